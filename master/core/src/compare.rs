//! Comparing a result with a reference result: the band rule of the FMI
//! cross-check.
//!
//! The reference signal is resampled onto `num` evenly spaced times between the
//! start and the stop time; a band is drawn around it, `dx` samples wide (the
//! running minimum and maximum over a centred window) and widened up and down by
//! `dy` times the reference's range (or by `dy` times its value if it is constant,
//! or by 0.5 if it is constantly zero). A sample of the result is an outlier when it
//! lies outside the band, linearly interpolated at its time. A result passes when no
//! signal has more than 10 % of its samples outside.
//!
//! This is the rule of the cross-check's own tool (fmpy's `validate_signal` with
//! `num = 1000, dx = 21, dy = 0.1`), down to its arithmetic: numpy's `linspace` and
//! `interp`, scipy's min/max filters in their default mode. Two differences, both
//! about NaN: a NaN sample of the result counts as an outlier here (it compares
//! false against both edges there, so it would pass), and a NaN in the reference
//! is left out of its range and window here (numpy's would make the band NaN, and
//! then nothing could fail).
//!
//! Written by hand: the rule is a few array operations, and no crate does this one.

/// The band's parameters: samples of the band, its width in samples, its height
/// as a fraction of the reference's range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    pub num: usize,
    pub dx: usize,
    pub dy: f64,
}

impl Default for Band {
    /// The cross-check's band: 1000 samples, 21 wide, 10 % high.
    fn default() -> Band {
        Band {
            num: 1000,
            dx: 21,
            dy: 0.1,
        }
    }
}

/// The share of a result's samples a signal may have outside the band.
pub const MAX_OUTSIDE: f64 = 0.1;

/// How many of a signal's samples lie outside the band around the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outliers {
    pub outside: usize,
    pub samples: usize,
}

impl Outliers {
    /// The share of samples outside (0 for an empty signal).
    pub fn fraction(&self) -> f64 {
        if self.samples == 0 {
            0.0
        } else {
            self.outside as f64 / self.samples as f64
        }
    }
}

/// numpy's `linspace(start, stop, num)`, value for value.
fn linspace(start: f64, stop: f64, num: usize) -> Vec<f64> {
    match num {
        0 => Vec::new(),
        1 => vec![start],
        _ => {
            let step = (stop - start) / (num - 1) as f64;
            let mut v: Vec<f64> = if step == 0.0 {
                (0..num)
                    .map(|i| i as f64 / (num - 1) as f64 * (stop - start) + start)
                    .collect()
            } else {
                (0..num).map(|i| i as f64 * step + start).collect()
            };
            v[num - 1] = stop;
            v
        }
    }
}

/// numpy's `interp(x, xp, fp)` at one point: linear between the samples, the end
/// values beyond them. `xp` is increasing and not empty.
fn interp(x: f64, xp: &[f64], fp: &[f64]) -> f64 {
    let n = xp.len();
    if x.is_nan() {
        return x;
    }
    if x < xp[0] {
        return fp[0];
    }
    if x >= xp[n - 1] {
        return fp[n - 1];
    }
    // The last j with xp[j] <= x (x < xp[n-1], so j < n - 1).
    let j = xp.partition_point(|&p| p <= x) - 1;
    let slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
    let y = slope * (x - xp[j]) + fp[j];
    if !y.is_nan() {
        return y;
    }
    let y = slope * (x - xp[j + 1]) + fp[j + 1];
    if y.is_nan() && fp[j] == fp[j + 1] {
        fp[j]
    } else {
        y
    }
}

/// scipy's `minimum_filter1d`/`maximum_filter1d(size)` in its default mode
/// ("reflect", which for a minimum or maximum is the window cut at the ends).
fn running(values: &[f64], size: usize, pick: fn(f64, f64) -> f64) -> Vec<f64> {
    let size = size.max(1);
    let before = size / 2;
    let after = size - 1 - before;
    let n = values.len();
    (0..n)
        .map(|i| {
            let lo = i.saturating_sub(before);
            let hi = (i + after).min(n - 1);
            values[lo..=hi]
                .iter()
                .copied()
                .reduce(pick)
                .unwrap_or(f64::NAN)
        })
        .collect()
}

/// The samples of `y(t)` outside the band around `y_ref(t_ref)`, counted between
/// `t_start` and `t_stop`. `t_ref` is non-decreasing (a repeated time is an event:
/// the first sample of it is kept) and not empty.
pub fn outliers(
    t: &[f64],
    y: &[f64],
    t_ref: &[f64],
    y_ref: &[f64],
    t_start: f64,
    t_stop: f64,
    band: Band,
) -> Outliers {
    let samples = t.len().min(y.len());
    let mut xp = Vec::with_capacity(t_ref.len());
    let mut fp = Vec::with_capacity(t_ref.len());
    for (i, (&tr, &yr)) in t_ref.iter().zip(y_ref).enumerate() {
        if i == 0 || tr - t_ref[i - 1] > 0.0 {
            xp.push(tr);
            fp.push(yr);
        }
    }
    if xp.is_empty() {
        return Outliers {
            outside: samples,
            samples,
        };
    }
    let t_band = linspace(t_start, t_stop, band.num);
    let y_band: Vec<f64> = t_band.iter().map(|&x| interp(x, &xp, &fp)).collect();
    let lowest = y_band.iter().copied().fold(f64::INFINITY, f64::min);
    let highest = y_band.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let w = if lowest == highest {
        if lowest == 0.0 {
            0.5
        } else {
            lowest.abs() * band.dy
        }
    } else {
        (highest - lowest) * band.dy
    };
    let y_min: Vec<f64> = running(&y_band, band.dx, f64::min)
        .into_iter()
        .map(|v| v - w)
        .collect();
    let y_max: Vec<f64> = running(&y_band, band.dx, f64::max)
        .into_iter()
        .map(|v| v + w)
        .collect();
    let outside = t
        .iter()
        .zip(y)
        .filter(|&(&ti, &yi)| {
            if !(ti >= t_start && ti <= t_stop) {
                return false;
            }
            let lo = interp(ti, &t_band, &y_min);
            let hi = interp(ti, &t_band, &y_max);
            yi.is_nan() || yi < lo || yi > hi
        })
        .count();
    Outliers { outside, samples }
}

/// A result as columns: the time, then named signals.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Columns {
    pub time: Vec<f64>,
    pub signals: Vec<(String, Vec<f64>)>,
}

impl Columns {
    pub fn signal(&self, name: &str) -> Option<&[f64]> {
        self.signals
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// Reads a CSV result: a header of names (the time first), then one row per
    /// sample; values are numbers, or `true`/`false`. Lines starting with `#` are
    /// comments.
    pub fn read_csv(path: &std::path::Path) -> Result<Columns, String> {
        let fail = |m: String| format!("{}: {m}", path.display());
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_path(path)
            .map_err(|e| fail(e.to_string()))?;
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| fail(e.to_string()))?
            .iter()
            .map(str::to_owned)
            .collect();
        if header.is_empty() || header[0].is_empty() {
            return Err(fail(
                "the header is empty: time first, then the signals".into(),
            ));
        }
        let mut columns = Columns {
            time: Vec::new(),
            signals: header[1..]
                .iter()
                .map(|n| (n.clone(), Vec::new()))
                .collect(),
        };
        for (row, record) in reader.records().enumerate() {
            let record = record.map_err(|e| fail(e.to_string()))?;
            // The header is line 1 (comments aside).
            let line = record.position().map_or(row as u64 + 2, |p| p.line());
            if record.len() != header.len() {
                return Err(fail(format!(
                    "line {line}: {} values for {} columns",
                    record.len(),
                    header.len()
                )));
            }
            for (i, field) in record.iter().enumerate() {
                let v = match field {
                    "true" | "True" => 1.0,
                    "false" | "False" => 0.0,
                    f => f.parse::<f64>().map_err(|_| {
                        fail(format!(
                            "line {line}, column \"{}\": \"{f}\" is not a number",
                            header[i]
                        ))
                    })?,
                };
                if i == 0 {
                    columns.time.push(v);
                } else {
                    columns.signals[i - 1].1.push(v);
                }
            }
        }
        Ok(columns)
    }
}

/// The verdict on a result against its reference.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// Every reference signal is in the band; the worst one, if any.
    Passed { worst: Option<(String, Outliers)> },
    /// A signal has more than [`MAX_OUTSIDE`] of its samples outside the band.
    Failed { worst: (String, Outliers) },
    /// The result cannot be compared: it is too short, misses the start or the
    /// stop, or lacks a reference signal.
    Invalid(String),
}

/// Compares a result with its reference over `[t_start, t_stop]`, as the
/// cross-check does.
pub fn compare(
    result: &Columns,
    reference: &Columns,
    t_start: f64,
    t_stop: f64,
    band: Band,
) -> Verdict {
    let t = &result.time;
    if t.len() < 2 {
        return Verdict::Invalid("the result must have at least two samples".into());
    }
    if t[0] > t_start {
        return Verdict::Invalid(format!(
            "the result starts at {} s, after the start time ({t_start} s)",
            t[0]
        ));
    }
    if t[t.len() - 1] < t_stop {
        return Verdict::Invalid(format!(
            "the result ends at {} s, before the stop time ({t_stop} s)",
            t[t.len() - 1]
        ));
    }
    if reference.time.is_empty() {
        return Verdict::Invalid("the reference has no samples".into());
    }
    let mut worst: Option<(String, Outliers)> = None;
    for (name, y_ref) in &reference.signals {
        let Some(y) = result.signal(name) else {
            return Verdict::Invalid(format!("the result has no \"{name}\""));
        };
        let o = outliers(t, y, &reference.time, y_ref, t_start, t_stop, band);
        if worst
            .as_ref()
            .is_none_or(|(_, w)| o.fraction() > w.fraction())
        {
            worst = Some((name.clone(), o));
        }
    }
    match worst {
        Some((name, o)) if o.fraction() > MAX_OUTSIDE => Verdict::Failed { worst: (name, o) },
        worst => Verdict::Passed { worst },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize, stop: f64) -> Vec<f64> {
        (0..n).map(|i| stop * i as f64 / (n - 1) as f64).collect()
    }

    #[test]
    fn linspace_ends_on_stop_and_steps_evenly() {
        let v = linspace(0.0, 1.0, 11);
        assert_eq!(v.len(), 11);
        assert_eq!(v[0], 0.0);
        assert_eq!(v[10], 1.0);
        assert_eq!(v[3], 3.0 * 0.1);
    }

    #[test]
    fn interp_is_linear_inside_and_flat_outside() {
        let xp = [0.0, 1.0, 3.0];
        let fp = [0.0, 2.0, 0.0];
        assert_eq!(interp(-1.0, &xp, &fp), 0.0);
        assert_eq!(interp(0.5, &xp, &fp), 1.0);
        assert_eq!(interp(1.0, &xp, &fp), 2.0);
        assert_eq!(interp(2.0, &xp, &fp), 1.0);
        assert_eq!(interp(3.0, &xp, &fp), 0.0);
        assert_eq!(interp(9.0, &xp, &fp), 0.0);
    }

    #[test]
    fn the_running_window_is_centred_and_cut_at_the_ends() {
        let v = [5.0, 1.0, 4.0, 2.0, 3.0];
        assert_eq!(running(&v, 3, f64::min), vec![1.0, 1.0, 1.0, 2.0, 2.0]);
        assert_eq!(running(&v, 3, f64::max), vec![5.0, 5.0, 4.0, 4.0, 3.0]);
        // An even size puts one more sample before than after (scipy's origin 0).
        assert_eq!(running(&v, 2, f64::max), vec![5.0, 5.0, 4.0, 4.0, 3.0]);
    }

    #[test]
    fn a_signal_equal_to_its_reference_has_no_outlier() {
        let t = grid(101, 1.0);
        let y: Vec<f64> = t.iter().map(|t| (6.0 * t).sin()).collect();
        let o = outliers(&t, &y, &t, &y, 0.0, 1.0, Band::default());
        assert_eq!(
            o,
            Outliers {
                outside: 0,
                samples: 101
            }
        );
    }

    #[test]
    fn the_band_is_a_tenth_of_the_range_high() {
        // A ramp from 0 to 10: the band is 1 above the running maximum, which over
        // a ramp sampled 1000 times and 21 wide reaches 10 samples ahead (0.1 in y).
        let t_ref = [0.0, 1.0];
        let y_ref = [0.0, 10.0];
        let t = [0.0, 0.5, 0.5, 0.5, 0.5, 1.0];
        let y = [0.0, 6.09, 6.11, 3.91, 3.89, 10.0];
        let o = outliers(&t, &y, &t_ref, &y_ref, 0.0, 1.0, Band::default());
        // 5 + 1 + 10 samples of 10/999: 6.1 is just inside, 6.11 and 3.89 are out.
        assert_eq!(o.outside, 2, "{o:?}");
    }

    #[test]
    fn a_constant_reference_gets_a_relative_band_or_half_a_unit_at_zero() {
        let t_ref = [0.0, 1.0];
        let t = [0.5, 0.5];
        let o = outliers(
            &t,
            &[2.19, 2.21],
            &t_ref,
            &[2.0, 2.0],
            0.0,
            1.0,
            Band::default(),
        );
        assert_eq!(o.outside, 1);
        let o = outliers(
            &t,
            &[0.49, -0.51],
            &t_ref,
            &[0.0, 0.0],
            0.0,
            1.0,
            Band::default(),
        );
        assert_eq!(o.outside, 1);
    }

    #[test]
    fn samples_outside_the_time_span_do_not_count_and_nan_does() {
        let t_ref = [0.0, 1.0];
        let y_ref = [0.0, 1.0];
        let t = [-1.0, 0.5, 2.0];
        let y = [100.0, f64::NAN, 100.0];
        let o = outliers(&t, &y, &t_ref, &y_ref, 0.0, 1.0, Band::default());
        assert_eq!(
            o,
            Outliers {
                outside: 1,
                samples: 3
            }
        );
    }

    #[test]
    fn an_event_keeps_the_first_sample_of_its_time() {
        // A step at 0.5 from 0 to 1 written as two rows of one time: the band at
        // 0.5 is the value before the step (widened by the window).
        let t_ref = [0.0, 0.5, 0.5, 1.0];
        let y_ref = [0.0, 0.0, 1.0, 1.0];
        let o = outliers(&[0.25], &[0.5], &t_ref, &y_ref, 0.0, 1.0, Band::default());
        assert_eq!(o.outside, 1, "0.5 is beyond the band at 0.25 (0 +- 0.1)");
    }

    fn columns(time: Vec<f64>, signals: &[(&str, Vec<f64>)]) -> Columns {
        Columns {
            time,
            signals: signals
                .iter()
                .map(|(n, v)| (n.to_string(), v.clone()))
                .collect(),
        }
    }

    #[test]
    fn compare_passes_fails_and_refuses_as_the_cross_check() {
        let t = grid(11, 1.0);
        let y: Vec<f64> = t.clone();
        let reference = columns(t.clone(), &[("y", y.clone())]);
        let same = columns(t.clone(), &[("y", y.clone()), ("z", vec![0.0; 11])]);
        assert!(matches!(
            compare(&same, &reference, 0.0, 1.0, Band::default()),
            Verdict::Passed { worst: Some((n, Outliers { outside: 0, .. })) } if n == "y"
        ));
        // 2 of 11 samples off: 18 % > 10 %.
        let mut off = y.clone();
        off[4] += 1.0;
        off[7] -= 1.0;
        let v = compare(
            &columns(t.clone(), &[("y", off)]),
            &reference,
            0.0,
            1.0,
            Band::default(),
        );
        assert_eq!(
            v,
            Verdict::Failed {
                worst: (
                    "y".into(),
                    Outliers {
                        outside: 2,
                        samples: 11
                    }
                )
            }
        );
        // 1 of 11: 9 %, a pass.
        let mut one = y.clone();
        one[4] += 1.0;
        assert!(matches!(
            compare(
                &columns(t.clone(), &[("y", one)]),
                &reference,
                0.0,
                1.0,
                Band::default()
            ),
            Verdict::Passed { .. }
        ));
        let short = columns(t[..10].to_vec(), &[("y", y[..10].to_vec())]);
        assert!(matches!(
            compare(&short, &reference, 0.0, 1.0, Band::default()),
            Verdict::Invalid(m) if m.contains("before the stop time")
        ));
        let other = columns(t.clone(), &[("x", y.clone())]);
        assert_eq!(
            compare(&other, &reference, 0.0, 1.0, Band::default()),
            Verdict::Invalid("the result has no \"y\"".into())
        );
    }

    #[test]
    fn read_csv_takes_quoted_names_booleans_and_says_where_a_value_is_bad() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.csv");
        std::fs::write(&path, "\"time\",\"y\",\"b\"\n0,1.5,false\n1,2.5,true\n").unwrap();
        let c = Columns::read_csv(&path).unwrap();
        assert_eq!(c.time, vec![0.0, 1.0]);
        assert_eq!(c.signal("y"), Some(&[1.5, 2.5][..]));
        assert_eq!(c.signal("b"), Some(&[0.0, 1.0][..]));
        std::fs::write(&path, "time,y\n0,1\n1,x\n").unwrap();
        let e = Columns::read_csv(&path).unwrap_err();
        assert!(
            e.ends_with("line 3, column \"y\": \"x\" is not a number"),
            "{e}"
        );
    }
}
