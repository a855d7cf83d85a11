//! Rows out of the real-time loop: a preallocated lock-free ring to a thread that
//! consumes them.
//!
//! The loop copies each row (a fixed number of `f64`s) into a single-producer
//! single-consumer ring (`rtrb`: wait-free, no allocation, no lock, no system
//! call); a thread of its own takes the rows out in batches and hands each to a
//! [`Sink`], which formats and writes them. The results' observers
//! ([`crate::observer::WriterThread`]), the telemetry ([`crate::telemetry`]) and the
//! hardware recordings ([`crate::recording`]) leave the loop this way.
//!
//! Nothing is dropped: when the ring is full (the disk stalled for longer than the
//! ring holds) the loop waits for room, and counts the waits. When the sink fails,
//! the loop's next row fails with its error (sinks that must never stop a run keep
//! their errors to themselves and report them at the end).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use rtrb::{Consumer, Producer, RingBuffer};

/// How long the consuming thread sleeps when the ring is empty, unless its sink
/// says otherwise ([`Sink::poll`]). Rows reach the sink at most this much later
/// than the loop made them; the loop never waits for it.
const POLL: Duration = Duration::from_millis(1);

/// How long the loop sleeps while the ring is full, before it looks again.
const FULL_WAIT: Duration = Duration::from_micros(100);

/// Where a spool's rows go, on the spool's thread.
pub trait Sink: Send + 'static {
    /// What the thread hands back at the end.
    type Output: Send + 'static;
    /// One row, in the order the loop pushed them.
    fn row(&mut self, row: &[f64]) -> std::io::Result<()>;
    /// After each batch of rows.
    fn flush(&mut self) -> std::io::Result<()>;
    /// After the last row, or after the first error (`result`: how the rows went).
    fn finish(self, result: std::io::Result<()>) -> Self::Output;
    /// How long to sleep when the ring is empty (a sink that only spills rows to
    /// disk may take them in larger batches: fewer wake-ups and system calls).
    fn poll(&self) -> Duration {
        POLL
    }
}

/// What the two threads share besides the ring.
#[derive(Default)]
struct Shared {
    /// Set by the loop: no more rows will come.
    closed: AtomicBool,
    /// Set by the consumer when the sink failed (the error is in `error`).
    failed: AtomicBool,
    /// Set by the consumer when it ended (also by a panic).
    ended: AtomicBool,
    error: Mutex<Option<String>>,
}

impl Shared {
    fn error(&self, what: &str) -> std::io::Error {
        let e = self.error.lock().unwrap_or_else(|p| p.into_inner());
        std::io::Error::other(
            e.clone()
                .unwrap_or_else(|| format!("the {what} thread ended")),
        )
    }
}

/// A spool: rows of `width` values into a ring, consumed by a [`Sink`] on a thread
/// of its own. The loop's end ([`Pusher`]) and the end that finishes it
/// ([`Joiner`]) may be held apart ([`Spool::split`]).
pub struct Spool<S: Sink> {
    pusher: Option<Pusher>,
    joiner: Joiner<S>,
}

/// The loop's end of a spool.
pub struct Pusher {
    producer: Producer<f64>,
    width: usize,
    shared: Arc<Shared>,
    what: &'static str,
    waits: u64,
}

/// The end that closes a spool and takes what its sink handed back. Dropped
/// unfinished (a panic, an early return), it still lets the sink take the rows
/// pushed and finish (what the sink does then with its file is the sink's).
pub struct Joiner<S: Sink> {
    thread: Option<JoinHandle<S::Output>>,
    shared: Arc<Shared>,
}

impl<S: Sink> Spool<S> {
    /// Starts `sink` on a thread named `name` (`what` names it in messages), with a
    /// ring of `rows` rows (at least 2) of `width` values (at least 1).
    pub fn start(
        sink: S,
        width: usize,
        rows: usize,
        name: &str,
        what: &'static str,
    ) -> std::io::Result<Spool<S>> {
        let width = width.max(1);
        let (producer, consumer) = RingBuffer::new(rows.max(2) * width);
        let shared = Arc::new(Shared::default());
        let theirs = shared.clone();
        let thread = std::thread::Builder::new()
            .name(name.into())
            .spawn(move || consume(sink, consumer, width, &theirs))
            .map_err(|e| {
                std::io::Error::new(e.kind(), format!("cannot start the {what} thread: {e}"))
            })?;
        Ok(Spool {
            pusher: Some(Pusher {
                producer,
                width,
                shared: shared.clone(),
                what,
                waits: 0,
            }),
            joiner: Joiner {
                thread: Some(thread),
                shared,
            },
        })
    }

    /// The two ends, to be held apart.
    pub fn split(mut self) -> (Pusher, Joiner<S>) {
        let pusher = self.pusher.take().expect("a spool is split once");
        (pusher, self.joiner)
    }

    /// Values per row.
    pub fn width(&self) -> usize {
        self.pusher.as_ref().map_or(0, |p| p.width)
    }

    /// Rows that fit in the ring now.
    pub fn room(&self) -> usize {
        self.pusher.as_ref().map_or(0, Pusher::room)
    }

    /// Times the loop found the ring full and waited.
    pub fn waits(&self) -> u64 {
        self.pusher.as_ref().map_or(0, |p| p.waits)
    }

    /// See [`Pusher::push_with`].
    pub fn push_with(&mut self, fill: impl FnOnce(&mut [f64], &mut [f64])) -> std::io::Result<()> {
        match self.pusher.as_mut() {
            Some(p) => p.push_with(fill),
            None => Err(std::io::Error::other("a row after the spool was split")),
        }
    }

    /// See [`Pusher::push`].
    pub fn push(&mut self, row: &[f64]) -> std::io::Result<()> {
        match self.pusher.as_mut() {
            Some(p) => p.push(row),
            None => Err(std::io::Error::other("a row after the spool was split")),
        }
    }

    /// No more rows: waits for the consumer to take the rest and finish the sink.
    /// `None` if its thread panicked.
    pub fn finish(mut self) -> Option<S::Output> {
        self.pusher = None;
        self.joiner.finish()
    }
}

impl Pusher {
    /// Rows that fit in the ring now.
    pub fn room(&self) -> usize {
        self.producer.slots() / self.width
    }

    /// Times the loop found the ring full and waited.
    pub fn waits(&self) -> u64 {
        self.waits
    }

    /// One row: `fill` writes its `width` values (given as the ring's two slices,
    /// the second empty unless the row wraps). Waits while the ring is full; fails
    /// when the sink has failed or its thread ended.
    pub fn push_with(&mut self, fill: impl FnOnce(&mut [f64], &mut [f64])) -> std::io::Result<()> {
        let mut waited = false;
        loop {
            if self.shared.failed.load(Ordering::Acquire) {
                return Err(self.shared.error(self.what));
            }
            if let Ok(mut chunk) = self.producer.write_chunk(self.width) {
                let (a, b) = chunk.as_mut_slices();
                fill(a, b);
                chunk.commit_all();
                return Ok(());
            }
            if !waited {
                waited = true;
                self.waits += 1;
            }
            if self.shared.ended.load(Ordering::Acquire) {
                return Err(self.shared.error(self.what));
            }
            // The consumer fell more than the whole ring behind: wait for it (on
            // the loop's own core it could not run while the loop spins).
            std::thread::sleep(FULL_WAIT);
        }
    }

    /// One row of `width` values.
    pub fn push(&mut self, row: &[f64]) -> std::io::Result<()> {
        if row.len() != self.width {
            // The ring has no frames: a row of another width would shift every
            // later one.
            return Err(std::io::Error::other(format!(
                "a row of {} values where the {} takes {}",
                row.len(),
                self.what,
                self.width
            )));
        }
        self.push_with(|a, b| {
            let (x, y) = row.split_at(a.len());
            a.copy_from_slice(x);
            b.copy_from_slice(y);
        })
    }
}

impl<S: Sink> Joiner<S> {
    /// No more rows: waits for the consumer to take the rest (rows pushed after this
    /// may be lost) and finish the sink. `None` if its thread panicked or was
    /// joined before.
    pub fn finish(&mut self) -> Option<S::Output> {
        self.shared.closed.store(true, Ordering::Release);
        self.thread.take()?.join().ok()
    }
}

impl<S: Sink> Drop for Joiner<S> {
    fn drop(&mut self) {
        if self.thread.is_some() {
            self.finish();
        }
    }
}

/// The consuming thread: batches of rows to the sink until the loop closes the
/// ring and it is empty.
fn consume<S: Sink>(
    mut sink: S,
    mut consumer: Consumer<f64>,
    width: usize,
    shared: &Shared,
) -> S::Output {
    /// Marks the consumer ended, also when the sink panics.
    struct Ended<'a>(&'a AtomicBool);
    impl Drop for Ended<'_> {
        fn drop(&mut self) {
            self.0.store(true, Ordering::Release);
        }
    }
    let _ended = Ended(&shared.ended);
    let mut row = vec![0.0; width];
    let result = (|| -> std::io::Result<()> {
        loop {
            // Read before looking at the ring: rows committed before the close are
            // then seen below.
            let closed = shared.closed.load(Ordering::Acquire);
            let batch = consumer.slots() / width;
            if batch == 0 {
                if closed {
                    return Ok(());
                }
                std::thread::sleep(sink.poll());
                continue;
            }
            for _ in 0..batch {
                let chunk = consumer
                    .read_chunk(width)
                    .map_err(|e| std::io::Error::other(e.to_string()))?;
                let (a, b) = chunk.as_slices();
                row[..a.len()].copy_from_slice(a);
                row[a.len()..].copy_from_slice(b);
                chunk.commit_all();
                sink.row(&row)?;
            }
            sink.flush()?;
        }
    })();
    if let Err(e) = &result {
        *shared.error.lock().unwrap_or_else(|p| p.into_inner()) = Some(e.to_string());
        shared.failed.store(true, Ordering::Release);
    }
    sink.finish(result)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Keeps every row; fails at row `fail_at` if given.
    struct Keep {
        rows: Vec<Vec<f64>>,
        fail_at: Option<usize>,
        flushes: usize,
    }

    impl Sink for Keep {
        type Output = (Vec<Vec<f64>>, usize, Option<String>);
        fn row(&mut self, row: &[f64]) -> std::io::Result<()> {
            if Some(self.rows.len()) == self.fail_at {
                return Err(std::io::Error::other("disk full"));
            }
            self.rows.push(row.to_vec());
            Ok(())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            self.flushes += 1;
            Ok(())
        }
        fn finish(self, r: std::io::Result<()>) -> Self::Output {
            (self.rows, self.flushes, r.err().map(|e| e.to_string()))
        }
    }

    fn keep(fail_at: Option<usize>) -> Keep {
        Keep {
            rows: Vec::new(),
            fail_at,
            flushes: 0,
        }
    }

    #[test]
    fn rows_through_a_small_ring_arrive_whole_and_in_order() {
        // 3 rows of 4 values for 500 rows: the ring goes round, and the loop may
        // have to wait for room.
        let mut s = Spool::start(keep(None), 4, 3, "t", "test").unwrap();
        for i in 0..500 {
            let x = f64::from(i);
            s.push(&[
                x,
                -x,
                x.sin(),
                f64::from_bits(0x7ff8_0000_0000_0001 + i as u64),
            ])
            .unwrap();
        }
        let (rows, _, e) = s.finish().unwrap();
        assert_eq!(e, None);
        assert_eq!(rows.len(), 500);
        for (i, r) in rows.iter().enumerate() {
            let x = i as f64;
            let want = [
                x,
                -x,
                x.sin(),
                f64::from_bits(0x7ff8_0000_0000_0001 + i as u64),
            ];
            assert_eq!(
                r.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                want.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                "row {i}"
            );
        }
    }

    #[test]
    fn a_failure_reaches_the_loop_and_a_wrong_width_is_refused() {
        let mut s = Spool::start(keep(Some(2)), 1, 2, "t", "test").unwrap();
        assert!(
            s.push(&[1.0, 2.0])
                .unwrap_err()
                .to_string()
                .contains("takes 1")
        );
        let mut failed = None;
        for i in 0..100_000 {
            if let Err(e) = s.push(&[f64::from(i)]) {
                failed = Some(e.to_string());
                break;
            }
            std::thread::sleep(Duration::from_micros(50));
        }
        assert!(failed.unwrap().contains("disk full"));
        let (rows, _, e) = s.finish().unwrap();
        assert_eq!(rows, vec![vec![0.0], vec![1.0]]);
        assert_eq!(e.as_deref(), Some("disk full"));
    }

    #[test]
    fn a_dropped_spool_finishes_its_sink() {
        struct Flag(Arc<AtomicBool>);
        impl Sink for Flag {
            type Output = ();
            fn row(&mut self, _: &[f64]) -> std::io::Result<()> {
                Ok(())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
            fn finish(self, _: std::io::Result<()>) {
                self.0.store(true, Ordering::Release);
            }
        }
        let done = Arc::new(AtomicBool::new(false));
        let mut s = Spool::start(Flag(done.clone()), 2, 4, "t", "test").unwrap();
        s.push(&[1.0, 2.0]).unwrap();
        drop(s);
        assert!(done.load(Ordering::Acquire));
    }
}
