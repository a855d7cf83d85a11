//! CSV results, written so that a crash leaves a valid file: the header is
//! written first, then the rows, formatted in memory and handed to the file only as
//! whole lines, one `write` at each flush (an offline run flushes every 100 ms, a
//! writer thread after each batch; either when 64 KiB are held), so the file never
//! ends in part of a row.
//!
//! Numbers are written as Rust's shortest round-trip form (`{:?}`: `0.1`, `1e-5`,
//! `100.0`), so reading a file back gives the recorded values bit for bit.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use super::{Column, Observer};

pub struct CsvWriter {
    path: PathBuf,
    /// The rows formatted so far, whole lines only...
    held: Vec<u8>,
    /// ...which reach the file at each flush (or when they pass [`BATCH`]).
    file: Option<File>,
    /// fmpy's header: every name quoted, without units and without this prefix.
    fmpy_header: Option<String>,
    /// Per column, the values of a String one (its rows hold indices into them).
    strings: Vec<Option<std::sync::Arc<super::StringTable>>>,
}

/// Bytes of formatted rows a [`CsvWriter`] holds before writing them without a
/// flush (a writer thread flushes once per batch of rows).
const BATCH: usize = 1 << 16;

/// Formats `x` as a results file writes it, into `out` (cleared first): Rust's
/// `{x:?}` (the shortest digits that read back to the same bits; decimal from 1e-4
/// to 1e16, else `1.5e-7`), made by the ryu crate, 3-4 times faster.
///
/// ryu finds the same shortest digits but lays out values below 1e-4 in decimal
/// (rewritten here to `{:?}`'s exponent form), and where the value lies exactly
/// half-way between two shortest digit strings it picks the even one, `{:?}` the
/// upper one. Such ties need a value whose exact decimal expansion has at most 18
/// significant digits ([`tie_possible`]: short binary fractions such as
/// 10 + 2^-16); those, and values from 1e9 on, take `{:?}` itself, so files stay
/// byte-identical to earlier runs' (scripts/compare-results.sh compares bytes).
/// `format_number_matches_rust_debug` checks millions of values, ties among them.
pub fn format_number(x: f64, out: &mut Vec<u8>) {
    out.clear();
    write_number(x, out);
}

/// [`format_number`], appended to `out`. Zeros and whole numbers below 1e9 (a
/// counter, an Integer or Boolean output, an input at rest: many of a results
/// file's values) are written by the itoa crate with `.0`, as `{:?}` writes them.
pub fn write_number(x: f64, out: &mut Vec<u8>) {
    let a = x.abs();
    if a < 1e9 && x.fract() == 0.0 {
        if x == 0.0 && x.is_sign_negative() {
            out.extend_from_slice(b"-0.0");
            return;
        }
        // Exact: |x| < 1e9 is a whole number.
        let mut digits = itoa::Buffer::new();
        out.extend_from_slice(digits.format(x as i64).as_bytes());
        out.extend_from_slice(b".0");
        return;
    }
    if !x.is_finite() || a >= 1e9 || tie_possible(x) {
        // Writing to a Vec cannot fail.
        let _ = write!(out, "{x:?}");
        return;
    }
    let mut buffer = ryu::Buffer::new();
    let s = buffer.format_finite(x).as_bytes();
    if a >= 1e-4 || a == 0.0 || s.contains(&b'e') {
        out.extend_from_slice(s);
        return;
    }
    // 0.0000577 -> 5.77e-5: the digits after the leading zeros, the exponent from
    // their count.
    let (sign, body) = match s.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, s),
    };
    let fraction = body.strip_prefix(b"0.").unwrap_or(body);
    let zeros = fraction.iter().take_while(|&&b| b == b'0').count();
    let digits = &fraction[zeros..];
    if sign {
        out.push(b'-');
    }
    out.push(digits[0]);
    if digits.len() > 1 {
        out.push(b'.');
        out.extend_from_slice(&digits[1..]);
    }
    let _ = write!(out, "e-{}", zeros + 1);
}

/// Whether `x`'s exact decimal expansion has at most 18 significant digits, so
/// that it may lie exactly half-way between two 17-digit (or shorter) strings.
/// `x = m 2^e` with `m` odd: for `e >= 0` an integer (exact, no tie below 1e9),
/// else `m 5^-e / 10^-e`, whose digits are those of `m 5^-e`.
fn tie_possible(x: f64) -> bool {
    let bits = x.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let fraction = bits & ((1 << 52) - 1);
    let (m, e) = if biased == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1 << 52), biased - 1075)
    };
    if m == 0 {
        return false;
    }
    let zeros = m.trailing_zeros();
    let (m, e) = (m >> zeros, e + zeros as i32);
    if e >= 0 {
        return false;
    }
    // 5^k > 10^18 for k >= 26: the digits of m 5^k are then more than 18.
    let k = (-e) as u32;
    k < 26 && u128::from(m) * 5u128.pow(k) < 1_000_000_000_000_000_000
}

/// CSV rows of text and numbers (numbers in their shortest round-trip form), for
/// the files a run writes: results, telemetry, recordings.
pub struct CsvRows<W: Write> {
    writer: csv::Writer<W>,
    number: Vec<u8>,
}

impl<W: Write> CsvRows<W> {
    pub fn new(w: W) -> Self {
        CsvRows {
            writer: csv::Writer::from_writer(w),
            number: Vec::with_capacity(32),
        }
    }

    /// A text field (quoted as CSV needs).
    pub fn text(&mut self, s: &str) -> std::io::Result<()> {
        self.writer.write_field(s).map_err(std::io::Error::other)
    }

    /// A Real, written so that it reads back bit for bit.
    pub fn real(&mut self, x: f64) -> std::io::Result<()> {
        format_number(x, &mut self.number);
        self.writer
            .write_field(&self.number)
            .map_err(std::io::Error::other)
    }

    /// A whole number.
    pub fn integer(&mut self, x: i128) -> std::io::Result<()> {
        self.number.clear();
        let _ = write!(self.number, "{x}");
        self.writer
            .write_field(&self.number)
            .map_err(std::io::Error::other)
    }

    /// Ends the row.
    pub fn end(&mut self) -> std::io::Result<()> {
        self.writer
            .write_record(None::<&[u8]>)
            .map_err(std::io::Error::other)
    }

    /// Hands what is buffered to the writer underneath.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.writer.flush()
    }

    /// The writer underneath, everything flushed to it.
    pub fn into_inner(self) -> std::io::Result<W> {
        self.writer
            .into_inner()
            .map_err(|e| std::io::Error::other(e.to_string()))
    }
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
            held: Vec::with_capacity(2 * BATCH),
            file: Some(file),
            fmpy_header: None,
            strings: Vec::new(),
        })
    }

    /// Writes the header as `fmpy` does (`"time","x",...`: every name quoted, no
    /// units), each column's name without `prefix` (a bare FMU run's instance), so
    /// the file reads as fmpy's results of the same FMU.
    pub fn fmpy_header(mut self, prefix: &str) -> CsvWriter {
        self.fmpy_header = Some(prefix.to_owned());
        self
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn fail(&self, e: std::io::Error) -> std::io::Error {
        std::io::Error::new(e.kind(), format!("writing {}: {e}", self.path.display()))
    }

    /// Hands the formatted rows to the file (one `write` of whole lines) if they
    /// are more than `at_least` bytes.
    fn write_held(&mut self, at_least: usize) -> std::io::Result<()> {
        let Some(file) = self.file.as_mut() else {
            return Ok(());
        };
        if self.held.len() > at_least {
            let r = file.write_all(&self.held);
            self.held.clear();
            r.map_err(|e| self.fail(e))?;
        }
        Ok(())
    }
}

impl Observer for CsvWriter {
    fn start(&mut self, columns: &[Column]) -> std::io::Result<()> {
        self.strings = columns.iter().map(|c| c.strings.clone()).collect();
        if let Some(prefix) = &self.fmpy_header {
            let quoted = |name: &str| format!("\"{}\"", name.replace('"', "\"\""));
            let names: Vec<String> = std::iter::once(quoted("time"))
                .chain(
                    columns
                        .iter()
                        .map(|c| quoted(c.name.strip_prefix(prefix.as_str()).unwrap_or(&c.name))),
                )
                .collect();
            self.held.extend_from_slice(names.join(",").as_bytes());
            self.held.push(b'\n');
            return self.write_held(0);
        }
        // The header's names are text, quoted as CSV needs.
        let mut header = CsvRows::new(Vec::new());
        header.text("time [s]")?;
        columns.iter().try_for_each(|c| header.text(&c.header()))?;
        header.end()?;
        self.held.extend_from_slice(&header.into_inner()?);
        self.write_held(0)
    }

    /// Numbers in their shortest round-trip form, which never needs quoting, are
    /// formatted here directly, as the csv crate would write them; a String
    /// column's text is always quoted (its quotes doubled).
    fn observe(&mut self, time: f64, values: &[f64]) -> std::io::Result<()> {
        if self.file.is_none() {
            return Ok(());
        }
        for (k, &x) in std::iter::once(&time).chain(values).enumerate() {
            if k > 0 {
                self.held.push(b',');
            }
            if let Some(Some(table)) = k.checked_sub(1).and_then(|c| self.strings.get(c)) {
                let held = &mut self.held;
                table.with(x, |text| {
                    held.push(b'"');
                    for b in text.unwrap_or("").bytes() {
                        if b == b'"' {
                            held.push(b'"');
                        }
                        held.push(b);
                    }
                    held.push(b'"');
                });
                continue;
            }
            write_number(x, &mut self.held);
        }
        self.held.push(b'\n');
        self.write_held(BATCH)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.write_held(0)
    }

    fn finish(&mut self) -> std::io::Result<()> {
        let held = self.write_held(0);
        if let Some(file) = self.file.take() {
            held?;
            file.sync_all()?;
        }
        Ok(())
    }
}

/// A results file read back (`time [s]` first, then one column per recorded
/// variable): the columns, their units, and the rows as numbers.
#[derive(Debug, Clone, PartialEq)]
pub struct Results {
    /// `time` first, then the variables, as `name` and unit (from `name [unit]`).
    pub columns: Vec<Column>,
    /// One row per recorded step, a value per column.
    pub rows: Vec<Vec<f64>>,
}

impl Results {
    /// Reads a results file written by [`CsvWriter`].
    pub fn read(path: &Path) -> Result<Results, String> {
        let fail = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
        let mut csv = csv::Reader::from_path(path).map_err(|e| fail(&e))?;
        let columns = csv
            .headers()
            .map_err(|e| fail(&e))?
            .iter()
            .map(|h| match h.rsplit_once(" [") {
                Some((name, unit)) if unit.ends_with(']') => Column::new(
                    name.to_string(),
                    Some(unit.trim_end_matches(']').to_string()),
                ),
                _ => Column::new(h.to_string(), None),
            })
            .collect::<Vec<_>>();
        let mut rows = Vec::new();
        for record in csv.records() {
            let record = record.map_err(|e| fail(&e))?;
            let line = record.position().map_or(0, |p| p.line());
            let row = record
                .iter()
                .map(|x| {
                    x.parse::<f64>()
                        .map_err(|_| fail(&format!("line {line}: \"{x}\" is not a number")))
                })
                .collect::<Result<Vec<f64>, String>>()?;
            rows.push(row);
        }
        Ok(Results { columns, rows })
    }

    /// The values of a column by name (`"time"` or `"<instance>.<variable>"`).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let k = self.columns.iter().position(|c| c.name == name)?;
        Some(self.rows.iter().map(|r| r[k]).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::{format_number, write_number};

    fn check(x: f64) {
        let mut out = Vec::new();
        format_number(x, &mut out);
        let mut appended = b"a,".to_vec();
        write_number(x, &mut appended);
        assert_eq!(&appended[2..], &out[..], "{x:e}");
        assert_eq!(
            std::str::from_utf8(&out).unwrap(),
            format!("{x:?}"),
            "{:e}",
            x
        );
    }

    #[test]
    fn format_number_matches_rust_debug() {
        for x in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.2,
            0.30000000000000004,
            1e-4,
            9.999999999999999e-5,
            1e-5,
            -2.5e-7,
            5e-324,
            f64::MIN_POSITIVE,
            1e9,
            999999999.9999999,
            1e15,
            1e16,
            f64::MAX,
            f64::MIN,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            123.456,
            1.5e-10,
        ] {
            check(x);
        }
        // Whole numbers (the itoa path) and their neighbours.
        for i in -100_000i64..100_000 {
            check(i as f64);
            check(i as f64 * 9_973.0);
        }
        for x in [
            999_999_999.0,
            -999_999_999.0,
            1e9 - 0.5,
            4503599627370496.0,
            1e300,
        ] {
            check(x);
            check(f64::from_bits(x.to_bits() + 1));
        }
        // Exact ties (10 + 2^-16 is 10.0000152587890625: {:?} rounds up), and short
        // binary fractions at every scale, where ties occur.
        check(10.0 + 2f64.powi(-16));
        for k in 1..45 {
            for i in 0..20_000u64 {
                check(i as f64 * 2f64.powi(-k));
                check(-(i as f64) * 2f64.powi(-k) + 3.0);
            }
        }
        // Random values over every magnitude (xorshift, fixed seed): whole bit
        // patterns, mantissas at scales from 1e-25 to 1e20, and steps of a grid.
        let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
        for i in 0..2_000_000u64 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let x = match i % 4 {
                0 => f64::from_bits(s),
                1 => (s as f64 / u64::MAX as f64) * 10f64.powi((s % 46) as i32 - 25),
                2 => (s % 100_000) as f64 * 1e-3,
                _ => (s % 1000) as f64 / 7.0 - 50.0,
            };
            check(x);
        }
    }
}
