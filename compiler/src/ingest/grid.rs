//! From rows to a [`FluxMap`], independent of the file format: snap the current jitter to
//! uniform grids, group the rows into operating points, resolve duplicate points and check
//! that every grid node is present. The angle axis (its sequence, grid and repeated
//! period-end position) is `angles.rs`'s.

use crate::error::{Diagnostic, Note, Result};
use crate::model::{AngleAxis, Axis, FluxMap, Grid3, Source};
use crate::spec::{DuplicateRule, IngestOptions, TableSource, DUPLICATE_AGREEMENT_PCT};
use std::collections::BTreeMap;
use std::path::Path;

/// A column of the file: its header name and 1-based column number.
#[derive(Clone, Debug)]
pub(crate) struct ColRef {
    pub name: String,
    pub index: usize,
}

/// One row in SI units.
#[derive(Clone, Debug)]
pub(crate) struct Sample {
    /// 1-based line in the file.
    pub line: usize,
    /// The point column's text, when the spec names one.
    pub point: Option<String>,
    pub id: f64,
    pub iq: f64,
    /// Electrical angle in rad (frame conversion and offset applied, not wrapped); 0 for a
    /// 2-D map.
    pub theta: f64,
    /// psi_d, psi_q, torque (torque only when `quantities` has 3 entries). In the inductance
    /// form the front end delivers Ld, Lq here and Psi in `extra`; `ingest` converts them.
    pub vals: [f64; 3],
    /// Psi of the inductance form; 0 otherwise.
    pub extra: f64,
}

/// What a front end delivers.
pub(crate) struct RawTable {
    pub rows: Vec<Sample>,
    pub id: ColRef,
    pub iq: ColRef,
    /// `None`: a 2-D map.
    pub theta: Option<ColRef>,
    /// psi_d, psi_q and (optional) torque columns, in that order.
    pub quantities: Vec<ColRef>,
    /// The Psi column of the inductance form (kept for messages about it).
    #[allow(dead_code)]
    pub extra: Option<ColRef>,
}

pub(super) const QUANTITY: [(&str, &str); 3] = [("psi_d", "Vs"), ("psi_q", "Vs"), ("torque", "Nm")];

/// Numbers in messages: up to 6 significant digits, no trailing zeros.
pub(crate) fn g(x: f64) -> String {
    sig(x, 6)
}

/// A grid value fitted from jittery samples, in messages: rounded to the power of ten at or
/// below a hundredth of the snap tolerance `tol` (the fit's own noise lies far below the
/// jitter it snapped), so a start of -2.6e-6 A fitted with a 0.05 A tolerance reads 0.
pub(crate) fn g_fitted(x: f64, tol: f64) -> String {
    if !(tol > 0.0) || !x.is_finite() {
        return g(x);
    }
    let q = 10f64.powf((tol / 100.0).log10().floor());
    g((x / q).round() * q + 0.0)
}

/// Percentages in messages: 3 significant digits.
pub(super) fn pct(x: f64) -> String {
    sig(x, 3)
}

fn sig(x: f64, digits: i32) -> String {
    if x == 0.0 || !x.is_finite() {
        return if x.is_finite() {
            "0".into()
        } else {
            format!("{x}")
        };
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-6..9).contains(&mag) {
        let s = format!("{:.*e}", (digits - 1) as usize, x);
        return match s.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => s,
        };
    }
    let decimals = (digits - 1 - mag).clamp(0, 15) as usize;
    let mut s = format!("{x:.decimals$}");
    if s.contains('.') {
        while s.ends_with('0') {
            s.pop();
        }
        if s.ends_with('.') {
            s.pop();
        }
    }
    if s == "-0" {
        s = "0".into();
    }
    s
}

pub(super) fn deg(x: f64) -> String {
    g(x.to_degrees())
}

/// Round `x` to a multiple of `q`, cleaning the binary residue when `q` is a short decimal
/// (so that -200.009 with q = 0.05 gives exactly -200.0).
pub(super) fn round_to(x: f64, q: f64) -> f64 {
    // `+ 0.0` turns -0.0 (from rounding a small negative value) into 0.0.
    let v = (x / q).round() * q + 0.0;
    for d in 0..=12 {
        let scale = 10f64.powi(d);
        let qs = q * scale;
        if (qs - qs.round()).abs() <= 1e-9 * qs.max(1.0) {
            return (v * scale).round() / scale + 0.0;
        }
    }
    v
}

/// A uniform axis fitted to jittery values, and each value's node.
struct AxisFit {
    axis: Axis,
    node_of: Vec<usize>,
    snapped: usize,
    max_jitter: f64,
    jitter_line: usize,
}

/// How a current axis is named and shown in messages: (id, iq) in A, or (I, beta) with beta
/// shown in deg.
#[derive(Clone, Copy, Debug)]
pub(crate) struct AxisSpec {
    pub name: &'static str,
    pub unit: &'static str,
    /// Multiply an SI value by this to show it in `unit`.
    pub scale: f64,
}

pub(crate) const ID_AXIS: AxisSpec = AxisSpec {
    name: "id",
    unit: "A",
    scale: 1.0,
};
pub(crate) const IQ_AXIS: AxisSpec = AxisSpec {
    name: "iq",
    unit: "A",
    scale: 1.0,
};

/// One current axis being fitted: where its values come from, for messages.
struct AxisCx<'a> {
    file: &'a Path,
    ax: AxisSpec,
    col: &'a ColRef,
    /// The snap tolerance, SI.
    tol: f64,
}

impl AxisCx<'_> {
    /// A value in the axis' display unit.
    fn show(&self, x: f64) -> String {
        g(x * self.ax.scale)
    }

    fn err(&self, line: usize, message: String) -> Diagnostic {
        Diagnostic::input(message)
            .file(self.file)
            .at(line, self.col.index)
            .field(self.col.name.clone())
    }
}

/// Values that lie within twice the tolerance of each other: (min, sum, count, first line in
/// file order), ascending.
type Cluster = (f64, f64, usize, usize);

/// Cluster `vals` (value, line) with tolerance `tol`, fit a uniform axis, snap.
fn fit_axis(
    file: &Path,
    ax: AxisSpec,
    col: &ColRef,
    vals: &[(f64, usize)],
    tol: f64,
) -> Result<AxisFit> {
    let cx = AxisCx { file, ax, col, tol };
    let (name, unit) = (ax.name, ax.unit);
    let clusters = clusters(vals, tol);
    let centers: Vec<f64> = clusters.iter().map(|c| c.1 / c.2 as f64).collect();
    let n = centers.len();
    let first_line = vals.first().map_or(2, |v| v.1);
    if n < 2 {
        return Err(cx.err(
            first_line,
            format!(
                "axis {name} has a single value ({} {unit}); a flux map needs at least 2 values of {name}",
                cx.show(centers.first().copied().unwrap_or(0.0))
            ),
        ));
    }
    if n > MAX_AXIS_NODES {
        return Err(cx.err(
            first_line,
            format!(
                "axis {name} has {n} distinct values, more than {MAX_AXIS_NODES}; is the snap \
                 tolerance {} {unit} too small for the jitter of the file?",
                cx.show(tol)
            ),
        ));
    }
    refuse_strays(&cx, vals, &clusters, &centers)?;
    let (start, step) = uniform_grid(&cx, &clusters, &centers)?;
    let axis = Axis {
        name: name.to_string(),
        unit: "A",
        start,
        step,
        len: n,
    };
    snap_to(&cx, vals, axis)
}

fn clusters(vals: &[(f64, usize)], tol: f64) -> Vec<Cluster> {
    let mut order: Vec<usize> = (0..vals.len()).collect();
    order.sort_by(|&a, &b| vals[a].0.total_cmp(&vals[b].0));
    let mut clusters: Vec<Cluster> = Vec::new();
    for &i in &order {
        let (v, line) = vals[i];
        match clusters.last_mut() {
            Some(c) if v - c.0 <= 2.0 * tol => {
                c.1 += v;
                c.2 += 1;
                c.3 = c.3.min(line);
            }
            _ => clusters.push((v, v, 1, line)),
        }
    }
    clusters
}

/// A value that few rows have, among values that many rows have, is a stray row (often a
/// row whose current was computed at a wrong rotor angle): name it, not the axis.
fn refuse_strays(
    cx: &AxisCx,
    vals: &[(f64, usize)],
    clusters: &[Cluster],
    centers: &[f64],
) -> Result<()> {
    let (name, unit, tol, n) = (cx.ax.name, cx.ax.unit, cx.tol, centers.len());
    let mut counts: Vec<usize> = clusters.iter().map(|c| c.2).collect();
    counts.sort_unstable();
    let median = counts[counts.len() / 2];
    if median < 4 {
        return Ok(());
    }
    let strays: Vec<usize> = (0..n).filter(|&k| clusters[k].2 * 4 <= median).collect();
    if strays.is_empty() || strays.len() * 4 >= n {
        return Ok(());
    }
    let lines: Vec<String> = strays
        .iter()
        .map(|&k| {
            let rows: Vec<String> = vals
                .iter()
                .filter(|(v, _)| (v - centers[k]).abs() <= 2.0 * tol)
                .map(|(_, l)| l.to_string())
                .collect();
            format!("{} {unit} (line {})", cx.show(centers[k]), rows.join(", "))
        })
        .collect();
    Err(cx.err(
        clusters[strays[0]].3,
        format!(
            "stray {name} values: {} appear in at most {} rows while the other {name} \
             values appear in about {median} rows each; check these rows (a rotor angle \
             step that differs from the others makes the currents computed back from the \
             phase currents drift)",
            lines.join("; "),
            strays.iter().map(|&k| clusters[k].2).max().unwrap_or(0)
        ),
    ))
}

/// The uniform grid (start, step) through the cluster centers: every step the typical one
/// within the tolerance, then the least-squares grid, rounded to the tolerance when the
/// rounded grid fits about as well.
fn uniform_grid(cx: &AxisCx, clusters: &[Cluster], centers: &[f64]) -> Result<(f64, f64)> {
    let (name, unit, tol, n) = (cx.ax.name, cx.ax.unit, cx.tol, centers.len());
    let steps: Vec<f64> = centers.windows(2).map(|w| w[1] - w[0]).collect();
    // The typical step: the one most other steps agree with.
    let typical = steps
        .iter()
        .copied()
        .max_by_key(|&s| {
            steps
                .iter()
                .filter(|&&t| (t - s).abs() <= 2.0 * tol)
                .count()
        })
        .unwrap_or(steps[0]);
    let not_uniform = |k: usize, why: String| -> Diagnostic {
        let shown = |xs: &[f64]| {
            xs.iter()
                .map(|&x| cx.show(round_to(x, tol)))
                .collect::<Vec<_>>()
                .join(", ")
        };
        cx.err(
            clusters[k].3,
            format!(
                "axis {name} is not uniform: the values are {} {unit} (steps {} {unit}); {why}; the \
                 grid must be uniform within the snap tolerance {} {unit}",
                shown(centers),
                shown(&steps),
                cx.show(tol)
            ),
        )
    };
    if let Some(k) = steps.iter().position(|&s| (s - typical).abs() > 2.0 * tol) {
        return Err(not_uniform(
            k + 1,
            format!(
                "the step to {} {unit} differs from the typical step {} {unit}",
                cx.show(round_to(centers[k + 1], tol)),
                cx.show(round_to(typical, tol))
            ),
        ));
    }
    // Least-squares start and step.
    let kf: Vec<f64> = (0..n).map(|k| k as f64).collect();
    let km = kf.iter().sum::<f64>() / n as f64;
    let cm = centers.iter().sum::<f64>() / n as f64;
    let sxx: f64 = kf.iter().map(|k| (k - km) * (k - km)).sum();
    let sxy: f64 = kf
        .iter()
        .zip(centers)
        .map(|(k, c)| (k - km) * (c - cm))
        .sum();
    let step = sxy / sxx;
    let start = cm - step * km;
    let off = |s0: f64, h: f64, k: usize| (centers[k] - (s0 + h * k as f64)).abs();
    let residual = |s0: f64, h: f64| (0..n).fold(0.0f64, |m, k| m.max(off(s0, h, k)));
    // The grid rounded to the tolerance is kept only when it fits about as well as the
    // least-squares grid (jitter around round nominal values); a step such as 200/31 A written
    // to 6 decimals keeps its fitted value instead of being rounded to 6.45 A.
    let (s_r, h_r) = (round_to(start, tol), round_to(step, tol));
    let r_ls = residual(start, step);
    let r_round = residual(s_r, h_r);
    if h_r > 0.0 && r_round <= tol && r_round <= (3.0 * r_ls).max(0.1 * tol) {
        return Ok((s_r, h_r));
    }
    if step > 0.0 && r_ls <= tol {
        return Ok((start, step));
    }
    let worst = (0..n)
        .max_by(|&a, &b| off(start, step, a).total_cmp(&off(start, step, b)))
        .unwrap_or(0);
    Err(not_uniform(
        worst,
        format!(
            "{} {unit} is {} {unit} off the best uniform grid {} + k * {} {unit}",
            cx.show(centers[worst]),
            cx.show(off(start, step, worst)),
            cx.show(start),
            cx.show(step)
        ),
    ))
}

/// Each value's node on `axis`, within the snap tolerance, with the jitter snapped.
fn snap_to(cx: &AxisCx, vals: &[(f64, usize)], axis: Axis) -> Result<AxisFit> {
    let (name, unit, tol) = (cx.ax.name, cx.ax.unit, cx.tol);
    let mut node_of = vec![0; vals.len()];
    let (mut snapped, mut max_jitter, mut jitter_line) = (0, 0.0f64, 0);
    for (i, &(v, line)) in vals.iter().enumerate() {
        let k = ((v - axis.start) / axis.step)
            .round()
            .clamp(0.0, (axis.len - 1) as f64) as usize;
        let jitter = (v - axis.node(k)).abs();
        if jitter > tol {
            return Err(cx.err(
                line,
                format!(
                    "{name} = {} {unit} is {} {unit} from the nearest grid node {} {unit}, more than \
                     the snap tolerance {} {unit}",
                    cx.show(v),
                    cx.show(jitter),
                    cx.show(axis.node(k)),
                    cx.show(tol)
                ),
            ));
        }
        if jitter > 1e-9 * tol {
            snapped += 1;
        }
        if jitter > max_jitter {
            max_jitter = jitter;
            jitter_line = line;
        }
        node_of[i] = k;
    }
    Ok(AxisFit {
        axis,
        node_of,
        snapped,
        max_jitter,
        jitter_line,
    })
}

/// The most nodes an axis may have (a larger grid is a unit or tolerance mistake).
const MAX_AXIS_NODES: usize = 2000;

/// Consecutive rows of one operating point.
pub(super) struct Run {
    pub(super) a: usize,
    pub(super) b: usize,
    /// Row indices, file order.
    pub(super) rows: Vec<usize>,
    /// Unwrapped angles, same order.
    pub(super) u: Vec<f64>,
    /// Values per angle node (after the checks: every entry filled).
    pub(super) vals: Vec<[f64; 3]>,
    /// File line per angle node.
    pub(super) lines: Vec<usize>,
}

impl Run {
    fn first_line(&self, t: &RawTable) -> usize {
        t.rows[self.rows[0]].line
    }
    fn last_line(&self, t: &RawTable) -> usize {
        t.rows[self.rows[self.rows.len() - 1]].line
    }
    pub(super) fn describe(&self, t: &RawTable) -> String {
        let lines = if self.rows.len() == 1 {
            format!("line {}", self.first_line(t))
        } else {
            format!("lines {}-{}", self.first_line(t), self.last_line(t))
        };
        match &t.rows[self.rows[0]].point {
            Some(p) => format!("point {p} ({lines})"),
            None => lines,
        }
    }
}

/// A flux map with the file line of every node (indexed like [`Grid3::data`]).
pub(crate) struct Assembled {
    pub map: FluxMap,
    pub notes: Vec<Note>,
    pub lines: Vec<usize>,
}

/// How the operating points of the current grid are named in messages.
pub(super) struct Nodes<'a> {
    axes: [AxisSpec; 2],
    id: &'a Axis,
    iq: &'a Axis,
    /// The snap tolerances the axes were fitted with (SI).
    snaps: [f64; 2],
}

impl Nodes<'_> {
    /// `id = -40 A, iq = 20 A` (or `I = .., beta = .. deg`) of node (a, b).
    pub(super) fn name(&self, a: usize, b: usize) -> String {
        let [ax0, ax1] = self.axes;
        format!(
            "{} = {} {}, {} = {} {}",
            ax0.name,
            g_fitted(self.id.node(a) * ax0.scale, self.snaps[0] * ax0.scale),
            ax0.unit,
            ax1.name,
            g_fitted(self.iq.node(b) * ax1.scale, self.snaps[1] * ax1.scale),
            ax1.unit
        )
    }
}

/// The values and file lines per angle node of each operating point kept.
type Chosen = BTreeMap<(usize, usize), (Vec<[f64; 3]>, Vec<usize>)>;

/// Assemble the flux map. `source` is filled by the caller (file, hash); rows is set here.
/// `axes` names the two current axes and `snaps` gives their snap tolerances (SI).
pub(crate) fn assemble(
    src: &TableSource,
    opts: &IngestOptions,
    t: RawTable,
    mut source: Source,
    axes: [AxisSpec; 2],
    snaps: [f64; 2],
    pole_pairs: u32,
) -> Result<Assembled> {
    let file = src.file.as_path();
    let mut notes = Vec::new();
    source.rows = t.rows.len();
    let (fid, fiq) = current_axes(file, &t, axes, snaps, &mut notes)?;
    let nodes = Nodes {
        axes,
        id: &fid.axis,
        iq: &fiq.axis,
        snaps,
    };
    let mut runs = operating_points(&t, &fid, &fiq);
    let theta = match &t.theta {
        None => {
            for run in &mut runs {
                run.vals = vec![t.rows[run.rows[0]].vals];
                run.lines = vec![t.rows[run.rows[0]].line];
            }
            AngleAxis {
                offset: 0.0,
                len: 1,
            }
        }
        Some(tc) => super::angles::axis(
            src,
            opts.positions,
            pole_pairs,
            &t,
            tc,
            &mut runs,
            &nodes,
            &mut notes,
        )?,
    };
    let chosen = resolve_duplicates(src, &t, &runs, theta.len, &nodes, &mut notes)?;
    let dims = [fid.axis.len, fiq.axis.len, theta.len];
    let (mut grids, lines) = fill(file, &t, &chosen, dims, &nodes)?;
    let torque = if grids.len() == 3 { grids.pop() } else { None };
    let psi_q = grids.pop();
    let psi_d = grids.pop();
    let (Some(psi_d), Some(psi_q)) = (psi_d, psi_q) else {
        return Err(Diagnostic::internal("ingest: flux columns missing").file(file));
    };
    Ok(Assembled {
        map: FluxMap {
            source,
            id: fid.axis,
            iq: fiq.axis,
            theta,
            psi_d,
            psi_q,
            torque,
        },
        notes,
        lines,
    })
}

/// Both current axes, with a note on the jitter snapped.
fn current_axes(
    file: &Path,
    t: &RawTable,
    axes: [AxisSpec; 2],
    snaps: [f64; 2],
    notes: &mut Vec<Note>,
) -> Result<(AxisFit, AxisFit)> {
    let ids: Vec<(f64, usize)> = t.rows.iter().map(|r| (r.id, r.line)).collect();
    let iqs: Vec<(f64, usize)> = t.rows.iter().map(|r| (r.iq, r.line)).collect();
    let fid = fit_axis(file, axes[0], &t.id, &ids, snaps[0])?;
    let fiq = fit_axis(file, axes[1], &t.iq, &iqs, snaps[1])?;
    let [ax0, ax1] = axes;
    if fid.snapped + fiq.snapped > 0 {
        notes.push(Note {
            file: Some(file.to_path_buf()),
            line: Some(if fid.max_jitter >= fiq.max_jitter {
                fid.jitter_line
            } else {
                fiq.jitter_line
            }),
            message: format!(
                "snapped {} of {} {n0} values (largest jitter {} {u0}) and {} {n1} values \
                 (largest {} {u1}) to the grid {n0} = {}..{} {u0} step {}, {n1} = {}..{} {u1} \
                 step {}",
                fid.snapped,
                t.rows.len(),
                g(fid.max_jitter * ax0.scale),
                fiq.snapped,
                g(fiq.max_jitter * ax1.scale),
                g_fitted(fid.axis.start * ax0.scale, snaps[0] * ax0.scale),
                g_fitted(fid.axis.end() * ax0.scale, snaps[0] * ax0.scale),
                g_fitted(fid.axis.step * ax0.scale, snaps[0] * ax0.scale),
                g_fitted(fiq.axis.start * ax1.scale, snaps[1] * ax1.scale),
                g_fitted(fiq.axis.end() * ax1.scale, snaps[1] * ax1.scale),
                g_fitted(fiq.axis.step * ax1.scale, snaps[1] * ax1.scale),
                n0 = ax0.name,
                n1 = ax1.name,
                u0 = ax0.unit,
                u1 = ax1.unit,
            ),
        });
    }
    Ok((fid, fiq))
}

/// Operating points: consecutive rows with the same snapped currents (and point name). In a
/// 2-D map every row is a point.
fn operating_points(t: &RawTable, fid: &AxisFit, fiq: &AxisFit) -> Vec<Run> {
    let mut runs: Vec<Run> = Vec::new();
    for (i, r) in t.rows.iter().enumerate() {
        let (a, b) = (fid.node_of[i], fiq.node_of[i]);
        let same = t.theta.is_some()
            && runs.last().is_some_and(|run| {
                run.a == a && run.b == b && t.rows[run.rows[0]].point == r.point
            });
        if same {
            if let Some(run) = runs.last_mut() {
                run.rows.push(i);
            }
        } else {
            runs.push(Run {
                a,
                b,
                rows: vec![i],
                u: Vec::new(),
                vals: Vec::new(),
                lines: Vec::new(),
            });
        }
    }
    runs
}

/// One set of values per operating point: a point that appears more than once is resolved
/// by `tables.duplicates` (with a note) or refused.
fn resolve_duplicates(
    src: &TableSource,
    t: &RawTable,
    runs: &[Run],
    n_th: usize,
    nodes: &Nodes,
    notes: &mut Vec<Note>,
) -> Result<Chosen> {
    let nq = t.quantities.len();
    let mut by_node: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
    for (k, run) in runs.iter().enumerate() {
        by_node.entry((run.a, run.b)).or_default().push(k);
    }
    let mut chosen: Chosen = BTreeMap::new();
    for (&(a, b), ks) in &by_node {
        if ks.len() == 1 {
            chosen.insert(
                (a, b),
                (runs[ks[0]].vals.clone(), runs[ks[0]].lines.clone()),
            );
            continue;
        }
        let first = &runs[ks[0]];
        let places = ks
            .iter()
            .map(|&k| runs[k].describe(t))
            .collect::<Vec<_>>()
            .join(" and ");
        let times = if ks.len() == 2 {
            "twice".to_string()
        } else {
            format!("{} times", ks.len())
        };
        let (difference, share) = duplicate_difference(t, runs, ks);
        let what = format!(
            "operating point {} appears {times}: {places}; largest difference {difference}",
            nodes.name(a, b),
        );
        let second_line = runs[ks[1]].first_line(t);
        let mean = || {
            let mut m = vec![[0.0; 3]; n_th];
            for &k in ks {
                for (p, v) in runs[k].vals.iter().enumerate() {
                    for q in 0..nq {
                        m[p][q] += v[q] / ks.len() as f64;
                    }
                }
            }
            m
        };
        let (vals, kept, kept_lines) = match src.duplicates {
            DuplicateRule::Agreeing if share > DUPLICATE_AGREEMENT_PCT => {
                return Err(Diagnostic::input(format!(
                    "{what}: more than the {} % within which a repeat counts as the same \
                     point (tables.duplicates = \"agreeing\"); set tables.duplicates to \
                     \"first\", \"last\" or \"mean\" to choose",
                    g(DUPLICATE_AGREEMENT_PCT)
                ))
                .file(&src.file)
                .line(second_line)
                .field("tables.duplicates"));
            }
            DuplicateRule::Agreeing => (
                mean(),
                format!(
                    "they agree within {} % of each quantity's largest value, so used their \
                     mean (tables.duplicates = \"agreeing\"; \"first\", \"last\" or \
                     \"error\" to choose otherwise)",
                    g(DUPLICATE_AGREEMENT_PCT)
                ),
                runs[ks[0]].lines.clone(),
            ),
            DuplicateRule::Error => {
                return Err(Diagnostic::input(format!(
                    "{what}; set tables.duplicates to \"first\", \"last\" or \"mean\" to accept it"
                ))
                .file(&src.file)
                .line(second_line)
                .field("tables.duplicates"));
            }
            DuplicateRule::First => (
                first.vals.clone(),
                format!("kept the first, {}", first.describe(t)),
                first.lines.clone(),
            ),
            DuplicateRule::Last => {
                let last = &runs[ks[ks.len() - 1]];
                (
                    last.vals.clone(),
                    format!("kept the last, {}", last.describe(t)),
                    last.lines.clone(),
                )
            }
            DuplicateRule::Mean => (mean(), "used their mean".to_string(), first.lines.clone()),
        };
        let key = if src.duplicates == DuplicateRule::Agreeing {
            ""
        } else {
            " (tables.duplicates)"
        };
        notes.push(Note {
            file: Some(src.file.clone()),
            line: Some(second_line),
            message: format!("{what}; {kept}{key}"),
        });
        chosen.insert((a, b), (vals, kept_lines));
    }
    Ok(chosen)
}

/// The largest difference of each quantity between the first run `ks[0]` and the others,
/// in its unit and as a share of its largest |value|; and the largest share (percent).
fn duplicate_difference(t: &RawTable, runs: &[Run], ks: &[usize]) -> (String, f64) {
    let nq = t.quantities.len();
    let max_abs: Vec<f64> = (0..nq)
        .map(|q| t.rows.iter().fold(0.0f64, |m, r| m.max(r.vals[q].abs())))
        .collect();
    let first = &runs[ks[0]];
    let mut diff = [0.0f64; 3];
    for &k in &ks[1..] {
        for (p, v) in runs[k].vals.iter().enumerate() {
            for q in 0..nq {
                diff[q] = diff[q].max((v[q] - first.vals[p][q]).abs());
            }
        }
    }
    let rel = |q: usize| {
        if max_abs[q] > 0.0 {
            100.0 * diff[q] / max_abs[q]
        } else {
            0.0
        }
    };
    let share = (0..nq).map(rel).fold(0.0f64, f64::max);
    let text = (0..nq)
        .map(|q| {
            let rel = rel(q);
            format!(
                "{} {} {} ({} % of max)",
                QUANTITY[q].0,
                g(diff[q]),
                QUANTITY[q].1,
                pct(rel)
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    (text, share)
}

/// The grids of psi_d, psi_q (and torque) with the file line of every node; every operating
/// point of the grid must be present.
fn fill(
    file: &Path,
    t: &RawTable,
    chosen: &Chosen,
    dims: [usize; 3],
    nodes: &Nodes,
) -> Result<(Vec<Grid3>, Vec<usize>)> {
    let [n_id, n_iq, n_th] = dims;
    for a in 0..n_id {
        for b in 0..n_iq {
            if !chosen.contains_key(&(a, b)) {
                let th = if t.theta.is_some() {
                    ", at every rotor position"
                } else {
                    ""
                };
                return Err(Diagnostic::input(format!(
                    "missing grid node {}{th}: the file has no rows for this operating point; \
                     every combination of the id and iq grid values must be present",
                    nodes.name(a, b)
                ))
                .file(file));
            }
        }
    }
    let mut grids: Vec<Grid3> = (0..t.quantities.len())
        .map(|q| {
            let unit = QUANTITY[q].1;
            let name = if q == 2 { "T" } else { QUANTITY[q].0 };
            Grid3::zeros(name, if unit == "Vs" { "Vs" } else { "Nm" }, dims)
        })
        .collect();
    let mut lines = vec![0usize; n_id * n_iq * n_th];
    for (&(a, b), (vals, ls)) in chosen {
        for (c, v) in vals.iter().enumerate() {
            for (q, grid) in grids.iter_mut().enumerate() {
                grid.set(a, b, c, v[q]);
            }
        }
        for (c, &l) in ls.iter().enumerate().take(n_th) {
            lines[(a * n_iq + b) * n_th + c] = l;
        }
    }
    Ok((grids, lines))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn number_formatting() {
        assert_eq!(g(-200.0), "-200");
        assert_eq!(g(0.000103), "0.000103");
        assert_eq!(g(259.99999999999997), "260");
        assert_eq!(g(1e300), "1e300");
        assert_eq!(g(-1.5e-9), "-1.5e-9");
        assert_eq!(pct(0.0596963), "0.0597");
        assert_eq!(g(-0.0000001), "-1e-7");
    }

    #[test]
    fn rounding_to_the_tolerance() {
        assert_eq!(round_to(-200.009, 0.05), -200.0);
        assert_eq!(round_to(39.991, 0.05), 40.0);
        assert_eq!(round_to(12.49, 0.025), 12.5);
        assert_eq!(round_to(0.3, 0.1), 0.3);
        assert!(round_to(-0.009, 0.05).is_sign_positive());
    }
}
