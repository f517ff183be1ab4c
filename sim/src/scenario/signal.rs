//! Measurements on sampled signals: spectra over whole periods (rustfft), peak-to-peak, THD,
//! step-response figures.
//!
//! Owns: the arithmetic of every metric the scenarios report. Must not: know about plants or
//! controllers; every function takes plain slices.

use rustfft::num_complex::Complex;
use rustfft::FftPlanner;
use serde::Serialize;

/// Peak-to-peak of `v` (0 for an empty slice).
pub fn pp(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    max(v) - min(v)
}

pub fn max(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
}

pub fn min(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::INFINITY, f64::min)
}

pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.iter().sum::<f64>() / v.len() as f64
}

pub fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// The amplitude spectrum of `x`, a window of exactly `periods` periods of the fundamental:
/// entry `h` is the amplitude of order `h` (entry 0 the mean, `|X_0| / N`; others
/// `2 |X_{h periods}| / N`), for `h = 0..=max_order` (orders at or beyond Nyquist read 0).
/// An exact window needs no taper: each order falls on its own bin.
pub fn order_spectrum(x: &[f64], periods: usize, max_order: usize) -> Vec<f64> {
    let n = x.len();
    if n == 0 || periods == 0 {
        return vec![0.0; max_order + 1];
    }
    let mut buf: Vec<Complex<f64>> = x.iter().map(|&v| Complex::new(v, 0.0)).collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    (0..=max_order)
        .map(|h| {
            let bin = h * periods;
            if bin == 0 {
                buf[0].norm() / n as f64
            } else if 2 * bin < n {
                2.0 * buf[bin].norm() / n as f64
            } else {
                0.0
            }
        })
        .collect()
}

/// The rms of what in `x` is neither a drift nor locked to the rotor: `x` a window of
/// exactly `periods` periods of the fundamental, its least-squares line removed (a loop
/// still settling drifts; it does not oscillate), then every FFT bin but the mean and the
/// orders that are multiples of `every` (Parseval: `sqrt(sum |X_k|^2) / N` over the other
/// bins of the two-sided spectrum, bin `k` standing for `min(k, N - k)`). In the dq
/// currents of a balanced machine at a constant speed and command the rotor puts content
/// at the orders 6k only (`every = 6`); noise, and an oscillation the loop sustains by
/// itself (a limit cycle), fall elsewhere.
pub fn unlocked_rms(x: &[f64], periods: usize, every: usize) -> f64 {
    let n = x.len();
    if n < 2 || periods == 0 {
        return 0.0;
    }
    let (mt, mx) = ((n - 1) as f64 / 2.0, mean(x));
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (k, &v) in x.iter().enumerate() {
        let t = k as f64 - mt;
        sxy += t * (v - mx);
        sxx += t * t;
    }
    let slope = sxy / sxx;
    let mut buf: Vec<Complex<f64>> = x
        .iter()
        .enumerate()
        .map(|(k, &v)| Complex::new(v - mx - slope * (k as f64 - mt), 0.0))
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let locked = periods * every.max(1);
    let e: f64 = (1..n)
        .filter(|&k| k.min(n - k) % locked != 0)
        .map(|k| buf[k].norm_sqr())
        .sum();
    e.sqrt() / n as f64
}

/// Total harmonic distortion of a spectrum from [`order_spectrum`]: the rms of orders
/// `2..=max_order` over the fundamental (order 1), as a fraction.
pub fn thd(spectrum: &[f64]) -> f64 {
    if spectrum.len() < 2 || spectrum[1] == 0.0 {
        return 0.0;
    }
    spectrum[2..].iter().map(|a| a * a).sum::<f64>().sqrt() / spectrum[1]
}

/// The window of whole periods for a period of `samples_per_period` samples (not necessarily
/// an integer): the smallest number of periods `>= min_periods` (and up to `4 min_periods +
/// 64`) whose length is a whole number of samples within 1e-6 of a sample, with its length.
/// Without one, the nearest whole length for `min_periods` periods, `exact = false` (the
/// spectrum then leaks a little).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Window {
    pub periods: usize,
    pub samples: usize,
    pub exact: bool,
}

pub fn whole_periods(samples_per_period: f64, min_periods: usize) -> Window {
    let min_periods = min_periods.max(1);
    for p in min_periods..=4 * min_periods + 64 {
        let len = p as f64 * samples_per_period;
        if (len - len.round()).abs() < 1e-6 && len.round() >= 1.0 {
            return Window {
                periods: p,
                samples: len.round() as usize,
                exact: true,
            };
        }
    }
    Window {
        periods: min_periods,
        samples: (min_periods as f64 * samples_per_period).round().max(1.0) as usize,
        exact: false,
    }
}

/// Figures of a step response `y[k]` (sample k after the command step) from `y0` to the
/// target `y1`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StepFigures {
    /// First sample at which `y` has covered 90 % of the step (None: never).
    pub samples_to_90: Option<usize>,
    /// First sample at which `y` reached the target (None: never).
    pub samples_to_100: Option<usize>,
    /// Largest excursion beyond the target, % of the step (0 if none).
    pub overshoot_pct: f64,
    /// First sample from which `y` stays within 2 % of the step around the target until the
    /// end of the record (None: it does not settle within the record).
    pub settling_2pct: Option<usize>,
}

pub fn step_figures(y: &[f64], y0: f64, y1: f64) -> StepFigures {
    let h = y1 - y0;
    if h == 0.0 || y.is_empty() {
        return StepFigures::default();
    }
    let frac = |v: f64| (v - y0) / h;
    let samples_to_90 = y.iter().position(|&v| frac(v) >= 0.9);
    let samples_to_100 = y.iter().position(|&v| frac(v) >= 1.0);
    let overshoot_pct = y
        .iter()
        .map(|&v| 100.0 * (frac(v) - 1.0))
        .fold(0.0, f64::max);
    let band = 0.02 * h.abs();
    let settling_2pct = match y.iter().rposition(|&v| (v - y1).abs() > band) {
        None => Some(0),
        Some(k) if k + 1 < y.len() => Some(k + 1),
        Some(_) => None,
    };
    StepFigures {
        samples_to_90,
        samples_to_100,
        overshoot_pct,
        settling_2pct,
    }
}

/// `|a - b| / |b|` in % (0 when both are 0; infinite when only `b` is).
pub fn rel_pct(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        100.0 * (a - b).abs() / b.abs()
    }
}

/// Amplitude in dB of `a` relative to `b`.
pub fn db(a: f64, b: f64) -> f64 {
    20.0 * (a / b).log10()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    #[test]
    fn order_spectrum_reads_the_amplitude_of_each_order() {
        // 3 periods of 100 samples: mean 2, order 1 of 5, order 6 of 0.3, order 12 of 0.1.
        let n = 300;
        let x: Vec<f64> = (0..n)
            .map(|k| {
                let ph = TAU * 3.0 * k as f64 / n as f64;
                2.0 + 5.0 * (ph + 0.4).sin()
                    + 0.3 * (6.0 * ph).cos()
                    + 0.1 * (12.0 * ph - 1.0).sin()
            })
            .collect();
        let s = order_spectrum(&x, 3, 24);
        assert!((s[0] - 2.0).abs() < 1e-12);
        assert!((s[1] - 5.0).abs() < 1e-12);
        assert!((s[6] - 0.3).abs() < 1e-12);
        assert!((s[12] - 0.1).abs() < 1e-12);
        assert!(s[5] < 1e-12 && s[24] < 1e-12);
        assert!((thd(&s) - (0.3f64.hypot(0.1) / 5.0)).abs() < 1e-12);
        // Beyond Nyquist: 0.
        assert_eq!(order_spectrum(&x, 3, 60)[60], 0.0);
    }

    #[test]
    fn unlocked_rms_sees_what_is_neither_a_drift_nor_a_6k_order() {
        // 4 periods of 100 samples: a drift, orders 1 and 6, and 0.5 at 11 cycles in the
        // window (bin 11: not an order). Cosines about the window's middle, so that the
        // line fit takes nothing from them (an even function is orthogonal to the line).
        let n = 400;
        let c = |cycles: f64, k: usize| (TAU * cycles * (k as f64 - 199.5) / n as f64).cos();
        let base = |k: usize| 150.0 + 0.01 * k as f64 + 5.0 * c(4.0, k) + 0.3 * c(24.0, k);
        let x: Vec<f64> = (0..n).map(|k| base(k) + 0.5 * c(11.0, k)).collect();
        let y: Vec<f64> = (0..n).map(base).collect();
        // Order 1 is not a multiple of 6: it counts (5 / sqrt 2) with `every = 6`.
        let r6 = unlocked_rms(&y, 4, 6);
        assert!((r6 - 5.0 / 2f64.sqrt()).abs() < 1e-9, "{r6}");
        // With every order locked, only the oscillation is left.
        let r = unlocked_rms(&x, 4, 1);
        assert!((r - 0.5 / 2f64.sqrt()).abs() < 1e-9, "{r}");
        assert!(unlocked_rms(&y, 4, 1) < 1e-9);
    }

    #[test]
    fn whole_periods_finds_an_exact_window() {
        assert_eq!(
            whole_periods(300.0, 4),
            Window {
                periods: 4,
                samples: 1200,
                exact: true
            }
        );
        // 112.5 samples per period: 2 periods are 225 samples.
        let w = whole_periods(112.5, 3);
        assert_eq!((w.periods, w.samples, w.exact), (4, 450, true));
        let w = whole_periods(std::f64::consts::PI * 10.0, 2);
        assert!(!w.exact && w.samples == 63);
    }

    #[test]
    fn step_figures_of_a_simple_response() {
        // 0 -> 10: 0, 5, 9, 10.5, 10.1, 9.9, 10, 10
        let y = [0.0, 5.0, 9.0, 10.5, 10.1, 9.9, 10.0, 10.0];
        let f = step_figures(&y, 0.0, 10.0);
        assert_eq!(f.samples_to_90, Some(2));
        assert_eq!(f.samples_to_100, Some(3));
        assert!((f.overshoot_pct - 5.0).abs() < 1e-12);
        assert_eq!(f.settling_2pct, Some(4));
        // Never settles: the last sample is out of the band.
        assert_eq!(step_figures(&[0.0, 5.0], 0.0, 10.0).settling_2pct, None);
        assert_eq!(pp(&y), 10.5);
        assert!((rel_pct(101.0, 100.0) - 1.0).abs() < 1e-12);
    }
}
