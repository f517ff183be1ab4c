//! Derivatives at the nodes of a cubic spline through uniformly spaced samples.
//!
//! Owns: the linear operator `D` that maps the values `y_0 .. y_{n-1}` at the nodes of a
//! uniform axis to the first derivative of the interpolating cubic spline at those same
//! nodes, edges included. The spline has not-a-knot end conditions (its third derivative is
//! continuous at the second and the second-to-last node), so it reproduces any cubic exactly
//! and needs no assumption about the slope or curvature at the ends of the data. With three
//! nodes the spline is the parabola through them, with two the straight line. Also the
//! value between the nodes ([`Derivative::weights`]): the cubic Hermite interpolant on the
//! node values and these derivatives, which is the spline itself (a cubic on each cell is
//! fixed by its end values and slopes), C1 (C2 for the spline's operator).
//! Must not: know about the tables' meaning (it is plain numerics).

/// `D[i][j]`: the derivative at node `i` is `sum_j D[i][j] y_j`, for node spacing `h`.
#[derive(Clone, Debug, PartialEq)]
pub struct Derivative {
    n: usize,
    d: Vec<f64>,
}

impl Derivative {
    /// The operator for `n >= 1` nodes spaced `h > 0` apart (`n = 1`: the derivative is 0).
    pub fn new(n: usize, h: f64) -> Derivative {
        let mut d = vec![0.0; n * n];
        for j in 0..n {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            let col = derivatives(&e, h);
            for i in 0..n {
                d[i * n + j] = col[i];
            }
        }
        Derivative { n, d }
    }

    /// The local difference operator: central differences inside, one-sided at the two
    /// ends. Second order inside and first at the ends, but positive on strictly rising
    /// samples, which the spline's derivative need not be (the model falls back to it when
    /// the spline makes an inductance matrix indefinite).
    pub fn local(n: usize, h: f64) -> Derivative {
        let mut d = vec![0.0; n * n];
        if n >= 2 {
            for i in 0..n {
                let (l, r) = (i.saturating_sub(1), (i + 1).min(n - 1));
                let w = 1.0 / ((r - l) as f64 * h);
                d[i * n + r] += w;
                d[i * n + l] -= w;
            }
        }
        Derivative { n, d }
    }

    /// The derivative at every node of the samples `y(k)`, `k = 0..n`.
    pub fn apply(&self, y: impl Fn(usize) -> f64) -> Vec<f64> {
        let ys: Vec<f64> = (0..self.n).map(y).collect();
        (0..self.n)
            .map(|i| {
                self.d[i * self.n..(i + 1) * self.n]
                    .iter()
                    .zip(&ys)
                    .map(|(a, b)| a * b)
                    .sum()
            })
            .collect()
    }
}

impl Derivative {
    /// The weights `w_j` of the samples in the interpolant's value at the fractional node
    /// position `p` (clamped to `[0, n - 1]`): `y(p) = sum_j w_j y_j`, the cubic Hermite
    /// interpolant on the end values and the derivatives of the cell holding `p`. The
    /// derivatives are taken per node spacing: use the operator of spacing 1.
    pub fn weights(&self, p: f64) -> Vec<f64> {
        let n = self.n;
        let mut w = vec![0.0; n];
        match n {
            0 => return w,
            1 => {
                w[0] = 1.0;
                return w;
            }
            _ => {}
        }
        let p = p.clamp(0.0, (n - 1) as f64);
        let i = (p.floor() as usize).min(n - 2);
        let t = p - i as f64;
        let (t2, t3) = (t * t, t * t * t);
        let (h00, h10, h01, h11) = (
            2.0 * t3 - 3.0 * t2 + 1.0,
            t3 - 2.0 * t2 + t,
            3.0 * t2 - 2.0 * t3,
            t3 - t2,
        );
        w[i] += h00;
        w[i + 1] += h01;
        for (j, x) in w.iter_mut().enumerate() {
            *x += h10 * self.d[i * n + j] + h11 * self.d[(i + 1) * n + j];
        }
        w
    }
}

/// Spline derivatives at the nodes of the samples `y` (spacing `h`).
fn derivatives(y: &[f64], h: f64) -> Vec<f64> {
    let n = y.len();
    match n {
        0 => vec![],
        1 => vec![0.0],
        2 => vec![(y[1] - y[0]) / h; 2],
        3 => {
            // The parabola through three points.
            vec![
                (-3.0 * y[0] + 4.0 * y[1] - y[2]) / (2.0 * h),
                (y[2] - y[0]) / (2.0 * h),
                (y[0] - 4.0 * y[1] + 3.0 * y[2]) / (2.0 * h),
            ]
        }
        _ => {
            // Second derivatives M: interior continuity of the first derivative,
            // M_{i-1} + 4 M_i + M_{i+1} = 6 (y_{i-1} - 2 y_i + y_{i+1}) / h^2, and not-a-knot
            // at both ends, M_0 - 2 M_1 + M_2 = 0, M_{n-3} - 2 M_{n-2} + M_{n-1} = 0.
            let mut a = vec![vec![0.0; n]; n];
            let mut rhs = vec![0.0; n];
            a[0][0] = 1.0;
            a[0][1] = -2.0;
            a[0][2] = 1.0;
            for i in 1..n - 1 {
                a[i][i - 1] = 1.0;
                a[i][i] = 4.0;
                a[i][i + 1] = 1.0;
                rhs[i] = 6.0 * (y[i - 1] - 2.0 * y[i] + y[i + 1]) / (h * h);
            }
            a[n - 1][n - 3] = 1.0;
            a[n - 1][n - 2] = -2.0;
            a[n - 1][n - 1] = 1.0;
            let m = solve(a, rhs);
            let mut d = vec![0.0; n];
            for i in 0..n - 1 {
                d[i] = (y[i + 1] - y[i]) / h - h * (2.0 * m[i] + m[i + 1]) / 6.0;
            }
            d[n - 1] = (y[n - 1] - y[n - 2]) / h + h * (m[n - 2] + 2.0 * m[n - 1]) / 6.0;
            d
        }
    }
}

/// Gaussian elimination with partial pivoting (the systems are small and well conditioned).
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .unwrap_or(c);
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            if f != 0.0 {
                for k in c..n {
                    a[r][k] -= f * a[c][k];
                }
                b[r] -= f * b[c];
            }
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_differences_stay_positive_where_the_spline_overshoots() {
        // A rising map with a sharp knee (saturation): the spline's slope dips below zero
        // on the flat stretch, the local differences do not.
        let y = [0.0, 1.0, 2.0, 2.01, 2.02, 2.03];
        let s = Derivative::new(6, 1.0).apply(|k| y[k]);
        assert!(s.iter().any(|&d| d <= 0.0), "{s:?}");
        let l = Derivative::local(6, 1.0).apply(|k| y[k]);
        assert!(l.iter().all(|&d| d > 0.0), "{l:?}");
        assert!(
            (l[0] - 1.0).abs() < 1e-12 && (l[2] - 0.505).abs() < 1e-12,
            "{l:?}"
        );
    }

    #[test]
    fn cubics_are_differentiated_exactly_at_every_node() {
        for n in [3usize, 4, 5, 6, 9, 33] {
            let h = 0.7;
            let f = |x: f64| 2.0 - 3.0 * x + 0.5 * x * x - 0.25 * x * x * x;
            let df = |x: f64| -3.0 + x - 0.75 * x * x;
            let d = Derivative::new(n, h).apply(|k| f(k as f64 * h));
            for (k, v) in d.iter().enumerate() {
                let x = k as f64 * h;
                let want = if n == 3 {
                    // three nodes: the parabola, exact for quadratics only
                    continue;
                } else {
                    df(x)
                };
                assert!(
                    (v - want).abs() < 1e-9 * (1.0 + want.abs()),
                    "n {n} node {k}: {v} vs {want}"
                );
            }
        }
    }

    #[test]
    fn the_weights_reproduce_a_cubic_between_the_nodes() {
        // Not-a-knot: exact on cubics anywhere, in node units; at a node the weight is 1 there.
        let f = |x: f64| 2.0 - 3.0 * x + 0.5 * x * x - 0.25 * x * x * x;
        for n in [4usize, 5, 6, 9] {
            let d = Derivative::new(n, 1.0);
            for q in 0..=4 * (n - 1) {
                let p = q as f64 / 4.0 + 0.01 * (q % 3) as f64;
                let v: f64 = d
                    .weights(p)
                    .iter()
                    .enumerate()
                    .map(|(j, w)| w * f(j as f64))
                    .sum();
                let want = f(p.min((n - 1) as f64));
                assert!(
                    (v - want).abs() < 1e-9 * (1.0 + want.abs()),
                    "n {n} at {p}: {v} vs {want}"
                );
            }
            let w = d.weights(2.0);
            assert!(w
                .iter()
                .enumerate()
                .all(|(j, &x)| (x - f64::from(u8::from(j == 2))).abs() < 1e-12));
        }
        // The weights sum to 1 (a constant is reproduced) for the local operator too.
        let s: f64 = Derivative::local(5, 1.0).weights(1.3).iter().sum();
        assert!((s - 1.0).abs() < 1e-12);
    }

    #[test]
    fn parabola_and_line_for_short_axes() {
        let d = Derivative::new(3, 2.0).apply(|k| (k as f64 * 2.0).powi(2));
        assert!(
            (d[0] - 0.0).abs() < 1e-12 && (d[1] - 4.0).abs() < 1e-12 && (d[2] - 8.0).abs() < 1e-12
        );
        let d = Derivative::new(2, 0.5).apply(|k| [1.0, 2.0][k]);
        assert_eq!(d, vec![2.0, 2.0]);
        assert_eq!(Derivative::new(1, 1.0).apply(|_| 5.0), vec![0.0]);
    }

    #[test]
    fn smooth_function_converges() {
        // sin on 33 nodes: the spline derivative is accurate to O(h^3) or better.
        let n = 33;
        let h = 0.1;
        let d = Derivative::new(n, h).apply(|k| (k as f64 * h).sin());
        let worst = d
            .iter()
            .enumerate()
            .map(|(k, v)| (v - (k as f64 * h).cos()).abs())
            .fold(0.0, f64::max);
        assert!(worst < 2e-4, "{worst}");
    }
}
