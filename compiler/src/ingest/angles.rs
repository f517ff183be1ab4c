//! The angle axis of a 3-D map, independent of the file format: each operating point's
//! angles unwrapped and checked, the uniform periodic grid fitted to all of them, the repeated
//! period-end position checked and dropped, and each operating point's values placed by angle
//! node.
//!
//! Owns: those steps and their messages (the steps the file actually has, when its angles are
//! not uniform). Must not: change the current axes (that is `grid.rs`).

use super::grid::{deg, g, pct, round_to, ColRef, Nodes, RawTable, Run, QUANTITY};
use crate::error::{Diagnostic, Note, Result};
use crate::model::AngleAxis;
use crate::spec::{Positions, TableSource};
use std::f64::consts::TAU;

/// What the steps of the angle axis share.
pub(super) struct Cx<'a> {
    pub(super) src: &'a TableSource,
    pub(super) pole_pairs: u32,
    pub(super) t: &'a RawTable,
    /// The angle column.
    pub(super) tc: &'a ColRef,
    pub(super) nodes: &'a Nodes<'a>,
    /// The snap tolerance, electrical rad.
    pub(super) snap: f64,
}

impl Cx<'_> {
    /// An error at `line` of the angle column.
    pub(super) fn at(&self, line: usize, msg: String) -> Diagnostic {
        Diagnostic::input(msg)
            .file(&self.src.file)
            .at(line, self.tc.index)
            .field(self.tc.name.clone())
    }
}

/// Wrapped angles within twice the snap tolerance: (min, max, sum, count, first line).
type Cluster = (f64, f64, f64, usize, usize);

/// The angle axis of a 3-D map: unwrap and check each run, fit the uniform periodic grid,
/// drop the repeated period-end position, and fill `run.vals` by angle node.
#[allow(clippy::too_many_arguments)]
pub(super) fn axis(
    src: &TableSource,
    positions: Positions,
    pole_pairs: u32,
    t: &RawTable,
    tc: &ColRef,
    runs: &mut [Run],
    nodes: &Nodes,
    notes: &mut Vec<Note>,
) -> Result<AngleAxis> {
    let cx = Cx {
        src,
        pole_pairs,
        t,
        tc,
        nodes,
        snap: src.snap_angle,
    };
    unwrap(&cx, runs)?;
    let clusters = clusters(&cx, runs);
    let axis = match periodic_grid(&cx, runs, &clusters) {
        Ok(axis) => axis,
        Err(e) => {
            if positions == Positions::DropPartial {
                if let Some(axis) = super::open_step::resample(&cx, runs, notes)? {
                    return Ok(axis);
                }
            }
            return Err(e);
        }
    };
    let placed = place(&cx, runs, &axis)?;
    placed.notes(&cx, &axis, notes);
    Ok(axis)
}

/// Step 1: unwrap each run: the angle increases, wrapping through 360 deg at most once; and the
/// rows are grouped by operating point.
fn unwrap(cx: &Cx, runs: &mut [Run]) -> Result<()> {
    let (t, snap) = (cx.t, cx.snap);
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
                    return Err(cx.at(
                        row.line,
                        format!(
                            "non-monotonic angle in operating point {}: {} deg follows {} deg \
                             (line {}); within an operating point the electrical angle must \
                             increase, wrapping through 360 deg at most once",
                            cx.nodes.name(run.a, run.b),
                            deg(row.theta),
                            deg(prev_row.theta),
                            prev_row.line
                        ),
                    ));
                }
            }
            if u > u0 + TAU + snap {
                return Err(cx.at(
                    row.line,
                    format!(
                        "operating point {} spans more than one electrical period: {} deg is \
                         more than 360 deg after its first angle {} deg (line {})",
                        cx.nodes.name(run.a, run.b),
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
        let mut v: Vec<f64> = t.rows.iter().map(|r| r.theta).collect();
        v.sort_by(f64::total_cmp);
        v.dedup_by(|a, b| (*a - *b).abs() <= snap);
        if v.len() > 1 {
            return Err(cx.at(
                t.rows[0].line,
                "every operating point has a single row: the rows must be grouped by operating \
                 point, with the rotor angle varying fastest (one run of rows per (id, iq))"
                    .to_string(),
            ));
        }
    }
    Ok(())
}

/// Step 2a: every wrapped angle clustered on the circle (the cluster near 2 pi merged into the
/// first).
fn clusters(cx: &Cx, runs: &[Run]) -> Vec<Cluster> {
    let snap = cx.snap;
    let mut wrapped: Vec<(f64, usize)> = runs
        .iter()
        .flat_map(|run| {
            run.u
                .iter()
                .zip(&run.rows)
                .map(|(&u, &i)| (u.rem_euclid(TAU), cx.t.rows[i].line))
        })
        .collect();
    wrapped.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut clusters: Vec<Cluster> = Vec::new();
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
    clusters
}

/// Step 2b: the uniform periodic grid of one position per cluster; refused, with a stray row or
/// the steps the file has, when none fits.
fn periodic_grid(cx: &Cx, runs: &[Run], clusters: &[Cluster]) -> Result<AngleAxis> {
    let snap = cx.snap;
    let n = clusters.len().max(1);
    let centers: Vec<f64> = clusters.iter().map(|c| c.2 / c.3 as f64).collect();
    let worst = match periodic_offset(&centers, snap) {
        Ok(offset) => return Ok(AngleAxis { offset, len: n }),
        Err(worst) => worst,
    };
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
        return Err(cx.at(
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
    let (which, steps) = steps_in_file(cx, runs);
    Err(cx.at(
        clusters[worst].4,
        format!(
            "the rotor angles are not uniform over one electrical period: the steps \
             ({which}) are {steps}; {n} distinct positions would need a uniform \
             step of {} deg electrical, and {} deg does not fit it (snap tolerance {} \
             deg); resample the run to uniform angles, or drop the odd positions",
            deg(TAU / n as f64),
            deg(centers[worst].rem_euclid(TAU)),
            deg(snap)
        ),
    ))
}

/// The angle steps of the longest run, in the file's frame (electrical or mechanical), each
/// with how often it occurs and where first: `(frame, "30 deg 10 times (first at line 3), ..")`.
fn steps_in_file(cx: &Cx, runs: &[Run]) -> (&'static str, String) {
    let frame = match cx.src.columns.theta_frame {
        crate::spec::AngleFrame::Electrical => 1.0,
        crate::spec::AngleFrame::Mechanical => 1.0 / cx.pole_pairs.max(1) as f64,
    };
    let text = runs
        .iter()
        .max_by_key(|r| r.rows.len())
        .map(|run| {
            // (step, count, first line)
            let mut steps: Vec<(f64, usize, usize)> = Vec::new();
            for w in 1..run.u.len() {
                let d = run.u[w] - run.u[w - 1];
                let line = cx.t.rows[run.rows[w]].line;
                match steps.iter_mut().find(|s| (s.0 - d).abs() <= cx.snap) {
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
    (which, text)
}

/// What placing the runs on the grid found, for the notes.
#[derive(Default)]
pub(super) struct Placed {
    snapped: usize,
    max_jitter: f64,
    jitter_line: usize,
    /// Runs whose repeated period-end position was dropped, the first one's line, and the
    /// largest mismatch per quantity (a share of its largest |value|).
    pub(super) dropped: usize,
    pub(super) dropped_line: Option<usize>,
    pub(super) worst_mismatch: [f64; 3],
    /// After a short last step: the largest torque mismatch of a period end whose flux
    /// linkages repeat (Nm), and its line.
    pub(super) short_step_torque: Option<(f64, usize)>,
}

/// How a repeated period end is compared with the first position.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum PeriodEnd {
    /// Every quantity within the periodicity tolerance.
    Every,
    /// The end comes after a short step: the flux linkages within the tolerance, the torque
    /// only noted (a solver's torque depends on how far the mesh moved in the last step,
    /// the flux linkages do not).
    AfterShortStep,
}

/// Step 3: each run on the grid: node indices, the repeated last position, missing nodes; then
/// `run.vals` and `run.lines` by angle node.
fn place(cx: &Cx, runs: &mut [Run], axis: &AngleAxis) -> Result<Placed> {
    let t = cx.t;
    let n = axis.len;
    let max_abs: Vec<f64> = (0..t.quantities.len())
        .map(|q| t.rows.iter().fold(0.0f64, |m, r| m.max(r.vals[q].abs())))
        .collect();
    let mut placed = Placed::default();
    for run in runs.iter_mut() {
        let (node0, mut ks) = run_nodes(cx, run, axis, &mut placed)?;
        if ks.len() > 1 && ks[ks.len() - 1] == n as i64 {
            period_end(cx, run, &max_abs, &mut placed, PeriodEnd::Every)?;
            ks.pop();
        }
        every_position(cx, run, axis, node0, &ks)?;
        let mut vals = vec![[0.0; 3]; n];
        let mut lines = vec![0usize; n];
        for w in 0..n {
            vals[(node0 + w) % n] = t.rows[run.rows[w]].vals;
            lines[(node0 + w) % n] = t.rows[run.rows[w]].line;
        }
        run.vals = vals;
        run.lines = lines;
    }
    Ok(placed)
}

/// The grid node of each row of `run` relative to its first row (small: a run spans at most
/// one period), and the first row's node on the axis; each within the snap tolerance, none
/// twice in a row.
fn run_nodes(
    cx: &Cx,
    run: &Run,
    axis: &AngleAxis,
    placed: &mut Placed,
) -> Result<(usize, Vec<i64>)> {
    let (n, snap, offset) = (axis.len, cx.snap, axis.offset);
    let step = TAU / n as f64;
    let k0f = ((run.u[0] - offset) / step).round();
    let node0 = (k0f.rem_euclid(n as f64) as usize).min(n - 1);
    let mut ks: Vec<i64> = Vec::with_capacity(run.rows.len());
    for (w, &u) in run.u.iter().enumerate() {
        let row = &cx.t.rows[run.rows[w]];
        let kf = ((u - offset) / step).round();
        let jitter = (u - offset - kf * step).abs();
        if jitter > snap {
            return Err(cx.at(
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
            placed.snapped += 1;
        }
        if jitter > placed.max_jitter {
            placed.max_jitter = jitter;
            placed.jitter_line = row.line;
        }
        let k = (kf - k0f) as i64;
        if ks.last() == Some(&k) {
            return Err(cx.at(
                row.line,
                format!(
                    "angle {} deg is the same grid position as the row before (line {}) \
                     in operating point {}",
                    deg(row.theta),
                    cx.t.rows[run.rows[w - 1]].line,
                    cx.nodes.name(run.a, run.b)
                ),
            ));
        }
        ks.push(k);
    }
    Ok((node0, ks))
}

/// The last row of `run` repeats its first position one period later: its values must match
/// the first row's within `tables.periodicity_tolerance` (the caller drops it).
pub(super) fn period_end(
    cx: &Cx,
    run: &Run,
    max_abs: &[f64],
    placed: &mut Placed,
    rule: PeriodEnd,
) -> Result<()> {
    let t = cx.t;
    let tol = cx.src.periodicity_tolerance;
    let (first, last) = (&t.rows[run.rows[0]], &t.rows[run.rows[run.rows.len() - 1]]);
    for q in 0..t.quantities.len() {
        let d = (last.vals[q] - first.vals[q]).abs();
        if max_abs[q] > 0.0 {
            placed.worst_mismatch[q] = placed.worst_mismatch[q].max(d / max_abs[q]);
        }
        if rule == PeriodEnd::AfterShortStep && QUANTITY[q].0 == "torque" {
            if d > placed.short_step_torque.map_or(0.0, |w| w.0) {
                placed.short_step_torque = Some((d, last.line));
            }
            continue;
        }
        if d > tol * max_abs[q] {
            let col = &t.quantities[q];
            return Err(Diagnostic::input(format!(
                "periodicity mismatch in operating point {}: the position {} deg repeats \
                 the first one (line {}) one electrical period later, but {} differs by \
                 {} {}, more than periodicity_tolerance = {} of max |{}| = {} {}",
                cx.nodes.name(run.a, run.b),
                deg(last.theta),
                first.line,
                col.name,
                g(d),
                QUANTITY[q].1,
                g(tol),
                QUANTITY[q].0,
                g(max_abs[q]),
                QUANTITY[q].1
            ))
            .file(&cx.src.file)
            .at(last.line, col.index)
            .field(col.name.clone()));
        }
    }
    placed.dropped += 1;
    placed.dropped_line.get_or_insert(last.line);
    Ok(())
}

/// Every node of one period, in order: row w is node w after the first.
fn every_position(cx: &Cx, run: &Run, axis: &AngleAxis, node0: usize, ks: &[i64]) -> Result<()> {
    let t = cx.t;
    let n = axis.len;
    let node = |rel: usize| axis.node((node0 + rel) % n);
    if let Some(w) = (0..ks.len()).find(|&w| ks[w] != w as i64) {
        let row = &t.rows[run.rows[w]];
        return Err(cx.at(
            row.line,
            format!(
                "missing grid node {}, theta = {} deg: no row for it in {}; expected \
                 before this row ({} deg)",
                cx.nodes.name(run.a, run.b),
                deg(node(w)),
                run.describe(t),
                deg(row.theta)
            ),
        ));
    }
    if ks.len() > n {
        let row = &t.rows[run.rows[n]];
        return Err(cx.at(
            row.line,
            format!(
                "operating point {} spans more than one electrical period ({} rows for {n} \
                 positions)",
                cx.nodes.name(run.a, run.b),
                ks.len()
            ),
        ));
    }
    if ks.len() < n {
        let last_row = &t.rows[run.rows[ks.len() - 1]];
        return Err(cx.at(
            last_row.line,
            format!(
                "missing grid node {}, theta = {} deg: {} has only {} of the {n} rotor \
                 positions; expected after this row",
                cx.nodes.name(run.a, run.b),
                deg(node(ks.len())),
                run.describe(t),
                ks.len()
            ),
        ));
    }
    Ok(())
}

impl Placed {
    /// The notes on the snapped jitter and the dropped period-end positions.
    pub(super) fn notes(&self, cx: &Cx, axis: &AngleAxis, notes: &mut Vec<Note>) {
        let file = Some(cx.src.file.clone());
        let n = axis.len;
        if self.snapped > 0 {
            notes.push(Note {
                file: file.clone(),
                line: Some(self.jitter_line),
                message: format!(
                    "snapped {} of {} angles to the grid of {n} positions (step {} deg, offset {} \
                     deg); largest jitter {} deg",
                    self.snapped,
                    cx.t.rows.len(),
                    deg(TAU / n as f64),
                    deg(axis.offset),
                    deg(self.max_jitter)
                ),
            });
        }
        if self.dropped > 0 {
            let mism = (0..cx.t.quantities.len())
                .map(|q| {
                    format!(
                        "{} {} %",
                        QUANTITY[q].0,
                        pct(100.0 * self.worst_mismatch[q])
                    )
                })
                .collect::<Vec<_>>()
                .join(", ");
            notes.push(Note {
                file,
                line: self.dropped_line,
                message: format!(
                    "dropped the repeated last position (the first angle + 360 deg) of {} \
                     operating points; largest mismatch with the first position, of max |value|: \
                     {mism} (periodicity_tolerance {} %)",
                    self.dropped,
                    g(100.0 * cx.src.periodicity_tolerance)
                ),
            });
        }
    }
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
