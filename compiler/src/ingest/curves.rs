//! One-dimensional interpolation the front ends resample with, as weights on the samples:
//! cubic splines on uniform nodes (`polar.rs`) and trigonometric interpolation on a period
//! sampled at positions that are not one uniform period (`angles.rs`).
//!
//! Owns: the spline's end conditions (not-a-knot, or a given slope at the first node) and the
//! trigonometric system. Must not: know what the samples are (plain numerics).

/// A cubic spline through values `y_0 .. y_{n-1}` at `x_k = x0 + k h`: not-a-knot at both
/// ends (the parabola for three nodes, the line for two), or with the slope at `x0` given
/// (`clamped`) and not-a-knot at the last node. Linear in the values: [`Spline::weights`]
/// gives `w` with `f(x) = sum_k w_k y_k + w_n s` (`s` the given slope; `w_n = 0` when not
/// clamped).
#[derive(Clone, Debug)]
pub(super) struct Spline {
    n: usize,
    x0: f64,
    h: f64,
    /// The slope at node i: `m_i = sum_j slopes[i][j] y_j + slopes[i][n] s`.
    slopes: Vec<Vec<f64>>,
}

impl Spline {
    pub(super) fn new(n: usize, x0: f64, h: f64, clamped: bool) -> Spline {
        let mut slopes = vec![vec![0.0; n + 1]; n];
        match (n, clamped) {
            (0, _) => {}
            (1, _) => {
                if clamped {
                    slopes[0][1] = 1.0;
                }
            }
            (2, false) => {
                for row in slopes.iter_mut() {
                    row[0] = -1.0 / h;
                    row[1] = 1.0 / h;
                }
            }
            (2, true) => {
                // the parabola through both values with the given slope at x0
                slopes[0][2] = 1.0;
                slopes[1][0] = -2.0 / h;
                slopes[1][1] = 2.0 / h;
                slopes[1][2] = -1.0;
            }
            (3, false) => {
                let k = 1.0 / (2.0 * h);
                slopes[0][..3].copy_from_slice(&[-3.0 * k, 4.0 * k, -k]);
                slopes[1][..3].copy_from_slice(&[-k, 0.0, k]);
                slopes[2][..3].copy_from_slice(&[k, -4.0 * k, 3.0 * k]);
            }
            _ => slopes = tridiagonal_slopes(n, h, clamped),
        }
        Spline { n, x0, h, slopes }
    }

    /// The weights of the value at `x` (length n + 1: the values, then the given slope).
    pub(super) fn weights(&self, x: f64) -> Vec<f64> {
        let n = self.n;
        let mut w = vec![0.0; n + 1];
        if n == 0 {
            return w;
        }
        if n == 1 {
            w[0] = 1.0;
            for (j, v) in self.slopes[0].iter().enumerate() {
                w[j] += (x - self.x0) * v;
            }
            return w;
        }
        let u = (x - self.x0) / self.h;
        let k = (u.floor().max(0.0) as usize).min(n - 2);
        let t = u - k as f64;
        let (t2, t3) = (t * t, t * t * t);
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + t;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        w[k] += h00;
        w[k + 1] += h01;
        for (x, (s0, s1)) in w
            .iter_mut()
            .zip(self.slopes[k].iter().zip(&self.slopes[k + 1]))
        {
            *x += self.h * (h10 * s0 + h11 * s1);
        }
        w
    }

    /// The weights of the slope at node `i`.
    pub(super) fn slope_at(&self, i: usize) -> &[f64] {
        &self.slopes[i]
    }
}

/// Slopes of the spline with n >= 4 nodes: rows `m_{i-1} + 4 m_i + m_{i+1} = 3 (y_{i+1} -
/// y_{i-1}) / h` inside; at the first node `m_0 = s` (clamped) or the not-a-knot condition
/// combined with the first interior row, `m_0 + 2 m_1 = (-5 y_0 + 4 y_1 + y_2) / (2 h)`; at
/// the last `2 m_{n-2} + m_{n-1} = (5 y_{n-1} - 4 y_{n-2} - y_{n-3}) / (2 h)`. Solved for
/// every unit right-hand side at once (Thomas algorithm: the rows are diagonally dominant
/// after the first elimination).
fn tridiagonal_slopes(n: usize, h: f64, clamped: bool) -> Vec<Vec<f64>> {
    let cols = n + 1;
    let (mut a, mut b, mut c) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut r = vec![vec![0.0; cols]; n];
    if clamped {
        b[0] = 1.0;
        r[0][n] = 1.0;
    } else {
        b[0] = 1.0;
        c[0] = 2.0;
        let k = 1.0 / (2.0 * h);
        r[0][0] = -5.0 * k;
        r[0][1] = 4.0 * k;
        r[0][2] = k;
    }
    for i in 1..n - 1 {
        a[i] = 1.0;
        b[i] = 4.0;
        c[i] = 1.0;
        r[i][i + 1] = 3.0 / h;
        r[i][i - 1] = -3.0 / h;
    }
    let k = 1.0 / (2.0 * h);
    a[n - 1] = 2.0;
    b[n - 1] = 1.0;
    r[n - 1][n - 1] = 5.0 * k;
    r[n - 1][n - 2] = -4.0 * k;
    r[n - 1][n - 3] = -k;
    for i in 1..n {
        let f = a[i] / b[i - 1];
        b[i] -= f * c[i - 1];
        let (lo, hi) = r.split_at_mut(i);
        for (x, y) in hi[0].iter_mut().zip(&lo[i - 1]) {
            *x -= f * y;
        }
    }
    let mut m = vec![vec![0.0; cols]; n];
    for i in (0..n).rev() {
        for j in 0..cols {
            let next = if i + 1 < n { c[i] * m[i + 1][j] } else { 0.0 };
            m[i][j] = (r[i][j] - next) / b[i];
        }
    }
    m
}

/// Trigonometric interpolation of one period (2 pi) sampled at the angles `at`: the weights
/// that give the values at the `n` uniform angles `start + 2 pi j / n` from the samples, for
/// `n = at.len()` (harmonics 0 to (n-1)/2, and the cosine of n/2 for an even n, as a DFT
/// has). `None` when the samples do not determine the series (two at one angle).
pub(super) fn trig_resample(at: &[f64], start: f64) -> Option<Vec<Vec<f64>>> {
    let n = at.len();
    let basis = |x: f64| -> Vec<f64> {
        let mut v = vec![1.0];
        let mut k = 1;
        while v.len() < n {
            v.push((k as f64 * x).cos());
            if v.len() < n {
                v.push((k as f64 * x).sin());
            }
            k += 1;
        }
        v
    };
    // A: rows = samples, columns = basis functions; coefficients c = A^-1 y.
    let a: Vec<Vec<f64>> = at.iter().map(|&x| basis(x)).collect();
    let inv = invert(a)?;
    let tau = std::f64::consts::TAU;
    Some(
        (0..n)
            .map(|j| {
                let b = basis(start + tau * j as f64 / n as f64);
                (0..n)
                    .map(|i| (0..n).map(|k| b[k] * inv[k][i]).sum())
                    .collect()
            })
            .collect(),
    )
}

/// The inverse of a square matrix by Gauss-Jordan elimination with partial pivoting; `None`
/// when it is singular (a pivot below 1e-10 of the largest entry).
fn invert(mut a: Vec<Vec<f64>>) -> Option<Vec<Vec<f64>>> {
    let n = a.len();
    let scale = a
        .iter()
        .flat_map(|r| r.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let mut inv: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
        .collect();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() <= 1e-10 * scale {
            return None;
        }
        a.swap(c, p);
        inv.swap(c, p);
        let d = a[c][c];
        for k in 0..n {
            a[c][k] /= d;
            inv[c][k] /= d;
        }
        for r in 0..n {
            if r != c && a[r][c] != 0.0 {
                let f = a[r][c];
                for k in 0..n {
                    a[r][k] -= f * a[c][k];
                    inv[r][k] -= f * inv[c][k];
                }
            }
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(s: &Spline, y: &[f64], slope: f64, x: f64) -> f64 {
        let w = s.weights(x);
        y.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>() + w[y.len()] * slope
    }

    #[test]
    fn not_a_knot_reproduces_cubics_and_clamped_ones_too() {
        let f = |x: f64| 1.0 - 2.0 * x + 0.3 * x * x + 0.05 * x * x * x;
        let df = |x: f64| -2.0 + 0.6 * x + 0.15 * x * x;
        for n in [4usize, 5, 8, 17] {
            let (x0, h) = (-1.0, 0.6);
            let y: Vec<f64> = (0..n).map(|k| f(x0 + h * k as f64)).collect();
            let free = Spline::new(n, x0, h, false);
            let clamped = Spline::new(n, x0, h, true);
            for k in 0..=40 {
                let x = x0 + (n - 1) as f64 * h * k as f64 / 40.0;
                assert!((eval(&free, &y, 0.0, x) - f(x)).abs() < 1e-9, "n {n} x {x}");
                assert!(
                    (eval(&clamped, &y, df(x0), x) - f(x)).abs() < 1e-9,
                    "n {n} x {x}"
                );
            }
            // the spline's slope at a node is the cubic's
            let m: f64 = free.slope_at(2).iter().zip(&y).map(|(a, b)| a * b).sum();
            assert!((m - df(x0 + 2.0 * h)).abs() < 1e-9);
        }
    }

    #[test]
    fn short_axes_are_the_parabola_and_the_line() {
        let p = |x: f64| 2.0 + x - 0.5 * x * x;
        let y3: Vec<f64> = (0..3).map(|k| p(k as f64)).collect();
        let s = Spline::new(3, 0.0, 1.0, false);
        assert!((eval(&s, &y3, 0.0, 1.5) - p(1.5)).abs() < 1e-12);
        let c = Spline::new(3, 0.0, 1.0, true);
        assert!((eval(&c, &y3, 1.0, 0.7) - p(0.7)).abs() < 1e-12);
        let c2 = Spline::new(2, 0.0, 2.0, true);
        let y2 = [p(0.0), p(2.0)];
        assert!((eval(&c2, &y2, 1.0, 1.3) - p(1.3)).abs() < 1e-12);
        let l = Spline::new(2, 0.0, 2.0, false);
        assert!((eval(&l, &[1.0, 3.0], 0.0, 0.5) - 1.5).abs() < 1e-12);
    }

    #[test]
    fn trigonometric_resampling_is_exact_for_band_limited_periods() {
        // 15 samples at a step of 25 deg (one gap of 10 deg before the period closes)
        let at: Vec<f64> = (0..15).map(|k| (25.0 * k as f64).to_radians()).collect();
        let f = |x: f64| 0.3 + (x + 0.2).cos() - 0.4 * (3.0 * x).sin() + 0.1 * (7.0 * x).cos();
        let w = trig_resample(&at, 0.0).unwrap();
        for (j, row) in w.iter().enumerate() {
            let x = std::f64::consts::TAU * j as f64 / 15.0;
            let v: f64 = row.iter().zip(&at).map(|(c, &a)| c * f(a)).sum();
            assert!((v - f(x)).abs() < 1e-9, "{j}: {v} vs {}", f(x));
        }
        assert!(trig_resample(&[0.0, 0.0, 1.0], 0.0).is_none());
    }
}
