//! Observers read the recorded variables after each recorded step; they never
//! change the simulation. [`CsvWriter`] writes a file incrementally, row by row;
//! [`MemoryRecorder`] keeps everything in memory (tests, notebooks), also shared
//! with the caller while a session owns it ([`MemoryRecorder::shared`]).

mod csv;
mod memory;

pub use csv::{CsvRows, CsvWriter, Results, format_number};
pub use memory::{MemoryRecorder, SharedRecorder};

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
    /// Called once at the end, also when the run failed.
    fn finish(&mut self) -> std::io::Result<()>;
}

/// The observers of a run, borrowed or owned.
pub trait Observers {
    fn is_empty(&self) -> bool;
    /// Calls `f` on every observer in order, stopping at the first error.
    fn each(
        &mut self,
        f: &mut dyn FnMut(&mut dyn Observer) -> std::io::Result<()>,
    ) -> std::io::Result<()>;
}

impl Observers for &mut [&mut dyn Observer] {
    fn is_empty(&self) -> bool {
        <[_]>::is_empty(self)
    }
    fn each(
        &mut self,
        f: &mut dyn FnMut(&mut dyn Observer) -> std::io::Result<()>,
    ) -> std::io::Result<()> {
        self.iter_mut().try_for_each(|o| f(&mut **o))
    }
}

impl Observers for Vec<Box<dyn Observer + Send>> {
    fn is_empty(&self) -> bool {
        <[_]>::is_empty(self)
    }
    fn each(
        &mut self,
        f: &mut dyn FnMut(&mut dyn Observer) -> std::io::Result<()>,
    ) -> std::io::Result<()> {
        self.iter_mut().try_for_each(|o| f(o.as_mut()))
    }
}
