//! The observers of a real-time run, on their own thread.
//!
//! The loop thread copies each recorded row (time, then one value per column) into
//! the preallocated lock-free ring of a [`Spool`]; the writer thread takes the rows
//! out in batches, gives each to every observer and flushes them once per batch (a
//! results file gets one `write` of whole lines per batch instead of one per row).
//! The loop thread never formats a number or touches a file.
//!
//! Nothing is dropped: when the ring is full (the disk stalled for longer than the
//! ring holds) the loop waits for room, and the run's summary counts those waits.
//! When an observer fails, the next row the loop hands on fails with its error, and
//! the run ends as any failed run does (the rows written so far stay valid).

use super::{Column, Direct, Observers};
use crate::spool::{Sink, Spool};

/// The observers, as the writer thread's sink.
struct ObserversSink(Direct);

impl Sink for ObserversSink {
    type Output = (Direct, std::io::Result<()>);

    fn row(&mut self, row: &[f64]) -> std::io::Result<()> {
        for o in self.0.iter_mut() {
            o.observe(row[0], &row[1..])?;
        }
        Ok(())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        for o in self.0.iter_mut() {
            o.flush()?;
        }
        Ok(())
    }

    fn finish(mut self, result: std::io::Result<()>) -> Self::Output {
        let finished = Observers::finish(&mut self.0);
        (self.0, result.and(finished))
    }
}

/// Observers called on a writer thread, fed through a ring of `rows` rows (see the
/// module documentation). Before [`Observers::start`] and after
/// [`Observers::finish`] it holds the observers.
pub struct WriterThread {
    observers: Option<Direct>,
    rows: usize,
    spool: Option<Spool<ObserversSink>>,
    waits: u64,
    empty: bool,
}

impl WriterThread {
    /// `observers` on a thread of their own, with room for `rows` rows between the
    /// loop and them (at least 2).
    pub fn new(observers: Direct, rows: usize) -> WriterThread {
        WriterThread {
            empty: observers.is_empty(),
            observers: Some(observers),
            rows: rows.max(2),
            spool: None,
            waits: 0,
        }
    }

    /// Rows that fit in the ring now (0 before the start).
    pub fn room(&self) -> usize {
        self.spool.as_ref().map_or(0, Spool::room)
    }
}

impl Observers for WriterThread {
    fn is_empty(&self) -> bool {
        self.empty
    }

    /// Starts the observers on the calling thread (their errors are the start's),
    /// then hands them to the writer thread.
    fn start(&mut self, columns: &[Column]) -> std::io::Result<()> {
        let mut observers = self
            .observers
            .take()
            .ok_or_else(|| std::io::Error::other("the writer thread was started twice"))?;
        if let Err(e) = Observers::start(&mut observers, columns) {
            self.observers = Some(observers);
            return Err(e);
        }
        let sink = ObserversSink(observers);
        self.spool = Some(Spool::start(
            sink,
            columns.len() + 1,
            self.rows,
            "cosim-writer",
            "results writer",
        )?);
        Ok(())
    }

    fn observe(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        let Some(spool) = self.spool.as_mut() else {
            return Err(std::io::Error::other(
                "a row before the writer thread was started, or after it finished",
            ));
        };
        if values.len() + 1 != spool.width() {
            // The ring has no frames: a row of another width would shift every
            // later one.
            return Err(std::io::Error::other(format!(
                "a row of {} values for {} columns",
                values.len(),
                spool.width() - 1
            )));
        }
        let result = spool.push_with(|a, b| {
            let row = std::iter::once(time).chain(values.iter().copied());
            for (slot, x) in a.iter_mut().chain(b.iter_mut()).zip(row) {
                *slot = x;
            }
        });
        self.waits = spool.waits();
        result
    }

    fn finish(&mut self) -> std::io::Result<()> {
        let Some(spool) = self.spool.take() else {
            // Never started: finish the observers here.
            return match self.observers.as_mut() {
                Some(o) => Observers::finish(o),
                None => Ok(()),
            };
        };
        match spool.finish() {
            Some((observers, result)) => {
                self.observers = Some(observers);
                result
            }
            None => Err(std::io::Error::other(
                "the results writer thread panicked; the results file holds the rows written before",
            )),
        }
    }

    fn waits(&self) -> u64 {
        self.waits
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observer::{MemoryRecorder, Observer};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::Duration;

    fn columns(n: usize) -> Vec<Column> {
        (0..n)
            .map(|k| Column::new(format!("m.x{k}"), None))
            .collect()
    }

    /// An observer that holds every row until told (counting the rows that came to
    /// the gate), then fails at a given row.
    struct Gate {
        open: Arc<AtomicBool>,
        entered: Arc<std::sync::atomic::AtomicUsize>,
        seen: usize,
        fail_at: Option<usize>,
    }

    impl Gate {
        fn new(open: bool, fail_at: Option<usize>) -> Gate {
            Gate {
                open: Arc::new(AtomicBool::new(open)),
                entered: Arc::default(),
                seen: 0,
                fail_at,
            }
        }
    }

    impl Observer for Gate {
        fn start(&mut self, _: &[Column]) -> std::io::Result<()> {
            Ok(())
        }
        fn observe(&mut self, _: f64, _: &[f64]) -> std::io::Result<()> {
            self.entered.fetch_add(1, Ordering::AcqRel);
            while !self.open.load(Ordering::Acquire) {
                std::thread::sleep(Duration::from_micros(50));
            }
            self.seen += 1;
            if Some(self.seen) == self.fail_at {
                return Err(std::io::Error::other("disk full"));
            }
            Ok(())
        }
        fn finish(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn every_row_arrives_in_order_bit_for_bit() {
        let shared = MemoryRecorder::shared();
        // A ring of 3 rows for 1000 rows: it goes round, and the loop may have to
        // wait.
        let mut w = WriterThread::new(vec![Box::new(shared.clone())], 3);
        w.start(&columns(3)).unwrap();
        let rows: Vec<[f64; 3]> = (0..1000)
            .map(|i| {
                let x = f64::from(i);
                [
                    x.sin(),
                    -x / 3.0,
                    f64::from_bits(0x7ff0_0000_0000_0001 + i as u64),
                ]
            })
            .collect();
        for (i, r) in rows.iter().enumerate() {
            w.observe(i as f64 * 1e-4, r).unwrap();
        }
        w.finish().unwrap();
        let got = shared.lock();
        assert!(got.finished);
        assert_eq!(got.rows.len(), 1000);
        for (i, (r, t)) in got.rows.iter().zip(&got.times).enumerate() {
            assert_eq!(t.to_bits(), (i as f64 * 1e-4).to_bits());
            let want: Vec<u64> = rows[i].iter().map(|x| x.to_bits()).collect();
            let have: Vec<u64> = r.iter().map(|x| x.to_bits()).collect();
            assert_eq!(have, want, "row {i}");
        }
    }

    #[test]
    fn a_full_ring_makes_the_loop_wait_and_loses_nothing() {
        let gate = Gate::new(false, None);
        let (open, entered) = (gate.open.clone(), gate.entered.clone());
        let shared = MemoryRecorder::shared();
        let mut w = WriterThread::new(vec![Box::new(gate), Box::new(shared.clone())], 4);
        w.start(&columns(2)).unwrap();
        // The writer takes the first row out of the ring and holds it at the gate.
        w.observe(0.0, &[0.0, 1.0]).unwrap();
        while entered.load(Ordering::Acquire) == 0 {
            std::thread::sleep(Duration::from_micros(100));
        }
        // Then the ring fills without waiting...
        let mut i = 1;
        while w.room() > 0 {
            w.observe(f64::from(i), &[0.0, 1.0]).unwrap();
            i += 1;
        }
        assert_eq!(i, 5, "a ring of 4 rows");
        assert_eq!(w.waits(), 0);
        // ...and the next row waits until the writer goes on.
        let opener = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            open.store(true, Ordering::Release);
        });
        for i in 5..20 {
            w.observe(f64::from(i), &[0.0, 1.0]).unwrap();
        }
        opener.join().unwrap();
        assert!(w.waits() >= 1, "the loop never waited for room");
        w.finish().unwrap();
        let rows = shared.lock();
        assert_eq!(rows.times, (0..20).map(f64::from).collect::<Vec<_>>());
    }

    #[test]
    fn a_row_of_the_wrong_width_is_refused() {
        let mut w = WriterThread::new(vec![Box::new(MemoryRecorder::new())], 8);
        w.start(&columns(2)).unwrap();
        let e = w.observe(0.0, &[1.0]).unwrap_err();
        assert!(e.to_string().contains("1 values for 2 columns"), "{e}");
        w.finish().unwrap();
    }

    #[test]
    fn an_observer_failure_reaches_the_loop_and_the_finish() {
        let gate = Gate::new(true, Some(3));
        let mut w = WriterThread::new(vec![Box::new(gate)], 2);
        w.start(&columns(1)).unwrap();
        // Rows go in until the writer has failed at the third; the loop is then
        // told at its next row (a bounded number of rows later).
        let mut failed_at = None;
        for i in 0..100_000 {
            if let Err(e) = w.observe(f64::from(i), &[0.0]) {
                assert!(e.to_string().contains("disk full"), "{e}");
                failed_at = Some(i);
                break;
            }
            if i > 10 {
                std::thread::sleep(Duration::from_micros(100));
            }
        }
        assert!(failed_at.is_some(), "the failure never reached the loop");
        let e = w.finish().unwrap_err();
        assert!(e.to_string().contains("disk full"), "{e}");
    }

    #[test]
    fn a_start_failure_is_the_starts_and_finish_still_finishes() {
        struct NoStart(Arc<AtomicBool>);
        impl Observer for NoStart {
            fn start(&mut self, _: &[Column]) -> std::io::Result<()> {
                Err(std::io::Error::other("cannot create results.csv"))
            }
            fn observe(&mut self, _: f64, _: &[f64]) -> std::io::Result<()> {
                Ok(())
            }
            fn finish(&mut self) -> std::io::Result<()> {
                self.0.store(true, Ordering::Release);
                Ok(())
            }
        }
        let finished = Arc::new(AtomicBool::new(false));
        let mut w = WriterThread::new(vec![Box::new(NoStart(finished.clone()))], 8);
        let e = w.start(&columns(1)).unwrap_err();
        assert!(e.to_string().contains("results.csv"), "{e}");
        assert!(w.observe(0.0, &[1.0]).is_err());
        w.finish().unwrap();
        assert!(finished.load(Ordering::Acquire));
    }
}
