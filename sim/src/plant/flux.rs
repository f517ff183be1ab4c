//! The plant's flux interpolant: psi_d, psi_q (and the FEA torque) as C1-smooth functions of
//! (id, iq, theta), with exact derivatives.
//!
//! # The interpolant
//! For each quantity `f` (psi_d, psi_q, torque) the node values `f[a][b][c]` on the uniform
//! grid `id_a x iq_b x theta_c` are interpolated as
//!
//! ```text
//! f(id, iq, theta) = sum_t S_t(id, iq) B_t(theta)
//! ```
//!
//! - `B_t` is the trigonometric (band-limited) basis over one electrical period, in the phase
//!   `phi = theta - theta_0` (theta_0 = the table's first node): `1`, `cos(h phi)`,
//!   `sin(h phi)` for `h = 1..=K` with `K = (N-1)/2` (integer division), and, when the number
//!   of positions `N` is even, the Nyquist term `cos(N/2 phi)` alone. That is the symmetric
//!   split of the Nyquist frequency between `+N/2` and `-N/2`: the real interpolant of lowest
//!   degree, its `sin(N/2 phi)` partner being zero at every node. The coefficients are the
//!   discrete Fourier transform of the `N` samples at each current node, so the series
//!   passes through every node exactly. `N = 1` (a 2-D map without position) is the constant
//!   term only, and `d/dtheta = 0`.
//! - `S_t` is the tensor-product cubic spline (bicubic, C2 inside the grid) of the t-th
//!   Fourier coefficient over the (id, iq) nodes, with **not-a-knot** end conditions in both
//!   axes: the first two and the last two cubic pieces of each axis are one cubic, so the
//!   spline reproduces any cubic exactly, and the ends carry the curvature of the data rather
//!   than the zero curvature a natural spline forces (which would bend the incremental
//!   inductance at the edges of the data, exactly where saturation is strongest). With only
//!   3 nodes on an axis the spline is the parabola through them, with 2 the straight line.
//!
//! Both steps are linear in the data, so interpolating in theta first and in current second
//! is the same function as the other way round.
//!
//! # Derivatives
//! [`FluxInterp::eval`] returns the incremental inductance matrix `dpsi/di` and `dpsi/dtheta`
//! as analytic derivatives of this same function (of the cubic pieces and of the trig series),
//! not as differences.
//!
//! # Continuation outside the grid
//! The data stop at the grid's edges; the plant must not (a start-up transient or a
//! controller fault drives the current beyond them). With `S` the spline above, `sigma` a
//! soft clamp of each current axis onto a band one grid step `D` wide around the grid
//! (`sigma(x) = x` on the grid, `edge + D tanh((x - edge) / D)` beyond it, so `sigma' = 1` at
//! the edge and falls to 0 far away), and `K = diag(K_d, K_q)` the far-field inductance:
//!
//! ```text
//! psi_d(id, iq) = S_d(sigma(id), sigma(iq)) + K_d (id - sigma(id))
//! psi_q(id, iq) = S_q(sigma(id), sigma(iq)) + K_q (iq - sigma(iq))
//! ```
//!
//! (theta as before). On the grid this is `S` itself. Just beyond an edge it is the linear
//! continuation of the flux with the edge's incremental inductance (`sigma' ~ 1`; `S` itself is
//! continued linearly within the band, each cardinal spline basis function along its tangent
//! at the edge node); over about one grid step the inductance of the direction that left the
//! grid blends into `K`; far away `Linc -> K`. `K_d`, `K_q` are the smallest `dpsi_d/did` and
//! `dpsi_q/diq` of the spline at the data's nodes (the most saturated values in the data).
//! Properties:
//! - C1 in current (value and Linc continuous; the second derivatives jump at the edges), and
//!   `eval` returns the exact derivatives of this continued function.
//! - Linc is regular (positive diagonal and determinant) for every current: column by column
//!   it is a convex combination `sigma' L_S + (1 - sigma') K` of the spline's Linc at a point
//!   of the band and the diagonal `K`, whose determinant is bilinear in the two weights, so it
//!   is positive if `det L_S > 0`, `L_dd > 0` and `L_qq > 0` at the band's points and `K` is
//!   positive. [`FluxInterp::new`] checks the first at sampled points (the nodes, the
//!   midpoints, half-way into the band and its outer edge, at every position and every
//!   midpoint between positions): a sampled check, not a proof between the samples.
//! - Any finite current gives a finite result; no current makes an index out of range.
//! - The torque (a column) is continued as the FEA torque at the soft-clamped current plus
//!   the change of `1.5 p (psi_d iq - psi_q id)` between there and the actual current.
//!
//! # Mismatch knobs ([`FluxScale`])
//! With `psi_0(theta) = psi(0, 0, theta)` the no-load flux (the interpolant at zero current,
//! continued if the grid does not contain it; both axes and all harmonics),
//! `psi'(i, theta) = magnet * psi_0(theta) + inductance * (psi(i, theta) - psi_0(theta))`:
//! `magnet` scales the no-load (magnet) flux with its cogging harmonics, `inductance` scales
//! the current-dependent part and so every incremental inductance. The torque follows the
//! same change of the dq torque expression: `T' = T + 1.5 p ((psi'_d - psi_d) iq -
//! (psi'_q - psi_q) id)` (the FEA torque's ripple and cogging are kept as they are).

use pmsmc::error::{Diagnostic, Result};
use pmsmc::model::{Axis, FluxMap, Grid3};
use std::f64::consts::TAU;

/// The flux linkage and its exact derivatives at one operating point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FluxPoint {
    /// `[psi_d, psi_q]`, Vs.
    pub psi: [f64; 2],
    /// Incremental inductance `[[dpsi_d/did, dpsi_d/diq], [dpsi_q/did, dpsi_q/diq]]`, H.
    pub linc: [[f64; 2]; 2],
    /// `[dpsi_d/dtheta, dpsi_q/dtheta]`, Vs per electrical rad.
    pub dpsi_dtheta: [f64; 2],
}

impl FluxPoint {
    /// Whether `linc` is usable as the machine's inductance: positive diagonal and positive
    /// determinant (the same criterion the compiler applies at the nodes), all finite.
    pub fn linc_is_regular(&self) -> bool {
        let [[a, b], [c, d]] = self.linc;
        let det = a * d - b * c;
        a > 0.0 && d > 0.0 && det > 0.0 && det.is_finite()
    }
}

/// The mismatch knobs on the flux (see the module documentation for the exact definition).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FluxScale {
    /// Scale of the no-load flux `psi(0, 0, theta)`, e.g. 0.95 for magnets 5 % weaker.
    pub magnet: f64,
    /// Scale of the current-dependent part `psi - psi_0` (and of every incremental inductance).
    pub inductance: f64,
}

impl Default for FluxScale {
    fn default() -> Self {
        FluxScale {
            magnet: 1.0,
            inductance: 1.0,
        }
    }
}

impl FluxScale {
    pub fn is_nominal(&self) -> bool {
        self.magnet == 1.0 && self.inductance == 1.0
    }
}

/// One location on a spline axis: the cell and the powers of the local coordinate that
/// multiply the cell's polynomial coefficients (continued linearly outside the grid).
#[derive(Clone, Copy, Debug)]
struct Loc {
    cell: usize,
    /// Multipliers of the coefficients of `u^0 .. u^3`.
    p: [f64; 4],
    /// Their derivatives with respect to the axis variable (A^-1).
    dp: [f64; 4],
}

/// A uniform axis with the cardinal basis of its not-a-knot cubic spline.
#[derive(Clone, Debug)]
struct SplineAxis {
    start: f64,
    step: f64,
    len: usize,
    /// `basis[(cell * len + node) * 4 + m]`: the coefficient of `u^m` (u in [0, 1] across the
    /// cell) of the spline through the unit data at `node`.
    basis: Vec<f64>,
}

impl SplineAxis {
    fn new(axis: &Axis) -> Result<SplineAxis> {
        if axis.len < 2 {
            return Err(Diagnostic::input(format!(
                "the plant needs at least 2 values of {} (the inductance is a derivative along it), the map has {}",
                axis.name, axis.len
            )));
        }
        if !(axis.start.is_finite() && axis.step.is_finite() && axis.step > 0.0) {
            return Err(Diagnostic::input(format!(
                "the {} axis is not a finite increasing grid (start {}, step {})",
                axis.name, axis.start, axis.step
            )));
        }
        let n = axis.len;
        let d = slopes(n);
        let mut basis = vec![0.0; (n - 1) * n * 4];
        for i in 0..n - 1 {
            for a in 0..n {
                let f0 = if a == i { 1.0 } else { 0.0 };
                let f1 = if a == i + 1 { 1.0 } else { 0.0 };
                let s0 = d[i * n + a];
                let s1 = d[(i + 1) * n + a];
                let c = &mut basis[(i * n + a) * 4..(i * n + a) * 4 + 4];
                c[0] = f0;
                c[1] = s0;
                c[2] = 3.0 * (f1 - f0) - 2.0 * s0 - s1;
                c[3] = 2.0 * (f0 - f1) + s0 + s1;
            }
        }
        Ok(SplineAxis {
            start: axis.start,
            step: axis.step,
            len: n,
            basis,
        })
    }

    fn cells(&self) -> usize {
        self.len - 1
    }

    fn end(&self) -> f64 {
        self.start + self.step * (self.len - 1) as f64
    }

    fn node(&self, k: usize) -> f64 {
        self.start + self.step * k as f64
    }

    /// The soft clamp `sigma(x)` onto the band `[start - D, end + D]`, `D` = one grid step,
    /// and its derivative: `x` itself on the grid; beyond an edge by `d`,
    /// `edge +- D tanh(d / D)`, with slope `1 - tanh^2(d / D)` (1 at the edge, so C1).
    #[inline]
    fn soft(&self, x: f64) -> (f64, f64) {
        let band = self.step;
        let end = self.end();
        if x > end {
            let t = ((x - end) / band).tanh();
            (end + band * t, 1.0 - t * t)
        } else if x < self.start {
            let t = ((self.start - x) / band).tanh();
            (self.start - band * t, 1.0 - t * t)
        } else {
            (x, 1.0)
        }
    }

    /// The cell of `x` and the multipliers of its polynomial coefficients. Beyond the first
    /// (last) node, `u < 0` (`u > 1`) and each power is replaced by its tangent at `u = 0`
    /// (`u = 1`): the linear continuation. NaN maps to cell 0 with NaN multipliers.
    #[inline]
    fn locate(&self, x: f64) -> Loc {
        let pos = (x - self.start) / self.step;
        let last = (self.len - 2) as f64;
        let fl = pos.floor();
        let cell = if fl >= 0.0 { fl.min(last) } else { 0.0 };
        let u = pos - cell;
        let cell = cell as usize;
        let inv = 1.0 / self.step;
        let (p, dp) = if u < 0.0 {
            ([1.0, u, 0.0, 0.0], [0.0, inv, 0.0, 0.0])
        } else if u > 1.0 {
            let e = u - 1.0;
            (
                [1.0, u, 1.0 + 2.0 * e, 1.0 + 3.0 * e],
                [0.0, inv, 2.0 * inv, 3.0 * inv],
            )
        } else {
            (
                [1.0, u, u * u, u * u * u],
                [0.0, inv, 2.0 * u * inv, 3.0 * u * u * inv],
            )
        };
        Loc { cell, p, dp }
    }
}

/// Node slopes (per index step) of the not-a-knot cubic spline through unit data:
/// `d[j * n + a]` is the slope at node `j` of the spline through `e_a`. `n >= 2`.
fn slopes(n: usize) -> Vec<f64> {
    let mut d = vec![0.0; n * n];
    match n {
        2 => {
            for j in 0..2 {
                d[j * 2] = -1.0;
                d[j * 2 + 1] = 1.0;
            }
        }
        3 => {
            // The parabola through the three points.
            let rows = [[-1.5, 2.0, -0.5], [-0.5, 0.0, 0.5], [0.5, -2.0, 1.5]];
            for j in 0..3 {
                d[j * 3..j * 3 + 3].copy_from_slice(&rows[j]);
            }
        }
        _ => {
            // M s = R f. Interior rows: C2 continuity, s_{j-1} + 4 s_j + s_{j+1} =
            // 3 (f_{j+1} - f_{j-1}). End rows: equal third derivative on the first two (last
            // two) cells, s_0 - s_2 = -2 f_0 + 4 f_1 - 2 f_2 and
            // s_{n-1} - s_{n-3} = 2 f_{n-3} - 4 f_{n-2} + 2 f_{n-1}.
            let mut m = vec![0.0; n * n];
            let mut r = vec![0.0; n * n];
            m[0] = 1.0;
            m[2] = -1.0;
            r[0] = -2.0;
            r[1] = 4.0;
            r[2] = -2.0;
            for j in 1..n - 1 {
                m[j * n + j - 1] = 1.0;
                m[j * n + j] = 4.0;
                m[j * n + j + 1] = 1.0;
                r[j * n + j - 1] = -3.0;
                r[j * n + j + 1] = 3.0;
            }
            let l = n - 1;
            m[l * n + l] = 1.0;
            m[l * n + l - 2] = -1.0;
            r[l * n + l - 2] = 2.0;
            r[l * n + l - 1] = -4.0;
            r[l * n + l] = 2.0;
            solve_in_place(&mut m, &mut r, n);
            d = r;
        }
    }
    d
}

/// Solve `M X = R` (n x n each, row-major) by Gaussian elimination with partial pivoting;
/// `R` becomes `X`. The not-a-knot matrix is nonsingular for every n >= 4.
fn solve_in_place(m: &mut [f64], r: &mut [f64], n: usize) {
    for col in 0..n {
        let piv = (col..n)
            .max_by(|&a, &b| m[a * n + col].abs().total_cmp(&m[b * n + col].abs()))
            .unwrap_or(col);
        if piv != col {
            for k in 0..n {
                m.swap(col * n + k, piv * n + k);
                r.swap(col * n + k, piv * n + k);
            }
        }
        let p = m[col * n + col];
        for row in 0..n {
            if row == col {
                continue;
            }
            let f = m[row * n + col] / p;
            if f == 0.0 {
                continue;
            }
            for k in 0..n {
                m[row * n + k] -= f * m[col * n + k];
                r[row * n + k] -= f * r[col * n + k];
            }
        }
    }
    for row in 0..n {
        let p = m[row * n + row];
        for k in 0..n {
            r[row * n + k] /= p;
        }
    }
}

/// The periodic theta axis and its trigonometric interpolation.
#[derive(Clone, Debug)]
struct TrigAxis {
    /// Electrical angle of node 0, rad.
    offset: f64,
    /// Number of positions N (= number of basis terms).
    len: usize,
}

impl TrigAxis {
    /// Phase `theta - offset`, reduced to `[0, 2pi)`.
    #[inline]
    fn phase(&self, theta: f64) -> f64 {
        (theta - self.offset).rem_euclid(TAU)
    }

    /// Coefficients of the basis terms (order: 1, cos phi, sin phi, ..., cos K phi, sin K phi,
    /// [cos N/2 phi]) of the interpolant through `samples` (N values at the nodes).
    fn coefficients(&self, samples: &[f64], cos_table: &[f64]) -> Vec<f64> {
        let n = self.len;
        let mut out = vec![0.0; n];
        let inv = 1.0 / n as f64;
        out[0] = samples.iter().sum::<f64>() * inv;
        let k = (n - 1) / 2;
        for h in 1..=k {
            let (mut a, mut b) = (0.0, 0.0);
            for (c, &f) in samples.iter().enumerate() {
                let j = (h * c) % n;
                a += f * cos_table[j];
                // sin(2 pi j / n) = cos(2 pi j / n - pi/2) = cos table at j - n/4: use the
                // identity through the table only when n is a multiple of 4; otherwise sin.
                b += f * sin_exact(j, n, cos_table);
            }
            out[2 * h - 1] = 2.0 * inv * a;
            out[2 * h] = 2.0 * inv * b;
        }
        if n.is_multiple_of(2) && n >= 2 {
            let alt: f64 = samples
                .iter()
                .enumerate()
                .map(|(c, &f)| if c % 2 == 0 { f } else { -f })
                .sum();
            out[n - 1] = alt * inv;
        }
        out
    }
}

/// `sin(2 pi j / n)`, symmetric with the cosine table (exact zeros where they belong).
fn sin_exact(j: usize, n: usize, cos_table: &[f64]) -> f64 {
    if n.is_multiple_of(4) {
        // sin(x) = cos(x - pi/2): index j - n/4 (mod n).
        cos_table[(j + 3 * n / 4) % n]
    } else {
        (TAU * j as f64 / n as f64).sin()
    }
}

/// `cos(2 pi j / n)` for `j in 0..n`, with the symmetries exact.
fn cos_table(n: usize) -> Vec<f64> {
    (0..n)
        .map(|j| {
            // Reduce to the first octant for accuracy and exact symmetry.
            let (jj, sign) = {
                let j = j % n;
                let jm = if 2 * j > n { n - j } else { j }; // cos is even
                if 4 * jm > n {
                    // cos(x) = -cos(pi - x)
                    if 4 * jm == n {
                        return 0.0;
                    }
                    (n as isize - 2 * jm as isize, -1.0)
                } else {
                    (2 * jm as isize, 1.0)
                }
            };
            // angle = pi * jj / n (jj = 2 jm or n - 2 jm)
            sign * (std::f64::consts::PI * jj as f64 / n as f64).cos()
        })
        .collect()
}

/// `Q` quantities interpolated together on the same grid: per current cell and basis term,
/// the 16 bicubic coefficients of each quantity.
#[derive(Clone, Debug)]
struct Interp3<const Q: usize> {
    id: SplineAxis,
    iq: SplineAxis,
    theta: TrigAxis,
    /// `coef[cell * N + t][q][m * 4 + n]`, `cell = cell_d * cells_q + cell_q`: the
    /// coefficient of `u^m v^n` of basis term t of quantity q.
    coef: Vec<[[f64; 16]; Q]>,
}

/// Polynomial coefficients of the quantities at one theta: `g[q][m * 4 + n]`.
type Poly<const Q: usize> = [[f64; 16]; Q];

/// The theta-dependent coefficients of the last evaluation, keyed by cell and angle.
#[derive(Clone, Copy, Debug)]
struct Cache<const Q: usize> {
    key: Option<(usize, u64)>,
    g: Poly<Q>,
    gp: Poly<Q>,
}

/// Reuse between evaluations of one [`FluxInterp`] at the same angle (the RK4 stages of a
/// substep share angles: stages 2 and 3, and stage 4 with the next substep's stage 1).
/// Results are bit-identical to [`FluxInterp::eval`]. Use one cache per interpolant.
#[derive(Clone, Copy, Debug)]
pub struct EvalCache(Cache<2>);

impl Default for EvalCache {
    fn default() -> Self {
        EvalCache(Cache {
            key: None,
            g: [[0.0; 16]; 2],
            gp: [[0.0; 16]; 2],
        })
    }
}

impl<const Q: usize> Interp3<Q> {
    fn new(id: &SplineAxis, iq: &SplineAxis, theta: &TrigAxis, grids: [&Grid3; Q]) -> Self {
        let (n0, n1, nt) = (id.len, iq.len, theta.len);
        let (c0, c1) = (id.cells(), iq.cells());
        let table = cos_table(nt);
        // Fourier terms per node: f[((q * n0 + a) * n1 + b) * nt + t].
        let mut f = vec![0.0; Q * n0 * n1 * nt];
        let mut samples = vec![0.0; nt];
        for (q, g) in grids.iter().enumerate() {
            for a in 0..n0 {
                for b in 0..n1 {
                    for (c, s) in samples.iter_mut().enumerate() {
                        *s = g.at(a, b, c);
                    }
                    let co = theta.coefficients(&samples, &table);
                    let base = ((q * n0 + a) * n1 + b) * nt;
                    f[base..base + nt].copy_from_slice(&co);
                }
            }
        }
        // Along iq: s1[(((q * n0 + a) * c1 + j) * 4 + n) * nt + t].
        let mut s1 = vec![0.0; Q * n0 * c1 * 4 * nt];
        for q in 0..Q {
            for a in 0..n0 {
                for j in 0..c1 {
                    for n in 0..4 {
                        let out = (((q * n0 + a) * c1 + j) * 4 + n) * nt;
                        for b in 0..n1 {
                            let w = iq.basis[(j * n1 + b) * 4 + n];
                            if w == 0.0 {
                                continue;
                            }
                            let src = ((q * n0 + a) * n1 + b) * nt;
                            for t in 0..nt {
                                s1[out + t] += w * f[src + t];
                            }
                        }
                    }
                }
            }
        }
        // Along id.
        let mut coef = vec![[[0.0; 16]; Q]; c0 * c1 * nt];
        for i in 0..c0 {
            for j in 0..c1 {
                for q in 0..Q {
                    for m in 0..4 {
                        for n in 0..4 {
                            for a in 0..n0 {
                                let w = id.basis[(i * n0 + a) * 4 + m];
                                if w == 0.0 {
                                    continue;
                                }
                                let src = (((q * n0 + a) * c1 + j) * 4 + n) * nt;
                                for t in 0..nt {
                                    coef[(i * c1 + j) * nt + t][q][m * 4 + n] += w * s1[src + t];
                                }
                            }
                        }
                    }
                }
            }
        }
        Interp3 {
            id: id.clone(),
            iq: iq.clone(),
            theta: theta.clone(),
            coef,
        }
    }

    /// The cell's polynomial coefficients at theta, and (if `DT`) their theta derivatives:
    /// the trig series summed with the rotation recurrence for cos/sin(h phi).
    #[inline]
    fn poly<const DT: bool>(&self, cell: usize, theta: f64) -> (Poly<Q>, Poly<Q>) {
        let nt = self.theta.len;
        let c = &self.coef[cell * nt..(cell + 1) * nt];
        let mut g = c[0];
        let mut gp = [[0.0; 16]; Q];
        if nt == 1 {
            return (g, gp);
        }
        let (s1, c1) = self.theta.phase(theta).sin_cos();
        let (mut ch, mut sh) = (c1, s1);
        let k = (nt - 1) / 2;
        for h in 1..=k {
            let (bc, bs) = (&c[2 * h - 1], &c[2 * h]);
            for q in 0..Q {
                axpy2(&mut g[q], &bc[q], ch, &bs[q], sh);
            }
            if DT {
                let hf = h as f64;
                for q in 0..Q {
                    axpy2(&mut gp[q], &bc[q], -hf * sh, &bs[q], hf * ch);
                }
            }
            let next_c = ch * c1 - sh * s1;
            sh = sh * c1 + ch * s1;
            ch = next_c;
        }
        if nt.is_multiple_of(2) {
            // Here (ch, sh) = (cos, sin)(N/2 phi).
            let blk = &c[nt - 1];
            for q in 0..Q {
                for e in 0..16 {
                    g[q][e] += blk[q][e] * ch;
                }
            }
            if DT {
                let dc = -((nt / 2) as f64) * sh;
                for q in 0..Q {
                    for e in 0..16 {
                        gp[q][e] += blk[q][e] * dc;
                    }
                }
            }
        }
        (g, gp)
    }

    fn cell(&self, lu: &Loc, lv: &Loc) -> usize {
        lu.cell * self.iq.cells() + lv.cell
    }

    /// Values only.
    #[inline]
    fn value(&self, x: f64, y: f64, theta: f64) -> [f64; Q] {
        let (lu, lv) = (self.id.locate(x), self.iq.locate(y));
        let (g, _) = self.poly::<false>(self.cell(&lu, &lv), theta);
        let mut out = [0.0; Q];
        for q in 0..Q {
            out[q] = combine(&g[q], &lu.p, &lv.p);
        }
        out
    }

    /// Values, d/dx, d/dy, d/dtheta.
    #[inline]
    fn full(&self, x: f64, y: f64, theta: f64) -> [[f64; Q]; 4] {
        let (lu, lv) = (self.id.locate(x), self.iq.locate(y));
        let (g, gp) = self.poly::<true>(self.cell(&lu, &lv), theta);
        Self::combine_full(&lu, &lv, &g, &gp)
    }

    /// [`Interp3::full`] reusing the theta-dependent coefficients of the last call when it
    /// was at the same cell and the same angle (bit for bit).
    #[inline]
    fn full_cached(&self, x: f64, y: f64, theta: f64, cache: &mut Cache<Q>) -> [[f64; Q]; 4] {
        let (lu, lv) = (self.id.locate(x), self.iq.locate(y));
        let key = (self.cell(&lu, &lv), theta.to_bits());
        if cache.key != Some(key) {
            let (g, gp) = self.poly::<true>(key.0, theta);
            *cache = Cache {
                key: Some(key),
                g,
                gp,
            };
        }
        Self::combine_full(&lu, &lv, &cache.g, &cache.gp)
    }

    #[inline]
    fn combine_full(lu: &Loc, lv: &Loc, g: &Poly<Q>, gp: &Poly<Q>) -> [[f64; Q]; 4] {
        let mut out = [[0.0; Q]; 4];
        for q in 0..Q {
            out[0][q] = combine(&g[q], &lu.p, &lv.p);
            out[1][q] = combine(&g[q], &lu.dp, &lv.p);
            out[2][q] = combine(&g[q], &lu.p, &lv.dp);
            out[3][q] = combine(&gp[q], &lu.p, &lv.p);
        }
        out
    }

    /// Per basis term, the coefficient of the value, d/dx and d/dy at the current (x, y):
    /// `out[t] = [value, d/dx, d/dy]` (each `[f64; Q]`).
    fn term_values(&self, x: f64, y: f64) -> Vec<[[f64; Q]; 3]> {
        let (lu, lv) = (self.id.locate(x), self.iq.locate(y));
        let nt = self.theta.len;
        let cell = self.cell(&lu, &lv);
        self.coef[cell * nt..(cell + 1) * nt]
            .iter()
            .map(|blk| {
                let mut v = [[0.0; Q]; 3];
                for q in 0..Q {
                    v[0][q] = combine(&blk[q], &lu.p, &lv.p);
                    v[1][q] = combine(&blk[q], &lu.dp, &lv.p);
                    v[2][q] = combine(&blk[q], &lu.p, &lv.dp);
                }
                v
            })
            .collect()
    }

    /// `scale * f + offset_t`, where `offset[t][q]` is added to the constant coefficient of
    /// every cell (a function of theta only: the constant monomial multiplies 1 everywhere,
    /// continuation included).
    fn affine(&self, scale: f64, offset: &[[f64; Q]]) -> Self {
        let nt = self.theta.len;
        let mut out = self.clone();
        for (k, blk) in out.coef.iter_mut().enumerate() {
            let t = k % nt;
            for q in 0..Q {
                for v in blk[q].iter_mut() {
                    *v *= scale;
                }
                blk[q][0] += offset[t][q];
            }
        }
        out
    }
}

/// `g += a x + b y`, elementwise.
#[inline(always)]
fn axpy2(g: &mut [f64; 16], x: &[f64; 16], a: f64, y: &[f64; 16], b: f64) {
    for ((g, x), y) in g.iter_mut().zip(x.iter()).zip(y.iter()) {
        *g += x * a + y * b;
    }
}

#[inline]
fn combine(g: &[f64; 16], pu: &[f64; 4], pv: &[f64; 4]) -> f64 {
    let mut s = 0.0;
    for m in 0..4 {
        let row =
            g[m * 4] * pv[0] + g[m * 4 + 1] * pv[1] + g[m * 4 + 2] * pv[2] + g[m * 4 + 3] * pv[3];
        s += pu[m] * row;
    }
    s
}

/// The basis functions (order of [`TrigAxis::coefficients`]) at theta.
fn trig_basis(axis: &TrigAxis, theta: f64) -> Vec<f64> {
    let n = axis.len;
    let mut b = vec![0.0; n];
    b[0] = 1.0;
    if n == 1 {
        return b;
    }
    let (s1, c1) = axis.phase(theta).sin_cos();
    let (mut ch, mut sh) = (c1, s1);
    for h in 1..=(n - 1) / 2 {
        b[2 * h - 1] = ch;
        b[2 * h] = sh;
        let next = ch * c1 - sh * s1;
        sh = sh * c1 + ch * s1;
        ch = next;
    }
    if n.is_multiple_of(2) {
        b[n - 1] = ch;
    }
    b
}

/// The trig series with coefficients `c` at theta, and its theta derivative.
fn trig_series(axis: &TrigAxis, c: &[f64], theta: f64) -> (f64, f64) {
    let n = axis.len;
    let mut v = c[0];
    let mut d = 0.0;
    if n == 1 {
        return (v, d);
    }
    let (s1, c1) = axis.phase(theta).sin_cos();
    let (mut ch, mut sh) = (c1, s1);
    for h in 1..=(n - 1) / 2 {
        let hf = h as f64;
        v += c[2 * h - 1] * ch + c[2 * h] * sh;
        d += hf * (-c[2 * h - 1] * sh + c[2 * h] * ch);
        let next = ch * c1 - sh * s1;
        sh = sh * c1 + ch * s1;
        ch = next;
    }
    if n.is_multiple_of(2) {
        v += c[n - 1] * ch;
        d -= (n / 2) as f64 * c[n - 1] * sh;
    }
    (v, d)
}

/// The plant's flux (and torque) interpolant; see the module documentation.
#[derive(Clone, Debug)]
pub struct FluxInterp {
    pole_pairs: u32,
    /// The data's spline x trig interpolant (psi_d, psi_q).
    nominal: Interp3<2>,
    /// With the [`FluxScale`] applied; `None` when nominal.
    scaled: Option<Interp3<2>>,
    /// The FEA torque column, when the map has one.
    torque: Option<Interp3<1>>,
    /// The far-field inductances `[K_d, K_q]`, H (nominal).
    far: [f64; 2],
    /// Fourier coefficients of the nominal no-load flux `psi(0, 0, theta)`, d and q.
    no_load: [Vec<f64>; 2],
    scale: FluxScale,
}

/// Checks of the map's shape that the plant relies on.
fn check_map(map: &FluxMap) -> Result<()> {
    let dims = [map.id.len, map.iq.len, map.theta.len];
    let file = &map.source.file;
    if map.theta.len == 0 || !map.theta.offset.is_finite() {
        return Err(Diagnostic::input("the flux map has no rotor positions").file(file));
    }
    let mut grids = vec![&map.psi_d, &map.psi_q];
    if let Some(t) = &map.torque {
        grids.push(t);
    }
    for g in grids {
        if g.dims != dims || g.data.len() != dims[0] * dims[1] * dims[2] {
            return Err(Diagnostic::internal(format!(
                "the {} table has dimensions {:?}, the axes say {:?}",
                g.name, g.dims, dims
            ))
            .file(file));
        }
        if let Some(k) = g.data.iter().position(|v| !v.is_finite()) {
            let c = k % dims[2];
            let b = (k / dims[2]) % dims[1];
            let a = k / (dims[2] * dims[1]);
            return Err(Diagnostic::input(format!(
                "the {} table is not finite at id = {} A, iq = {} A, theta = {:.2} deg",
                g.name,
                map.id.node(a),
                map.iq.node(b),
                map.theta.node(c).to_degrees()
            ))
            .file(file));
        }
    }
    Ok(())
}

/// Sample points along a spline axis for the construction check: the band edges, half-way
/// into the band, every node and every midpoint.
fn check_points(a: &SplineAxis) -> Vec<f64> {
    let mut v = vec![a.start - a.step, a.start - 0.5 * a.step];
    for k in 0..a.len {
        v.push(a.node(k));
        if k + 1 < a.len {
            v.push(a.node(k) + 0.5 * a.step);
        }
    }
    v.push(a.end() + 0.5 * a.step);
    v.push(a.end() + a.step);
    v
}

impl FluxInterp {
    /// Build the interpolant from the raw flux map (about a millisecond for 6 x 6 x 36) and
    /// check it: the spline's incremental inductance must be regular (positive diagonal and
    /// determinant) at every node, every midpoint, half-way into and at the edge of the
    /// continuation band, at every position and every midpoint between positions. That makes
    /// the continued Linc regular for every current (see the module documentation).
    pub fn new(map: &FluxMap, pole_pairs: u32) -> Result<FluxInterp> {
        check_map(map)?;
        let file = &map.source.file;
        let id = SplineAxis::new(&map.id).map_err(|e| e.file(file))?;
        let iq = SplineAxis::new(&map.iq).map_err(|e| e.file(file))?;
        let theta = TrigAxis {
            offset: map.theta.offset,
            len: map.theta.len,
        };
        let nominal = Interp3::new(&id, &iq, &theta, [&map.psi_d, &map.psi_q]);
        let torque = map
            .torque
            .as_ref()
            .map(|t| Interp3::new(&id, &iq, &theta, [t]));

        // The check, and the far-field inductances (the smallest L_dd and L_qq at the nodes).
        let nth = 2 * theta.len;
        let bases: Vec<Vec<f64>> = (0..nth)
            .map(|k| trig_basis(&theta, theta.offset + TAU * k as f64 / nth as f64))
            .collect();
        let mut far = [f64::MAX; 2];
        let (px, py) = (check_points(&id), check_points(&iq));
        for (ix, &x) in px.iter().enumerate() {
            for (iy, &y) in py.iter().enumerate() {
                let terms = nominal.term_values(x, y);
                let at_node = ix >= 2
                    && iy >= 2
                    && (ix - 2) % 2 == 0
                    && (iy - 2) % 2 == 0
                    && ix < px.len() - 2
                    && iy < py.len() - 2;
                for (k, b) in bases.iter().enumerate() {
                    let mut l = [[0.0; 2]; 2];
                    for (t, tv) in terms.iter().enumerate() {
                        for r in 0..2 {
                            l[r][0] += tv[1][r] * b[t];
                            l[r][1] += tv[2][r] * b[t];
                        }
                    }
                    let p = FluxPoint {
                        linc: l,
                        ..FluxPoint::default()
                    };
                    if !p.linc_is_regular() {
                        let th = theta.offset + TAU * k as f64 / nth as f64;
                        return Err(Diagnostic::input(format!(
                            "the flux map's interpolant is not physically consistent at \
                             id = {x:.2} A, iq = {y:.2} A, theta = {:.2} deg: the incremental \
                             inductance [[{:.3e}, {:.3e}], [{:.3e}, {:.3e}]] H has a \
                             non-positive diagonal or determinant (psi_d must rise with id and \
                             psi_q with iq, on the grid and one grid step beyond it)",
                            th.to_degrees(),
                            l[0][0],
                            l[0][1],
                            l[1][0],
                            l[1][1]
                        ))
                        .file(file));
                    }
                    if at_node && k % 2 == 0 {
                        far[0] = far[0].min(l[0][0]);
                        far[1] = far[1].min(l[1][1]);
                    }
                }
            }
        }
        let mut out = FluxInterp {
            pole_pairs,
            nominal,
            scaled: None,
            torque,
            far,
            no_load: [Vec::new(), Vec::new()],
            scale: FluxScale::default(),
        };
        // The no-load flux: the continued interpolant at zero current.
        let (sx, _) = out.nominal.id.soft(0.0);
        let (sy, _) = out.nominal.iq.soft(0.0);
        let terms = out.nominal.term_values(sx, sy);
        let mut d: Vec<f64> = terms.iter().map(|v| v[0][0]).collect();
        let mut q: Vec<f64> = terms.iter().map(|v| v[0][1]).collect();
        d[0] += far[0] * (0.0 - sx);
        q[0] += far[1] * (0.0 - sy);
        out.no_load = [d, q];
        Ok(out)
    }

    /// The same interpolant with the mismatch knobs applied (replacing any earlier scale).
    /// Refuses non-finite knobs and an inductance scale that is not positive.
    pub fn with_scale(&self, scale: FluxScale) -> Result<FluxInterp> {
        if !(scale.magnet.is_finite() && scale.inductance.is_finite() && scale.inductance > 0.0) {
            return Err(Diagnostic::input(format!(
                "the flux scale needs finite knobs and a positive inductance scale, got magnet {}, inductance {}",
                scale.magnet, scale.inductance
            )));
        }
        let mut out = self.clone();
        out.scale = scale;
        out.scaled = if scale.is_nominal() {
            None
        } else {
            let k = scale.magnet - scale.inductance;
            let offset: Vec<[f64; 2]> = (0..self.no_load[0].len())
                .map(|t| [k * self.no_load[0][t], k * self.no_load[1][t]])
                .collect();
            Some(self.nominal.affine(scale.inductance, &offset))
        };
        Ok(out)
    }

    fn active(&self) -> (&Interp3<2>, [f64; 2]) {
        let k = self.scale.inductance;
        match &self.scaled {
            Some(s) => (s, [k * self.far[0], k * self.far[1]]),
            None => (&self.nominal, self.far),
        }
    }

    /// Flux linkage, incremental inductance and dpsi/dtheta at (id, iq, theta), with the
    /// scale applied. Currents in A (any value), theta electrical rad (any real value).
    #[inline]
    pub fn eval(&self, id: f64, iq: f64, theta: f64) -> FluxPoint {
        let (a, k) = self.active();
        let (sx, dsx) = a.id.soft(id);
        let (sy, dsy) = a.iq.soft(iq);
        let [v, dx, dy, dt] = a.full(sx, sy, theta);
        Self::assemble(k, [id, iq], [sx, sy], [dsx, dsy], v, dx, dy, dt)
    }

    /// [`FluxInterp::eval`] with a cache of the theta-dependent part (bit-identical).
    #[inline]
    pub fn eval_cached(&self, id: f64, iq: f64, theta: f64, cache: &mut EvalCache) -> FluxPoint {
        let (a, k) = self.active();
        let (sx, dsx) = a.id.soft(id);
        let (sy, dsy) = a.iq.soft(iq);
        let [v, dx, dy, dt] = a.full_cached(sx, sy, theta, &mut cache.0);
        Self::assemble(k, [id, iq], [sx, sy], [dsx, dsy], v, dx, dy, dt)
    }

    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn assemble(
        k: [f64; 2],
        i: [f64; 2],
        s: [f64; 2],
        ds: [f64; 2],
        v: [f64; 2],
        dx: [f64; 2],
        dy: [f64; 2],
        dt: [f64; 2],
    ) -> FluxPoint {
        FluxPoint {
            psi: [v[0] + k[0] * (i[0] - s[0]), v[1] + k[1] * (i[1] - s[1])],
            linc: [
                [ds[0] * dx[0] + k[0] * (1.0 - ds[0]), ds[1] * dy[0]],
                [ds[0] * dx[1], ds[1] * dy[1] + k[1] * (1.0 - ds[1])],
            ],
            dpsi_dtheta: dt,
        }
    }

    /// `[psi_d, psi_q]` only (cheaper than [`FluxInterp::eval`]), with the scale applied.
    #[inline]
    pub fn psi(&self, id: f64, iq: f64, theta: f64) -> [f64; 2] {
        let (a, k) = self.active();
        let (sx, _) = a.id.soft(id);
        let (sy, _) = a.iq.soft(iq);
        let v = a.value(sx, sy, theta);
        [v[0] + k[0] * (id - sx), v[1] + k[1] * (iq - sy)]
    }

    /// The data's own flux (scale ignored), continued the same way.
    pub fn psi_nominal(&self, id: f64, iq: f64, theta: f64) -> [f64; 2] {
        let a = &self.nominal;
        let (sx, _) = a.id.soft(id);
        let (sy, _) = a.iq.soft(iq);
        let v = a.value(sx, sy, theta);
        [
            v[0] + self.far[0] * (id - sx),
            v[1] + self.far[1] * (iq - sy),
        ]
    }

    /// Air-gap torque, Nm. Without a torque column: `1.5 p (psi_d iq - psi_q id)` of the
    /// (scaled, continued) flux. With one: the FEA torque interpolated like the flux (its
    /// ripple and cogging included) at the soft-clamped current `s`, plus the change of
    /// `1.5 p (psi_d iq - psi_q id)` from the data's flux at `s` to the plant's flux at `i`.
    /// On the grid without a scale that change is zero; with a scale it is the scale's change
    /// of the dq torque; beyond the grid it continues the torque with the dq expression.
    pub fn torque(&self, id: f64, iq: f64, theta: f64) -> f64 {
        let k = 1.5 * self.pole_pairs as f64;
        let psi = self.psi(id, iq, theta);
        match &self.torque {
            None => k * (psi[0] * iq - psi[1] * id),
            Some(t) => {
                let (sx, _) = t.id.soft(id);
                let (sy, _) = t.iq.soft(iq);
                let base = t.value(sx, sy, theta)[0];
                if self.scaled.is_none() && sx == id && sy == iq {
                    return base;
                }
                let at_s = self.nominal.value(sx, sy, theta);
                base + k * ((psi[0] * iq - psi[1] * id) - (at_s[0] * sy - at_s[1] * sx))
            }
        }
    }

    /// Whether the map had a torque column (else the torque is the dq expression).
    pub fn has_fea_torque(&self) -> bool {
        self.torque.is_some()
    }

    /// The nominal no-load flux `psi(0, 0, theta)` and its theta derivative:
    /// `([psi_d, psi_q], [dpsi_d/dtheta, dpsi_q/dtheta])`.
    pub fn no_load_flux(&self, theta: f64) -> ([f64; 2], [f64; 2]) {
        let (d, dd) = trig_series(&self.nominal.theta, &self.no_load[0], theta);
        let (q, dq) = trig_series(&self.nominal.theta, &self.no_load[1], theta);
        ([d, q], [dd, dq])
    }

    pub fn scale(&self) -> FluxScale {
        self.scale
    }
    pub fn pole_pairs(&self) -> u32 {
        self.pole_pairs
    }
    /// The far-field inductances `[K_d, K_q]`, H (with the scale applied).
    pub fn far_inductance(&self) -> [f64; 2] {
        self.active().1
    }
    /// `(first, last)` id node of the data grid, A.
    pub fn id_range(&self) -> (f64, f64) {
        (self.nominal.id.start, self.nominal.id.end())
    }
    /// `(first, last)` iq node of the data grid, A.
    pub fn iq_range(&self) -> (f64, f64) {
        (self.nominal.iq.start, self.nominal.iq.end())
    }
    /// Number of rotor positions of the data (1: no position dependence).
    pub fn positions(&self) -> usize {
        self.nominal.theta.len
    }
    /// Electrical angle of the data's first position, rad.
    pub fn theta_offset(&self) -> f64 {
        self.nominal.theta.offset
    }
    /// The data node `(id, iq)` of index `(a, b)`, A.
    pub fn node(&self, a: usize, b: usize) -> (f64, f64) {
        (self.nominal.id.node(a), self.nominal.iq.node(b))
    }
}

#[cfg(test)]
pub(crate) mod internal {
    //! Test access to the 1-D spline.
    use super::*;

    /// The not-a-knot spline through `values` on nodes 0, 1, .., n-1 (unit step), at x:
    /// (value, derivative), continued linearly outside (the raw spline, before the soft
    /// clamp).
    pub fn spline_1d(values: &[f64], x: f64) -> (f64, f64) {
        let axis = Axis {
            name: "x".into(),
            unit: "",
            start: 0.0,
            step: 1.0,
            len: values.len(),
        };
        let s = SplineAxis::new(&axis).expect("axis");
        let l = s.locate(x);
        let n = s.len;
        let (mut v, mut d) = (0.0, 0.0);
        for (a, &f) in values.iter().enumerate() {
            for m in 0..4 {
                let w = s.basis[(l.cell * n + a) * 4 + m];
                v += f * w * l.p[m];
                d += f * w * l.dp[m];
            }
        }
        (v, d)
    }
}
