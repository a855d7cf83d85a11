//! Signal shapes `s(t)`: their values, their parameter checks, and a table as one
//! line of text. The master's sources (cosim-core's `Signal`) and the signals FMU
//! both evaluate through [`Shape::value`], so a source exported as an FMU gives the
//! same numbers bit for bit.
//!
//! [`Shape::value`] is called every communication step: it never allocates, and a
//! table looks its time up with a binary search.

use std::fmt::{self, Write as _};

/// Times within this fraction (relative to the edge time, absolute below 1 s) of a
/// switching edge count as on it, so a grid time `start + k*step` that rounds a hair
/// below the edge still switches at that step.
pub const EDGE_TOLERANCE: f64 = 1e-12;

fn edge_tolerance(edge: f64) -> f64 {
    EDGE_TOLERANCE * edge.abs().max(1.0)
}

/// Which shape a signal has; the value is the FMU's `kind` parameter, the name the
/// experiment file's `kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(i32)]
pub enum Kind {
    Constant = 0,
    Step = 1,
    Ramp = 2,
    PulseTrain = 3,
    CosinePulse = 4,
    Table = 5,
}

impl Kind {
    /// Every kind, in the order of their values.
    pub const ALL: [Kind; 6] = [
        Kind::Constant,
        Kind::Step,
        Kind::Ramp,
        Kind::PulseTrain,
        Kind::CosinePulse,
        Kind::Table,
    ];

    /// The name as written in an experiment file (`step`, `pulse_train`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            Kind::Constant => "constant",
            Kind::Step => "step",
            Kind::Ramp => "ramp",
            Kind::PulseTrain => "pulse_train",
            Kind::CosinePulse => "cosine_pulse",
            Kind::Table => "table",
        }
    }

    /// What the kind computes, in one line (the FMU's Enumeration item).
    pub const fn summary(self) -> &'static str {
        match self {
            Kind::Constant => "s = value",
            Kind::Step => "before for t < t0, after from t0 on",
            Kind::Ramp => "from up to t0, then linear to the value to at t1, held from there",
            Kind::PulseTrain => {
                "low before t0; then high for the first width of every period, low for the rest"
            }
            Kind::CosinePulse => {
                "amplitude/2 (1 - cos(2 pi (t - t0)/duration)) from t0 to t0 + duration, 0 outside"
            }
            Kind::Table => {
                "the rows of table, linear between them (held with hold), the first/last value outside"
            }
        }
    }

    /// The kind of an FMU `kind` value.
    pub fn from_value(value: i32) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| *k as i32 == value)
    }

    /// The kind of a name ([`Kind::name`]).
    pub fn from_name(name: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A signal `s(t)` with its parameters; values are in the unit of what it drives,
/// times in s. A table borrows its rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape<'a> {
    /// `s(t) = value`.
    Constant { value: f64 },
    /// `before` for `t < t0`, `after` for `t >= t0`.
    Step { t0: f64, before: f64, after: f64 },
    /// `from` up to `t0`, linear to `to` at `t1`, then `to`.
    Ramp {
        t0: f64,
        t1: f64,
        from: f64,
        to: f64,
    },
    /// `low` before `t0`; from `t0` on, `high` during the first `width` seconds of
    /// every `period`, `low` for the rest.
    PulseTrain {
        t0: f64,
        period: f64,
        width: f64,
        low: f64,
        high: f64,
    },
    /// One raised-cosine pulse: `amplitude/2 * (1 - cos(2 pi (t - t0)/duration))` for
    /// `t0 <= t <= t0 + duration`, 0 outside (peak `amplitude` at the middle).
    CosinePulse {
        t0: f64,
        duration: f64,
        amplitude: f64,
    },
    /// Rows of time and value ([`table_value`]).
    Table {
        times: &'a [f64],
        values: &'a [f64],
        hold: bool,
    },
}

impl Shape<'_> {
    pub fn kind(&self) -> Kind {
        match self {
            Shape::Constant { .. } => Kind::Constant,
            Shape::Step { .. } => Kind::Step,
            Shape::Ramp { .. } => Kind::Ramp,
            Shape::PulseTrain { .. } => Kind::PulseTrain,
            Shape::CosinePulse { .. } => Kind::CosinePulse,
            Shape::Table { .. } => Kind::Table,
        }
    }

    /// The kind's Real parameters, by their names in the FMU and in an experiment
    /// file (none for a table).
    pub fn real_parameters(&self) -> Vec<(&'static str, f64)> {
        match *self {
            Shape::Constant { value } => vec![("value", value)],
            Shape::Step { t0, before, after } => {
                vec![("t0", t0), ("before", before), ("after", after)]
            }
            Shape::Ramp { t0, t1, from, to } => {
                vec![("t0", t0), ("t1", t1), ("from", from), ("to", to)]
            }
            Shape::PulseTrain {
                t0,
                period,
                width,
                low,
                high,
            } => vec![
                ("t0", t0),
                ("period", period),
                ("width", width),
                ("low", low),
                ("high", high),
            ],
            Shape::CosinePulse {
                t0,
                duration,
                amplitude,
            } => vec![("t0", t0), ("duration", duration), ("amplitude", amplitude)],
            Shape::Table { .. } => Vec::new(),
        }
    }

    /// The signals FMU's parameters that make it this signal, by name: `kind`
    /// first, then the kind's own (a table's rows as [`table_text`]). The other
    /// parameters keep their start values: the kind does not read them.
    pub fn parameters(&self) -> Vec<(&'static str, Parameter)> {
        let kind = ("kind", Parameter::Integer(self.kind() as i32));
        let reals = self.real_parameters().into_iter();
        let mut out: Vec<_> = std::iter::once(kind)
            .chain(reals.map(|(name, x)| (name, Parameter::Real(x))))
            .collect();
        if let Shape::Table {
            times,
            values,
            hold,
        } = *self
        {
            out.push(("table", Parameter::String(table_text(times, values))));
            out.push(("hold", Parameter::Boolean(hold)));
        }
        out
    }

    /// The signal's value at time `t` (s). A table's rows must have passed
    /// [`Shape::check`] (at least one row).
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        match *self {
            Shape::Constant { value } => value,
            Shape::Step { t0, before, after } => {
                if t >= t0 - edge_tolerance(t0) {
                    after
                } else {
                    before
                }
            }
            Shape::Ramp { t0, t1, from, to } => {
                if t <= t0 {
                    from
                } else if t >= t1 {
                    to
                } else {
                    from + (to - from) * (t - t0) / (t1 - t0)
                }
            }
            Shape::PulseTrain {
                t0,
                period,
                width,
                low,
                high,
            } => {
                let tol = edge_tolerance(t.abs().max(t0.abs()));
                if t < t0 - tol {
                    return low;
                }
                let elapsed = (t - t0).max(0.0);
                let mut phase = elapsed - period * (elapsed / period).floor();
                if phase > period - tol {
                    // Just below the start of the next period: it has started.
                    phase = 0.0;
                }
                if phase < width - tol { high } else { low }
            }
            Shape::CosinePulse {
                t0,
                duration,
                amplitude,
            } => {
                if t < t0 || t > t0 + duration {
                    0.0
                } else {
                    amplitude / 2.0
                        * (1.0 - (2.0 * std::f64::consts::PI * (t - t0) / duration).cos())
                }
            }
            Shape::Table {
                times,
                values,
                hold,
            } => table_value(times, values, hold, t),
        }
    }

    /// Checks the parameters (finite, durations positive, a table's rows in order);
    /// the message names the parameter and says what it must be.
    pub fn check(&self) -> Result<(), String> {
        if let Some((name, x)) = self
            .real_parameters()
            .into_iter()
            .find(|(_, x)| !x.is_finite())
        {
            return Err(format!("{name} = {x} must be a finite number"));
        }
        match *self {
            Shape::Ramp { t0, t1, .. } if t1 <= t0 => Err(format!(
                "a ramp needs t1 > t0 (got t0 = {t0}, t1 = {t1}); for a jump use kind = \"step\""
            )),
            Shape::PulseTrain { period, .. } if period <= 0.0 => {
                Err(format!("period = {period} must be > 0 s"))
            }
            Shape::PulseTrain { period, width, .. } if width < 0.0 || width > period => Err(
                format!("width = {width} must lie between 0 and period = {period} s"),
            ),
            Shape::CosinePulse { duration, .. } if duration <= 0.0 => {
                Err(format!("duration = {duration} must be > 0 s"))
            }
            Shape::Table { times, values, .. } => check_table(times, values),
            _ => Ok(()),
        }
    }
}

/// The value of one of the signals FMU's parameters ([`Shape::parameters`]).
#[derive(Debug, Clone, PartialEq)]
pub enum Parameter {
    Integer(i32),
    Real(f64),
    Boolean(bool),
    String(String),
}

/// The value of a table at `t`: linear interpolation between the rows around `t`
/// (or, with `hold`, the last row's value at or before `t`); the first/last value
/// outside the table's time range. At an event (two rows of one time) the second
/// row's value applies from its time on. `times` never decrease and there is at
/// least one row ([`check_table`]).
#[inline]
pub fn table_value(times: &[f64], values: &[f64], hold: bool, t: f64) -> f64 {
    // Number of rows with time <= t: an event's second row is then the last.
    let i = times.partition_point(|&x| x <= t);
    if i == 0 {
        return values[0];
    }
    if i == times.len() || hold {
        return values[i - 1];
    }
    let (t0, t1) = (times[i - 1], times[i]);
    let (v0, v1) = (values[i - 1], values[i]);
    v0 + (v1 - v0) * (t - t0) / (t1 - t0)
}

/// Whether a row of time `t` may follow the rows of `times`: times never decrease,
/// and one time is on two rows at most (an event: the value before it, the value
/// from it on). The message says which rule `t` breaks.
pub fn check_next_time(times: &[f64], t: f64) -> Result<(), String> {
    if let Some(&last) = times.last().filter(|&&last| t < last) {
        return Err(format!(
            "time {t} is before the previous row's {last}; times (first column) must \
             not decrease (two rows of one time are an event: the value before it, \
             then the value from it on)"
        ));
    }
    if times.len() >= 2 && times[times.len() - 1] == t && times[times.len() - 2] == t {
        return Err(format!(
            "time {t} is on three rows; an event takes two (the value before it and \
             the value from it on)"
        ));
    }
    Ok(())
}

/// Checks a table's rows: at least one, one value per time, every number finite,
/// times in order ([`check_next_time`]). The message names the row (from 1).
pub fn check_table(times: &[f64], values: &[f64]) -> Result<(), String> {
    if times.is_empty() {
        return Err("the table has no rows; give at least one time and value".into());
    }
    if times.len() != values.len() {
        return Err(format!(
            "the table has {} times but {} values; every row needs one of each",
            times.len(),
            values.len()
        ));
    }
    for (i, (&t, &v)) in times.iter().zip(values).enumerate() {
        let row = i + 1;
        if !t.is_finite() || !v.is_finite() {
            return Err(format!(
                "row {row}: time {t}, value {v}: both must be finite numbers"
            ));
        }
        check_next_time(&times[..i], t).map_err(|e| format!("row {row}: {e}"))?;
    }
    Ok(())
}

/// A table as one line of text: `t y;t y;...`, each number in Rust's shortest form
/// that reads back as the same `f64` (`{:?}`: `0.1`, `1e-7`, `-0.0`). No newline:
/// the text is meant for an XML attribute, where newlines do not survive.
///
/// # Panics
/// If `times` and `values` differ in length.
pub fn table_text(times: &[f64], values: &[f64]) -> String {
    assert_eq!(times.len(), values.len(), "table_text: one value per time");
    let mut text = String::with_capacity(times.len() * 16);
    for (i, (t, y)) in times.iter().zip(values).enumerate() {
        if i > 0 {
            text.push(';');
        }
        // Writing to a String cannot fail.
        let _ = write!(text, "{t:?} {y:?}");
    }
    text
}

/// Why a table's text ([`parse_table_text`]) was refused.
#[derive(Debug, Clone, PartialEq)]
pub struct TableTextError {
    /// The pair it is about, counting from 1 (`None`: the whole text).
    pub pair: Option<usize>,
    /// What is wrong, and what to write instead.
    pub message: String,
}

impl fmt::Display for TableTextError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.pair {
            Some(n) => write!(f, "pair {n}: {}", self.message),
            None => f.write_str(&self.message),
        }
    }
}

impl std::error::Error for TableTextError {}

const TABLE_TEXT_FORM: &str =
    "write the table as pairs of time (s) and value separated by ';', e.g. \"0 0;1 10;1 20\"";

/// Reads [`table_text`]'s form back: pairs `t y` (time and value, separated by
/// spaces) separated by `;`, spaces around them and one `;` at the end allowed.
/// Every number must be finite, and the times in order as [`check_next_time`] says.
/// Returns the times and the values.
pub fn parse_table_text(text: &str) -> Result<(Vec<f64>, Vec<f64>), TableTextError> {
    let body = text.trim();
    let body = body.strip_suffix(';').unwrap_or(body);
    if body.trim().is_empty() {
        return Err(TableTextError {
            pair: None,
            message: format!("the table is empty; {TABLE_TEXT_FORM}"),
        });
    }
    let pairs = body.split(';').count();
    let (mut times, mut values) = (Vec::with_capacity(pairs), Vec::with_capacity(pairs));
    for (i, pair) in body.split(';').enumerate() {
        let fail = |message: String| TableTextError {
            pair: Some(i + 1),
            message,
        };
        let pair = pair.trim();
        let mut fields = pair.split_whitespace();
        let (Some(t), Some(y), None) = (fields.next(), fields.next(), fields.next()) else {
            let n = pair.split_whitespace().count();
            return Err(fail(format!(
                "\"{pair}\" has {n} numbers, not 2 (a time and a value); {TABLE_TEXT_FORM}"
            )));
        };
        let number = |field: &str, what: &str| {
            field
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    fail(format!(
                        "the {what} \"{field}\" of \"{pair}\" is not a finite number; {TABLE_TEXT_FORM}"
                    ))
                })
        };
        let (t, y) = (number(t, "time")?, number(y, "value")?);
        check_next_time(&times, t).map_err(fail)?;
        times.push(t);
        values.push(y);
    }
    Ok((times, values))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn kinds_have_their_file_names_and_values() {
        for (i, k) in Kind::ALL.into_iter().enumerate() {
            assert_eq!(k as i32, i as i32);
            assert_eq!(Kind::from_value(i as i32), Some(k));
            assert_eq!(Kind::from_name(k.name()), Some(k));
        }
        assert_eq!(Kind::PulseTrain.name(), "pulse_train");
        assert_eq!(Kind::from_value(6), None);
        assert_eq!(Kind::from_name("sine"), None);
    }

    // The values below are worked out by hand from the shapes' definitions.

    #[test]
    fn step_switches_at_t0_even_a_hair_below() {
        let s = Shape::Step {
            t0: 2.0,
            before: -3.0,
            after: 7.0,
        };
        assert_eq!(s.value(1.0), -3.0);
        assert_eq!(s.value(2.0 - 1e-9), -3.0);
        assert_eq!(s.value(2.0 - 1e-13), 7.0, "within 1e-12 * 2 s of the edge");
        assert_eq!(s.value(2.0), 7.0);
        assert_eq!(s.value(1e9), 7.0);
    }

    #[test]
    fn ramp_is_linear_between_its_ends() {
        let s = Shape::Ramp {
            t0: 2.0,
            t1: 6.0,
            from: 1.0,
            to: 9.0,
        };
        // Slope (9 - 1)/(6 - 2) = 2 per second.
        for (t, y) in [
            (0.0, 1.0),
            (2.0, 1.0),
            (3.0, 3.0),
            (4.0, 5.0),
            (5.5, 8.0),
            (6.0, 9.0),
            (7.0, 9.0),
        ] {
            assert_eq!(s.value(t), y, "t = {t}");
        }
    }

    #[test]
    fn pulse_train_is_high_for_width_of_each_period() {
        // Period 2 s from t0 = 1 s, high for the first 0.5 s of each.
        let s = Shape::PulseTrain {
            t0: 1.0,
            period: 2.0,
            width: 0.5,
            low: 0.0,
            high: 3.0,
        };
        for (t, y) in [
            (0.0, 0.0),
            (0.75, 0.0),
            (1.0, 3.0),
            (1.25, 3.0),
            (1.5, 0.0),
            (2.0, 0.0),
            (3.0, 3.0),
            (3.25, 3.0),
            (3.5, 0.0),
            (2001.0, 3.0),
            (2001.75, 0.0),
        ] {
            assert_eq!(s.value(t), y, "t = {t}");
        }
        // A time a hair before the start of a period counts as on it: 3 periods of
        // 0.1 s, less one part in 1e15.
        let fine = Shape::PulseTrain {
            t0: 0.0,
            period: 0.1,
            width: 0.05,
            low: 0.0,
            high: 1.0,
        };
        assert_eq!(fine.value(0.3 - 1e-16), 1.0);
    }

    #[test]
    fn cosine_pulse_rises_to_amplitude_at_its_middle() {
        let s = Shape::CosinePulse {
            t0: 1.0,
            duration: 4.0,
            amplitude: 2.0,
        };
        // 2/2 (1 - cos(2 pi (t - 1)/4)): 0 at 1, 1 at 2 (cos pi/2 = 0), 2 at 3, 1 at 4.
        assert_eq!(s.value(0.5), 0.0);
        assert_eq!(s.value(1.0), 0.0);
        assert!((s.value(2.0) - 1.0).abs() < 1e-15);
        assert_eq!(s.value(3.0), 2.0);
        assert!((s.value(4.0) - 1.0).abs() < 1e-15);
        assert!(s.value(5.0).abs() < 1e-15);
        assert_eq!(s.value(5.0 + 1e-9), 0.0);
    }

    #[test]
    fn table_interpolates_holds_and_jumps_at_events() {
        let times = [0.0, 2.0, 2.0, 4.0];
        let values = [0.0, 8.0, -1.0, 3.0];
        let at = |hold, t| table_value(&times, &values, hold, t);
        assert_eq!(at(false, -1.0), 0.0);
        assert_eq!(at(false, 1.0), 4.0);
        assert_eq!(at(false, 1.5), 6.0);
        assert_eq!(at(false, 2.0), -1.0, "from the event on, its second row");
        assert_eq!(at(false, 3.0), 1.0);
        assert_eq!(at(false, 9.0), 3.0);
        assert_eq!(at(true, 1.5), 0.0);
        assert_eq!(at(true, 2.0), -1.0);
        assert_eq!(at(true, 3.9), -1.0);
        assert_eq!(at(true, 4.0), 3.0);
        assert_eq!(table_value(&[1.0], &[5.0], false, 0.0), 5.0);
    }

    #[test]
    fn checks_name_the_parameter() {
        let e = Shape::Ramp {
            t0: 1.0,
            t1: 1.0,
            from: 0.0,
            to: 1.0,
        }
        .check()
        .unwrap_err();
        assert!(e.contains("t1 > t0"), "{e}");
        let pulse = |period, width| Shape::PulseTrain {
            t0: 0.0,
            period,
            width,
            low: 0.0,
            high: 1.0,
        };
        assert!(pulse(1.0, 1.5).check().unwrap_err().contains("width = 1.5"));
        assert!(pulse(1.0, -0.1).check().unwrap_err().contains("width"));
        assert!(pulse(0.0, 0.0).check().unwrap_err().contains("period = 0"));
        assert!(pulse(1.0, 1.0).check().is_ok());
        let e = Shape::CosinePulse {
            t0: 0.0,
            duration: 0.0,
            amplitude: 1.0,
        }
        .check()
        .unwrap_err();
        assert!(e.contains("duration"), "{e}");
        let e = Shape::Step {
            t0: f64::INFINITY,
            before: 0.0,
            after: 1.0,
        }
        .check()
        .unwrap_err();
        assert!(e.contains("t0 = inf must be a finite number"), "{e}");
        let table = |times: &'static [f64], values: &'static [f64]| Shape::Table {
            times,
            values,
            hold: false,
        };
        assert!(table(&[], &[]).check().unwrap_err().contains("no rows"));
        assert!(table(&[0.0], &[]).check().unwrap_err().contains("1 times"));
        let e = table(&[0.0, 1.0, 0.5], &[0.0; 3]).check().unwrap_err();
        assert!(e.starts_with("row 3: time 0.5 is before"), "{e}");
        let e = table(&[1.0; 3], &[0.0; 3]).check().unwrap_err();
        assert!(e.contains("three rows"), "{e}");
        assert!(
            table(&[0.0, f64::NAN], &[0.0; 2])
                .check()
                .unwrap_err()
                .contains("row 2")
        );
        assert!(table(&[0.0, 1.0, 1.0], &[0.0; 3]).check().is_ok());
    }

    #[test]
    fn table_text_is_one_line_of_shortest_numbers() {
        let text = table_text(&[0.0, 0.1, 1e-7, 2.0], &[-0.0, 1.0 / 3.0, 1e300, 5.0]);
        assert_eq!(text, "0.0 -0.0;0.1 0.3333333333333333;1e-7 1e300;2.0 5.0");
        assert_eq!(table_text(&[], &[]), "");
    }

    #[test]
    fn table_text_parses_with_spaces_and_a_final_semicolon() {
        let (t, y) = parse_table_text("  0 1 ;  2.5\t-3e2;\n4 4; ").unwrap();
        assert_eq!(t, [0.0, 2.5, 4.0]);
        assert_eq!(y, [1.0, -300.0, 4.0]);
    }

    #[test]
    fn table_text_errors_name_the_pair() {
        let err = |text: &str| parse_table_text(text).unwrap_err();
        let e = err("");
        assert_eq!(e.pair, None);
        assert!(e.message.contains("empty"), "{e}");
        let e = err("0 0;1 x");
        assert_eq!(e.pair, Some(2));
        assert!(
            e.to_string()
                .starts_with("pair 2: the value \"x\" of \"1 x\" is not a finite number"),
            "{e}"
        );
        let e = err("0 0;inf 1");
        assert_eq!(e.pair, Some(2));
        assert!(e.message.contains("time \"inf\""), "{e}");
        let e = err("0 0;1");
        assert_eq!(e.pair, Some(2));
        assert!(e.message.contains("has 1 numbers, not 2"), "{e}");
        let e = err("0 0;;1 1");
        assert_eq!(e.pair, Some(2));
        assert!(e.message.contains("has 0 numbers"), "{e}");
        let e = err("0 0,1 1");
        assert_eq!(e.pair, Some(1));
        assert!(e.message.contains("has 3 numbers"), "{e}");
        let e = err("0 0;2 1;1 3");
        assert_eq!(e.pair, Some(3));
        assert!(e.message.contains("must not decrease"), "{e}");
        let e = err("0 0;1 1;1 2;1 3");
        assert_eq!(e.pair, Some(4));
        assert!(e.message.contains("three rows"), "{e}");
    }

    /// Rows a table may have: times in order, none on more than two rows.
    fn rows() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
        let number = prop_oneof![
            any::<f64>().prop_filter("finite", |x| x.is_finite()),
            -1e3..1e3_f64,
            Just(0.0),
            Just(-0.0),
        ];
        prop::collection::vec((number.clone(), number), 1..40).prop_map(|mut pairs| {
            pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut rows: Vec<(f64, f64)> = Vec::new();
            for p in pairs {
                let n = rows.len();
                if n < 2 || rows[n - 1].0 != p.0 || rows[n - 2].0 != p.0 {
                    rows.push(p);
                }
            }
            rows.into_iter().unzip()
        })
    }

    proptest! {
        #[test]
        fn table_text_round_trips_bit_for_bit((times, values) in rows()) {
            let text = table_text(&times, &values);
            prop_assert!(!text.contains('\n') && !text.contains('\r'));
            let (t, y) = parse_table_text(&text).unwrap();
            let bits = |xs: &[f64]| xs.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&t), bits(&times));
            prop_assert_eq!(bits(&y), bits(&values));
            prop_assert!(check_table(&t, &y).is_ok());
        }
    }
}
