//! Observers read the recorded variables after each recorded step; they never
//! change the simulation. [`CsvWriter`] writes a file incrementally, row by row;
//! [`MemoryRecorder`] keeps everything in memory (tests, notebooks), also shared
//! with the caller while a session owns it ([`MemoryRecorder::shared`]).
//!
//! The run loop hands rows on through [`Observers`]: to the observers themselves
//! (offline runs), or through a preallocated lock-free ring to a [`WriterThread`]
//! that calls them (real-time runs: the loop thread only copies the row).

mod csv;
mod memory;
mod writer;

pub use csv::{CsvRows, CsvWriter, Results, format_number};
pub use memory::{MemoryRecorder, SharedRecorder};
pub use writer::WriterThread;

/// A recorded column: `"<instance>.<variable>"` and its unit.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    pub name: String,
    pub unit: Option<String>,
}

impl Column {
    /// The header of the column in a results file: `name [unit]`, or `name`.
    pub fn header(&self) -> String {
        match &self.unit {
            Some(u) => format!("{} [{u}]", self.name),
            None => self.name.clone(),
        }
    }
}

pub trait Observer {
    /// Called once before the first row.
    fn start(&mut self, columns: &[Column]) -> std::io::Result<()>;
    /// One row: the time and one value per column.
    fn observe(&mut self, time: f64, values: &[f64]) -> std::io::Result<()>;
    /// Hands the rows observed so far on (a file writes them). The run loop calls
    /// it after every row; the writer thread after each batch of rows.
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
    /// Called once at the end, also when the run failed.
    fn finish(&mut self) -> std::io::Result<()>;
}

/// The observers of a run as the run loop sees them: the observers themselves, or
/// the ring to the thread that calls them ([`WriterThread`]).
pub trait Observers {
    fn is_empty(&self) -> bool;
    /// Before the first row.
    fn start(&mut self, columns: &[Column]) -> std::io::Result<()>;
    /// One row, handed on before the next.
    fn observe(&mut self, time: f64, values: &[f64]) -> std::io::Result<()>;
    /// At the end, also when the run failed: every row handed on and every
    /// observer finished (the first error is returned, after all were finished).
    fn finish(&mut self) -> std::io::Result<()>;
    /// How often the loop waited for room to hand a row on (0 but for a writer
    /// thread that fell behind).
    fn waits(&self) -> u64 {
        0
    }
}

/// Calls every observer in turn: each row is observed and flushed before the
/// loop goes on (a crash keeps every row up to the last).
fn each_row(
    observers: &mut dyn Iterator<Item = &mut dyn Observer>,
    time: f64,
    values: &[f64],
) -> std::io::Result<()> {
    for o in observers {
        o.observe(time, values)?;
        o.flush()?;
    }
    Ok(())
}

/// Finishes every observer, also after one failed; the first error.
fn finish_all(observers: &mut dyn Iterator<Item = &mut dyn Observer>) -> std::io::Result<()> {
    let mut first = Ok(());
    for o in observers {
        let r = o.finish();
        if first.is_ok() {
            first = r;
        }
    }
    first
}

impl Observers for &mut [&mut dyn Observer] {
    fn is_empty(&self) -> bool {
        <[_]>::is_empty(self)
    }
    fn start(&mut self, columns: &[Column]) -> std::io::Result<()> {
        self.iter_mut().try_for_each(|o| o.start(columns))
    }
    fn observe(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        each_row(&mut self.iter_mut().map(|o| &mut **o as _), time, values)
    }
    fn finish(&mut self) -> std::io::Result<()> {
        finish_all(&mut self.iter_mut().map(|o| &mut **o as _))
    }
}

/// Owned observers, called on the loop's thread.
pub type Direct = Vec<Box<dyn Observer + Send>>;

impl Observers for Direct {
    fn is_empty(&self) -> bool {
        <[_]>::is_empty(self)
    }
    fn start(&mut self, columns: &[Column]) -> std::io::Result<()> {
        self.iter_mut().try_for_each(|o| o.start(columns))
    }
    fn observe(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        each_row(&mut self.iter_mut().map(|o| o.as_mut() as _), time, values)
    }
    fn finish(&mut self) -> std::io::Result<()> {
        finish_all(&mut self.iter_mut().map(|o| o.as_mut() as _))
    }
}
