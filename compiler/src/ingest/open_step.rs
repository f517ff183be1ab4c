//! Rotor positions at a uniform step that does not divide the electrical period (FEMAG moves
//! the rotor by a step of its airgap mesh: 23 steps of 1.991 deg overshoot a period of
//! 45 deg mechanical): every operating point's values resampled onto the uniform period by
//! trigonometric interpolation (`tables.positions = "drop-partial"`, the default).
//!
//! Owns: recognising that layout (every point: the same step, the same first angle, the same
//! count, and at most the repeated period end after them), the resampling and its note.
//! Must not: accept angles that are not one step apart (`angles.rs` refuses them with the
//! steps the file has).

use super::angles::{period_end, Cx, PeriodEnd, Placed};
use super::curves::trig_resample;
use super::grid::{g, Run, QUANTITY};
use crate::error::{Note, Result};
use crate::model::AngleAxis;
use std::f64::consts::TAU;

/// The uniform axis the runs were resampled onto (each run's `vals` and `lines` filled), or
/// `None` when the angles are not that layout.
pub(super) fn resample(
    cx: &Cx,
    runs: &mut [Run],
    notes: &mut Vec<Note>,
) -> Result<Option<AngleAxis>> {
    let snap = cx.snap;
    let Some(first) = runs.iter().max_by_key(|r| r.u.len()) else {
        return Ok(None);
    };
    if first.u.len() < 4 {
        return Ok(None);
    }
    let h = first.u[1] - first.u[0];
    let u0 = first.u[0].rem_euclid(TAU);
    // the count of positions before any period-end repeat
    let count = |run: &Run| -> Option<usize> {
        let m = run.u.len();
        let on_step = |k: usize| (run.u[k] - run.u[0] - k as f64 * h).abs() <= snap;
        let end = m >= 2 && (run.u[m - 1] - run.u[0] - TAU).abs() <= snap && !on_step(m - 1);
        let n = if end { m - 1 } else { m };
        (0..n).all(on_step).then_some(n)
    };
    let Some(n) = count(first) else {
        return Ok(None);
    };
    // n steps overshoot the period, or the last step before it is short by at most one
    let gap = TAU - (n - 1) as f64 * h;
    if !(h > snap && (n as f64 * h - TAU).abs() > snap && gap > snap && gap <= 2.0 * h) {
        return Ok(None);
    }
    for run in runs.iter() {
        let same_start = {
            let d = (run.u[0].rem_euclid(TAU) - u0).rem_euclid(TAU);
            d.min(TAU - d) <= snap
        };
        if count(run) != Some(n) || !same_start {
            return Ok(None);
        }
    }
    let at: Vec<f64> = (0..n).map(|k| k as f64 * h).collect();
    let Some(w) = trig_resample(&at, 0.0) else {
        return Ok(None);
    };
    let t = cx.t;
    let nq = t.quantities.len();
    let max_abs: Vec<f64> = (0..nq)
        .map(|q| t.rows.iter().fold(0.0f64, |m, r| m.max(r.vals[q].abs())))
        .collect();
    let mut placed = Placed::default();
    let step = TAU / n as f64;
    let offset = u0.rem_euclid(step);
    let node0 = ((u0 - offset) / step).round() as usize % n;
    let mut top = [0.0f64; 3];
    for run in runs.iter_mut() {
        if run.u.len() > n {
            period_end(cx, run, &max_abs, &mut placed, PeriodEnd::AfterShortStep)?;
        }
        let mut vals = vec![[0.0; 3]; n];
        let mut lines = vec![0usize; n];
        for (j, wj) in w.iter().enumerate().take(n) {
            let node = (node0 + j) % n;
            for (q, v) in vals[node].iter_mut().enumerate().take(nq) {
                *v = (0..n).map(|k| wj[k] * t.rows[run.rows[k]].vals[q]).sum();
            }
            let nearest = ((j as f64 * step) / h).round().clamp(0.0, (n - 1) as f64) as usize;
            lines[node] = t.rows[run.rows[nearest]].line;
        }
        // the amplitude of the highest full harmonic, of each quantity's largest |value|
        let kmax = (n - 1) / 2;
        for q in 0..nq {
            let (mut re, mut im) = (0.0, 0.0);
            for (j, v) in vals.iter().enumerate() {
                let a = kmax as f64 * step * j as f64;
                re += v[q] * a.cos();
                im += v[q] * a.sin();
            }
            if max_abs[q] > 0.0 {
                top[q] = top[q].max(2.0 / n as f64 * re.hypot(im) / max_abs[q]);
            }
        }
        run.vals = vals;
        run.lines = lines;
    }
    let frame = match cx.src.columns.theta_frame {
        crate::spec::AngleFrame::Mechanical => cx.pole_pairs.max(1) as f64,
        crate::spec::AngleFrame::Electrical => {
            if cx.src.format == crate::spec::TableFormat::Femag {
                cx.pole_pairs.max(1) as f64
            } else {
                1.0
            }
        }
    };
    let axis = AngleAxis { offset, len: n };
    let shares = (0..nq)
        .map(|q| format!("{} {} %", QUANTITY[q].0, g(100.0 * top[q])))
        .collect::<Vec<_>>()
        .join(", ");
    let line = runs.first().map(|r| cx.t.rows[r.rows[n - 1]].line);
    notes.push(Note {
        file: Some(cx.src.file.clone()),
        line,
        message: format!(
            "the rotor positions are {n} at a step of {} deg electrical ({} deg in the file's \
             frame), which does not divide the electrical period: the last step before it \
             closes is {} deg; every operating point's values are resampled onto {n} uniform \
             positions ({} deg apart, from {} deg) by trigonometric interpolation through its \
             {n} samples (harmonics 0 to {}; the highest carries up to {shares} of the largest \
             value: a large share would mean too few positions for the table's harmonics) \
             (tables.positions = \"drop-partial\"; \"strict\" refuses such positions){}",
            g(h.to_degrees()),
            g(h.to_degrees() / frame),
            g(gap.to_degrees()),
            g(step.to_degrees()),
            g(u0.to_degrees()),
            (n - 1) / 2,
            if placed.dropped > 0 {
                format!(
                    "; dropped the repeated last position (the first angle + 360 deg) of {} \
                     operating points, whose flux linkages repeat the first position's{}",
                    placed.dropped,
                    match placed.short_step_torque {
                        Some((d, line)) => format!(
                            " (their torque after the short step differs from the first \
                             position's by up to {} Nm, line {line}: the solver's torque \
                             depends on the last step's length; not used)",
                            g(d)
                        ),
                        None => String::new(),
                    }
                )
            } else {
                String::new()
            }
        ),
    });
    Ok(Some(axis))
}
