//! Building and measuring the candidate representations of a [`Field`].

use super::cost;
use super::{fmt_for, harmonics_of, unflatten, Choice, Field, Options};
use crate::ir::{Format, TableError, TableRepr};
use crate::model::spectral;
use crate::model::spline::Derivative;
use crate::model::Axis;
use std::f64::consts::TAU;

/// A representation, dequantized, for evaluation in f64 (exactly what the stored numbers
/// mean; the fixed-point arithmetic that evaluates them at run time is a separate error).
#[derive(Clone, Debug)]
enum Eval {
    /// Values at the nodes of `axes` x `m` angle positions over `2pi/period` (`m == 1`:
    /// no angle axis), node-major, the angle fastest; linear interpolation in every
    /// direction.
    Grid {
        axes: Vec<Axis>,
        m: usize,
        period: u32,
        vals: Vec<f64>,
    },
    /// Per node of `axes`, a series in the spectral layout of `n` samples.
    Fourier {
        axes: Vec<Axis>,
        coef: Vec<Vec<f64>>,
    },
}

fn pos(a: &Axis, x: f64) -> (usize, f64) {
    if a.len < 2 {
        return (0, 0.0);
    }
    let p = ((x - a.start) / a.step).clamp(0.0, (a.len - 1) as f64);
    let i = (p.floor() as usize).min(a.len - 2);
    (i, p - i as f64)
}

/// Bilinear (or linear) weights of the corners of the cell holding `x`: (flat node index,
/// weight).
fn corners(axes: &[Axis], x: &[f64]) -> Vec<(usize, f64)> {
    let n = axes.len();
    let loc: Vec<(usize, f64)> = axes.iter().zip(x).map(|(a, &v)| pos(a, v)).collect();
    let mut out = vec![];
    for c in 0..1usize << n {
        let mut w = 1.0;
        let mut idx = 0;
        for k in 0..n {
            let (i, f) = loc[k];
            let (node, wk) = if c >> k & 1 == 1 {
                ((i + 1).min(axes[k].len - 1), f)
            } else {
                (i, 1.0 - f)
            };
            w *= wk;
            idx = idx * axes[k].len + node;
        }
        out.push((idx, w));
    }
    out
}

/// The angle cell of a grid of `m` positions over `2pi/period` holding `phi`: (the
/// position below, the one above, the fraction between them).
fn angle_cell(m: usize, period: u32, phi: f64) -> (usize, usize, f64) {
    if m > 1 {
        let p = (phi * period as f64).rem_euclid(TAU) / TAU * m as f64;
        let i = (p.floor() as usize).min(m - 1);
        (i, (i + 1) % m, p - i as f64)
    } else {
        (0, 0, 0.0)
    }
}

/// A grid's value from its corners `tc` (of nonzero weight) and its angle cell.
fn grid_value(vals: &[f64], m: usize, tc: &[(usize, f64)], cell: (usize, usize, f64)) -> f64 {
    let (t0, t1, wt) = cell;
    tc.iter()
        .map(|&(n, w)| {
            let a = vals[n * m + t0];
            let b = vals[n * m + t1];
            w * (a + (b - a) * wt)
        })
        .sum()
}

/// The corners of `x` whose weight is not zero (a point on a node or a cell edge has some
/// of zero weight, which are skipped).
fn weighted_corners(axes: &[Axis], x: &[f64]) -> Vec<(usize, f64)> {
    let mut c = corners(axes, x);
    c.retain(|&(_, w)| w != 0.0);
    c
}

impl Eval {
    /// The representation at the current point whose corners are `tc`
    /// ([`weighted_corners`] of its axes), at angle `phi` whose series basis is `basis`
    /// ([`spectral::basis_at`]).
    fn at_corners(&self, tc: &[(usize, f64)], phi: f64, basis: &[(f64, f64)]) -> f64 {
        match self {
            Eval::Grid {
                m, period, vals, ..
            } => grid_value(vals, *m, tc, angle_cell(*m, *period, phi)),
            Eval::Fourier { coef, .. } => tc
                .iter()
                .map(|&(n, w)| w * spectral::eval_at(&coef[n], basis))
                .sum(),
        }
    }
    /// The series (Fourier) or the angle values (grid) at a current point.
    fn axes(&self) -> &[Axis] {
        match self {
            Eval::Grid { axes, .. } | Eval::Fourier { axes, .. } => axes,
        }
    }
}

/// The node currents of every node of `axes`.
fn node_points(axes: &[Axis]) -> Vec<Vec<f64>> {
    let dims: Vec<usize> = axes.iter().map(|a| a.len).collect();
    let total: usize = dims.iter().product::<usize>().max(1);
    (0..total)
        .map(|n| {
            unflatten(n, &dims)
                .iter()
                .zip(axes)
                .map(|(&i, a)| a.node(i))
                .collect()
        })
        .collect()
}

/// The union of the breakpoints of two grids over the same span, per axis: the points where
/// the difference of two piecewise-multilinear functions on them takes its extremes.
fn union_points(a: &[Axis], b: &[Axis]) -> Vec<Vec<f64>> {
    let per_axis: Vec<Vec<f64>> = a
        .iter()
        .zip(b)
        .map(|(x, y)| {
            let mut v: Vec<f64> = (0..x.len).map(|i| x.node(i)).collect();
            v.extend((0..y.len).map(|i| y.node(i)));
            v.sort_by(f64::total_cmp);
            v.dedup_by(|p, q| (*p - *q).abs() <= 1e-9 * (1.0 + q.abs()));
            v
        })
        .collect();
    let dims: Vec<usize> = per_axis.iter().map(|v| v.len()).collect();
    let total: usize = dims.iter().product::<usize>().max(1);
    (0..total)
        .map(|n| {
            unflatten(n, &dims)
                .iter()
                .zip(&per_axis)
                .map(|(&i, v)| v[i])
                .collect()
        })
        .collect()
}

/// The angles where a representation is measured at the current nodes: the FEA's own
/// samples and two angles in every FEA step, at 0.4 and 0.7 of it (off the nodes of every
/// grid candidate, whose positions are 1, 2, 3 or 4 times the FEA's).
pub(super) fn test_angles(n: usize) -> Vec<f64> {
    if n < 2 {
        return vec![0.0];
    }
    let mut v: Vec<f64> = (0..n).map(|c| TAU * c as f64 / n as f64).collect();
    for off in [0.4, 0.7] {
        v.extend((0..n).map(|c| TAU * (c as f64 + off) / n as f64));
    }
    v
}

/// The multipliers of each coefficient of a series of `n` samples at angle `phi` (the
/// layout of [`spectral`]): `eval(c, phi) = sum_j c[j] row[j]`.
pub(super) fn basis_row(n: usize, phi: f64) -> Vec<f64> {
    (0..n)
        .map(|j| {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            spectral::eval(&e, phi)
        })
        .collect()
}

/// Max and RMS of |repr - model| at the model's current nodes and the [`test_angles`]: at
/// the FEA samples and between them, where the model is its band-limited series. At the
/// first difference beyond `stop` the measurement ends: the max returned is then that
/// difference (beyond `stop`, as the whole max would be) and the RMS is meaningless (the
/// search stops at the budget for candidates that fail it; `f64::INFINITY` measures all).
fn node_errors(e: &Eval, f: &Field, stop: f64) -> (f64, f64) {
    let (mut mx, mut ss, mut cnt) = (0.0f64, 0.0, 0usize);
    let want = f.model_at_test_angles();
    let angles = test_angles(f.theta.len);
    let na = angles.len();
    match e {
        Eval::Fourier { axes, coef } => fourier_differences(axes, coef, f, |d| {
            mx = mx.max(d.abs());
            ss += d * d;
            cnt += 1;
            d.abs() <= stop || d.is_nan()
        }),
        Eval::Grid {
            axes,
            m,
            period,
            vals,
        } => {
            let cells: Vec<_> = angles
                .iter()
                .map(|&phi| angle_cell(*m, *period, phi))
                .collect();
            'nodes: for (node, x) in node_points(&f.axes).iter().enumerate() {
                let tc = weighted_corners(axes, x);
                for (a, &cell) in cells.iter().enumerate() {
                    let d = grid_value(vals, *m, &tc, cell) - want[node * na + a];
                    mx = mx.max(d.abs());
                    ss += d * d;
                    cnt += 1;
                    if d.abs() > stop {
                        break 'nodes;
                    }
                }
            }
        }
    }
    (mx, (ss / cnt.max(1) as f64).sqrt())
}

/// The differences of a Fourier representation (`coef` on `axes`) from the model at every
/// current node and test angle of `f`, node-major, handed to `visit` until it returns false.
fn fourier_differences(
    axes: &[Axis],
    coef: &[Vec<f64>],
    f: &Field,
    mut visit: impl FnMut(f64) -> bool,
) {
    let want = f.model_at_test_angles();
    let na = test_angles(f.theta.len).len();
    // the series at a node point is a weighted sum of the stored nodes' series: sum the
    // coefficients first, then evaluate only the nonzero ones at every angle
    let rows = f.test_basis();
    let n = f.theta.len;
    for (node, x) in node_points(&f.axes).iter().enumerate() {
        let mut c = vec![0.0; n];
        for (k, w) in corners(axes, x) {
            if w != 0.0 {
                for (a, b) in c.iter_mut().zip(&coef[k]) {
                    *a += w * b;
                }
            }
        }
        let nz: Vec<usize> = (0..n).filter(|&j| c[j] != 0.0).collect();
        for a in 0..na {
            let r = &rows[a];
            let v: f64 = nz.iter().map(|&j| c[j] * r[j]).sum();
            if !visit(v - want[node * na + a]) {
                return;
            }
        }
    }
}

/// The most current nodes a field may have for [`between_errors`] to measure it: the
/// spline's weights reach every node, so the cost grows with the square of the node count
/// (a 65 x 65 grid would take minutes); above it the figure is not given.
const BETWEEN_MAX_NODES: usize = 2000;

/// Lattice points per cell and current axis where [`between_errors`] measures (the nodes,
/// the edges' and cells' midpoints among them).
const BETWEEN_STEPS: usize = 4;

/// Max |repr - model| between the field's current nodes, where the model is the C1 spline
/// in current ([`Field::spline_coef_at`]), at every FEA angle sample: `(at the cell
/// midpoints, on the lattice of BETWEEN_STEPS points per cell and axis)` (nodes, edge and
/// cell midpoints included; between the angle samples [`node_errors`] measures). `None`
/// without a current axis of two nodes or more.
fn between_errors(e: &Eval, f: &Field) -> Option<(f64, f64)> {
    if f.axes.iter().all(|a| a.len < 2) || f.coef.len() > BETWEEN_MAX_NODES {
        return None;
    }
    let n = f.theta.len;
    let ops: Vec<Derivative> = f.axes.iter().map(|a| Derivative::new(a.len, 1.0)).collect();
    let angles: Vec<f64> = (0..n).map(|c| TAU * c as f64 / n as f64).collect();
    let rows: Vec<Vec<f64>> = angles.iter().map(|&phi| basis_row(n, phi)).collect();
    let per_axis: Vec<usize> = f
        .axes
        .iter()
        .map(|a| BETWEEN_STEPS * a.len.saturating_sub(1) + 1)
        .collect();
    let total: usize = per_axis.iter().product();
    let (mut mid, mut all) = (0.0f64, 0.0f64);
    for k in 0..total {
        let q = unflatten(k, &per_axis);
        let pos: Vec<f64> = q.iter().map(|&i| i as f64 / BETWEEN_STEPS as f64).collect();
        let is_mid = q
            .iter()
            .zip(&f.axes)
            .all(|(&i, a)| a.len < 2 || i % BETWEEN_STEPS == BETWEEN_STEPS / 2);
        let x: Vec<f64> = f
            .axes
            .iter()
            .zip(&pos)
            .map(|(a, &p)| a.start + p * a.step)
            .collect();
        let want = f.spline_coef_at(&pos, &ops);
        // a Fourier table at the point is its corners' series weighted: the difference of
        // two series, evaluated once per angle
        let diff = match e {
            Eval::Fourier { axes, coef } => {
                let mut c: Vec<f64> = want.iter().map(|v| -v).collect();
                for (j, w) in corners(axes, &x) {
                    if w != 0.0 {
                        for (a, b) in c.iter_mut().zip(&coef[j]) {
                            *a += w * b;
                        }
                    }
                }
                Some(c)
            }
            Eval::Grid { .. } => None,
        };
        // a grid table's corners at the point (its angle cell per angle below)
        let tc = weighted_corners(e.axes(), &x);
        for (r, &phi) in rows.iter().zip(&angles) {
            let d = match &diff {
                Some(c) => c.iter().zip(r).map(|(c, b)| c * b).sum::<f64>(),
                None => {
                    e.at_corners(&tc, phi, &[])
                        - want.iter().zip(r).map(|(c, b)| c * b).sum::<f64>()
                }
            }
            .abs();
            all = all.max(d);
            if is_mid {
                mid = mid.max(d);
            }
        }
    }
    Some((mid, all))
}

/// Max |repr - model| at the points `pts` (current) and the angles of samples `cs`.
fn errors_at(e: &Eval, f: &Field, pts: &[Vec<f64>], cs: impl Iterator<Item = usize>) -> f64 {
    let n = f.theta.len;
    let at: Vec<(f64, Vec<(f64, f64)>)> = cs
        .map(|c| {
            let phi = TAU * c as f64 / n as f64;
            (phi, spectral::basis_at(n, phi))
        })
        .collect();
    let mut mx: f64 = 0.0;
    for x in pts {
        let mc = f.coef_at_current(x);
        let tc = weighted_corners(e.axes(), x);
        for (phi, basis) in &at {
            let v = e.at_corners(&tc, *phi, basis);
            mx = mx.max((v - spectral::eval_at(&mc, basis)).abs());
        }
    }
    mx
}

/// Sum of k^2 times the amplitudes of a series: a bound on its second derivative.
fn curvature(c: &[f64]) -> f64 {
    spectral::orders(c.len())
        .map(|k| (k * k) as f64 * spectral::amplitude(c, k))
        .sum()
}

/// The angle positions of a grid, `m` over one period `2pi/period`, each with its series
/// basis for `n` samples.
fn position_bases(n: usize, m: usize, period: u32) -> Vec<Vec<(f64, f64)>> {
    let span = TAU / period as f64;
    (0..m)
        .map(|p| spectral::basis_at(n, span * p as f64 / m as f64))
        .collect()
}

/// The series `coef` (one per node) at `m` angle positions over `2pi/period`, node-major.
fn sample_all(coef: &[Vec<f64>], m: usize, period: u32) -> Vec<f64> {
    let n = coef.first().map_or(0, Vec::len);
    let bases = position_bases(n, m, period);
    let mut v = Vec::with_capacity(coef.len() * m);
    for c in coef {
        spectral::eval_many(c, &bases, &mut v);
    }
    v
}

/// The unquantized values of a grid candidate: the model on `src`'s current axes at `m`
/// angle positions over one period `2pi/period` of the angle (every harmonic of the field a
/// multiple of `period`). Made once for every storage width tried.
pub(super) struct GridValues {
    m: usize,
    period: u32,
    vals: Vec<f64>,
}

impl GridValues {
    pub(super) fn new(f: &Field, src: &Field, m: usize, period: u32) -> GridValues {
        let n = f.theta.len;
        let m = if n > 1 { m } else { 1 };
        let period = if n > 1 { period.max(1) } else { 1 };
        GridValues {
            m,
            period,
            vals: sample_all(&src.coef, m, period),
        }
    }
}

/// The bytes and the lookup cost of the grid candidate of `src` at `m` angle positions,
/// `bits` wide (what [`grid`] makes, known before it is made).
pub(super) fn grid_shape(
    f: &Field,
    src: &Field,
    m: usize,
    bits: u32,
    o: &Options,
) -> (usize, cost::Lookup) {
    let m = if f.theta.len > 1 { m } else { 1 };
    let dims = src.axes.len() + usize::from(m > 1);
    (
        src.nodes() * m * bits as usize / 8,
        cost::grid(dims, bits, o.mul_64),
    )
}

/// The bytes and the lookup cost of the Fourier candidate of `src` with the harmonics
/// `orders`, `bits` wide (what [`fourier`] makes, known before it is made).
pub(super) fn fourier_shape(
    f: &Field,
    src: &Field,
    orders: &[usize],
    bits: u32,
    o: &Options,
) -> (usize, cost::Lookup) {
    let harmonics = harmonics_of(orders, f.theta.len);
    let values: usize = harmonics
        .iter()
        .map(|h| if h.cos_only { 1 } else { 2 })
        .sum();
    (
        src.nodes() * (16 + values * bits as usize) / 8,
        cost::fourier(src.axes.len(), &harmonics, bits, o.mul_64),
    )
}

/// The grid candidate of the values `gv` of `src`, `bits` wide.
pub(super) fn grid(
    f: &Field,
    src: &Field,
    gv: &GridValues,
    bits: u32,
    o: &Options,
    full: bool,
) -> Choice {
    let n = f.theta.len;
    let (m, period, vals) = (gv.m, gv.period, &gv.vals);
    let span = TAU / period as f64;
    let nodes = src.nodes();
    let (lo, hi) = min_max(vals);
    let fmt = fmt_for(bits, lo, hi);
    let raw: Vec<i64> = vals.iter().map(|&v| fmt.quantize(v)).collect();
    let deq: Vec<f64> = raw.iter().map(|&r| fmt.to_f64(r)).collect();
    let e = Eval::Grid {
        axes: src.axes.clone(),
        m,
        period,
        vals: deq.clone(),
    };
    // measured in full when finishing, and for what may be the fallback (a grid at the FEA's
    // positions, chosen by its error when nothing passes); otherwise up to the budget
    let fallback = m == 1 || m * period as usize == n;
    let stop = if full || fallback {
        f64::INFINITY
    } else {
        o.tables_percent / 100.0 * f.max_abs()
    };
    let (node_max, node_rms) = node_errors(&e, f, stop);
    // Sound bound: at the union of both current grids (the difference is multilinear in
    // current between them), the angle values' error plus the chord error of the series.
    let mut bound: f64 = 0.0;
    let pts = if full {
        union_points(&f.axes, &src.axes)
    } else {
        vec![]
    };
    let bases = if full {
        position_bases(n, m, period)
    } else {
        vec![]
    };
    for x in pts {
        let mc = f.coef_at_current(&x);
        let tc = corners(e.axes(), &x);
        let chord = if m > 1 {
            (span / m as f64).powi(2) / 8.0 * curvature(&mc)
        } else {
            0.0
        };
        for (p, basis) in bases.iter().enumerate() {
            let v: f64 = tc.iter().map(|&(k, w)| w * deq[k * m + p]).sum();
            let d = (v - spectral::eval_at(&mc, basis)).abs();
            bound = bound.max(d + chord);
        }
    }
    // Held out: every other angle sample (a grid at half the positions), every other node.
    let held_out_theta = if !full {
        None
    } else if n > 1 && m % 2 == 0 && m * period as usize == n {
        // A grid at the FEA's own angles: the same grid on the even ones.
        // (the values at the even positions: the series at the same angles)
        let half: Vec<f64> = (0..nodes)
            .flat_map(|node| (0..m / 2).map(move |p| vals[node * m + 2 * p]))
            .collect();
        let h = Eval::Grid {
            axes: src.axes.clone(),
            m: m / 2,
            period,
            vals: half,
        };
        Some(errors_at(&h, f, &node_points(&f.axes), (1..n).step_by(2)))
    } else if n > 1 && n.is_multiple_of(2) {
        // A grid resampled from the series: the series refitted from the even samples.
        let reduced = refit_even_samples(src);
        let h = Eval::Grid {
            axes: src.axes.clone(),
            m,
            period,
            vals: sample_all(&reduced, m, period),
        };
        Some(errors_at(&h, f, &node_points(&f.axes), (1..n).step_by(2)))
    } else {
        None
    };
    let held_out_current = if !full {
        None
    } else {
        held_out_nodes(f, |g| Eval::Grid {
            axes: g.axes.clone(),
            m,
            period,
            vals: sample_all(&g.coef, m, period),
        })
    };
    let between = if full { between_errors(&e, f) } else { None };
    let dims = src.axes.len() + usize::from(m > 1);
    let desc = format!(
        "grid {} x {}, {}-bit{}",
        dims_text(&src.axes),
        if m > 1 && period > 1 {
            format!("{m} angles per 1/{period} turn")
        } else if m > 1 {
            format!("{m} angles")
        } else {
            "no angle".to_string()
        },
        bits,
        coarse_text(f, src)
    );
    Choice {
        repr: TableRepr::Grid { fmt, raw },
        axes: src.axes.clone(),
        theta: (m > 1).then_some(super::GridAngle {
            offset: f.theta.offset,
            period,
            len: m,
        }),
        error: TableError {
            bound: bound.max(node_max),
            node_max,
            node_rms,
            held_out_theta,
            held_out_current,
            midpoint_max: between.map(|b| b.0),
            between_max: between.map(|b| b.1),
            max_abs: f.max_abs(),
        },
        desc,
        cost: cost::grid(dims, bits, o.mul_64),
        considered: vec![],
    }
}

/// The series at every node refitted from the even samples only (a DFT of half the
/// samples, embedded in the full layout): what the angle hold-out sees.
fn refit_even_samples(src: &Field) -> Vec<Vec<f64>> {
    let n = src.theta.len;
    src.coef
        .iter()
        .map(|c| {
            let even: Vec<f64> = (0..n / 2)
                .map(|p| spectral::eval(c, TAU * (2 * p) as f64 / n as f64))
                .collect();
            let h = spectral::dft(&even);
            // harmonic k of the half-rate series is harmonic k of the full one
            let mut full = vec![0.0; n];
            for k in spectral::orders(n / 2) {
                let (a, b) = spectral::pair(&h, k);
                if k == 0 {
                    full[0] = a;
                } else if 2 * k < n {
                    full[2 * k - 1] = a;
                    full[2 * k] = b;
                }
            }
            full
        })
        .collect()
}

/// Every other current node held out: the representation built by `make` from the field
/// restricted to the even nodes (a grid of twice the step), measured at the odd nodes inside
/// the kept span. `None` when an axis has fewer than three nodes.
fn held_out_nodes(f: &Field, make: impl Fn(&Field) -> Eval) -> Option<f64> {
    if f.axes.iter().any(|a| a.len < 3) {
        return None;
    }
    let axes: Vec<Axis> = f
        .axes
        .iter()
        .map(|a| Axis {
            step: 2.0 * a.step,
            len: a.len.div_ceil(2),
            ..a.clone()
        })
        .collect();
    let dims: Vec<usize> = axes.iter().map(|a| a.len).collect();
    let fdims: Vec<usize> = f.axes.iter().map(|a| a.len).collect();
    let total: usize = dims.iter().product();
    let coef = (0..total)
        .map(|n| {
            let idx = unflatten(n, &dims);
            let mut flat = 0;
            for (k, &i) in idx.iter().enumerate() {
                flat = flat * fdims[k] + 2 * i;
            }
            f.coef[flat].clone()
        })
        .collect();
    let g = Field {
        axes: axes.clone(),
        coef,
        cache: Default::default(),
        ..f.clone()
    };
    let e = make(&g);
    // odd nodes (on at least one axis) inside the kept span
    let pts: Vec<Vec<f64>> = node_points(&f.axes)
        .into_iter()
        .enumerate()
        .filter(|(n, x)| {
            let idx = unflatten(*n, &fdims);
            idx.iter().any(|i| i % 2 == 1)
                && x.iter()
                    .zip(&axes)
                    .all(|(v, a)| *v <= a.end() + 1e-9 * a.step)
        })
        .map(|(_, x)| x)
        .collect();
    if pts.is_empty() {
        return None;
    }
    Some(errors_at(&e, f, &pts, 0..f.theta.len))
}

/// Candidate harmonic sets for `src`: harmonics by descending largest amplitude over the
/// nodes; the shortest prefix whose truncation error at the samples is within `limit`, and
/// the next two (they leave room for coarser storage).
pub(super) fn harmonic_sets(src: &Field, limit: f64) -> Vec<Vec<usize>> {
    let n = src.theta.len;
    let mut order: Vec<(usize, f64)> = spectral::orders(n)
        .filter(|&k| k > 0)
        .map(|k| {
            (
                k,
                src.coef
                    .iter()
                    .map(|c| spectral::amplitude(c, k))
                    .fold(0.0, f64::max),
            )
        })
        .filter(|(_, a)| *a > 0.0)
        .collect();
    order.sort_by(|x, y| y.1.total_cmp(&x.1).then(x.0.cmp(&y.0)));
    // The truncation error at the samples, kept incrementally: per node the residual of the
    // series less its mean and the harmonics kept so far (O(nodes n) per harmonic added,
    // where re-evaluating every truncated series would be O(nodes n^2)).
    // the cosine and sine of every multiple of 2pi/n, by its residue mod n
    let trig: Vec<(f64, f64)> = (0..n)
        .map(|r| {
            let ph = std::f64::consts::TAU * r as f64 / n as f64;
            (ph.cos(), ph.sin())
        })
        .collect();
    let harmonic_at = |c: &[f64], k: usize, m: usize| -> f64 {
        let (a, b) = spectral::pair(c, k);
        let (cos, sin) = trig[(k * m) % n];
        a * cos + b * sin
    };
    let bases = spectral::sample_bases(n);
    let mut residual: Vec<Vec<f64>> = src
        .coef
        .iter()
        .map(|c| {
            spectral::samples_at(c, &bases)
                .iter()
                .map(|v| v - c[0])
                .collect()
        })
        .collect();
    let residual_max = |r: &[Vec<f64>]| r.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let trunc_err = |keep: &[usize]| -> f64 {
        let mut mx: f64 = 0.0;
        for c in &src.coef {
            let t = spectral::truncate(c, keep);
            let (st, sc) = (
                spectral::samples_at(&t, &bases),
                spectral::samples_at(c, &bases),
            );
            for (a, b) in st.iter().zip(sc) {
                mx = mx.max((a - b).abs());
            }
        }
        mx
    };
    let mut sets = vec![];
    let mut keep = vec![0usize];
    let mut found = None;
    for (i, (k, _)) in order.iter().enumerate() {
        if found.is_none() && residual_max(&residual) <= limit {
            found = Some(i);
        }
        for (r, c) in residual.iter_mut().zip(&src.coef) {
            for (m, v) in r.iter_mut().enumerate() {
                *v -= harmonic_at(c, *k, m);
            }
        }
        if let Some(f0) = found {
            if i >= f0 + 3 {
                break;
            }
            let mut s = keep.clone();
            s.sort_unstable();
            sets.push(s);
        }
        keep.push(*k);
    }
    if found.is_none() || sets.len() < 3 {
        let mut s = keep.clone();
        s.sort_unstable();
        if trunc_err(&s) <= limit || found.is_none() {
            sets.push(s);
        }
    }
    sets.dedup();
    // more than 8 harmonics is never smaller than a grid at these sizes
    sets.retain(|s| s.len() <= 9);
    sets
}

/// The Fourier candidate: the harmonics `orders` of `src` at every node, mean 16 bits,
/// harmonics `bits` wide, with a scale that keeps every corner sum within 32 bits.
pub(super) fn fourier(
    f: &Field,
    src: &Field,
    orders: &[usize],
    bits: u32,
    o: &Options,
    full: bool,
) -> Choice {
    let n = f.theta.len;
    let harmonics = harmonics_of(orders, n);
    let nodes = src.nodes();
    let means: Vec<f64> = src.coef.iter().map(|c| c[0]).collect();
    let (mlo, mhi) = min_max(&means);
    let mean_fmt = fmt_for(16, mlo, mhi);
    let mut hmax: f64 = 0.0;
    let mut smax: f64 = 0.0;
    for c in &src.coef {
        let mut s = c[0].abs();
        for h in &harmonics {
            let (a, b) = spectral::pair(c, h.k as usize);
            hmax = hmax.max(a.abs()).max(b.abs());
            s += a.abs() + b.abs();
        }
        smax = smax.max(s);
    }
    // Harmonic scale: fits `bits`, and the corner sum mean * 2^(fh+15-fm) + sum h * basis
    // stays below 2^31 (with a margin of one LSB of the mean per node).
    let fit = fmt_for(bits, -hmax, hmax).frac;
    let limit = if smax > 0.0 {
        ((1u64 << 31) as f64 / (1.02 * smax + mean_fmt.lsb()))
            .log2()
            .floor() as i32
            - 15
    } else {
        fit
    };
    let fh = fit.min(limit).max(mean_fmt.frac - 15);
    let harm_fmt = Format::new(bits, fh);
    let rec = 1 + harmonics
        .iter()
        .map(|h| if h.cos_only { 1 } else { 2 })
        .sum::<usize>();
    let mut raw = Vec::with_capacity(nodes * rec);
    let mut deq = Vec::with_capacity(nodes);
    for c in &src.coef {
        let mut d = vec![0.0; n];
        let m = mean_fmt.quantize(c[0]);
        raw.push(m);
        d[0] = mean_fmt.to_f64(m);
        for h in &harmonics {
            let k = h.k as usize;
            let (a, b) = spectral::pair(c, k);
            let ra = harm_fmt.quantize(a);
            raw.push(ra);
            if h.cos_only {
                d[n - 1] = harm_fmt.to_f64(ra);
            } else {
                let rb = harm_fmt.quantize(b);
                raw.push(rb);
                d[2 * k - 1] = harm_fmt.to_f64(ra);
                d[2 * k] = harm_fmt.to_f64(rb);
            }
        }
        deq.push(d);
    }
    let e = Eval::Fourier {
        axes: src.axes.clone(),
        coef: deq.clone(),
    };
    let stop = if full {
        f64::INFINITY
    } else {
        o.tables_percent / 100.0 * f.max_abs()
    };
    let (node_max, node_rms) = node_errors(&e, f, stop);
    // Sound bound: at the union current grid, the amplitudes of the coefficient differences.
    let mut bound: f64 = 0.0;
    let pts = if full {
        union_points(&f.axes, &src.axes)
    } else {
        vec![]
    };
    for x in pts {
        let mc = f.coef_at_current(&x);
        let mut rc = vec![0.0; n];
        for (k, w) in corners(&src.axes, &x) {
            for (r, v) in rc.iter_mut().zip(&deq[k]) {
                *r += w * v;
            }
        }
        let diff: Vec<f64> = rc.iter().zip(&mc).map(|(a, b)| a - b).collect();
        let b: f64 = spectral::orders(n)
            .map(|k| spectral::amplitude(&diff, k))
            .sum();
        bound = bound.max(b);
    }
    let held_out_theta = if full {
        held_out_fourier_theta(src, f, orders)
    } else {
        None
    };
    let held_out_current = if !full {
        None
    } else {
        held_out_nodes(f, |g| Eval::Fourier {
            axes: g.axes.clone(),
            coef: g
                .coef
                .iter()
                .map(|c| spectral::truncate(c, orders))
                .collect(),
        })
    };
    let between = if full { between_errors(&e, f) } else { None };
    let ks: Vec<String> = orders.iter().map(|k| k.to_string()).collect();
    let desc = format!(
        "Fourier in theta, harmonics {{{}}}, on {}, mean 16-bit, harmonics {}-bit{}",
        ks.join(","),
        dims_text(&src.axes),
        bits,
        coarse_text(f, src)
    );
    let repr = TableRepr::Fourier {
        harmonics: harmonics.clone(),
        origin: f.theta.offset,
        mean_fmt,
        harm_fmt,
        raw,
    };
    Choice {
        cost: cost::fourier(src.axes.len(), &harmonics, bits, o.mul_64),
        repr,
        axes: src.axes.clone(),
        theta: None,
        error: TableError {
            bound: bound.max(node_max),
            node_max,
            node_rms,
            held_out_theta,
            held_out_current,
            midpoint_max: between.map(|b| b.0),
            between_max: between.map(|b| b.1),
            max_abs: f.max_abs(),
        },
        desc,
        considered: vec![],
    }
}

/// The harmonics `orders` fitted by least squares to the even samples of every node, and
/// measured at the odd ones. `None` when the even samples cannot tell two of the harmonics
/// apart (they alias onto each other) or there are too few samples.
fn held_out_fourier_theta(src: &Field, f: &Field, orders: &[usize]) -> Option<f64> {
    let n = src.theta.len;
    if n < 4 || n % 2 == 1 {
        return None;
    }
    // Columns of the design matrix over the even samples.
    let mut cols: Vec<(usize, bool)> = vec![];
    for &k in orders {
        cols.push((k, false));
        if k > 0 && 2 * k != n {
            cols.push((k, true));
        }
    }
    let rows: Vec<f64> = (0..n / 2)
        .map(|p| TAU * (2 * p) as f64 / n as f64)
        .collect();
    if cols.len() > rows.len() {
        return None;
    }
    let basis = |k: usize, sin: bool, phi: f64| {
        if sin {
            (k as f64 * phi).sin()
        } else {
            (k as f64 * phi).cos()
        }
    };
    // Normal equations A^T A c = A^T y, solved by Gaussian elimination; singular -> None.
    let m = cols.len();
    let mut ata = vec![vec![0.0; m]; m];
    for (i, &(ki, si)) in cols.iter().enumerate() {
        for (j, &(kj, sj)) in cols.iter().enumerate() {
            ata[i][j] = rows
                .iter()
                .map(|&p| basis(ki, si, p) * basis(kj, sj, p))
                .sum();
        }
    }
    let scale = ata
        .iter()
        .map(|r| r.iter().fold(0.0f64, |a, b| a.max(b.abs())))
        .fold(0.0, f64::max);
    let lu = factor(ata, 1e-9 * scale)?;
    let mut worst: f64 = 0.0;
    let fdims: Vec<usize> = f.axes.iter().map(|a| a.len).collect();
    let _ = fdims;
    for (node, c) in src.coef.iter().enumerate() {
        let y: Vec<f64> = rows.iter().map(|&p| spectral::eval(c, p)).collect();
        let aty: Vec<f64> = cols
            .iter()
            .map(|&(k, s)| rows.iter().zip(&y).map(|(&p, v)| basis(k, s, p) * v).sum())
            .collect();
        let x = lu.solve(aty);
        for q in (1..n).step_by(2) {
            let phi = TAU * q as f64 / n as f64;
            let v: f64 = cols
                .iter()
                .zip(&x)
                .map(|(&(k, s), a)| a * basis(k, s, phi))
                .sum();
            worst = worst.max((v - spectral::eval(c, phi)).abs());
        }
        let _ = node;
    }
    Some(worst)
}

struct Lu {
    a: Vec<Vec<f64>>,
    perm: Vec<usize>,
}

fn factor(mut a: Vec<Vec<f64>>, tiny: f64) -> Option<Lu> {
    let n = a.len();
    let mut perm: Vec<usize> = (0..n).collect();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() <= tiny {
            return None;
        }
        a.swap(c, p);
        perm.swap(c, p);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            a[r][c] = f;
            for k in c + 1..n {
                a[r][k] -= f * a[c][k];
            }
        }
    }
    Some(Lu { a, perm })
}

impl Lu {
    fn solve(&self, b: Vec<f64>) -> Vec<f64> {
        let n = b.len();
        let mut y: Vec<f64> = self.perm.iter().map(|&p| b[p]).collect();
        for r in 0..n {
            for k in 0..r {
                y[r] -= self.a[r][k] * y[k];
            }
        }
        for r in (0..n).rev() {
            for k in r + 1..n {
                y[r] -= self.a[r][k] * y[k];
            }
            y[r] /= self.a[r][r];
        }
        y
    }
}

/// Coarser uniform grids over the same spans: per axis every length from 2 up to one less
/// than the field's (at most 12 per axis, the ones nearest the field's first), combined.
pub(super) fn coarser_grids(axes: &[Axis]) -> Vec<Vec<Axis>> {
    let options: Vec<Vec<Axis>> = axes
        .iter()
        .map(|a| {
            let mut v = vec![a.clone()];
            let mut lens: Vec<usize> = (2..a.len).rev().collect();
            lens.truncate(12);
            // CHOICE: an axis of more than 24 nodes gets 6 coarser lengths spaced by about
            // 3/4 (every length of a long axis would make hundreds of grids, each evaluated
            // at full size: the search would dominate the compile of a JMAG-RT-size map)
            if a.len > 24 {
                lens.clear();
                let mut l = a.len;
                while lens.len() < 6 {
                    l = ((l as f64) * 0.75).round() as usize;
                    if l < 2 {
                        break;
                    }
                    lens.push(l);
                }
            }
            for l in lens {
                v.push(Axis {
                    step: (a.end() - a.start) / (l - 1) as f64,
                    len: l,
                    ..a.clone()
                });
            }
            v
        })
        .collect();
    let mut out = vec![];
    let dims: Vec<usize> = options.iter().map(|v| v.len()).collect();
    let total: usize = dims.iter().product();
    for n in 1..total {
        let idx = unflatten(n, &dims);
        out.push(
            idx.iter()
                .zip(&options)
                .map(|(&i, v)| v[i].clone())
                .collect(),
        );
    }
    out
}

fn dims_text(axes: &[Axis]) -> String {
    axes.iter()
        .map(|a| format!("{} {}", a.len, a.name))
        .collect::<Vec<_>>()
        .join(" x ")
}

fn coarse_text(f: &Field, src: &Field) -> String {
    if f.axes == src.axes {
        String::new()
    } else {
        let steps: Vec<String> = src
            .axes
            .iter()
            .map(|a| format!("{} step {:.4} {}", a.name, a.step, a.unit))
            .collect();
        format!(" (coarser current grid: {})", steps.join(", "))
    }
}

fn min_max(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
            (l.min(x), h.max(x))
        })
}

/// A one-line description of a representation's storage, for emitted comments.
pub(crate) fn storage_note(r: &TableRepr) -> String {
    match r {
        TableRepr::Grid { fmt, raw } => format!("{} values as {}", raw.len(), fmt.q()),
        TableRepr::Fourier {
            harmonics,
            mean_fmt,
            harm_fmt,
            raw,
            ..
        } => {
            let ks: Vec<String> = harmonics
                .iter()
                .map(|h| {
                    if h.cos_only {
                        format!("{} (cos)", h.k)
                    } else {
                        h.k.to_string()
                    }
                })
                .collect();
            format!(
                "{} records [mean as {}, harmonics {} as {}]",
                raw.len() / r.record(),
                mean_fmt.q(),
                ks.join(", "),
                harm_fmt.q()
            )
        }
    }
}

/// Whether the error of the field resampled on `src`'s axes (exact numbers, every
/// harmonic) at the field's nodes and test angles exceeds `limit` (that error is a lower
/// bound of every representation on that grid); stops at the first point beyond it.
pub(super) fn resample_exceeds(f: &Field, src: &Field, limit: f64) -> bool {
    let mut over = false;
    fourier_differences(&src.axes, &src.coef, f, |d| {
        over = d.abs() > limit;
        !over
    });
    over
}
