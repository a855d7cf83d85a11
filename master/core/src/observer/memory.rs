//! Results kept in memory.

use std::sync::{Arc, Mutex, MutexGuard};

use super::{Column, Observer};

#[derive(Debug, Default, Clone)]
pub struct MemoryRecorder {
    pub columns: Vec<Column>,
    pub times: Vec<f64>,
    /// One row per recorded step.
    pub rows: Vec<Vec<f64>>,
    pub finished: bool,
}

impl MemoryRecorder {
    pub fn new() -> Self {
        Self::default()
    }

    /// A recorder to give a session (`Box::new(shared.clone())`) and read while or
    /// after it runs (`shared.lock()`).
    pub fn shared() -> SharedRecorder {
        SharedRecorder(Arc::new(Mutex::new(MemoryRecorder::new())))
    }

    /// The column of a recorded variable by name.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c.name == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

impl Observer for MemoryRecorder {
    fn start(&mut self, columns: &[Column]) -> std::io::Result<()> {
        self.columns = columns.to_vec();
        Ok(())
    }
    fn observe(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        self.times.push(time);
        self.rows.push(values.to_vec());
        Ok(())
    }
    fn finish(&mut self) -> std::io::Result<()> {
        self.finished = true;
        Ok(())
    }
}

/// A [`MemoryRecorder`] shared between a session and its caller.
#[derive(Debug, Clone, Default)]
pub struct SharedRecorder(Arc<Mutex<MemoryRecorder>>);

impl SharedRecorder {
    /// The recording so far.
    pub fn lock(&self) -> MutexGuard<'_, MemoryRecorder> {
        // A panic while recording leaves rows that are still rows.
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }
}

impl Observer for SharedRecorder {
    fn start(&mut self, columns: &[Column]) -> std::io::Result<()> {
        self.lock().start(columns)
    }
    fn observe(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        self.lock().observe(time, values)
    }
    fn finish(&mut self) -> std::io::Result<()> {
        self.lock().finish()
    }
}
