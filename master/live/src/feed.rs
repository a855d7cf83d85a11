//! What a live run hands the server: the newest row, the run's state, and the
//! loop's own counters.
//!
//! [`LiveObserver`] is one of the run's observers. In a real-time run it runs on
//! the writer thread, fed from the loop through the preallocated ring like the
//! results file; it keeps only the newest row (a copy into a buffer allocated at
//! the start), so it never holds the writer up. The server's threads take that row
//! at their own rate ([`Feed::newest`]).

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Instant;

use cosim_core::observer::{Column, Observer};
use cosim_core::system::Liveness;

/// Where a run is, as the page shows it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    /// Set up, not started (a `--live-wait` for the first page, or the
    /// initialization).
    Waiting,
    Running,
    Finished,
    Failed,
}

impl RunState {
    pub fn as_str(self) -> &'static str {
        match self {
            RunState::Waiting => "waiting",
            RunState::Running => "running",
            RunState::Finished => "finished",
            RunState::Failed => "failed",
        }
    }

    pub fn is_over(self) -> bool {
        matches!(self, RunState::Finished | RunState::Failed)
    }
}

/// The newest row: its model time and values.
#[derive(Debug, Clone)]
pub struct Row {
    /// Counts the rows observed (0: none yet).
    pub seq: u64,
    pub time: f64,
    pub values: Vec<f64>,
}

#[derive(Debug)]
struct Inner {
    columns: Vec<Column>,
    row: Row,
    state: RunState,
    message: String,
    /// Changes whenever `state` or `message` does.
    state_seq: u64,
    liveness: Option<Arc<Liveness>>,
    started: Option<Instant>,
    /// Pages connected now, and ever.
    pages: usize,
    pages_ever: u64,
}

/// Shared by the run (through [`LiveObserver`] and the CLI's state changes) and
/// the server's threads.
#[derive(Debug)]
pub struct Feed {
    inner: Mutex<Inner>,
    wake: std::sync::Condvar,
}

impl Default for Feed {
    fn default() -> Self {
        Feed {
            inner: Mutex::new(Inner {
                columns: Vec::new(),
                row: Row {
                    seq: 0,
                    time: 0.0,
                    values: Vec::new(),
                },
                state: RunState::Waiting,
                message: String::new(),
                state_seq: 0,
                liveness: None,
                started: None,
                pages: 0,
                pages_ever: 0,
            }),
            wake: std::sync::Condvar::new(),
        }
    }
}

impl Feed {
    pub fn new() -> Arc<Feed> {
        Arc::new(Feed::default())
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        // A panic elsewhere while holding it leaves plain data: go on with it.
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// An observer that hands this feed every row.
    pub fn observer(self: &Arc<Feed>) -> LiveObserver {
        LiveObserver { feed: self.clone() }
    }

    /// The run's counters (steps, deadlines missed, lateness) and its start.
    pub fn attach(&self, liveness: Arc<Liveness>) {
        self.lock().liveness = Some(liveness);
    }

    /// The state the page shows, with a message (the error of a failed run).
    pub fn set_state(&self, state: RunState, message: impl Into<String>) {
        let mut g = self.lock();
        if state == RunState::Running && g.started.is_none() {
            g.started = Some(Instant::now());
        }
        g.state = state;
        g.message = message.into();
        g.state_seq += 1;
        drop(g);
        self.wake.notify_all();
    }

    pub fn state(&self) -> (RunState, String, u64) {
        let g = self.lock();
        (g.state, g.message.clone(), g.state_seq)
    }

    pub fn columns(&self) -> Vec<Column> {
        self.lock().columns.clone()
    }

    /// The newest row into `out` if it is newer than `seen` (a row's `seq`);
    /// whether it was.
    pub fn newest(&self, seen: u64, out: &mut Row) -> bool {
        let g = self.lock();
        if g.row.seq == seen {
            return false;
        }
        out.seq = g.row.seq;
        out.time = g.row.time;
        out.values.clear();
        out.values.extend_from_slice(&g.row.values);
        true
    }

    /// Steps done, deadlines missed, the newest step's lateness (s), and the
    /// seconds since the run started.
    pub fn counters(&self) -> (u64, u64, f64, f64) {
        let g = self.lock();
        let wall = g.started.map_or(0.0, |s| s.elapsed().as_secs_f64());
        match &g.liveness {
            Some(l) => (l.steps(), l.missed(), l.lateness(), wall),
            None => (0, 0, 0.0, wall),
        }
    }

    /// A page connected (false when `limit` pages already are).
    pub fn page_connected(&self, limit: usize) -> bool {
        let mut g = self.lock();
        if g.pages >= limit {
            return false;
        }
        g.pages += 1;
        g.pages_ever += 1;
        drop(g);
        self.wake.notify_all();
        true
    }

    pub fn page_left(&self) {
        let mut g = self.lock();
        g.pages = g.pages.saturating_sub(1);
    }

    /// Pages connected now.
    pub fn pages(&self) -> usize {
        self.lock().pages
    }

    /// Waits until a page has connected, at most `timeout`; whether one did.
    pub fn wait_for_page(&self, timeout: std::time::Duration) -> bool {
        self.wait_for_page_unless(timeout, &std::sync::atomic::AtomicBool::new(false))
    }

    /// [`Feed::wait_for_page`], ending early once `stop` is set (a signal).
    pub fn wait_for_page_unless(
        &self,
        timeout: std::time::Duration,
        stop: &std::sync::atomic::AtomicBool,
    ) -> bool {
        let deadline = Instant::now().checked_add(timeout);
        let mut g = self.lock();
        while g.pages_ever == 0 && !stop.load(std::sync::atomic::Ordering::Relaxed) {
            let left = match deadline {
                Some(d) => d.saturating_duration_since(Instant::now()),
                None => std::time::Duration::from_secs(3600),
            };
            if left.is_zero() {
                break;
            }
            // Woken by a page, or every 50 ms to look at `stop`.
            let slice = left.min(std::time::Duration::from_millis(50));
            g = self
                .wake
                .wait_timeout(g, slice)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
        g.pages_ever > 0
    }

    /// Waits until every page has left, at most `timeout`.
    pub fn wait_for_pages_to_leave(&self, timeout: std::time::Duration) {
        let deadline = Instant::now() + timeout;
        while self.pages() > 0 && Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
    }
}

/// The run's observer that keeps the newest row for the server.
#[derive(Debug)]
pub struct LiveObserver {
    feed: Arc<Feed>,
}

impl Observer for LiveObserver {
    fn start(&mut self, columns: &[Column]) -> std::io::Result<()> {
        let mut g = self.feed.lock();
        g.columns = columns.to_vec();
        // Allocated once: a row is a copy into this buffer.
        g.row.values = vec![f64::NAN; columns.len()];
        Ok(())
    }

    /// A copy under a lock that the page threads take for as long as a copy
    /// (on the writer thread in a real-time run; in an offline run, which has no
    /// deadlines, on the loop's thread).
    fn observe(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        let mut g = self.feed.lock();
        let row = &mut g.row;
        row.seq += 1;
        row.time = time;
        if row.values.len() == values.len() {
            row.values.copy_from_slice(values);
        } else {
            row.values.clear();
            row.values.extend_from_slice(values);
        }
        Ok(())
    }

    fn finish(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_newest_row_is_handed_once_and_in_full() {
        let feed = Feed::new();
        let mut o = feed.observer();
        o.start(&[
            Column::new("a.x", None),
            Column::new("a.y", Some("m".into())),
        ])
        .unwrap();
        let mut row = Row {
            seq: 0,
            time: 0.0,
            values: Vec::new(),
        };
        assert!(!feed.newest(0, &mut row), "no row yet");
        o.observe(0.0, &[1.0, 2.0]).unwrap();
        o.observe(0.5, &[3.0, 4.0]).unwrap();
        assert!(feed.newest(0, &mut row));
        assert_eq!(
            (row.seq, row.time, row.values.as_slice()),
            (2, 0.5, &[3.0, 4.0][..])
        );
        assert!(!feed.newest(row.seq, &mut row), "nothing newer");
        o.observe(1.0, &[5.0, 6.0]).unwrap();
        assert!(feed.newest(2, &mut row));
        assert_eq!(row.values, [5.0, 6.0]);
    }

    #[test]
    fn pages_are_counted_and_limited() {
        let feed = Feed::new();
        assert!(!feed.wait_for_page(std::time::Duration::from_millis(1)));
        assert!(feed.page_connected(2));
        assert!(feed.page_connected(2));
        assert!(!feed.page_connected(2), "a third page is refused");
        assert!(feed.wait_for_page(std::time::Duration::ZERO));
        feed.page_left();
        assert_eq!(feed.pages(), 1);
    }
}
