//! (I, beta) tables: tables over current amplitude and phase (JMAG-RT, the source paper,
//! FEMAG's ldq runs), resampled onto a uniform (id, iq) grid.
//!
//! Owns: the checks of the (I, beta) data themselves (the sign convention against the torque
//! identity, the positive definite incremental inductance at its nodes), the (id, iq) grid
//! (`tables.resample`, or the largest rectangle inside the (I, beta) grid), the coverage
//! check, the resampling and its held-out error. The resampling: cubic splines in beta at
//! each I, then in I; with an I = 0 row, every beta's I = 0 node is the one no-load point
//! (their mean, exact at the (0, 0) node), and the spline in I starts there with the slope of
//! one gradient fitted to every beta, so the flux is C1 in the (id, iq) plane at zero current
//! as well. The torque is the torque identity of the resampled flux plus the resampled
//! residual of the file's torque against its own flux. Must not: change values at (I, beta)
//! nodes, or extrapolate outside the (I, beta) grid.

use super::checks::{identity_with, torque_identity};
use super::curves::Spline;
use super::grid::{g, AxisSpec};
use crate::error::{Diagnostic, Note, Result};
use crate::model::{Axis, FluxMap, Grid3};
use crate::spec::{BetaConvention, IngestOptions, Range, Repair, Resample, TableSource};
use std::f64::consts::{FRAC_PI_2, TAU};

pub(super) const I_AXIS: AxisSpec = AxisSpec {
    name: "I",
    unit: "A",
    scale: 1.0,
};
pub(super) const BETA_AXIS: AxisSpec = AxisSpec {
    name: "beta",
    unit: "deg",
    scale: 180.0 / std::f64::consts::PI,
};

/// The (I, beta) map `polar` (file lines `plines`) resampled onto the (id, iq) grid of `rs`
/// (or the largest rectangle inside it), after the data's own checks; the notes say what was
/// checked, chosen and the held-out error.
#[allow(clippy::too_many_arguments)]
pub(super) fn resample(
    src: &TableSource,
    polar: &FluxMap,
    plines: &[usize],
    convention: BetaConvention,
    rs: Option<&Resample>,
    pole_pairs: u32,
    opts: &IngestOptions,
    notes: &mut Vec<Note>,
) -> Result<(FluxMap, Vec<usize>)> {
    notes.push(check_convention(src, polar, convention, pole_pairs, opts)?);
    torque_identity(
        src,
        opts,
        pole_pairs,
        polar,
        plines,
        Some(convention),
        notes,
    )?;
    if opts.repair == Repair::None {
        positive_definite(src, polar, plines, convention)?;
    }
    let mut polar = polar.clone();
    let origin = no_load_point(src, &mut polar, notes);
    let (id_axis, iq_axis, targets) = match rs {
        Some(rs) => coverage(src, &polar, convention, rs, pole_pairs, opts)?,
        None => {
            let (rs, note) = auto_rectangle(src, &polar, convention)?;
            notes.push(note);
            coverage(src, &polar, convention, &rs, pole_pairs, opts)?
        }
    };
    let (ia, ba) = (&polar.id, &polar.iq);
    let rsm = Resampler::new(ia, ba, convention, origin);
    let n_th = polar.theta.len;
    let dims = [id_axis.len, iq_axis.len, n_th];
    let residual = polar
        .torque
        .as_ref()
        .map(|t| residual(&polar, t, convention, pole_pairs));
    let mut psi_d = Grid3::zeros(&polar.psi_d.name, polar.psi_d.unit, dims);
    let mut psi_q = Grid3::zeros(&polar.psi_q.name, polar.psi_q.unit, dims);
    let mut torque = polar
        .torque
        .as_ref()
        .map(|t| Grid3::zeros(&t.name, t.unit, dims));
    let p15 = 1.5 * pole_pairs as f64;
    let (mean_d, mean_q) = (position_mean(&polar.psi_d), position_mean(&polar.psi_q));
    for a in 0..id_axis.len {
        for b in 0..iq_axis.len {
            let (i, beta) = targets[a * iq_axis.len + b];
            let w = rsm.weights(i, beta);
            let (id, iq) = (id_axis.node(a), iq_axis.node(b));
            let (sd, sq) = (rsm.shape(&mean_d, beta), rsm.shape(&mean_q, beta));
            for c in 0..n_th {
                let d = rsm.flux(&w, &polar.psi_d, i, beta, c, sd.as_deref());
                let q = rsm.flux(&w, &polar.psi_q, i, beta, c, sq.as_deref());
                psi_d.set(a, b, c, d);
                psi_q.set(a, b, c, q);
                if let (Some(t), Some(r)) = (torque.as_mut(), residual.as_ref()) {
                    t.set(a, b, c, p15 * (d * iq - q * id) + apply(&w, r, c));
                }
            }
        }
    }
    // Each resampled node takes the file lines of the polar node nearest to it.
    let mut lines = vec![0usize; id_axis.len * iq_axis.len * n_th];
    for a in 0..id_axis.len {
        for b in 0..iq_axis.len {
            let (i, beta) = targets[a * iq_axis.len + b];
            let (pa, pb) = (
                ia.position(i).round() as usize,
                ba.position(beta).round() as usize,
            );
            for c in 0..n_th {
                lines[(a * iq_axis.len + b) * n_th + c] = plines[(pa * ba.len + pb) * n_th + c];
            }
        }
    }
    notes.push(resample_note(
        src, &polar, &rsm, convention, pole_pairs, &id_axis, &iq_axis,
    ));
    Ok((
        FluxMap {
            source: polar.source.clone(),
            id: id_axis,
            iq: iq_axis,
            theta: polar.theta.clone(),
            psi_d,
            psi_q,
            torque,
        },
        lines,
    ))
}

/// The mean of `f` over the rotor positions (a grid of one position).
fn position_mean(f: &Grid3) -> Grid3 {
    let [n0, n1, n2] = f.dims;
    let mut m = Grid3::zeros(&f.name, f.unit, [n0, n1, 1]);
    for a in 0..n0 {
        for b in 0..n1 {
            m.set(
                a,
                b,
                0,
                (0..n2).map(|c| f.at(a, b, c)).sum::<f64>() / n2 as f64,
            );
        }
    }
    m
}

/// `sum_k w_k f_k` over the (I, beta) nodes at rotor position node `c`.
fn apply(w: &[f64], f: &Grid3, c: usize) -> f64 {
    let [n_i, n_b, _] = f.dims;
    let mut s = 0.0;
    for a in 0..n_i {
        for b in 0..n_b {
            let x = w[a * n_b + b];
            if x != 0.0 {
                s += x * f.at(a, b, c);
            }
        }
    }
    s
}

/// The torque less its identity with the flux, 1.5 p (psi_d iq - psi_q id), at every node.
fn residual(polar: &FluxMap, t: &Grid3, conv: BetaConvention, pole_pairs: u32) -> Grid3 {
    let mut r = t.clone();
    let [n_i, n_b, n_th] = t.dims;
    for a in 0..n_i {
        for b in 0..n_b {
            let (id, iq) = conv.to_dq(polar.id.node(a), polar.iq.node(b));
            for c in 0..n_th {
                let ident = 1.5
                    * pole_pairs as f64
                    * (polar.psi_d.at(a, b, c) * iq - polar.psi_q.at(a, b, c) * id);
                r.set(a, b, c, t.at(a, b, c) - ident);
            }
        }
    }
    r
}

/// With an I = 0 row, its nodes (one per beta) are one operating point: each value becomes
/// their mean, with a note of how far apart they were. Whether the grid has that row.
fn no_load_point(src: &TableSource, polar: &mut FluxMap, notes: &mut Vec<Note>) -> bool {
    if polar.id.start.abs() > src.snap_current.max(1e-9) {
        return false;
    }
    let [_, n_b, n_th] = polar.psi_d.dims;
    let mut spread = [0.0f64; 3];
    let mut top = [0.0f64; 3];
    let mut grids: Vec<&mut Grid3> = vec![&mut polar.psi_d, &mut polar.psi_q];
    if let Some(t) = polar.torque.as_mut() {
        grids.push(t);
    }
    for (q, grid) in grids.into_iter().enumerate() {
        for c in 0..n_th {
            let vals: Vec<f64> = (0..n_b).map(|b| grid.at(0, b, c)).collect();
            let mean = vals.iter().sum::<f64>() / n_b as f64;
            top[q] = top[q].max(mean.abs());
            for (b, v) in vals.iter().enumerate() {
                spread[q] = spread[q].max((v - mean).abs());
                grid.set(0, b, c, mean);
            }
        }
    }
    // a spread at the float rounding of the values is none
    let shown = |q: usize| {
        g(if spread[q] <= 1e-12 * top[q] {
            0.0
        } else {
            spread[q]
        })
    };
    if n_b > 1 {
        notes.push(Note {
            file: Some(src.file.clone()),
            line: None,
            message: format!(
                "the I = 0 nodes of the {n_b} beta values are one operating point (no load): \
                 each rotor position takes their mean, within psi_d {} Vs, psi_q {} Vs{} of \
                 each of them",
                shown(0),
                shown(1),
                if polar.torque.is_some() {
                    format!(", torque {} Nm", shown(2))
                } else {
                    String::new()
                }
            ),
        });
    }
    true
}

/// The resampling as weights on the (I, beta) nodes.
struct Resampler {
    n_i: usize,
    n_b: usize,
    /// Along I: clamped at I = 0 (with the no-load row) or not-a-knot.
    along_i: Spline,
    /// Along I, not-a-knot: each beta's own slope at I = 0.
    free_i: Spline,
    along_b: Spline,
    conv: BetaConvention,
    origin: bool,
    /// The least-squares gradient at zero current from the slopes of each beta: `g =
    /// fit s` (2 x n_b), or `None` when the betas do not determine it (then each beta's own
    /// slope, splined in beta).
    fit: Option<[Vec<f64>; 2]>,
    /// The I axis: first node and step (A).
    i_start: f64,
    i_step: f64,
    /// The axes, for messages.
    i_axis: (f64, f64, usize),
    b_axis: (f64, f64, usize),
}

impl Resampler {
    fn new(ia: &Axis, ba: &Axis, conv: BetaConvention, origin: bool) -> Resampler {
        let (n_i, n_b) = (ia.len, ba.len);
        let u: Vec<(f64, f64)> = (0..n_b).map(|b| conv.to_dq(1.0, ba.node(b))).collect();
        let (mut s11, mut s12, mut s22) = (0.0, 0.0, 0.0);
        for &(x, y) in &u {
            s11 += x * x;
            s12 += x * y;
            s22 += y * y;
        }
        let det = s11 * s22 - s12 * s12;
        let fit = (origin && det > 1e-6 * (n_b * n_b) as f64).then(|| {
            let (i11, i12, i22) = (s22 / det, -s12 / det, s11 / det);
            [
                u.iter().map(|&(x, y)| i11 * x + i12 * y).collect(),
                u.iter().map(|&(x, y)| i12 * x + i22 * y).collect(),
            ]
        });
        Resampler {
            n_i,
            n_b,
            along_i: Spline::new(n_i, ia.start, ia.step, origin),
            free_i: Spline::new(n_i, ia.start, ia.step, false),
            along_b: Spline::new(n_b, ba.start, ba.step, false),
            conv,
            origin,
            fit,
            i_start: ia.start,
            i_step: ia.step,
            i_axis: (ia.start, ia.end(), n_i),
            b_axis: (ba.start, ba.end(), n_b),
        }
    }

    /// The values at the I nodes at `beta` (each splined in beta) and the scheme's slopes
    /// there (d/dI), at rotor position node `c` of `f`.
    fn along(&self, f: &Grid3, beta: f64, c: usize) -> (Vec<f64>, Vec<f64>) {
        let n_i = self.n_i;
        let wb = self.along_b.weights(beta);
        let y: Vec<f64> = (0..n_i)
            .map(|a| (0..self.n_b).map(|b| wb[b] * f.at(a, b, c)).sum())
            .collect();
        // The slope at I = 0 the linear scheme gives (clamped: the fitted gradient).
        let s0 = if self.origin {
            apply(&self.weights_of_slope0(beta), f, c)
        } else {
            0.0
        };
        let m = (0..n_i)
            .map(|k| {
                let row = self.along_i.slope_at(k);
                (0..n_i).map(|a| row[a] * y[a]).sum::<f64>() + row[n_i] * s0
            })
            .collect();
        (y, m)
    }

    /// Where the scheme's cubic in I at `beta` can overshoot, the change of each I node's
    /// slope that keeps the curve's shape, decided on `mean` (the quantity's mean over the
    /// rotor positions, one position), so every position gets the same change and the map
    /// stays smooth in theta; `None` where no slope needs one. The rule (Fritsch and
    /// Carlson's region, where a cubic overshoots, is a slope against an adjacent secant or
    /// more than 3 times it): there an interior slope becomes the harmonic mean of its two
    /// secants (0 between secants of opposite sign), the first 0 or 3 times its secant, and
    /// the last its secant times the ratio of that secant to the slope before it (a
    /// saturating curve keeps flattening). With few current steps across a saturation knee
    /// the spline overshoots (psi_q falling with iq); this keeps monotone curves monotone.
    fn shape(&self, mean: &Grid3, beta: f64) -> Option<Vec<f64>> {
        let n_i = self.n_i;
        if n_i < 3 {
            return None;
        }
        let (y, spline) = self.along(mean, beta, 0);
        let mut m = spline.clone();
        let d: Vec<f64> = (0..n_i - 1)
            .map(|k| (y[k + 1] - y[k]) / self.i_step)
            .collect();
        let over = |m: f64, s: f64| m * s <= 0.0 || m.abs() > 3.0 * s.abs();
        for k in 0..n_i {
            m[k] = match ((k > 0).then(|| d[k - 1]), (k + 1 < n_i).then(|| d[k])) {
                (Some(l), Some(r)) if l * r <= 0.0 => 0.0,
                (Some(l), Some(r)) if over(m[k], l) || over(m[k], r) => 2.0 * l * r / (l + r),
                (None, Some(r)) if m[k] * r <= 0.0 => 0.0,
                (None, Some(r)) if over(m[k], r) => 3.0 * r,
                (Some(l), None) if over(m[k], l) => {
                    let prev = m[k - 1];
                    if prev * l > 0.0 {
                        l * (l / prev).min(1.0)
                    } else {
                        l
                    }
                }
                _ => m[k],
            };
        }
        let change: Vec<f64> = m.iter().zip(&spline).map(|(a, b)| a - b).collect();
        change.iter().any(|&x| x != 0.0).then_some(change)
    }

    /// A flux linkage at (i, beta), rotor position node `c`: from the linear weights `w` of
    /// [`Resampler::weights`], or with the slope changes of [`Resampler::shape`] the cubic
    /// Hermite in I through the same values with the changed slopes.
    fn flux(
        &self,
        w: &[f64],
        f: &Grid3,
        i: f64,
        beta: f64,
        c: usize,
        change: Option<&[f64]>,
    ) -> f64 {
        let Some(change) = change else {
            return apply(w, f, c);
        };
        let (y, mut m) = self.along(f, beta, c);
        for (x, dx) in m.iter_mut().zip(change) {
            *x += dx;
        }
        let h = self.i_step;
        let n_i = self.n_i;
        let u = ((i - self.i_start) / h).clamp(0.0, (n_i - 1) as f64);
        let k = (u.floor() as usize).min(n_i - 2);
        let t = u - k as f64;
        let (t2, t3) = (t * t, t * t * t);
        (2.0 * t3 - 3.0 * t2 + 1.0) * y[k]
            + (-2.0 * t3 + 3.0 * t2) * y[k + 1]
            + h * ((t3 - 2.0 * t2 + t) * m[k] + (t3 - t2) * m[k + 1])
    }

    /// The weights of the slope at I = 0 of the linear scheme at `beta` (with the no-load
    /// row): the fitted gradient along beta's direction, from each beta's own slope.
    fn weights_of_slope0(&self, beta: f64) -> Vec<f64> {
        let (n_i, n_b) = (self.n_i, self.n_b);
        let wb = self.along_b.weights(beta);
        let gamma: Vec<f64> = match &self.fit {
            Some([gx, gy]) => {
                let (ux, uy) = self.conv.to_dq(1.0, beta);
                (0..n_b).map(|b| ux * gx[b] + uy * gy[b]).collect()
            }
            None => wb[..n_b].to_vec(),
        };
        let s0 = self.free_i.slope_at(0);
        let mut w = vec![0.0; n_i * n_b];
        for a in 0..n_i {
            for b in 0..n_b {
                w[a * n_b + b] = gamma[b] * s0[a];
            }
        }
        w
    }

    /// The weights of every (I, beta) node (index a n_b + b) in the value at (i, beta).
    fn weights(&self, i: f64, beta: f64) -> Vec<f64> {
        let (n_i, n_b) = (self.n_i, self.n_b);
        let wi = self.along_i.weights(i);
        let wb = self.along_b.weights(beta);
        let mut w = vec![0.0; n_i * n_b];
        for a in 0..n_i {
            for b in 0..n_b {
                w[a * n_b + b] = wi[a] * wb[b];
            }
        }
        if !self.origin {
            return w;
        }
        // The I = 0 row is the one no-load value f0 (each of its nodes holds it): its
        // weight goes to the row as a whole; then the slope at I = 0, s* = sum_b gamma_b s_b
        // with s_b = sum_a S0_a f_ab each beta's not-a-knot slope.
        let row0: f64 = w[..n_b].iter().sum();
        for x in w.iter_mut().take(n_b) {
            *x = row0 / n_b as f64;
        }
        let gamma: Vec<f64> = match &self.fit {
            Some([gx, gy]) => {
                let (ux, uy) = self.conv.to_dq(1.0, beta);
                (0..n_b).map(|b| ux * gx[b] + uy * gy[b]).collect()
            }
            None => wb[..n_b].to_vec(),
        };
        let ws = wi[n_i];
        let s0 = self.free_i.slope_at(0);
        for a in 0..n_i {
            for b in 0..n_b {
                w[a * n_b + b] += ws * gamma[b] * s0[a];
            }
        }
        w
    }
}

/// Step 1: the sign convention against the torque identity at the (I, beta) nodes: refused
/// when another convention fits and this one does not.
fn check_convention(
    src: &TableSource,
    polar: &FluxMap,
    convention: BetaConvention,
    pole_pairs: u32,
    opts: &IngestOptions,
) -> Result<Note> {
    let file = &src.file;
    let note = |message: String| Note {
        file: Some(file.clone()),
        line: None,
        message,
    };
    let Some(t) = &polar.torque else {
        return Ok(note(format!(
            "assumed: beta convention \"{}\" ({}) as declared; without a torque column \
             nothing checks it",
            convention.name(),
            convention.formula()
        )));
    };
    let score = |conv: BetaConvention| convention_score(polar, t, conv, pole_pairs);
    let mine = score(convention);
    let others: Vec<(BetaConvention, f64)> = BetaConvention::ALL
        .iter()
        .filter(|&&c| c != convention)
        .map(|&c| (c, score(c)))
        .collect();
    let best = others
        .iter()
        .copied()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((convention, mine));
    let tol = opts.torque_tolerance_pct / 100.0;
    if mine > tol && best.1 <= tol {
        return Err(Diagnostic::input(format!(
            "tables.beta = \"{}\" ({}) does not fit the torque column: the mean torque \
             differs from 1.5 p (psi_d iq - psi_q id) by up to {} %, while with \"{}\" ({}) \
             it agrees within {} %; set tables.beta = \"{}\"",
            convention.name(),
            convention.formula(),
            g(100.0 * mine),
            best.0.name(),
            best.0.formula(),
            g(100.0 * best.1),
            best.0.name()
        ))
        .file(file)
        .field("tables.beta"));
    }
    let rest = others
        .iter()
        .map(|(c, s)| format!("\"{}\" would be off by {} %", c.name(), g(100.0 * s)))
        .collect::<Vec<_>>()
        .join(", ");
    Ok(note(format!(
        "checked: beta convention \"{}\" ({}) fits the torque identity at the (I, beta) nodes \
         within {} % ({rest})",
        convention.name(),
        convention.formula(),
        g(100.0 * mine),
    )))
}

/// The largest relative misfit of the torque identity at the (I, beta) nodes in `conv`.
fn convention_score(polar: &FluxMap, t: &Grid3, conv: BetaConvention, pole_pairs: u32) -> f64 {
    let (ia, ba) = (&polar.id, &polar.iq);
    let r = identity_with(polar, t, pole_pairs, |a, b| {
        conv.to_dq(ia.node(a), ba.node(b))
    });
    let scale = r.iter().fold(0.0f64, |s, x| s.max(x.mean.abs()));
    r.iter()
        .map(|x| (x.mean - x.ident).abs() / (x.mean.abs().max(0.1 * scale)).max(1e-300))
        .fold(0.0f64, f64::max)
}

/// Local differences along axis k of an (I, beta) grid at node index i of n.
fn span(i: usize, n: usize) -> (usize, usize) {
    if n < 2 {
        (0, 0)
    } else {
        (i.saturating_sub(1), (i + 1).min(n - 1))
    }
}

/// Step 2: the incremental inductance of the (I, beta) data at its nodes (I > 0), in the
/// (id, iq) plane: the local differences along I and beta, through the convention's
/// Jacobian, must be positive definite (as `checks.rs` asks of an (id, iq) map).
fn positive_definite(
    src: &TableSource,
    polar: &FluxMap,
    plines: &[usize],
    conv: BetaConvention,
) -> Result<()> {
    let (ia, ba) = (&polar.id, &polar.iq);
    let [n_i, n_b, n_th] = polar.psi_d.dims;
    let mut bad: Vec<String> = Vec::new();
    let mut first_line = None;
    let mut count = 0usize;
    for a in 0..n_i {
        let i = ia.node(a);
        if i <= src.snap_current.max(1e-9) {
            continue;
        }
        for b in 0..n_b {
            let beta = ba.node(b);
            let (di, dbeta) = (conv.to_dq(1.0, beta), conv.to_dq(i, beta + FRAC_PI_2));
            // T = d(id, iq)/d(I, beta); L = J T^-1
            let det_t = di.0 * dbeta.1 - dbeta.0 * di.1;
            if det_t.abs() < 1e-12 {
                continue;
            }
            let (a0, a1) = span(a, n_i);
            let (b0, b1) = span(b, n_b);
            for c in 0..n_th {
                let d = |f: &Grid3| {
                    let fi = if a1 > a0 {
                        (f.at(a1, b, c) - f.at(a0, b, c)) / (ia.step * (a1 - a0) as f64)
                    } else {
                        0.0
                    };
                    let fb = if b1 > b0 {
                        (f.at(a, b1, c) - f.at(a, b0, c)) / (ba.step * (b1 - b0) as f64)
                    } else {
                        0.0
                    };
                    // [df/did, df/diq] = [fi, fb] T^-1
                    (
                        (fi * dbeta.1 - fb * di.1) / det_t,
                        (-fi * dbeta.0 + fb * di.0) / det_t,
                    )
                };
                let (ldd, ldq) = d(&polar.psi_d);
                let (lqd, lqq) = d(&polar.psi_q);
                let det = ldd * lqq - ldq * lqd;
                if ldd > 0.0 && lqq > 0.0 && det > 0.0 {
                    continue;
                }
                count += 1;
                let line = plines[(a * n_b + b) * n_th + c];
                first_line.get_or_insert(line);
                if bad.len() < 5 {
                    bad.push(format!(
                        "I = {} A, beta = {} deg{} (line {line}): dpsi_d/did = {:.3e} H, \
                         dpsi_q/diq = {:.3e} H, det = {:.3e} H^2",
                        g(i),
                        g(beta.to_degrees()),
                        if n_th > 1 {
                            format!(", theta = {} deg", g(polar.theta.node(c).to_degrees()))
                        } else {
                            String::new()
                        },
                        ldd,
                        lqq,
                        det
                    ));
                }
            }
        }
    }
    if count == 0 {
        return Ok(());
    }
    let mut d = Diagnostic::input(format!(
        "the (I, beta) data are not physically consistent at {count} of {} nodes: the \
         incremental inductance matrix in (id, iq) (local differences along I and beta, \
         through the convention \"{}\") must be positive definite; fix the data, or set \
         tables.repair = \"smooth\" or \"monotone\" (applied to the resampled map); it is not \
         at {}{}",
        n_i * n_b * n_th,
        conv.name(),
        bad.join("; "),
        match count.saturating_sub(bad.len()) {
            0 => String::new(),
            k => format!("; and {k} more"),
        }
    ))
    .file(&src.file)
    .field("tables.repair");
    if let Some(l) = first_line {
        d = d.line(l);
    }
    Err(d)
}

/// The (I, beta) of (id, iq), beta brought into the grid's turn.
fn polar_of(conv: BetaConvention, ba: &Axis, tol_b: f64, id: f64, iq: f64) -> (f64, f64) {
    let (i, mut beta) = conv.to_polar(id, iq);
    let lo = ba.start - tol_b;
    while beta < lo {
        beta += TAU;
    }
    while beta > ba.end() + tol_b && beta - TAU >= lo {
        beta -= TAU;
    }
    (i, beta)
}

/// Whether (id, iq) lies inside the (I, beta) grid within the tolerances.
fn inside(polar: &FluxMap, conv: BetaConvention, tol: (f64, f64), id: f64, iq: f64) -> bool {
    let (ia, ba) = (&polar.id, &polar.iq);
    let (i, beta) = polar_of(conv, ba, tol.1, id, iq);
    let i_ok = i >= ia.start - tol.0 && i <= ia.end() + tol.0;
    let at_origin = i <= tol.0 && ia.start <= tol.0;
    i_ok && (at_origin || (beta >= ba.start - tol.1 && beta <= ba.end() + tol.1))
}

/// Step 3: every (id, iq) node of `rs` inside the (I, beta) grid: the two axes and each
/// node's (I, beta).
type Coverage = (Axis, Axis, Vec<(f64, f64)>);

fn coverage(
    src: &TableSource,
    polar: &FluxMap,
    convention: BetaConvention,
    rs: &Resample,
    pole_pairs: u32,
    opts: &IngestOptions,
) -> Result<Coverage> {
    let (ia, ba) = (&polar.id, &polar.iq);
    let (n_id, n_iq) = (rs.nodes[0], rs.nodes[1]);
    let axis = |name: &str, r: Range, n: usize| Axis {
        name: name.into(),
        unit: "A",
        start: r.lo,
        step: (r.hi - r.lo) / (n - 1) as f64,
        len: n,
    };
    let (id_axis, iq_axis) = (axis("id", rs.id, n_id), axis("iq", rs.iq, n_iq));
    let tol = (src.snap_current.max(1e-9), src.snap_angle.max(1e-12));
    let covered = |conv: BetaConvention| {
        (0..n_id)
            .all(|a| (0..n_iq).all(|b| inside(polar, conv, tol, id_axis.node(a), iq_axis.node(b))))
    };
    let mut uncovered = Vec::new();
    let mut pos = Vec::with_capacity(n_id * n_iq);
    for a in 0..n_id {
        for b in 0..n_iq {
            let (id, iq) = (id_axis.node(a), iq_axis.node(b));
            let (i, beta) = polar_of(convention, ba, tol.1, id, iq);
            if !inside(polar, convention, tol, id, iq) {
                uncovered.push(format!(
                    "(id, iq) = ({}, {}) A is I = {} A, beta = {} deg",
                    g(id),
                    g(iq),
                    g(i),
                    g(beta.to_degrees())
                ));
            }
            // beta is irrelevant at zero current
            let beta = if i <= tol.0 { ba.start } else { beta };
            pos.push((i.clamp(ia.start, ia.end()), beta.clamp(ba.start, ba.end())));
        }
    }
    if uncovered.is_empty() {
        return Ok((id_axis, iq_axis, pos));
    }
    // Another convention under which the grid covers the rectangle and the torque fits.
    let tolerance = opts.torque_tolerance_pct / 100.0;
    let hint = BetaConvention::ALL
        .iter()
        .filter(|&&c| c != convention && covered(c))
        .find(|&&c| {
            polar
                .torque
                .as_ref()
                .is_none_or(|t| convention_score(polar, t, c, pole_pairs) <= tolerance)
        })
        .map_or(String::new(), |c| {
            format!(
                "; with tables.beta = \"{}\" ({}) the grid covers it{}",
                c.name(),
                c.formula(),
                if polar.torque.is_some() {
                    " and the torque identity holds"
                } else {
                    ""
                }
            )
        });
    let shown: Vec<&str> = uncovered.iter().take(4).map(|s| s.as_str()).collect();
    Err(Diagnostic::input(format!(
        "the (I, beta) grid (I = {}..{} A, beta = {}..{} deg, tables.beta = \"{}\": {}) does \
         not cover the rectangle of tables.resample (id = {}..{} A, iq = {}..{} A): {} of \
         its {} nodes lie outside, e.g. {}{hint}; otherwise shrink tables.resample to the \
         covered region (or remove it: the largest rectangle inside the grid is the default), \
         or extend the table",
        g(ia.start),
        g(ia.end()),
        g(ba.start.to_degrees()),
        g(ba.end().to_degrees()),
        convention.name(),
        convention.formula(),
        g(rs.id.lo),
        g(rs.id.hi),
        g(rs.iq.lo),
        g(rs.iq.hi),
        uncovered.len(),
        n_id * n_iq,
        shown.join("; ")
    ))
    .file(&src.file)
    .field("tables.resample"))
}

/// Whether the whole rectangle (its edges, sampled) lies inside the grid (no tolerance).
fn rect_inside(polar: &FluxMap, conv: BetaConvention, r: [f64; 4]) -> bool {
    let [x0, x1, y0, y1] = r;
    if !(x0 < x1 && y0 < y1) {
        return false;
    }
    let tol = (1e-9, 1e-12);
    const K: usize = 16;
    (0..=K).all(|k| {
        let t = k as f64 / K as f64;
        let (x, y) = (x0 + t * (x1 - x0), y0 + t * (y1 - y0));
        inside(polar, conv, tol, x, y0)
            && inside(polar, conv, tol, x, y1)
            && inside(polar, conv, tol, x0, y)
            && inside(polar, conv, tol, x1, y)
    })
}

/// `x` moved toward `inward` (+1 up, -1 down) to a multiple of `q`, or to the nearest
/// multiple when that is within `tol`.
fn nice(x: f64, q: f64, inward: f64, tol: f64) -> f64 {
    let near = (x / q).round() * q;
    if (near - x).abs() <= tol {
        return near + 0.0;
    }
    (if inward > 0.0 {
        (x / q).ceil()
    } else {
        (x / q).floor()
    }) * q
        + 0.0
}

/// Without `tables.resample`: the largest rectangle inside the (I, beta) grid, its sides at
/// round values, with nodes about half the grid's finer spacing apart; and the note saying so.
fn auto_rectangle(
    src: &TableSource,
    polar: &FluxMap,
    conv: BetaConvention,
) -> Result<(Resample, Note)> {
    let (ia, ba) = (&polar.id, &polar.iq);
    // The bounding box, from the grid's outline.
    let (mut bx, mut by) = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
    );
    for k in 0..=64 {
        let beta = ba.start + (ba.end() - ba.start) * k as f64 / 64.0;
        for i in [ia.start, ia.end()] {
            let (x, y) = conv.to_dq(i, beta);
            bx = (bx.0.min(x), bx.1.max(x));
            by = (by.0.min(y), by.1.max(y));
        }
    }
    let area = |r: &[f64; 4]| (r[1] - r[0]) * (r[3] - r[2]);
    const N: usize = 24;
    let xs: Vec<f64> = (0..=N)
        .map(|k| bx.0 + (bx.1 - bx.0) * k as f64 / N as f64)
        .collect();
    let ys: Vec<f64> = (0..=N)
        .map(|k| by.0 + (by.1 - by.0) * k as f64 / N as f64)
        .collect();
    let mut best: Option<[f64; 4]> = None;
    for i0 in 0..=N {
        for i1 in i0 + 1..=N {
            for j0 in 0..=N {
                for j1 in j0 + 1..=N {
                    let r = [xs[i0], xs[i1], ys[j0], ys[j1]];
                    if best.is_some_and(|b| area(&r) <= area(&b)) {
                        continue;
                    }
                    if rect_inside(polar, conv, r) {
                        best = Some(r);
                    }
                }
            }
        }
    }
    let Some(mut r) = best else {
        return Err(Diagnostic::input(format!(
            "the (I, beta) grid (I = {}..{} A, beta = {}..{} deg) holds no rectangle of \
             (id, iq) to resample onto: give one with tables.resample",
            g(ia.start),
            g(ia.end()),
            g(ba.start.to_degrees()),
            g(ba.end().to_degrees())
        ))
        .file(&src.file)
        .field("tables.resample"));
    };
    // Push each side out as far as it stays inside (bisection), twice round.
    let bound = [bx.0, bx.1, by.0, by.1];
    for _ in 0..2 {
        for side in 0..4 {
            let (mut ok, mut out) = (r[side], bound[side]);
            for _ in 0..40 {
                let mid = 0.5 * (ok + out);
                let mut t = r;
                t[side] = mid;
                if rect_inside(polar, conv, t) {
                    ok = mid;
                } else {
                    out = mid;
                }
            }
            r[side] = ok;
        }
    }
    // Round values: a multiple of a power of ten about a twentieth of the grid's extent.
    let extent = (bx.1 - bx.0).max(by.1 - by.0);
    let q = 10f64.powf((extent / 20.0).log10().floor());
    let tol = src.snap_current.max(1e-9);
    let rounded = [
        nice(r[0], q, 1.0, tol),
        nice(r[1], q, -1.0, tol),
        nice(r[2], q, 1.0, tol),
        nice(r[3], q, -1.0, tol),
    ];
    let covered = |t: [f64; 4]| {
        t[0] < t[1]
            && t[2] < t[3]
            && [(t[0], t[2]), (t[0], t[3]), (t[1], t[2]), (t[1], t[3])]
                .iter()
                .all(|&(x, y)| inside(polar, conv, (tol, src.snap_angle.max(1e-12)), x, y))
            && rect_inside(
                polar,
                conv,
                [t[0] + tol, t[1] - tol, t[2] + tol, t[3] - tol],
            )
    };
    if covered(rounded) {
        r = rounded;
    }
    let spacing = ia
        .step
        .min(ia.end().abs().max(ia.start.abs()) * ba.step.abs());
    let h = (0.5 * spacing).max(1e-9);
    let nodes = |len: f64| (((len / h).ceil() as usize) + 1).clamp(3, 33);
    let rs = Resample {
        id: Range { lo: r[0], hi: r[1] },
        iq: Range { lo: r[2], hi: r[3] },
        nodes: [nodes(r[1] - r[0]), nodes(r[3] - r[2])],
    };
    let origin = rs.id.lo <= tol && rs.id.hi >= -tol && rs.iq.lo <= tol && rs.iq.hi >= -tol;
    let warn = if origin {
        String::new()
    } else {
        format!(
            "; warning: it does not reach zero current (beta = {}..{} deg leaves no \
             rectangle with (0, 0) inside the grid): outside it the model holds the value \
             at its edge, so declare ranges.id_a and ranges.iq_a within it or give \
             tables.resample a grid from a table that covers them",
            g(ba.start.to_degrees()),
            g(ba.end().to_degrees())
        )
    };
    let note = Note {
        file: Some(src.file.clone()),
        line: None,
        message: format!(
            "tables.resample not given: the (I, beta) grid is resampled onto id = {}..{} A \
             ({} nodes) x iq = {}..{} A ({} nodes), the largest rectangle inside it (in \
             \"{}\": {}), with nodes about half the grid's finer spacing ({} A) apart; set \
             tables.resample to choose another{warn}",
            g(rs.id.lo),
            g(rs.id.hi),
            rs.nodes[0],
            g(rs.iq.lo),
            g(rs.iq.hi),
            rs.nodes[1],
            conv.name(),
            conv.formula(),
            g(spacing)
        ),
    };
    Ok((rs, note))
}

/// The largest error of the resampling from every other node, at the nodes left out, per
/// quantity, and the quantity's largest |value|; `None` when no axis has 3 nodes.
fn held_out(
    polar: &FluxMap,
    rsm: &Resampler,
    conv: BetaConvention,
    pole_pairs: u32,
) -> Option<[(f64, f64); 3]> {
    let (ia, ba) = (&polar.id, &polar.iq);
    let [n_i, n_b, n_th] = polar.psi_d.dims;
    let (si, sb) = (n_i >= 3, n_b >= 3);
    if !si && !sb {
        return None;
    }
    let sub = |ax: &Axis, on: bool| Axis {
        name: ax.name.clone(),
        unit: ax.unit,
        start: ax.start,
        step: if on { 2.0 * ax.step } else { ax.step },
        len: if on { ax.len.div_ceil(2) } else { ax.len },
    };
    let (sia, sba) = (sub(ia, si), sub(ba, sb));
    let small = Resampler::new(&sia, &sba, conv, rsm.origin);
    let pick = |f: &Grid3| {
        let mut out = Grid3::zeros(&f.name, f.unit, [sia.len, sba.len, n_th]);
        for a in 0..sia.len {
            for b in 0..sba.len {
                for c in 0..n_th {
                    let (fa, fb) = (if si { 2 * a } else { a }, if sb { 2 * b } else { b });
                    out.set(a, b, c, f.at(fa, fb, c));
                }
            }
        }
        out
    };
    let (pd, pq) = (pick(&polar.psi_d), pick(&polar.psi_q));
    let (mean_d, mean_q) = (position_mean(&pd), position_mean(&pq));
    let res = polar
        .torque
        .as_ref()
        .map(|t| pick(&residual(polar, t, conv, pole_pairs)));
    let mut worst = [(0.0f64, 0.0f64); 3];
    worst[0].1 = polar.psi_d.max_abs();
    worst[1].1 = polar.psi_q.max_abs();
    worst[2].1 = polar.torque.as_ref().map_or(0.0, |t| t.max_abs());
    for a in 0..n_i {
        for b in 0..n_b {
            let held = (si && a % 2 == 1) || (sb && b % 2 == 1);
            let reach = (!si || a <= 2 * (sia.len - 1)) && (!sb || b <= 2 * (sba.len - 1));
            if !held || !reach {
                continue;
            }
            let (i, beta) = (ia.node(a), ba.node(b));
            let w = small.weights(i, beta);
            let (id, iq) = conv.to_dq(i, beta);
            let (sd, sq) = (small.shape(&mean_d, beta), small.shape(&mean_q, beta));
            for c in 0..n_th {
                let d = small.flux(&w, &pd, i, beta, c, sd.as_deref());
                let q = small.flux(&w, &pq, i, beta, c, sq.as_deref());
                worst[0].0 = worst[0].0.max((d - polar.psi_d.at(a, b, c)).abs());
                worst[1].0 = worst[1].0.max((q - polar.psi_q.at(a, b, c)).abs());
                if let (Some(r), Some(t)) = (res.as_ref(), polar.torque.as_ref()) {
                    let tv = 1.5 * pole_pairs as f64 * (d * iq - q * id) + apply(&w, r, c);
                    worst[2].0 = worst[2].0.max((tv - t.at(a, b, c)).abs());
                }
            }
        }
    }
    Some(worst)
}

/// Step 4: the note on the resampling, with the held-out error per quantity.
fn resample_note(
    src: &TableSource,
    polar: &FluxMap,
    rsm: &Resampler,
    conv: BetaConvention,
    pole_pairs: u32,
    id_axis: &Axis,
    iq_axis: &Axis,
) -> Note {
    let mut parts = Vec::new();
    if let Some(w) = held_out(polar, rsm, conv, pole_pairs) {
        for (k, (name, unit)) in [("psi_d", "Vs"), ("psi_q", "Vs"), ("torque", "Nm")]
            .iter()
            .enumerate()
        {
            if k == 2 && polar.torque.is_none() {
                continue;
            }
            let (e, m) = w[k];
            let pct = if m > 0.0 { 100.0 * e / m } else { 0.0 };
            parts.push(format!("{name} {} {unit} ({} % of max)", g(e), g(pct)));
        }
    }
    let held = if parts.is_empty() {
        "no held-out check (it needs 3 or more nodes along I or beta)".to_string()
    } else {
        format!(
            "held-out error (the resampling of every other node, at the nodes left out: an \
             upper estimate of its error at full resolution): {}",
            parts.join(", ")
        )
    };
    let (i0, i1, ni) = rsm.i_axis;
    let (b0, b1, nb) = rsm.b_axis;
    let how = if rsm.origin {
        "cubic splines (not-a-knot) in beta, then in I from the no-load point with the slope \
         of one gradient fitted to every beta (C1 in the (id, iq) plane, the no-load point \
         exact), the slopes in I changed where that cubic could overshoot between the file's \
         current steps (Fritsch-Carlson, decided on the mean over the positions)"
    } else {
        "cubic splines (not-a-knot) in beta, then in I, the slopes in I changed where that \
         cubic could overshoot between the file's current steps (Fritsch-Carlson, decided on \
         the mean over the positions)"
    };
    Note {
        file: Some(src.file.clone()),
        line: None,
        message: format!(
            "resampled the (I, beta) grid ({ni} x {nb} nodes, I = {}..{} A, beta = {}..{} deg) \
             onto id = {}..{} A ({} nodes) x iq = {}..{} A ({} nodes) by {how}; the torque is \
             1.5 p (psi_d iq - psi_q id) of the resampled flux plus the resampled residual of \
             the file's torque against its own flux (so the identity holds as well as at the \
             file's nodes); {held}",
            g(i0),
            g(i1),
            g(b0.to_degrees()),
            g(b1.to_degrees()),
            g(id_axis.start),
            g(id_axis.end()),
            id_axis.len,
            g(iq_axis.start),
            g(iq_axis.end()),
            iq_axis.len
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(start: f64, step: f64, len: usize) -> Axis {
        Axis {
            name: "x".into(),
            unit: "A",
            start,
            step,
            len,
        }
    }

    /// A smooth function of (id, iq) sampled on an (I, beta) grid with an I = 0 row is
    /// resampled exactly where it is a quadratic, and C1 at the origin.
    #[test]
    fn quadratics_in_the_plane_are_resampled_exactly() {
        let f = |id: f64, iq: f64| 0.16 + 1.2e-3 * id + 2e-4 * iq - 3e-6 * id * iq + 1e-6 * iq * iq;
        let conv = BetaConvention::Femag;
        let (ia, ba) = (
            axis(0.0, 50.0, 5),
            axis((-90f64).to_radians(), 15f64.to_radians(), 7),
        );
        let mut grid = Grid3::zeros("psi_d", "Vs", [5, 7, 1]);
        for a in 0..5 {
            for b in 0..7 {
                let (id, iq) = conv.to_dq(ia.node(a), ba.node(b));
                grid.set(a, b, 0, f(id, iq));
            }
        }
        let r = Resampler::new(&ia, &ba, conv, true);
        for (id, iq) in [
            (0.0, 0.0),
            (-5.0, 3.0),
            (-20.0, 40.0),
            (-100.0, 100.0),
            (0.0, 180.0),
        ] {
            let (i, beta) = polar_of(conv, &ba, 1e-12, id, iq);
            let beta = if i == 0.0 { ba.start } else { beta };
            let v = apply(&r.weights(i, beta), &grid, 0);
            // exact along I (a quadratic in I at fixed beta); in beta a quadratic in sin,
            // cos, splined at 15 deg steps
            assert!(
                (v - f(id, iq)).abs() < 2e-5,
                "({id}, {iq}): {v} vs {}",
                f(id, iq)
            );
        }
    }
}
