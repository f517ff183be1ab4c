//! From rows to a [`FluxMap`], independent of the file format: snap the current and angle
//! jitter to uniform grids, group the rows into operating points, check the angle sequence,
//! drop the repeated period-end position, resolve duplicate points and check that every grid
//! node is present.

use crate::error::{Diagnostic, Note, Result};
use crate::model::{AngleAxis, Axis, FluxMap, Grid3, Source};
use crate::spec::{DuplicateRule, TableSource};
use std::collections::BTreeMap;
use std::f64::consts::TAU;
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

const QUANTITY: [(&str, &str); 3] = [("psi_d", "Vs"), ("psi_q", "Vs"), ("torque", "Nm")];

/// Numbers in messages: up to 6 significant digits, no trailing zeros.
pub(crate) fn g(x: f64) -> String {
    sig(x, 6)
}

/// Percentages in messages: 3 significant digits.
fn pct(x: f64) -> String {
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

fn deg(x: f64) -> String {
    g(x.to_degrees())
}

/// Round `x` to a multiple of `q`, cleaning the binary residue when `q` is a short decimal
/// (so that -200.009 with q = 0.05 gives exactly -200.0).
fn round_to(x: f64, q: f64) -> f64 {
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

/// Cluster `vals` (value, line) with tolerance `tol`, fit a uniform axis, snap.
fn fit_axis(
    file: &Path,
    ax: AxisSpec,
    col: &ColRef,
    vals: &[(f64, usize)],
    tol: f64,
) -> Result<AxisFit> {
    let (name, unit, sc) = (ax.name, ax.unit, ax.scale);
    let show = |x: f64| g(x * sc);
    let mut order: Vec<usize> = (0..vals.len()).collect();
    order.sort_by(|&a, &b| vals[a].0.total_cmp(&vals[b].0));
    // Clusters: (min, sum, count, first line in file order).
    let mut clusters: Vec<(f64, f64, usize, usize)> = Vec::new();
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
    let centers: Vec<f64> = clusters.iter().map(|c| c.1 / c.2 as f64).collect();
    let n = centers.len();
    let list = || {
        centers
            .iter()
            .map(|&c| show(round_to(c, tol)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if n < 2 {
        return Err(Diagnostic::input(format!(
            "axis {name} has a single value ({} {unit}); a flux map needs at least 2 values of {name}",
            show(centers.first().copied().unwrap_or(0.0))
        ))
        .file(file)
        .at(vals.first().map_or(2, |v| v.1), col.index)
        .field(col.name.clone()));
    }
    if n > MAX_AXIS_NODES {
        return Err(Diagnostic::input(format!(
            "axis {name} has {n} distinct values, more than {MAX_AXIS_NODES}; is the snap \
             tolerance {} {unit} too small for the jitter of the file?",
            show(tol)
        ))
        .file(file)
        .at(vals.first().map_or(2, |v| v.1), col.index)
        .field(col.name.clone()));
    }
    // A value that few rows have, among values that many rows have, is a stray row (often a
    // row whose current was computed at a wrong rotor angle): name it, not the axis.
    let mut counts: Vec<usize> = clusters.iter().map(|c| c.2).collect();
    counts.sort_unstable();
    let median = counts[counts.len() / 2];
    if median >= 4 {
        let strays: Vec<usize> = (0..n).filter(|&k| clusters[k].2 * 4 <= median).collect();
        if !strays.is_empty() && strays.len() * 4 < n {
            let lines: Vec<String> = strays
                .iter()
                .map(|&k| {
                    let rows: Vec<String> = vals
                        .iter()
                        .filter(|(v, _)| (v - centers[k]).abs() <= 2.0 * tol)
                        .map(|(_, l)| l.to_string())
                        .collect();
                    format!("{} {unit} (line {})", show(centers[k]), rows.join(", "))
                })
                .collect();
            return Err(Diagnostic::input(format!(
                "stray {name} values: {} appear in at most {} rows while the other {name} \
                 values appear in about {median} rows each; check these rows (a rotor angle \
                 step that differs from the others makes the currents computed back from the \
                 phase currents drift)",
                lines.join("; "),
                strays.iter().map(|&k| clusters[k].2).max().unwrap_or(0)
            ))
            .file(file)
            .at(clusters[strays[0]].3, col.index)
            .field(col.name.clone()));
        }
    }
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
        Diagnostic::input(format!(
            "axis {name} is not uniform: the values are {} {unit} (steps {} {unit}); {why}; the \
             grid must be uniform within the snap tolerance {} {unit}",
            list(),
            steps
                .iter()
                .map(|&s| show(round_to(s, tol)))
                .collect::<Vec<_>>()
                .join(", "),
            show(tol)
        ))
        .file(file)
        .at(clusters[k].3, col.index)
        .field(col.name.clone())
    };
    if let Some(k) = steps.iter().position(|&s| (s - typical).abs() > 2.0 * tol) {
        return Err(not_uniform(
            k + 1,
            format!(
                "the step to {} {unit} differs from the typical step {} {unit}",
                show(round_to(centers[k + 1], tol)),
                show(round_to(typical, tol))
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
        .zip(&centers)
        .map(|(k, c)| (k - km) * (c - cm))
        .sum();
    let step = sxy / sxx;
    let start = cm - step * km;
    let residual = |s0: f64, h: f64| {
        centers
            .iter()
            .enumerate()
            .fold(0.0f64, |m, (k, c)| m.max((c - (s0 + h * k as f64)).abs()))
    };
    // The grid rounded to the tolerance is kept only when it fits about as well as the
    // least-squares grid (jitter around round nominal values); a step such as 200/31 A written
    // to 6 decimals keeps its fitted value instead of being rounded to 6.45 A.
    let (s_r, h_r) = (round_to(start, tol), round_to(step, tol));
    let r_ls = residual(start, step);
    let r_round = residual(s_r, h_r);
    let (start, step) = if h_r > 0.0 && r_round <= tol && r_round <= (3.0 * r_ls).max(0.1 * tol) {
        (s_r, h_r)
    } else if step > 0.0 && r_ls <= tol {
        (start, step)
    } else {
        let worst = (0..n)
            .max_by(|&a, &b| {
                let ra = (centers[a] - (start + step * a as f64)).abs();
                let rb = (centers[b] - (start + step * b as f64)).abs();
                ra.total_cmp(&rb)
            })
            .unwrap_or(0);
        return Err(not_uniform(
            worst,
            format!(
                "{} {unit} is {} {unit} off the best uniform grid {} + k * {} {unit}",
                show(centers[worst]),
                show((centers[worst] - (start + step * worst as f64)).abs()),
                show(start),
                show(step)
            ),
        ));
    };
    let axis = Axis {
        name: name.to_string(),
        unit: "A",
        start,
        step,
        len: n,
    };
    let mut node_of = vec![0; vals.len()];
    let (mut snapped, mut max_jitter, mut jitter_line) = (0, 0.0f64, 0);
    for (i, &(v, line)) in vals.iter().enumerate() {
        let k = ((v - start) / step).round().clamp(0.0, (n - 1) as f64) as usize;
        let jitter = (v - axis.node(k)).abs();
        if jitter > tol {
            return Err(Diagnostic::input(format!(
                "{name} = {} {unit} is {} {unit} from the nearest grid node {} {unit}, more than \
                 the snap tolerance {} {unit}",
                show(v),
                show(jitter),
                show(axis.node(k)),
                show(tol)
            ))
            .file(file)
            .at(line, col.index)
            .field(col.name.clone()));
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
struct Run {
    a: usize,
    b: usize,
    /// Row indices, file order.
    rows: Vec<usize>,
    /// Unwrapped angles, same order.
    u: Vec<f64>,
    /// Values per angle node (after the checks: every entry filled).
    vals: Vec<[f64; 3]>,
    /// File line per angle node.
    lines: Vec<usize>,
}

impl Run {
    fn first_line(&self, t: &RawTable) -> usize {
        t.rows[self.rows[0]].line
    }
    fn last_line(&self, t: &RawTable) -> usize {
        t.rows[self.rows[self.rows.len() - 1]].line
    }
    fn describe(&self, t: &RawTable) -> String {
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

/// Assemble the flux map. `source` is filled by the caller (file, hash); rows is set here.
/// `axes` names the two current axes and `snaps` gives their snap tolerances (SI).
pub(crate) fn assemble(
    src: &TableSource,
    t: RawTable,
    mut source: Source,
    axes: [AxisSpec; 2],
    snaps: [f64; 2],
    pole_pairs: u32,
) -> Result<Assembled> {
    let file = src.file.as_path();
    let mut notes = Vec::new();
    let nq = t.quantities.len();
    source.rows = t.rows.len();

    // Current axes.
    let ids: Vec<(f64, usize)> = t.rows.iter().map(|r| (r.id, r.line)).collect();
    let iqs: Vec<(f64, usize)> = t.rows.iter().map(|r| (r.iq, r.line)).collect();
    let fid = fit_axis(file, axes[0], &t.id, &ids, snaps[0])?;
    let fiq = fit_axis(file, axes[1], &t.iq, &iqs, snaps[1])?;
    let [ax0, ax1] = axes;
    let (n_id, n_iq) = (fid.axis.len, fiq.axis.len);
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
                g(fid.axis.start * ax0.scale),
                g(fid.axis.end() * ax0.scale),
                g(fid.axis.step * ax0.scale),
                g(fiq.axis.start * ax1.scale),
                g(fiq.axis.end() * ax1.scale),
                g(fiq.axis.step * ax1.scale),
                n0 = ax0.name,
                n1 = ax1.name,
                u0 = ax0.unit,
                u1 = ax1.unit,
            ),
        });
    }
    let node_name = |a: usize, b: usize| {
        format!(
            "{} = {} {}, {} = {} {}",
            ax0.name,
            g(fid.axis.node(a) * ax0.scale),
            ax0.unit,
            ax1.name,
            g(fiq.axis.node(b) * ax1.scale),
            ax1.unit
        )
    };

    // Operating points: consecutive rows with the same snapped currents (and point name). In a
    // 2-D map every row is a point.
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

    let theta_axis = match &t.theta {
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
        Some(tc) => angles(src, pole_pairs, &t, tc, &mut runs, &node_name, &mut notes)?,
    };
    let n_th = theta_axis.len;

    // Duplicate operating points.
    let mut by_node: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
    for (k, run) in runs.iter().enumerate() {
        by_node.entry((run.a, run.b)).or_default().push(k);
    }
    let max_abs: Vec<f64> = (0..nq)
        .map(|q| t.rows.iter().fold(0.0f64, |m, r| m.max(r.vals[q].abs())))
        .collect();
    let mut chosen: BTreeMap<(usize, usize), Vec<[f64; 3]>> = BTreeMap::new();
    let mut chosen_lines: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
    for (&(a, b), ks) in &by_node {
        if ks.len() == 1 {
            chosen.insert((a, b), runs[ks[0]].vals.clone());
            chosen_lines.insert((a, b), runs[ks[0]].lines.clone());
            continue;
        }
        let first = &runs[ks[0]];
        let mut diff = [0.0f64; 3];
        for &k in &ks[1..] {
            for (p, v) in runs[k].vals.iter().enumerate() {
                for q in 0..nq {
                    diff[q] = diff[q].max((v[q] - first.vals[p][q]).abs());
                }
            }
        }
        let diffs = (0..nq)
            .map(|q| {
                let rel = if max_abs[q] > 0.0 {
                    100.0 * diff[q] / max_abs[q]
                } else {
                    0.0
                };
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
        let places = ks
            .iter()
            .map(|&k| runs[k].describe(&t))
            .collect::<Vec<_>>()
            .join(" and ");
        let times = if ks.len() == 2 {
            "twice".to_string()
        } else {
            format!("{} times", ks.len())
        };
        let second_line = runs[ks[1]].first_line(&t);
        let (vals, kept, kept_lines) = match src.duplicates {
            DuplicateRule::Error => {
                return Err(Diagnostic::input(format!(
                    "operating point {} appears {times}: {places}; largest difference {diffs}; \
                     set tables.duplicates to \"first\", \"last\" or \"mean\" to accept it",
                    node_name(a, b)
                ))
                .file(file)
                .line(second_line)
                .field("tables.duplicates"));
            }
            DuplicateRule::First => (
                first.vals.clone(),
                format!("kept the first, {}", first.describe(&t)),
                first.lines.clone(),
            ),
            DuplicateRule::Last => {
                let last = &runs[ks[ks.len() - 1]];
                (
                    last.vals.clone(),
                    format!("kept the last, {}", last.describe(&t)),
                    last.lines.clone(),
                )
            }
            DuplicateRule::Mean => {
                let mut m = vec![[0.0; 3]; n_th];
                for &k in ks {
                    for (p, v) in runs[k].vals.iter().enumerate() {
                        for q in 0..nq {
                            m[p][q] += v[q] / ks.len() as f64;
                        }
                    }
                }
                (m, "used their mean".to_string(), first.lines.clone())
            }
        };
        notes.push(Note {
            file: Some(file.to_path_buf()),
            line: Some(second_line),
            message: format!(
                "operating point {} appears {times}: {places}; largest difference {diffs}; {kept} \
                 (tables.duplicates)",
                node_name(a, b)
            ),
        });
        chosen.insert((a, b), vals);
        chosen_lines.insert((a, b), kept_lines);
    }

    // Every operating point present.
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
                    node_name(a, b)
                ))
                .file(file));
            }
        }
    }

    let dims = [n_id, n_iq, n_th];
    let mut grids: Vec<Grid3> = (0..nq)
        .map(|q| {
            let unit = QUANTITY[q].1;
            let name = if q == 2 { "T" } else { QUANTITY[q].0 };
            Grid3::zeros(name, if unit == "Vs" { "Vs" } else { "Nm" }, dims)
        })
        .collect();
    let mut lines = vec![0usize; n_id * n_iq * n_th];
    for (&(a, b), vals) in &chosen {
        for (c, v) in vals.iter().enumerate() {
            for (q, grid) in grids.iter_mut().enumerate() {
                grid.set(a, b, c, v[q]);
            }
        }
        if let Some(ls) = chosen_lines.get(&(a, b)) {
            for (c, &l) in ls.iter().enumerate().take(n_th) {
                lines[(a * n_iq + b) * n_th + c] = l;
            }
        }
    }
    let torque = if nq == 3 { grids.pop() } else { None };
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
            theta: theta_axis,
            psi_d,
            psi_q,
            torque,
        },
        notes,
        lines,
    })
}

/// The angle axis of a 3-D map: unwrap and check each run, fit the uniform periodic grid,
/// drop the repeated period-end position, and fill `run.vals` by angle node.
fn angles(
    src: &TableSource,
    pole_pairs: u32,
    t: &RawTable,
    tc: &ColRef,
    runs: &mut [Run],
    node_name: &dyn Fn(usize, usize) -> String,
    notes: &mut Vec<Note>,
) -> Result<AngleAxis> {
    let file = src.file.as_path();
    let snap = src.snap_angle;
    let nq = t.quantities.len();
    let at = |line: usize, msg: String| -> Diagnostic {
        Diagnostic::input(msg)
            .file(file)
            .at(line, tc.index)
            .field(tc.name.clone())
    };

    // 1. Unwrap each run: the angle increases, wrapping through 360 deg at most once.
    for run in runs.iter_mut() {
        let r0 = &t.rows[run.rows[0]];
        let u0 = r0.theta;
        run.u = vec![u0];
        let mut wraps = 0.0;
        for w in 1..run.rows.len() {
            let (prev_row, row) = (&t.rows[run.rows[w - 1]], &t.rows[run.rows[w]]);
            let prev = run.u[w - 1];
            let mut u = row.theta + wraps * TAU;
            if u <= prev {
                if wraps == 0.0 && u + TAU > prev && u <= u0 + snap {
                    wraps = 1.0;
                    u += TAU;
                } else {
                    return Err(at(
                        row.line,
                        format!(
                            "non-monotonic angle in operating point {}: {} deg follows {} deg \
                             (line {}); within an operating point the electrical angle must \
                             increase, wrapping through 360 deg at most once",
                            node_name(run.a, run.b),
                            deg(row.theta),
                            deg(prev_row.theta),
                            prev_row.line
                        ),
                    ));
                }
            }
            if u > u0 + TAU + snap {
                return Err(at(
                    row.line,
                    format!(
                        "operating point {} spans more than one electrical period: {} deg is \
                         more than 360 deg after its first angle {} deg (line {})",
                        node_name(run.a, run.b),
                        deg(row.theta),
                        deg(u0),
                        r0.line
                    ),
                ));
            }
            run.u.push(u);
        }
    }
    if runs.iter().all(|r| r.rows.len() == 1) && runs.len() > 1 {
        let distinct = {
            let mut v: Vec<f64> = t.rows.iter().map(|r| r.theta).collect();
            v.sort_by(f64::total_cmp);
            v.dedup_by(|a, b| (*a - *b).abs() <= snap);
            v.len()
        };
        if distinct > 1 {
            return Err(at(
                t.rows[0].line,
                "every operating point has a single row: the rows must be grouped by operating \
                 point, with the rotor angle varying fastest (one run of rows per (id, iq))"
                    .to_string(),
            ));
        }
    }

    // 2. The periodic grid from every wrapped angle: cluster on the circle.
    let mut wrapped: Vec<(f64, usize)> = runs
        .iter()
        .flat_map(|run| {
            run.u
                .iter()
                .zip(&run.rows)
                .map(|(&u, &i)| (u.rem_euclid(TAU), t.rows[i].line))
        })
        .collect();
    wrapped.sort_by(|a, b| a.0.total_cmp(&b.0));
    // (min, max, sum, count, first line)
    let mut clusters: Vec<(f64, f64, f64, usize, usize)> = Vec::new();
    for &(w, line) in &wrapped {
        match clusters.last_mut() {
            Some(c) if w - c.0 <= 2.0 * snap => {
                c.1 = w;
                c.2 += w;
                c.3 += 1;
                c.4 = c.4.min(line);
            }
            _ => clusters.push((w, w, w, 1, line)),
        }
    }
    if clusters.len() > 1 {
        let (first_min, last_max) = (clusters[0].0, clusters[clusters.len() - 1].1);
        if first_min + TAU - last_max <= 2.0 * snap {
            if let Some(last) = clusters.pop() {
                // Shift the cluster near 2 pi down by one period and merge it into the first.
                let c = &mut clusters[0];
                c.0 = last.0 - TAU;
                c.2 += last.2 - TAU * last.3 as f64;
                c.3 += last.3;
                c.4 = c.4.min(last.4);
            }
        }
    }
    let n = clusters.len().max(1);
    let step = TAU / n as f64;
    let centers: Vec<f64> = clusters.iter().map(|c| c.2 / c.3 as f64).collect();
    let offset = match periodic_offset(&centers, snap) {
        Ok(offset) => offset,
        Err(worst) => {
            // A few stray angles among well-populated positions: name the first stray row.
            let mut counts: Vec<usize> = clusters.iter().map(|c| c.3).collect();
            counts.sort_unstable();
            let median = counts[counts.len() / 2];
            let main: Vec<usize> = (0..clusters.len())
                .filter(|&k| 2 * clusters[k].3 > median)
                .collect();
            let main_centers: Vec<f64> = main.iter().map(|&k| centers[k]).collect();
            let stray = (0..clusters.len())
                .filter(|k| !main.contains(k))
                .min_by_key(|&k| clusters[k].4);
            if let (Some(k), Ok(off)) = (stray, periodic_offset(&main_centers, snap)) {
                let m = main.len();
                return Err(at(
                    clusters[k].4,
                    format!(
                        "angle {} deg is not on the angle grid of the other rows ({m} positions, \
                         step {} deg, offset {} deg, snap tolerance {} deg)",
                        deg(centers[k].rem_euclid(TAU)),
                        deg(TAU / m as f64),
                        deg(off),
                        deg(snap)
                    ),
                ));
            }
            // Name the steps the file actually has (of the longest run), in the file's frame.
            let frame = match src.columns.theta_frame {
                crate::spec::AngleFrame::Electrical => 1.0,
                crate::spec::AngleFrame::Mechanical => 1.0 / pole_pairs.max(1) as f64,
            };
            let steps_text = runs
                .iter()
                .max_by_key(|r| r.rows.len())
                .map(|run| {
                    // (step, count, first line)
                    let mut steps: Vec<(f64, usize, usize)> = Vec::new();
                    for w in 1..run.u.len() {
                        let d = run.u[w] - run.u[w - 1];
                        let line = t.rows[run.rows[w]].line;
                        match steps.iter_mut().find(|s| (s.0 - d).abs() <= snap) {
                            Some(s) => s.1 += 1,
                            None => steps.push((d, 1, line)),
                        }
                    }
                    steps
                        .iter()
                        .map(|(d, c, l)| {
                            let times = if *c == 1 {
                                "once".to_string()
                            } else {
                                format!("{c} times")
                            };
                            format!(
                                "{} deg {times} (first at line {l})",
                                g(d.to_degrees() * frame)
                            )
                        })
                        .collect::<Vec<_>>()
                        .join(", ")
                })
                .unwrap_or_default();
            let which = if frame == 1.0 {
                "electrical"
            } else {
                "mechanical"
            };
            return Err(at(
                clusters[worst].4,
                format!(
                    "the rotor angles are not uniform over one electrical period: the steps \
                     ({which}) are {steps_text}; {n} distinct positions would need a uniform \
                     step of {} deg electrical, and {} deg does not fit it (snap tolerance {} \
                     deg); resample the run to uniform angles, or drop the odd positions",
                    deg(step),
                    deg(centers[worst].rem_euclid(TAU)),
                    deg(snap)
                ),
            ));
        }
    };
    let axis = AngleAxis { offset, len: n };

    // 3. Each run on the grid: node indices, the repeated last position, missing nodes.
    let mut snapped = 0usize;
    let (mut max_jitter, mut jitter_line) = (0.0f64, 0usize);
    let mut dropped = 0usize;
    let mut dropped_line = None;
    let max_abs: Vec<f64> = (0..nq)
        .map(|q| t.rows.iter().fold(0.0f64, |m, r| m.max(r.vals[q].abs())))
        .collect();
    let mut worst_mismatch = [0.0f64; 3];
    for run in runs.iter_mut() {
        // Node numbers relative to the run's first row (small: a run spans at most one period),
        // and the first row's node on the axis.
        let k0f = ((run.u[0] - offset) / step).round();
        let node0 = (k0f.rem_euclid(n as f64) as usize).min(n - 1);
        let mut ks: Vec<i64> = Vec::with_capacity(run.rows.len());
        for (w, &u) in run.u.iter().enumerate() {
            let row = &t.rows[run.rows[w]];
            let kf = ((u - offset) / step).round();
            let jitter = (u - offset - kf * step).abs();
            if jitter > snap {
                return Err(at(
                    row.line,
                    format!(
                        "angle {} deg is {} deg from the nearest grid position {} deg, more \
                         than the snap tolerance {} deg",
                        deg(row.theta),
                        deg(jitter),
                        deg((offset + kf * step).rem_euclid(TAU)),
                        deg(snap)
                    ),
                ));
            }
            if jitter > 1e-9 * snap {
                snapped += 1;
            }
            if jitter > max_jitter {
                max_jitter = jitter;
                jitter_line = row.line;
            }
            let k = (kf - k0f) as i64;
            if let Some(&prev) = ks.last() {
                if k == prev {
                    return Err(at(
                        row.line,
                        format!(
                            "angle {} deg is the same grid position as the row before (line {}) \
                             in operating point {}",
                            deg(row.theta),
                            t.rows[run.rows[w - 1]].line,
                            node_name(run.a, run.b)
                        ),
                    ));
                }
            }
            ks.push(k);
        }
        let node = |rel: usize| axis.node((node0 + rel) % n);
        // The repeated position one period after the first.
        if ks.len() > 1 && ks[ks.len() - 1] == n as i64 {
            let (first, last) = (&t.rows[run.rows[0]], &t.rows[run.rows[run.rows.len() - 1]]);
            for q in 0..nq {
                let d = (last.vals[q] - first.vals[q]).abs();
                let allowed = src.periodicity_tolerance * max_abs[q];
                if max_abs[q] > 0.0 {
                    worst_mismatch[q] = worst_mismatch[q].max(d / max_abs[q]);
                }
                if d > allowed {
                    let col = &t.quantities[q];
                    return Err(Diagnostic::input(format!(
                        "periodicity mismatch in operating point {}: the position {} deg repeats \
                         the first one (line {}) one electrical period later, but {} differs by \
                         {} {}, more than periodicity_tolerance = {} of max |{}| = {} {}",
                        node_name(run.a, run.b),
                        deg(last.theta),
                        first.line,
                        col.name,
                        g(d),
                        QUANTITY[q].1,
                        g(src.periodicity_tolerance),
                        QUANTITY[q].0,
                        g(max_abs[q]),
                        QUANTITY[q].1
                    ))
                    .file(file)
                    .at(last.line, col.index)
                    .field(col.name.clone()));
                }
            }
            dropped += 1;
            dropped_line.get_or_insert(last.line);
            ks.pop();
        }
        // Every node, in order: row w is node w after the first.
        if let Some(w) = (0..ks.len()).find(|&w| ks[w] != w as i64) {
            let row = &t.rows[run.rows[w]];
            return Err(at(
                row.line,
                format!(
                    "missing grid node {}, theta = {} deg: no row for it in {}; expected \
                     before this row ({} deg)",
                    node_name(run.a, run.b),
                    deg(node(w)),
                    run.describe(t),
                    deg(row.theta)
                ),
            ));
        }
        if ks.len() > n {
            let row = &t.rows[run.rows[n]];
            return Err(at(
                row.line,
                format!(
                    "operating point {} spans more than one electrical period ({} rows for {n} \
                     positions)",
                    node_name(run.a, run.b),
                    ks.len()
                ),
            ));
        }
        if ks.len() < n {
            let last_row = &t.rows[run.rows[ks.len() - 1]];
            return Err(at(
                last_row.line,
                format!(
                    "missing grid node {}, theta = {} deg: {} has only {} of the {n} rotor \
                     positions; expected after this row",
                    node_name(run.a, run.b),
                    deg(node(ks.len())),
                    run.describe(t),
                    ks.len()
                ),
            ));
        }
        let mut vals = vec![[0.0; 3]; n];
        let mut lines = vec![0usize; n];
        for w in 0..n {
            vals[(node0 + w) % n] = t.rows[run.rows[w]].vals;
            lines[(node0 + w) % n] = t.rows[run.rows[w]].line;
        }
        run.vals = vals;
        run.lines = lines;
    }
    if snapped > 0 {
        notes.push(Note {
            file: Some(file.to_path_buf()),
            line: Some(jitter_line),
            message: format!(
                "snapped {snapped} of {} angles to the grid of {n} positions (step {} deg, offset {} \
                 deg); largest jitter {} deg",
                t.rows.len(),
                deg(step),
                deg(offset),
                deg(max_jitter)
            ),
        });
    }
    if dropped > 0 {
        let mism = (0..nq)
            .map(|q| format!("{} {} %", QUANTITY[q].0, pct(100.0 * worst_mismatch[q])))
            .collect::<Vec<_>>()
            .join(", ");
        notes.push(Note {
            file: Some(file.to_path_buf()),
            line: dropped_line,
            message: format!(
                "dropped the repeated last position (the first angle + 360 deg) of {dropped} \
                 operating points; largest mismatch with the first position, of max |value|: \
                 {mism} (periodicity_tolerance {} %)",
                g(100.0 * src.periodicity_tolerance)
            ),
        });
    }
    Ok(axis)
}

/// The offset of the uniform periodic grid through `centers` (wrapped angles of distinct
/// positions, one per grid node): rounded to the snap tolerance in degrees when that still fits,
/// in `[0, step)`. `Err(k)`: no uniform grid of `centers.len()` nodes fits; `k` fits worst.
fn periodic_offset(centers: &[f64], snap: f64) -> std::result::Result<f64, usize> {
    let n = centers.len().max(1);
    let step = TAU / n as f64;
    // Mean phase of the centers modulo the step (a circular mean).
    let (s, c) = centers.iter().fold((0.0, 0.0), |(s, c), &x| {
        let a = x / step * TAU;
        (s + a.sin(), c + a.cos())
    });
    let phase = (s.atan2(c) / TAU * step).rem_euclid(step);
    let residual = |off: f64, x: f64| {
        let k = ((x - off) / step).round();
        (x - off - k * step).abs()
    };
    let fits = |off: f64| centers.iter().all(|&x| residual(off, x) <= snap);
    let mut rounded = round_to(phase.to_degrees(), snap.to_degrees()).to_radians();
    if rounded >= step - 1e-12 || rounded < 0.0 {
        rounded = 0.0;
    }
    if fits(rounded) {
        Ok(rounded)
    } else if fits(phase) {
        Ok(phase)
    } else {
        Err((0..centers.len())
            .max_by(|&a, &b| residual(phase, centers[a]).total_cmp(&residual(phase, centers[b])))
            .unwrap_or(0))
    }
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
