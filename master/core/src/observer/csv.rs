//! CSV results, written so that a crash leaves a valid file: the header is
//! written first, then each row, and each row reaches the file as one `write` of a
//! complete line (the writer's buffer is flushed after every row, so it never holds
//! part of one across a crash).
//!
//! Numbers are written as Rust's shortest round-trip form (`{:?}`: `0.1`, `1e-5`,
//! `100.0`), so reading a file back gives the recorded values bit for bit.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::{Column, Observer};

pub struct CsvWriter {
    path: PathBuf,
    writer: Option<csv::Writer<File>>,
    /// One formatted number, reused.
    number: Vec<u8>,
}

/// Formats `x` as a results file writes it, into `out` (cleared first).
pub fn format_number(x: f64, out: &mut Vec<u8>) {
    out.clear();
    // Writing to a Vec cannot fail.
    let _ = write!(out, "{x:?}");
}

impl CsvWriter {
    /// Creates (truncates) the file; the folder is created if missing.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        let file = File::create(path).map_err(|e| {
            std::io::Error::new(e.kind(), format!("cannot create {}: {e}", path.display()))
        })?;
        Ok(CsvWriter {
            path: path.to_owned(),
            writer: Some(csv::Writer::from_writer(file)),
            number: Vec::with_capacity(32),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn fail(&self, e: impl std::fmt::Display) -> std::io::Error {
        std::io::Error::other(format!("writing {}: {e}", self.path.display()))
    }

    /// Ends the record and hands it to the file.
    fn end_row(&mut self) -> std::io::Result<()> {
        let Some(w) = self.writer.as_mut() else {
            return Ok(());
        };
        let r = w
            .write_record(None::<&[u8]>)
            .map_err(std::io::Error::other)
            .and_then(|()| w.flush());
        r.map_err(|e| self.fail(e))
    }
}

impl Observer for CsvWriter {
    fn start(&mut self, columns: &[Column]) -> std::io::Result<()> {
        if let Some(w) = self.writer.as_mut() {
            let header = std::iter::once("time [s]".to_string()).chain(columns.iter().map(Column::header));
            let r = header
                .map(|h| w.write_field(h))
                .collect::<Result<(), _>>();
            r.map_err(|e| self.fail(e))?;
        }
        self.end_row()
    }

    fn observe(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        if let Some(w) = self.writer.as_mut() {
            let mut write = |x: f64| {
                format_number(x, &mut self.number);
                w.write_field(&self.number)
            };
            let r = std::iter::once(time)
                .chain(values.iter().copied())
                .try_for_each(&mut write);
            if let Err(e) = r {
                return Err(std::io::Error::other(format!(
                    "writing {}: {e}",
                    self.path.display()
                )));
            }
        }
        self.end_row()
    }

    fn finish(&mut self) -> std::io::Result<()> {
        if let Some(w) = self.writer.take() {
            let file = w
                .into_inner()
                .map_err(|e| std::io::Error::other(format!("writing {}: {e}", self.path.display())))?;
            file.sync_all()?;
        }
        Ok(())
    }
}
