//! Signals that drive unconnected inputs: functions of simulated time.
//!
//! The shapes, their checks and the table's interpolation are the signals FMU's
//! (fmus/signals, `signals::shape`): a source exported as an instance of that FMU
//! computes the same numbers. [`Signal::value`] is called every communication
//! step, so it never allocates; a table looks its time up with a binary search.

use std::path::{Path, PathBuf};

pub use signals::Shape;

/// A signal `s(t)`; values are in the unit of the input it drives.
#[derive(Debug, Clone, PartialEq)]
pub enum Signal {
    /// One of the signals FMU's shapes given by its parameters: constant, step,
    /// ramp, pulse train, raised-cosine pulse (a table is [`Signal::Table`], which
    /// owns its rows).
    Shape(Shape<'static>),
    /// A column of a CSV file, linearly interpolated in time, held outside its range.
    Table(Table),
}

impl Signal {
    /// The signal's value at time `t` (s).
    pub fn value(&self, t: f64) -> f64 {
        self.shape().value(t)
    }

    /// The signal as the signals FMU's shape: its kind and parameters (a table's
    /// rows borrowed).
    pub fn shape(&self) -> Shape<'_> {
        match self {
            Signal::Shape(shape) => *shape,
            Signal::Table(table) => table.shape(),
        }
    }

    /// The kind's name as written in the file (`step`, `pulse_train`, ...).
    pub fn kind(&self) -> &'static str {
        self.shape().kind().name()
    }

    /// Checks the parameters (finite, durations positive, ...); the message says which.
    pub(crate) fn check(&self) -> Result<(), String> {
        self.shape().check()
    }
}

/// One column of a CSV file against its first column (time, s).
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The CSV file (absolute).
    pub file: PathBuf,
    /// The column's header.
    pub column: String,
    /// Times (s), never decreasing: two rows of the same time are an event, the
    /// value before it and the value from it on.
    pub times: Vec<f64>,
    /// The column's values, one per time.
    pub values: Vec<f64>,
    /// Hold each value until the next row instead of interpolating: for Integer,
    /// Boolean and discrete Real inputs (set when the table is resolved).
    pub hold: bool,
}

/// Why a table could not be loaded: the message and, if on one line, the line.
#[derive(Debug, Clone, PartialEq)]
pub struct TableError {
    pub line: Option<usize>,
    pub message: String,
}

impl Table {
    /// Reads `column` of the CSV file at `file` (read with the csv crate: quoted
    /// headers, spaces around fields): a header row, then rows of numbers, time in
    /// the first column. Blank lines and lines starting with `#` are skipped.
    pub fn load(file: &Path, column: &str) -> Result<Table, TableError> {
        let text = std::fs::read_to_string(file).map_err(|e| TableError {
            line: None,
            message: format!(
                "cannot read it: {e}; check the path (relative to the experiment file)"
            ),
        })?;
        Table::parse(&text, file, column)
    }

    /// [`Table::load`] from text already read (`file` is only remembered).
    pub fn parse(text: &str, file: &Path, column: &str) -> Result<Table, TableError> {
        Table::parse_values(text, file, column, |field| {
            field.parse::<f64>().ok().filter(|x| x.is_finite())
        })
    }

    /// `column` of the CSV file at `file` as texts (a String input's values): the
    /// table's values are indices into the texts returned, held from row to row.
    /// Times as in [`Table::load`].
    pub fn load_texts(file: &Path, column: &str) -> Result<(Table, Vec<String>), TableError> {
        let text = std::fs::read_to_string(file).map_err(|e| TableError {
            line: None,
            message: format!(
                "cannot read it: {e}; check the path (relative to the experiment file)"
            ),
        })?;
        let mut texts: Vec<String> = Vec::new();
        let mut table = Table::parse_values(&text, file, column, |field| {
            let k = texts.iter().position(|t| t == field).unwrap_or_else(|| {
                texts.push(field.to_owned());
                texts.len() - 1
            });
            Some(k as f64)
        })?;
        table.hold = true;
        Ok((table, texts))
    }

    /// The table, each value of `column` made a number by `value` (`None`: not a
    /// number, refused).
    fn parse_values(
        text: &str,
        file: &Path,
        column: &str,
        mut value: impl FnMut(&str) -> Option<f64>,
    ) -> Result<Table, TableError> {
        let mut csv = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        // Lines of only spaces are blank too (the csv crate skips empty ones).
        let mut rows = csv
            .records()
            .filter(|r| !matches!(r, Ok(r) if r.iter().all(str::is_empty)));
        let line_of = |r: &csv::StringRecord| r.position().map(|p| p.line() as usize);
        let broken = |e: csv::Error| TableError {
            line: e.position().map(|p| p.line() as usize),
            message: e.to_string(),
        };
        let header = rows
            .next()
            .ok_or_else(|| TableError {
                line: None,
                message: "the file is empty; it needs a header row (time first) and data rows"
                    .into(),
            })?
            .map_err(broken)?;
        let header_line = line_of(&header);
        let headers: Vec<&str> = header.iter().collect();
        let index = match headers.iter().position(|h| *h == column) {
            Some(0) => {
                return Err(TableError {
                    line: header_line,
                    message: format!(
                        "column \"{column}\" is the time column (the first); choose a data column: {}",
                        headers[1..].join(", ")
                    ),
                });
            }
            Some(i) => i,
            None => {
                return Err(TableError {
                    line: header_line,
                    message: format!(
                        "no column \"{column}\" in the header (columns: {}){}",
                        headers.join(", "),
                        super::names::did_you_mean(column, headers.iter().skip(1).copied())
                    ),
                });
            }
        };
        let mut times = Vec::new();
        let mut values = Vec::new();
        for row in rows {
            let row = row.map_err(broken)?;
            let line = line_of(&row);
            if row.len() != headers.len() {
                return Err(TableError {
                    line,
                    message: format!(
                        "{} fields, but the header has {} columns; every row needs one value per column",
                        row.len(),
                        headers.len()
                    ),
                });
            }
            let not_a_number = |i: usize| TableError {
                line,
                message: format!(
                    "column {} (\"{}\"): \"{}\" is not a finite number",
                    i + 1,
                    headers[i],
                    &row[i]
                ),
            };
            let t = row[0]
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| not_a_number(0))?;
            let v = value(&row[index]).ok_or_else(|| not_a_number(index))?;
            signals::check_next_time(&times, t).map_err(|message| TableError { line, message })?;
            times.push(t);
            values.push(v);
        }
        if times.is_empty() {
            return Err(TableError {
                line: None,
                message: "no data rows after the header; add rows of time and values".into(),
            });
        }
        Ok(Table {
            file: file.to_path_buf(),
            column: column.to_string(),
            times,
            values,
            hold: false,
        })
    }

    /// The value at `t`: linear interpolation (or, with `hold`, the last row's value
    /// at or before `t`); the first/last value outside the table's time range. At an
    /// event (two rows of one time) the second row's value applies from its time on.
    pub fn value(&self, t: f64) -> f64 {
        signals::table_value(&self.times, &self.values, self.hold, t)
    }

    /// The table as the signals FMU's shape (its rows borrowed).
    pub fn shape(&self) -> Shape<'_> {
        Shape::Table {
            times: &self.times,
            values: &self.values,
            hold: self.hold,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn constant() {
        let s = Signal::Shape(Shape::Constant { value: 2.5 });
        assert_eq!(s.value(-1.0), 2.5);
        assert_eq!(s.value(0.0), 2.5);
        assert_eq!(s.value(1e6), 2.5);
    }

    #[test]
    fn step_is_after_exactly_at_t0() {
        let s = Signal::Shape(Shape::Step {
            t0: 0.05,
            before: 0.0,
            after: 1.0,
        });
        assert_eq!(s.value(0.0), 0.0);
        assert_eq!(s.value(0.0499), 0.0);
        assert_eq!(s.value(0.05 - 1e-9), 0.0);
        assert_eq!(s.value(0.05), 1.0);
        assert_eq!(s.value(0.2), 1.0);
        // The grid time 500 * 1e-4 is the step time even if it rounds below 0.05.
        assert_eq!(s.value(500.0 * 1e-4), 1.0);
        let mut t = 0.0_f64;
        for _ in 0..500 {
            t += 1e-4;
        }
        assert!((t - 0.05).abs() < 1e-14, "{t}");
        assert_eq!(s.value(t), 1.0);
        assert_eq!(s.value(0.05 - 1e-15), 1.0);
    }

    #[test]
    fn ramp_edges_and_middle() {
        let s = Signal::Shape(Shape::Ramp {
            t0: 1.0,
            t1: 3.0,
            from: 2.0,
            to: -2.0,
        });
        assert_eq!(s.value(0.0), 2.0);
        assert_eq!(s.value(1.0), 2.0);
        assert!(close(s.value(1.5), 1.0));
        assert!(close(s.value(2.0), 0.0));
        assert_eq!(s.value(3.0), -2.0);
        assert_eq!(s.value(10.0), -2.0);
    }

    #[test]
    fn pulse_train_edges() {
        let s = Signal::Shape(Shape::PulseTrain {
            t0: 1.0,
            period: 0.5,
            width: 0.125,
            low: -1.0,
            high: 4.0,
        });
        assert_eq!(s.value(0.0), -1.0);
        assert_eq!(s.value(0.999), -1.0);
        assert_eq!(s.value(1.0), 4.0); // rising edge at t0
        assert_eq!(s.value(1.1), 4.0);
        assert_eq!(s.value(1.125), -1.0); // falling edge at t0 + width
        assert_eq!(s.value(1.3), -1.0);
        assert_eq!(s.value(1.5), 4.0); // next period
        assert_eq!(s.value(1.625), -1.0);
        assert_eq!(s.value(1.4999999), -1.0);
        assert_eq!(s.value(101.0), 4.0);
        assert_eq!(s.value(101.2), -1.0);
        // Grid times that round just below an edge count as on it.
        assert_eq!(s.value(1.0 + 5.0 * 0.1), 4.0);
        assert_eq!(s.value(1.5 - 1e-15), 4.0);
        // Width 0: never high; width = period: always high after t0.
        let never = Signal::Shape(Shape::PulseTrain {
            t0: 0.0,
            period: 1.0,
            width: 0.0,
            low: 0.0,
            high: 1.0,
        });
        assert_eq!(never.value(0.0), 0.0);
        assert_eq!(never.value(2.0), 0.0);
        let always = Signal::Shape(Shape::PulseTrain {
            t0: 0.0,
            period: 1.0,
            width: 1.0,
            low: 0.0,
            high: 1.0,
        });
        assert_eq!(always.value(0.0), 1.0);
        assert_eq!(always.value(0.999999), 1.0);
        assert_eq!(always.value(3.0), 1.0);
    }

    #[test]
    fn cosine_pulse_shape() {
        let s = Signal::Shape(Shape::CosinePulse {
            t0: 0.1,
            duration: 0.15,
            amplitude: 5.7,
        });
        assert_eq!(s.value(0.0), 0.0);
        assert_eq!(s.value(0.1), 0.0);
        assert!(close(s.value(0.1 + 0.075), 5.7)); // peak at the middle
        assert!(close(
            s.value(0.1 + 0.0375),
            5.7 / 2.0 * (1.0 - (std::f64::consts::PI / 2.0).cos())
        ));
        assert!(s.value(0.25).abs() < 1e-12);
        assert_eq!(s.value(0.2500001), 0.0);
        assert_eq!(s.value(1.0), 0.0);
    }

    fn table() -> Table {
        let csv = "time, TA, GAS\n# a comment\n0.0, 0.0, 1\n\n1.0, 10.0, 2\n3.0, 30.0, 4\n";
        Table::parse(csv, Path::new("emg.csv"), "TA").unwrap()
    }

    #[test]
    fn an_event_row_jumps_and_hold_keeps_each_value_to_the_next_row() {
        let csv = "t,x\n0,0\n1,10\n1,20\n2,0\n";
        let mut t = Table::parse(csv, Path::new("x.csv"), "x").unwrap();
        assert_eq!(t.value(0.5), 5.0);
        assert_eq!(t.value(1.0 - 1e-9).round(), 10.0);
        assert_eq!(
            t.value(1.0),
            20.0,
            "from the event on, the second row's value"
        );
        assert_eq!(t.value(1.5), 10.0);
        t.hold = true;
        assert_eq!(t.value(0.999), 0.0);
        assert_eq!(t.value(1.0), 20.0);
        assert_eq!(t.value(1.999), 20.0);
        assert_eq!(t.value(5.0), 0.0);
        let e = Table::parse("t,x\n0,0\n1,1\n1,2\n1,3\n", Path::new("x.csv"), "x").unwrap_err();
        assert!(e.message.contains("three rows"), "{e:?}");
        let e = Table::parse("t,x\n1,0\n0,1\n", Path::new("x.csv"), "x").unwrap_err();
        assert!(e.message.contains("must not decrease"), "{e:?}");
    }

    #[test]
    fn table_interpolates_and_holds() {
        let s = Signal::Table(table());
        assert_eq!(s.value(-5.0), 0.0);
        assert_eq!(s.value(0.0), 0.0);
        assert!(close(s.value(0.25), 2.5));
        assert_eq!(s.value(1.0), 10.0);
        assert!(close(s.value(2.0), 20.0));
        assert!(close(s.value(2.9), 29.0));
        assert_eq!(s.value(3.0), 30.0);
        assert_eq!(s.value(100.0), 30.0);
        let gas = Table::parse("t,TA,GAS\n0,0,1\n2,0,3\n", Path::new("x.csv"), "GAS").unwrap();
        assert_eq!(gas.value(1.0), 2.0);
        let single = Table::parse("t,x\n1,7\n", Path::new("x.csv"), "x").unwrap();
        assert_eq!(single.value(0.0), 7.0);
        assert_eq!(single.value(1.0), 7.0);
        assert_eq!(single.value(2.0), 7.0);
    }

    #[test]
    fn table_errors_name_line_and_column() {
        let f = Path::new("emg.csv");
        let e = Table::parse("time,TA\n0,1\n1,abc\n", f, "TA").unwrap_err();
        assert_eq!(e.line, Some(3));
        assert!(
            e.message
                .contains("column 2 (\"TA\"): \"abc\" is not a finite number"),
            "{}",
            e.message
        );
        let e = Table::parse("time,TA\n0,1\n1\n", f, "TA").unwrap_err();
        assert_eq!(e.line, Some(3));
        assert!(
            e.message.contains("1 fields, but the header has 2 columns"),
            "{}",
            e.message
        );
        let e = Table::parse("time,TA,GAS\n0,1,2\n", f, "TX").unwrap_err();
        assert_eq!(e.line, Some(1));
        assert!(e.message.contains("no column \"TX\""), "{}", e.message);
        assert!(e.message.contains("did you mean \"TA\"?"), "{}", e.message);
        let e = Table::parse("time,TA\n1,1\n0,2\n", f, "TA").unwrap_err();
        assert_eq!(e.line, Some(3));
        assert!(e.message.contains("must not decrease"), "{}", e.message);
        let e = Table::parse("time,TA\n", f, "TA").unwrap_err();
        assert!(e.message.contains("no data rows"), "{}", e.message);
        let e = Table::parse("time,TA\n0,1\n", f, "time").unwrap_err();
        assert!(e.message.contains("is the time column"), "{}", e.message);
        let e = Table::load(Path::new("/nonexistent/emg.csv"), "TA").unwrap_err();
        assert!(e.message.contains("cannot read it"), "{}", e.message);
    }

    #[test]
    fn checks_reject_bad_parameters() {
        assert!(
            Signal::Shape(Shape::Ramp {
                t0: 1.0,
                t1: 1.0,
                from: 0.0,
                to: 1.0
            })
            .check()
            .unwrap_err()
            .contains("t1 > t0")
        );
        let p = Signal::Shape(Shape::PulseTrain {
            t0: 0.0,
            period: 1.0,
            width: 2.0,
            low: 0.0,
            high: 1.0,
        });
        assert!(p.check().unwrap_err().contains("width"));
        let p = Signal::Shape(Shape::PulseTrain {
            t0: 0.0,
            period: 0.0,
            width: 0.0,
            low: 0.0,
            high: 1.0,
        });
        assert!(p.check().unwrap_err().contains("period"));
        let c = Signal::Shape(Shape::CosinePulse {
            t0: 0.0,
            duration: -1.0,
            amplitude: 1.0,
        });
        assert!(c.check().unwrap_err().contains("duration"));
        assert!(
            Signal::Shape(Shape::Constant { value: f64::NAN })
                .check()
                .unwrap_err()
                .contains("finite")
        );
        assert!(
            Signal::Shape(Shape::Step {
                t0: 0.0,
                before: 0.0,
                after: 1.0
            })
            .check()
            .is_ok()
        );
    }
}
