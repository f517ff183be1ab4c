//! The behavior motor model in engineering units (f64), as the front ends deliver it, and the
//! tables derived from it at compile time.
//!
//! Owns: the grid types; the model's mathematical definition (a trigonometric series in the
//! rotor angle at every current node, interpolated bilinearly in current) and its f64
//! evaluation; the fit of the series to the FEA samples (`spectral`); the derivation of the
//! incremental inductances (cubic-spline derivatives in current, `spline`), their inverse,
//! the back-EMF (the spectral derivative of the flux series) and the apparent-inductance
//! form. Must not: know about fixed point, the IR, or any file format. Front ends build a
//! [`FluxMap`]; [`BehaviorModel::derive`] does the rest. docs/controllers.md says how each
//! table is derived.
//!
//! Conventions: currents are peak values in A (amplitude-invariant dq), flux linkages in Vs,
//! torque in Nm, the rotor angle is electrical, in rad, in the frame of the tables.

pub mod operating;
pub mod spectral;
pub mod spline;

use crate::error::{Diagnostic, Result};
use std::f64::consts::TAU;
use std::path::PathBuf;

/// A uniform, non-periodic axis: `start + k * step` for `k in 0..len`, `step > 0`.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub name: String,
    pub unit: &'static str,
    pub start: f64,
    pub step: f64,
    pub len: usize,
}

impl Axis {
    pub fn end(&self) -> f64 {
        self.start + self.step * (self.len - 1) as f64
    }
    pub fn node(&self, k: usize) -> f64 {
        self.start + self.step * k as f64
    }
    /// The index of the node nearest to zero (the lower index on a tie): where the behavior
    /// model's current starts after a reset.
    pub fn nearest_to_zero(&self) -> usize {
        let mut best = 0;
        for k in 1..self.len {
            if self.node(k).abs() < self.node(best).abs() {
                best = k;
            }
        }
        best
    }

    /// Fractional index of `x`, clamped to `[0, len-1]`.
    pub fn position(&self, x: f64) -> f64 {
        ((x - self.start) / self.step).clamp(0.0, (self.len - 1) as f64)
    }
}

/// A uniform periodic axis over one electrical revolution: nodes at `offset + k * 2pi/len`.
#[derive(Clone, Debug, PartialEq)]
pub struct AngleAxis {
    /// Electrical angle of node 0, rad, in `[0, 2pi)`.
    pub offset: f64,
    /// Number of distinct positions; 1 means the map has no position dependence.
    pub len: usize,
}

impl AngleAxis {
    pub fn step(&self) -> f64 {
        TAU / self.len as f64
    }
    pub fn node(&self, k: usize) -> f64 {
        (self.offset + self.step() * k as f64).rem_euclid(TAU)
    }
    /// Fractional index in `[0, len)` of the electrical angle `theta` (any real value).
    pub fn position(&self, theta: f64) -> f64 {
        let p = ((theta - self.offset).rem_euclid(TAU)) / self.step();
        if p >= self.len as f64 {
            0.0
        } else {
            p
        }
    }
}

/// Values over (id, iq, theta), row-major: `data[(i_id * n_iq + i_iq) * n_theta + i_theta]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid3 {
    pub name: String,
    pub unit: &'static str,
    pub dims: [usize; 3],
    pub data: Vec<f64>,
}

impl Grid3 {
    pub fn zeros(name: &str, unit: &'static str, dims: [usize; 3]) -> Self {
        Grid3 {
            name: name.to_string(),
            unit,
            dims,
            data: vec![0.0; dims[0] * dims[1] * dims[2]],
        }
    }
    pub fn idx(&self, a: usize, b: usize, c: usize) -> usize {
        (a * self.dims[1] + b) * self.dims[2] + c
    }
    pub fn at(&self, a: usize, b: usize, c: usize) -> f64 {
        self.data[self.idx(a, b, c)]
    }
    pub fn set(&mut self, a: usize, b: usize, c: usize, v: f64) {
        let i = self.idx(a, b, c);
        self.data[i] = v;
    }
    pub fn max_abs(&self) -> f64 {
        self.data.iter().fold(0.0, |m, v| m.max(v.abs()))
    }
    pub fn map(&self, name: &str, unit: &'static str, f: impl Fn(f64) -> f64) -> Grid3 {
        Grid3 {
            name: name.to_string(),
            unit,
            dims: self.dims,
            data: self.data.iter().map(|&v| f(v)).collect(),
        }
    }
    /// Multilinear interpolation at fractional indices (p0, p1 clamped to the grid, p2
    /// periodic). The interpolation order is axis 0, then 1, then 2 (it does not matter in
    /// exact arithmetic).
    pub fn interp_pos(&self, p: [f64; 3]) -> f64 {
        let [n0, n1, n2] = self.dims;
        let split = |x: f64, n: usize| -> (usize, f64) {
            if n == 1 {
                return (0, 0.0);
            }
            let i = (x.floor() as usize).min(n - 2);
            (i, x - i as f64)
        };
        let (i0, w0) = split(p[0].clamp(0.0, (n0 - 1) as f64), n0);
        let (i1, w1) = split(p[1].clamp(0.0, (n1 - 1) as f64), n1);
        let (i2, w2) = if n2 == 1 {
            (0, 0.0)
        } else {
            let i = (p[2].floor() as usize).min(n2 - 1);
            (i, p[2] - i as f64)
        };
        let j0 = (i0 + 1).min(n0 - 1);
        let j1 = (i1 + 1).min(n1 - 1);
        let j2 = (i2 + 1) % n2;
        let l = |a: f64, b: f64, w: f64| a + (b - a) * w;
        let c = |b: usize, c: usize| l(self.at(i0, b, c), self.at(j0, b, c), w0);
        let c00 = c(i1, i2);
        let c10 = c(j1, i2);
        let c01 = c(i1, j2);
        let c11 = c(j1, j2);
        l(l(c00, c10, w1), l(c01, c11, w1), w2)
    }
}

/// Where the tables came from, for the comments in emitted code.
#[derive(Clone, Debug, PartialEq)]
pub struct Source {
    pub file: PathBuf,
    /// Data rows read (header excluded).
    pub rows: usize,
    /// FNV-1a 64 of the file's bytes, so emitted code names the exact input.
    pub fnv64: u64,
}

/// The flux-map form as a front end delivers it: psi_d, psi_q and T over (id, iq, theta).
#[derive(Clone, Debug, PartialEq)]
pub struct FluxMap {
    pub source: Source,
    pub id: Axis,
    pub iq: Axis,
    pub theta: AngleAxis,
    pub psi_d: Grid3,
    pub psi_q: Grid3,
    /// FEA torque; `None` when the file has no torque column (then derived from the fluxes).
    pub torque: Option<Grid3>,
}

/// One model quantity over (id, iq, theta): its values at the FEA sample positions and, per
/// current node, the coefficients of its series in theta (layout in [`spectral`]). The
/// model's value between nodes is the bilinear interpolation in current of the series
/// evaluated at the angle; at the samples it is `samples`.
#[derive(Clone, Debug, PartialEq)]
pub struct Quantity {
    pub name: String,
    pub unit: &'static str,
    pub samples: Grid3,
    /// `coef[a * n_iq + b]`: the series at current node (a, b), `n_theta` coefficients.
    pub coef: Vec<Vec<f64>>,
}

impl Quantity {
    /// The quantity whose series passes through `samples` at every node.
    pub fn from_samples(name: &str, unit: &'static str, samples: Grid3) -> Quantity {
        let [n0, n1, n2] = samples.dims;
        let mut coef = Vec::with_capacity(n0 * n1);
        for a in 0..n0 {
            for b in 0..n1 {
                let x: Vec<f64> = (0..n2).map(|c| samples.at(a, b, c)).collect();
                coef.push(spectral::dft(&x));
            }
        }
        Quantity {
            name: name.to_string(),
            unit,
            samples: Grid3 {
                name: name.to_string(),
                unit,
                ..samples
            },
            coef,
        }
    }

    /// The quantity with the given series per node (its samples are the series' values).
    pub fn from_coef(
        name: &str,
        unit: &'static str,
        dims: [usize; 3],
        coef: Vec<Vec<f64>>,
    ) -> Quantity {
        let mut samples = Grid3::zeros(name, unit, dims);
        let bases = spectral::sample_bases(dims[2]);
        for a in 0..dims[0] {
            for b in 0..dims[1] {
                for (c, v) in spectral::samples_at(&coef[a * dims[1] + b], &bases)
                    .into_iter()
                    .enumerate()
                {
                    samples.set(a, b, c, v);
                }
            }
        }
        Quantity {
            name: name.to_string(),
            unit,
            samples,
            coef,
        }
    }

    pub fn dims(&self) -> [usize; 3] {
        self.samples.dims
    }
    /// The series of current node (a, b).
    pub fn node(&self, a: usize, b: usize) -> &[f64] {
        &self.coef[a * self.samples.dims[1] + b]
    }
    /// Largest |value| at the samples.
    pub fn max_abs(&self) -> f64 {
        self.samples.max_abs()
    }
    /// The same quantity scaled by `k` (samples and series).
    pub fn scaled(&self, name: &str, unit: &'static str, k: f64) -> Quantity {
        Quantity {
            name: name.to_string(),
            unit,
            samples: self.samples.map(name, unit, |v| v * k),
            coef: self
                .coef
                .iter()
                .map(|c| c.iter().map(|v| v * k).collect())
                .collect(),
        }
    }
}

/// How the series in theta was fitted to the FEA samples.
#[derive(Clone, Debug, PartialEq)]
pub struct Fit {
    /// The harmonic orders kept for the flux linkages (both axes) and for the torque,
    /// ascending, 0 (the mean) included.
    pub psi_harmonics: Vec<usize>,
    pub torque_harmonics: Vec<usize>,
    /// The largest difference between the fitted series and the FEA samples, as a fraction
    /// of each quantity's max |value|, and where (current node a, b and sample c).
    pub residual: Vec<(String, f64, [usize; 3])>,
    /// The fit tolerance it was asked for, % (`model.fit_tolerance_percent`).
    pub fit_tolerance_percent: f64,
    /// How the incremental inductances were derived in current.
    pub linc: LincMethod,
}

/// The derivative in current behind the incremental inductances.
#[derive(Clone, Debug, PartialEq)]
pub enum LincMethod {
    /// The not-a-knot cubic spline's (third order, exact on cubics).
    Spline,
    /// Local differences, because the spline's derivatives made the inductance matrix
    /// indefinite at the node named (a map with flat or noisy stretches).
    Local { spline_failed_at: String },
}

/// Options of the model derivation (`[model]` in the spec).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelOptions {
    /// Harmonics of the flux linkages and of the torque are kept, in order of their largest
    /// amplitude over the nodes, until the series reproduces every FEA sample within this
    /// percentage of the quantity's max |value| (`model.fit_tolerance_percent`). 0 keeps every
    /// harmonic the samples resolve.
    pub fit_tolerance_percent: f64,
}

/// `model.fit_tolerance_percent` when not given, %.
pub const DEFAULT_FIT_TOLERANCE_PERCENT: f64 = 0.2;

impl Default for ModelOptions {
    fn default() -> Self {
        ModelOptions {
            fit_tolerance_percent: DEFAULT_FIT_TOLERANCE_PERCENT,
        }
    }
}

/// The behavior model with every table the controllers use, all on the flux map's grid.
#[derive(Clone, Debug, PartialEq)]
pub struct BehaviorModel {
    pub source: Source,
    pub pole_pairs: u32,
    pub id: Axis,
    pub iq: Axis,
    pub theta: AngleAxis,
    pub fit: Fit,
    /// The fitted flux linkages, Vs.
    pub psi_d: Quantity,
    pub psi_q: Quantity,
    /// Torque, Nm (the fitted FEA torque, or 1.5 p (psi_d iq - psi_q id) when the file has
    /// none).
    pub torque: Quantity,
    /// Incremental inductances d psi_x / d i_y, H: cubic-spline derivatives in current of
    /// the fitted flux series (the same harmonics).
    pub l_dd: Quantity,
    pub l_dq: Quantity,
    pub l_qd: Quantity,
    pub l_qq: Quantity,
    /// Inverse of the incremental inductance matrix, 1/H, inverted at every sample; its
    /// series is the one through those samples.
    pub g_dd: Quantity,
    pub g_dq: Quantity,
    pub g_qd: Quantity,
    pub g_qq: Quantity,
    /// Back-EMF per electrical rad/s, Vs: ke = d psi/d theta + J psi, the spectral
    /// derivative of the flux series.
    pub ke_d: Quantity,
    pub ke_q: Quantity,
    /// Apparent-inductance form: psi_d = Ld id + Psi, psi_q = Lq iq.
    pub ld_app: Quantity,
    pub lq_app: Quantity,
    pub psi_m: Quantity,
    /// Largest |L_dq - L_qd| and |Gamma_dq - Gamma_qd| at the samples, H and 1/H, with the
    /// current node and sample: a lossless magnetic field has L_dq = L_qd.
    pub asymmetry_l: (f64, [usize; 3]),
    pub asymmetry_g: (f64, [usize; 3]),
}

/// Keep harmonics of `qs` (by descending largest normalized amplitude over the nodes) until
/// every quantity's series reproduces its samples within `tol` of its max |value|.
fn choose_harmonics(qs: &[&Quantity], tol: f64) -> Vec<usize> {
    let n = qs[0].dims()[2];
    let mut order: Vec<(usize, f64)> = spectral::orders(n)
        .map(|k| {
            let m = qs
                .iter()
                .map(|q| {
                    let mx = q.max_abs().max(f64::MIN_POSITIVE);
                    q.coef
                        .iter()
                        .map(|c| spectral::amplitude(c, k))
                        .fold(0.0, f64::max)
                        / mx
                })
                .fold(0.0, f64::max);
            (k, m)
        })
        .collect();
    // The mean first, then by amplitude (ties by order).
    order.sort_by(|x, y| {
        (x.0 != 0)
            .cmp(&(y.0 != 0))
            .then(y.1.total_cmp(&x.1))
            .then(x.0.cmp(&y.0))
    });
    let mut keep: Vec<usize> = vec![];
    for (k, _) in order {
        keep.push(k);
        if tol > 0.0 && qs.iter().all(|q| residual(q, &keep).0 <= tol) {
            break;
        }
    }
    keep.sort_unstable();
    keep
}

/// Largest |sample - truncated series| over all samples, as a fraction of max |value|, and
/// where.
fn residual(q: &Quantity, keep: &[usize]) -> (f64, [usize; 3]) {
    let [n0, n1, _] = q.dims();
    let mx = q.max_abs().max(f64::MIN_POSITIVE);
    let mut worst = (0.0, [0, 0, 0]);
    let bases = spectral::sample_bases(q.dims()[2]);
    for a in 0..n0 {
        for b in 0..n1 {
            let t = spectral::samples_at(&spectral::truncate(q.node(a, b), keep), &bases);
            for (c, v) in t.iter().enumerate() {
                let e = (v - q.samples.at(a, b, c)).abs() / mx;
                if e > worst.0 {
                    worst = (e, [a, b, c]);
                }
            }
        }
    }
    worst
}

/// The first sample where the incremental inductance matrix `[l_dd, l_dq, l_qd, l_qq]` is
/// not positive definite (diagonal > 0 and determinant > 0).
fn indefinite(ls: &[Quantity; 4]) -> Option<[usize; 3]> {
    let [n0, n1, n2] = ls[0].dims();
    for a in 0..n0 {
        for b in 0..n1 {
            for c in 0..n2 {
                let v = |k: usize| ls[k].samples.at(a, b, c);
                let det = v(0) * v(3) - v(1) * v(2);
                if !(v(0) > 0.0 && v(3) > 0.0 && det > 0.0) {
                    return Some([a, b, c]);
                }
            }
        }
    }
    None
}

fn truncated(q: &Quantity, keep: &[usize]) -> Quantity {
    let coef = q.coef.iter().map(|c| spectral::truncate(c, keep)).collect();
    Quantity::from_coef(&q.name, q.unit, q.dims(), coef)
}

/// Apply a per-node linear map to the series of `q` (coefficient-wise), e.g. a spline
/// derivative along a current axis.
fn along(
    q: &Quantity,
    name: &str,
    unit: &'static str,
    axis: usize,
    d: &spline::Derivative,
) -> Quantity {
    let [n0, n1, n2] = q.dims();
    let mut coef = vec![vec![0.0; n2]; n0 * n1];
    for j in 0..n2 {
        if axis == 0 {
            for b in 0..n1 {
                let col = d.apply(|a| q.node(a, b)[j]);
                for a in 0..n0 {
                    coef[a * n1 + b][j] = col[a];
                }
            }
        } else {
            for a in 0..n0 {
                let row = d.apply(|b| q.node(a, b)[j]);
                for b in 0..n1 {
                    coef[a * n1 + b][j] = row[b];
                }
            }
        }
    }
    Quantity::from_coef(name, unit, [n0, n1, n2], coef)
}

impl BehaviorModel {
    /// Derive every controller table from a flux map. Fails if the map is not physically
    /// consistent (an incremental inductance matrix that is not positive definite).
    pub fn derive(map: &FluxMap, pole_pairs: u32) -> Result<BehaviorModel> {
        Self::derive_with(map, pole_pairs, &ModelOptions::default())
    }

    /// [`BehaviorModel::derive`] with explicit options.
    pub fn derive_with(
        map: &FluxMap,
        pole_pairs: u32,
        opts: &ModelOptions,
    ) -> Result<BehaviorModel> {
        let dims = [map.id.len, map.iq.len, map.theta.len];
        if dims[0] < 2 || dims[1] < 2 {
            return Err(Diagnostic::input(format!(
                "the grid needs at least 2 values of id and of iq, has {} x {}",
                dims[0], dims[1]
            ))
            .file(&map.source.file));
        }
        let (psi_d, psi_q, torque, mut fit) = fitted(map, pole_pairs, opts);
        let ([l_dd, l_dq, l_qd, l_qq], linc) = incremental_inductances(map, &psi_d, &psi_q)?;
        fit.linc = linc;
        let pw = Pointwise::of(map, [&l_dd, &l_dq, &l_qd, &l_qq], &psi_d, &psi_q);
        let (ke_d, ke_q) = back_emf(dims, &psi_d, &psi_q);
        // Quantities derived sample by sample keep the symmetry of the fluxes: only the
        // multiples of their base harmonic (the rest are aliases, spectral::keep_multiples).
        let base = fit
            .psi_harmonics
            .iter()
            .chain(&fit.torque_harmonics)
            .filter(|&&k| k > 0)
            .fold(0usize, |g, &k| gcd_usize(g, k));
        let q = |n: &str, u: &'static str, g: Grid3| {
            let mut x = Quantity::from_samples(n, u, g);
            for c in &mut x.coef {
                spectral::keep_multiples(c, base);
            }
            x
        };
        Ok(BehaviorModel {
            source: map.source.clone(),
            pole_pairs,
            id: map.id.clone(),
            iq: map.iq.clone(),
            theta: map.theta.clone(),
            fit,
            psi_d,
            psi_q,
            torque,
            l_dd,
            l_dq,
            l_qd,
            l_qq,
            g_dd: q("Gamma_dd", "1/H", pw.g_dd),
            g_dq: q("Gamma_dq", "1/H", pw.g_dq),
            g_qd: q("Gamma_qd", "1/H", pw.g_qd),
            g_qq: q("Gamma_qq", "1/H", pw.g_qq),
            ke_d,
            ke_q,
            ld_app: q("Ld", "H", pw.ld_app),
            lq_app: q("Lq", "H", pw.lq_app),
            psi_m: q("Psi", "Vs", pw.psi_m),
            asymmetry_l: pw.asym_l,
            asymmetry_g: pw.asym_g,
        })
    }

    /// Fractional grid position of an operating point (currents clamped to the grid; theta
    /// as a fraction of the sample spacing from the first sample, in `[0, len)`).
    pub fn position(&self, id: f64, iq: f64, theta: f64) -> [f64; 3] {
        [
            self.id.position(id),
            self.iq.position(iq),
            self.theta.position(theta),
        ]
    }

    /// The model's value of `q` at (id, iq, theta): currents clamped to the grid, the
    /// series of the four surrounding current nodes evaluated at theta, then interpolated
    /// bilinearly in current.
    pub fn eval(&self, q: &Quantity, id: f64, iq: f64, theta: f64) -> f64 {
        let phi = (theta - self.theta.offset).rem_euclid(TAU);
        let split = |p: f64, n: usize| -> (usize, usize, f64) {
            let i = (p.floor() as usize).min(n - 2);
            (i, i + 1, p - i as f64)
        };
        let (a0, a1, wa) = split(self.id.position(id), self.id.len);
        let (b0, b1, wb) = split(self.iq.position(iq), self.iq.len);
        let s = |a: usize, b: usize| spectral::eval(q.node(a, b), phi);
        let lo = s(a0, b0) + (s(a0, b1) - s(a0, b0)) * wb;
        let hi = s(a1, b0) + (s(a1, b1) - s(a1, b0)) * wb;
        lo + (hi - lo) * wa
    }

    /// The model's series in theta at (id, iq) (layout of [`spectral`]): the series
    /// [`BehaviorModel::eval`] evaluates at an angle, interpolated in current the same way
    /// (currents clamped to the grid, bilinear). Its coefficient 0 is the mean over the
    /// period.
    pub fn series_at(&self, q: &Quantity, id: f64, iq: f64) -> Vec<f64> {
        let split = |p: f64, n: usize| -> (usize, usize, f64) {
            let i = (p.floor() as usize).min(n - 2);
            (i, i + 1, p - i as f64)
        };
        let (a0, a1, wa) = split(self.id.position(id), self.id.len);
        let (b0, b1, wb) = split(self.iq.position(iq), self.iq.len);
        let (s00, s01, s10, s11) = (
            q.node(a0, b0),
            q.node(a0, b1),
            q.node(a1, b0),
            q.node(a1, b1),
        );
        (0..s00.len())
            .map(|k| {
                let lo = s00[k] + (s01[k] - s00[k]) * wb;
                let hi = s10[k] + (s11[k] - s10[k]) * wb;
                lo + (hi - lo) * wa
            })
            .collect()
    }

    /// The mean over one electrical period of `q` at (id, iq): coefficient 0 of
    /// [`BehaviorModel::series_at`].
    pub fn mean_at(&self, q: &Quantity, id: f64, iq: f64) -> f64 {
        let split = |p: f64, n: usize| -> (usize, usize, f64) {
            let i = (p.floor() as usize).min(n - 2);
            (i, i + 1, p - i as f64)
        };
        let (a0, a1, wa) = split(self.id.position(id), self.id.len);
        let (b0, b1, wb) = split(self.iq.position(iq), self.iq.len);
        let s = |a: usize, b: usize| q.node(a, b)[0];
        let lo = s(a0, b0) + (s(a0, b1) - s(a0, b0)) * wb;
        let hi = s(a1, b0) + (s(a1, b1) - s(a1, b0)) * wb;
        lo + (hi - lo) * wa
    }

    /// [`BehaviorModel::eval`] of `q` at one `id` and `theta` for any number of `iq`: the
    /// series of the two id columns around `id` evaluated once at `theta` (the same numbers,
    /// bit for bit; for searches along iq).
    pub fn eval_along_iq(&self, q: &Quantity, id: f64, theta: f64) -> impl Fn(f64) -> f64 + '_ {
        let phi = (theta - self.theta.offset).rem_euclid(TAU);
        let basis = spectral::basis_at(self.theta.len, phi);
        let split = |p: f64, n: usize| -> (usize, usize, f64) {
            let i = (p.floor() as usize).min(n - 2);
            (i, i + 1, p - i as f64)
        };
        let (a0, a1, wa) = split(self.id.position(id), self.id.len);
        let column = |a: usize| -> Vec<f64> {
            (0..self.iq.len)
                .map(|b| spectral::eval_at(q.node(a, b), &basis))
                .collect()
        };
        let (c0, c1) = (column(a0), column(a1));
        move |iq: f64| {
            let (b0, b1, wb) = split(self.iq.position(iq), self.iq.len);
            let lo = c0[b0] + (c0[b1] - c0[b0]) * wb;
            let hi = c1[b0] + (c1[b1] - c1[b0]) * wb;
            lo + (hi - lo) * wa
        }
    }
}

/// The flux linkages and the torque of a map as truncated Fourier series in theta (the
/// harmonics that meet the fit tolerance), with the fit's residuals. Without a torque table,
/// the torque is 1.5 p (psi_d iq - psi_q id).
fn fitted(
    map: &FluxMap,
    pole_pairs: u32,
    opts: &ModelOptions,
) -> (Quantity, Quantity, Quantity, Fit) {
    let dims = [map.id.len, map.iq.len, map.theta.len];
    let raw_d = Quantity::from_samples("psi_d", "Vs", map.psi_d.clone());
    let raw_q = Quantity::from_samples("psi_q", "Vs", map.psi_q.clone());
    let tol = opts.fit_tolerance_percent / 100.0;
    let psi_harmonics = choose_harmonics(&[&raw_d, &raw_q], tol);
    let psi_d = truncated(&raw_d, &psi_harmonics);
    let psi_q = truncated(&raw_q, &psi_harmonics);
    let raw_t = match &map.torque {
        Some(t) => Quantity::from_samples("T", "Nm", t.clone()),
        None => {
            let mut t = Grid3::zeros("T", "Nm", dims);
            for a in 0..dims[0] {
                for b in 0..dims[1] {
                    let (id, iq) = (map.id.node(a), map.iq.node(b));
                    for c in 0..dims[2] {
                        t.set(
                            a,
                            b,
                            c,
                            1.5 * pole_pairs as f64
                                * (psi_d.samples.at(a, b, c) * iq - psi_q.samples.at(a, b, c) * id),
                        );
                    }
                }
            }
            Quantity::from_samples("T", "Nm", t)
        }
    };
    let torque_harmonics = if map.torque.is_some() {
        choose_harmonics(&[&raw_t], tol)
    } else {
        psi_harmonics.clone()
    };
    let torque = truncated(&raw_t, &torque_harmonics);
    let fit = Fit {
        residual: vec![
            (
                "psi_d".to_string(),
                residual(&raw_d, &psi_harmonics).0,
                residual(&raw_d, &psi_harmonics).1,
            ),
            (
                "psi_q".to_string(),
                residual(&raw_q, &psi_harmonics).0,
                residual(&raw_q, &psi_harmonics).1,
            ),
            (
                "torque".to_string(),
                residual(&raw_t, &torque_harmonics).0,
                residual(&raw_t, &torque_harmonics).1,
            ),
        ],
        psi_harmonics,
        torque_harmonics,
        fit_tolerance_percent: opts.fit_tolerance_percent,
        linc: LincMethod::Spline,
    };

    (psi_d, psi_q, torque, fit)
}

/// The incremental inductances (the derivatives of the flux series along id and iq): by the
/// C1 spline, or by local differences where the spline's matrix is not positive definite.
/// Fails where neither is.
fn incremental_inductances(
    map: &FluxMap,
    psi_d: &Quantity,
    psi_q: &Quantity,
) -> Result<([Quantity; 4], LincMethod)> {
    let dims = [map.id.len, map.iq.len, map.theta.len];
    let at = |[a, b, c]: [usize; 3]| {
        format!(
            "id = {} A, iq = {} A, theta = {:.2} deg",
            map.id.node(a),
            map.iq.node(b),
            map.theta.node(c).to_degrees()
        )
    };
    let incremental = |d_id: &spline::Derivative, d_iq: &spline::Derivative| {
        [
            along(psi_d, "L_dd", "H", 0, d_id),
            along(psi_d, "L_dq", "H", 1, d_iq),
            along(psi_q, "L_qd", "H", 0, d_id),
            along(psi_q, "L_qq", "H", 1, d_iq),
        ]
    };
    let mut linc = LincMethod::Spline;
    let mut ls = incremental(
        &spline::Derivative::new(dims[0], map.id.step),
        &spline::Derivative::new(dims[1], map.iq.step),
    );
    if let Some(bad) = indefinite(&ls) {
        linc = LincMethod::Local {
            spline_failed_at: at(bad),
        };
        ls = incremental(
            &spline::Derivative::local(dims[0], map.id.step),
            &spline::Derivative::local(dims[1], map.iq.step),
        );
    }
    if let Some(bad @ [a, b, c]) = indefinite(&ls) {
        let v = |k: usize| ls[k].samples.at(a, b, c);
        return Err(Diagnostic::input(format!(
            "the flux map is not physically consistent at {}: the incremental inductance \
             matrix [[{:.3e}, {:.3e}], [{:.3e}, {:.3e}]] H is not positive definite (psi_d \
             must rise with id and psi_q with iq{})",
            at(bad),
            v(0),
            v(1),
            v(2),
            v(3),
            if linc == LincMethod::Spline {
                ""
            } else {
                ", by local differences too"
            }
        ))
        .file(&map.source.file));
    }

    Ok((ls, linc))
}

/// The quantities derived node by node from the incremental inductances and the fluxes: the
/// inverse matrix Gamma = Linc^-1, the apparent form (Ld, Lq, Psi) and the largest asymmetry
/// of Linc and of Gamma with where it is.
struct Pointwise {
    g_dd: Grid3,
    g_dq: Grid3,
    g_qd: Grid3,
    g_qq: Grid3,
    ld_app: Grid3,
    lq_app: Grid3,
    psi_m: Grid3,
    asym_l: (f64, [usize; 3]),
    asym_g: (f64, [usize; 3]),
}

impl Pointwise {
    fn of(map: &FluxMap, ls: [&Quantity; 4], psi_d: &Quantity, psi_q: &Quantity) -> Pointwise {
        let dims = [map.id.len, map.iq.len, map.theta.len];
        let [l_dd, l_dq, l_qd, l_qq] = ls;
        let z = |n: &str, u: &'static str| Grid3::zeros(n, u, dims);
        let mut o = Pointwise {
            g_dd: z("Gamma_dd", "1/H"),
            g_dq: z("Gamma_dq", "1/H"),
            g_qd: z("Gamma_qd", "1/H"),
            g_qq: z("Gamma_qq", "1/H"),
            ld_app: z("Ld", "H"),
            lq_app: z("Lq", "H"),
            psi_m: z("Psi", "Vs"),
            asym_l: (0.0, [0; 3]),
            asym_g: (0.0, [0; 3]),
        };
        let p0 = map.id.position(0.0);
        for a in 0..dims[0] {
            for b in 0..dims[1] {
                for c in 0..dims[2] {
                    let ldd = l_dd.samples.at(a, b, c);
                    let ldq = l_dq.samples.at(a, b, c);
                    let lqd = l_qd.samples.at(a, b, c);
                    let lqq = l_qq.samples.at(a, b, c);
                    let det = ldd * lqq - ldq * lqd;
                    o.g_dd.set(a, b, c, lqq / det);
                    o.g_dq.set(a, b, c, -ldq / det);
                    o.g_qd.set(a, b, c, -lqd / det);
                    o.g_qq.set(a, b, c, ldd / det);
                    if (ldq - lqd).abs() > o.asym_l.0 {
                        o.asym_l = ((ldq - lqd).abs(), [a, b, c]);
                    }
                    if ((ldq - lqd) / det).abs() > o.asym_g.0 {
                        o.asym_g = (((ldq - lqd) / det).abs(), [a, b, c]);
                    }
                    // Apparent form. Psi is psi_d at id = 0 (interpolated along id, clamped),
                    // for the same iq and theta; at id = 0 or iq = 0 the apparent inductance
                    // is its limit, the incremental one.
                    let (id, iq) = (map.id.node(a), map.iq.node(b));
                    let pd = |k: usize| psi_d.samples.at(k, b, c);
                    let pm = {
                        let i = (p0.floor() as usize).min(dims[0] - 2);
                        let w = p0 - i as f64;
                        pd(i) + (pd(i + 1) - pd(i)) * w
                    };
                    o.psi_m.set(a, b, c, pm);
                    let ld = if id.abs() < 1e-6 * map.id.step {
                        ldd
                    } else {
                        (pd(a) - pm) / id
                    };
                    o.ld_app.set(a, b, c, ld);
                    let lq = if iq.abs() < 1e-6 * map.iq.step {
                        lqq
                    } else {
                        psi_q.samples.at(a, b, c) / iq
                    };
                    o.lq_app.set(a, b, c, lq);
                }
            }
        }
        o
    }
}

/// The back-EMF constants: the exact derivative in theta of the flux series plus J psi
/// (ke_d = dpsi_d/dtheta - psi_q, ke_q = dpsi_q/dtheta + psi_d).
fn back_emf(dims: [usize; 3], psi_d: &Quantity, psi_q: &Quantity) -> (Quantity, Quantity) {
    let ke = |name: &str, dpsi: &Quantity, other: &Quantity, sign: f64| {
        let coef = dpsi
            .coef
            .iter()
            .zip(&other.coef)
            .map(|(c, o)| {
                spectral::derivative(c)
                    .iter()
                    .zip(o)
                    .map(|(d, v)| d + sign * v)
                    .collect()
            })
            .collect();
        Quantity::from_coef(name, "Vs", dims, coef)
    };
    (
        ke("ke_d", psi_d, psi_q, -1.0),
        ke("ke_q", psi_q, psi_d, 1.0),
    )
}

fn gcd_usize(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd_usize(b, a % b)
    }
}
