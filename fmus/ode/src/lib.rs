//! # ode: the fixed-step integrator of the models
//!
//! The classic fourth-order Runge-Kutta step, generic over the state size, and the
//! sub-stepping of a communication step.
//!
//! Every model that integrates with a fixed step uses these two, so the arithmetic
//! is the same everywhere: stages `y + (h/2) k`, result
//! `y + h/6 (k1 + 2 k2 + 2 k3 + k4)`, evaluated element by element in that order.
//!
//! ```
//! // y' = -y from y(0) = 1 over 1 s in sub-steps of at most 0.01 s.
//! let n = ode::substeps(1.0, 0.01);
//! let h = 1.0 / n as f64;
//! let y = (0..n).fold([1.0], |y, _| ode::rk4(&y, h, |y| [-y[0]]));
//! assert!((y[0] - (-1.0f64).exp()).abs() < 1e-10);
//! ```

use std::convert::Infallible;

/// One classic RK4 step of length `h` from `y` for `y' = f(y)` (a right-hand side
/// that depends on time takes it from its own closure).
#[inline]
pub fn rk4<const N: usize>(
    y: &[f64; N],
    h: f64,
    mut f: impl FnMut(&[f64; N]) -> [f64; N],
) -> [f64; N] {
    match try_rk4(y, h, |y| Ok::<_, Infallible>(f(y))) {
        Ok(next) => next,
        Err(never) => match never {},
    }
}

/// [`rk4`] with a right-hand side that may fail (the failure of the first stage
/// that fails is returned).
#[inline]
pub fn try_rk4<const N: usize, E>(
    y: &[f64; N],
    h: f64,
    mut f: impl FnMut(&[f64; N]) -> Result<[f64; N], E>,
) -> Result<[f64; N], E> {
    let stage = |k: &[f64; N], a: f64| -> [f64; N] { std::array::from_fn(|i| y[i] + a * k[i]) };
    let k1 = f(y)?;
    let k2 = f(&stage(&k1, 0.5 * h))?;
    let k3 = f(&stage(&k2, 0.5 * h))?;
    let k4 = f(&stage(&k3, h))?;
    Ok(std::array::from_fn(|i| {
        y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    }))
}

/// The number of equal sub-steps of at most `max_step` that cover `span` (at least
/// one). A ratio a hair above a whole number from rounding (1e-3 / 1e-5 =
/// 100.00000000000001) gives that whole number, not one more.
#[inline]
pub fn substeps(span: f64, max_step: f64) -> usize {
    ((span / max_step) * (1.0 - 1e-9)).ceil().max(1.0) as usize
}

/// Advances `y` over `span` in [`substeps`] equal RK4 steps of at most `max_step`.
#[inline]
pub fn rk4_over<const N: usize>(
    y: &[f64; N],
    span: f64,
    max_step: f64,
    mut f: impl FnMut(&[f64; N]) -> [f64; N],
) -> [f64; N] {
    let n = substeps(span, max_step);
    let h = span / n as f64;
    (0..n).fold(*y, |y, _| rk4(&y, h, &mut f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substeps_round_sensibly() {
        assert_eq!(substeps(1e-3, 1e-5), 100);
        assert_eq!(substeps(1e-4, 1e-5), 10);
        assert_eq!(substeps(1.05e-4, 1e-5), 11);
        assert_eq!(substeps(3e-6, 1e-5), 1);
        assert_eq!(substeps(0.0, 1e-5), 1);
    }

    /// The harmonic oscillator y'' = -y: the global error of RK4 falls as h^4
    /// (against the closed form cos t, -sin t).
    #[test]
    fn rk4_is_fourth_order() {
        let error = |n: usize| {
            let h = 1.0 / n as f64;
            let y = (0..n).fold([1.0, 0.0], |y, _| rk4(&y, h, |y| [y[1], -y[0]]));
            ((y[0] - 1f64.cos()).powi(2) + (y[1] + 1f64.sin()).powi(2)).sqrt()
        };
        let ratio = error(20) / error(40);
        assert!(
            (ratio - 16.0).abs() < 0.5,
            "error ratio {ratio} for half the step"
        );
    }

    /// The result is the classic formula, element by element, bit for bit.
    #[test]
    fn rk4_is_the_classic_formula() {
        let f = |y: &[f64; 2]| [y[1] * 1.5 - 0.25 * y[0], (y[0] * y[1]).sin()];
        let (y, h) = ([0.3, -1.7], 0.013);
        let k1 = f(&y);
        let k2 = f(&[y[0] + 0.5 * h * k1[0], y[1] + 0.5 * h * k1[1]]);
        let k3 = f(&[y[0] + 0.5 * h * k2[0], y[1] + 0.5 * h * k2[1]]);
        let k4 = f(&[y[0] + h * k3[0], y[1] + h * k3[1]]);
        let expected = [0, 1].map(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        assert_eq!(rk4(&y, h, f), expected);
        let failing = try_rk4(&y, h, |_| Err::<[f64; 2], _>("no"));
        assert_eq!(failing, Err("no"));
    }
}
