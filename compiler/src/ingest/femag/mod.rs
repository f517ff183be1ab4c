//! The FEMAG front end: a FEMAG result file (`.BATCH`, `.BCH` text) into rows in dq, or in
//! (I, beta) for an ldq run.
//!
//! What it reads (`parse.rs`): the machine data (`Number of Pole pairs`, the armature
//! length), the run's title, and for every operating point the per-position tables of each
//! winding (`Flux observed:` blocks: displacement in mechanical deg, phase flux linkage
//! `Flux_k` in Vs, phase current `Current_K` in A, peak) and of the torque (`Torque-Force`
//! blocks with an `F-Path Angle ... Torque` header, Nm). The operating points come in
//! sections: before the first `Results for` line, the no-load run; then a section per id
//! (`Results for Id [A]`, a "Fast Psid-Psiq-Identification") or per current angle beta
//! (`Results for Angle I-Up [Degree]`, a "Fast LD-LQ-Identification"). Within a section the
//! n-th table of each winding and the n-th torque table are operating point n. Windings 1, 2,
//! 3 are phases a, b, c. The psi and torque tables over the operating points (`summary.rs`)
//! are checked against the per-position tables, or make a map without rotor position when
//! the file has no per-position tables.
//!
//! What it computes: theta_el = p theta_mech + offset, with the offset that puts the no-load
//! flux's fundamental on +d (from a run whose currents are all zero); the amplitude-invariant
//! Park transform of the phase currents and flux linkages at theta_el; for an ldq run, the
//! current amplitude I of each row and its section's beta, whose convention it checks against
//! the currents. A last position after a short step whose phase currents do not give the
//! point's current at its angle (FEMAG writes the currents of the next full step there) is
//! dropped with a note (`tables.positions`). Must not: guess what is not in the file (a
//! missing no-load run or phase is an error).

mod parse;
mod summary;

pub use parse::{parse, FemagPoint, FemagRun, RunKind};
pub use summary::{Summary, SummaryRow};

use super::grid::{g, ColRef, RawTable, Sample};
use crate::error::{Diagnostic, Note, Result};
use crate::spec::{BetaConvention, IngestOptions, Positions, TableSource};
use std::f64::consts::{PI, TAU};

/// How the rows of a FEMAG file give the currents.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Layout {
    /// `id`, `iq` of each row (a psid-q run).
    Dq,
    /// I (A) in `id` and beta (rad) in `iq` of each row, in this convention (an ldq run).
    Polar(BetaConvention),
}

/// Amplitude-invariant Park transform of phase values at electrical angle `th`.
fn park(x: [f64; 3], th: f64) -> (f64, f64) {
    let (a, b, c) = (x[0], x[1], x[2]);
    let s = 2.0 / 3.0;
    let d = s * (a * th.cos() + b * (th - TAU / 3.0).cos() + c * (th + TAU / 3.0).cos());
    let q = -s * (a * th.sin() + b * (th - TAU / 3.0).sin() + c * (th + TAU / 3.0).sin());
    (d, q)
}

fn max_current(pt: &FemagPoint) -> f64 {
    pt.currents
        .iter()
        .flat_map(|c| c.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()))
}

/// One operating point in dq: per row the electrical angle (rad) and id, iq, psi_d, psi_q.
struct Dq {
    th: Vec<f64>,
    i: Vec<(f64, f64)>,
    psi: Vec<(f64, f64)>,
}

fn to_dq(pt: &FemagPoint, p: f64, offset: f64) -> Dq {
    let th: Vec<f64> = pt
        .theta_mech_deg
        .iter()
        .map(|t| p * t.to_radians() + offset)
        .collect();
    Dq {
        i: (0..th.len()).map(|k| park(pt.currents[k], th[k])).collect(),
        psi: (0..th.len()).map(|k| park(pt.flux[k], th[k])).collect(),
        th,
    }
}

/// The rows of a FEMAG file in dq (or (I, beta)), electrical angle, and how they give the
/// currents.
pub(super) fn read(
    src: &TableSource,
    opts: &IngestOptions,
    pole_pairs: u32,
    bytes: &[u8],
    notes: &mut Vec<Note>,
) -> Result<(RawTable, Layout)> {
    let file = &src.file;
    let text = String::from_utf8_lossy(bytes);
    let mut run = parse(file, &text)?;
    if let Some(p) = run.pole_pairs {
        if p != pole_pairs {
            return Err(Diagnostic::input(format!(
                "the FEMAG file says {p} pole pairs, but machine.pole_pairs = {pole_pairs}; the \
                 angle conversion needs the right number: set machine.pole_pairs = {p}"
            ))
            .file(file)
            .field("machine.pole_pairs"));
        }
    }
    if run.points.is_empty() || run.kind.is_none() {
        if let Some(s) = run.summary.clone() {
            return summary_map(src, &run, &s, notes);
        }
        return Err(unknown_run(file, &run));
    }
    let p = pole_pairs as f64;
    let (offset, no_load_line) = no_load_offset(file, &run, p)?;
    let mut dq: Vec<Dq> = run.points.iter().map(|pt| to_dq(pt, p, offset)).collect();
    partial_positions(src, opts, pole_pairs, &mut run, &mut dq, notes)?;
    let kind = run.kind.unwrap_or(RunKind::PsidPsiq);
    let (rows, layout) = match kind {
        RunKind::PsidPsiq => (dq_rows(&run, &dq), Layout::Dq),
        RunKind::Ldq => {
            let conv = ldq_convention(src, opts, &run, &dq)?;
            (polar_rows(&run, &dq), Layout::Polar(conv))
        }
    };
    if let Some(s) = &run.summary {
        notes.extend(summary_check(src, &run, &dq, s));
    }
    let used = match kind {
        RunKind::PsidPsiq => run.points.len(),
        RunKind::Ldq => run.points.iter().filter(|pt| pt.section.is_some()).count(),
    };
    notes.push(Note {
        file: Some(file.clone()),
        line: None,
        message: format!(
            "FEMAG result file{}: {} operating points of {} positions, p = {pole_pairs}{}; \
             phases a, b, c are windings 1, 2, 3; theta_el = p theta_mech + {} deg, the offset \
             that puts the no-load flux's fundamental on +d (no-load run at line {}); \
             amplitude-invariant dq of the peak phase currents and flux linkages{}",
            run.title
                .as_ref()
                .map_or(String::new(), |t| format!(" (\"{t}\")")),
            used,
            run.points[0].theta_mech_deg.len(),
            if run.pole_pairs.is_some() {
                " (as the file says)"
            } else {
                " (from the spec; the file does not say)"
            },
            g((offset.rem_euclid(TAU)) * 180.0 / PI),
            no_load_line,
            match layout {
                Layout::Dq => String::new(),
                Layout::Polar(c) => format!(
                    "; an ldq run: each point's current amplitude I from its phase currents \
                     and beta from its `{}` section, in FEMAG's convention ({}), checked \
                     against the currents",
                    RunKind::Ldq.label(),
                    c.formula()
                ),
            }
        ),
    });
    let col = |name: &str, index: usize| ColRef {
        name: name.to_string(),
        index,
    };
    let (cid, ciq) = match layout {
        Layout::Dq => (col("Current_K", 6), col("Current_K", 6)),
        Layout::Polar(_) => (col("Current_K", 6), col(RunKind::Ldq.label(), 1)),
    };
    Ok((
        RawTable {
            rows,
            id: cid,
            iq: ciq,
            theta: Some(col("Displ.", 2)),
            quantities: vec![col("Flux_k", 3), col("Flux_k", 3), col("Torque", 7)],
            extra: None,
        },
        layout,
    ))
}

/// A file whose operating points pmsmc cannot tell apart: no sections of a run kind it
/// reads (and no summary table).
fn unknown_run(file: &std::path::Path, run: &FemagRun) -> Diagnostic {
    let found = if run.labels.is_empty() {
        "none".to_string()
    } else {
        run.labels
            .iter()
            .map(|(l, line)| format!("`{l}` (line {line})"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let title = run
        .title
        .as_ref()
        .map_or("without a run title".to_string(), |t| format!("\"{t}\""));
    let tables = if run.points.is_empty() {
        "no per-position flux and torque tables".to_string()
    } else {
        format!(
            "{} operating point(s) of per-position tables outside any such section",
            run.points.len()
        )
    };
    let mut d = Diagnostic::input(format!(
        "this FEMAG run ({title}) is not a run type pmsmc reads: it reads a \"Fast \
         Psid-Psiq-Identification\" (sections `{}`), a \"Fast LD-LQ-Identification\" \
         (sections `{}`), or the psi and torque tables of either (\"Function: \
         PSID-Psiq-Identification\", \"Function: Ld-Lq-Identification RMS-values\"); the file \
         has {tables}, and its `Results for` sections are: {found}",
        RunKind::PsidPsiq.label(),
        RunKind::Ldq.label()
    ))
    .file(file);
    if let Some(pt) = run.points.first() {
        d = d.line(pt.lines[0]);
    }
    d
}

/// The offset of theta_el from the no-load run: the phase of the fundamental of the flux
/// space vector; and the run's first line.
fn no_load_offset(file: &std::path::Path, run: &FemagRun, p: f64) -> Result<(f64, usize)> {
    // The run before the first section, else any point with all currents zero.
    let Some(no_load) = run
        .points
        .iter()
        .filter(|pt| max_current(pt) < 1e-3)
        .min_by_key(|pt| pt.section.is_some())
    else {
        return Err(Diagnostic::input(
            "the FEMAG file has no no-load run (an operating point with all phase currents \
             zero): pmsmc puts the d axis on the no-load flux and needs that run",
        )
        .file(file)
        .line(run.points[0].lines[0]));
    };
    let (mut re, mut im) = (0.0, 0.0);
    // Positions over one period only (the repeated end position would count twice), and
    // not a last position after a short step (a partial position: its values are those of
    // the next full step, `partial_positions`).
    let period = 360.0 / p;
    let ths = &no_load.theta_mech_deg;
    let m = ths.len();
    let partial = m >= 4 && {
        let h = median(ths.windows(2).take(m - 2).map(|w| w[1] - w[0]).collect());
        let last = ths[m - 1] - ths[m - 2];
        h > 0.0 && last > 0.0 && last < h * (1.0 - 1e-3)
    };
    for (k, th) in ths.iter().enumerate() {
        if *th - ths[0] >= period - 1e-9 || (partial && k == m - 1) {
            break;
        }
        let f = no_load.flux[k];
        let alpha = 2.0 / 3.0 * (f[0] - 0.5 * f[1] - 0.5 * f[2]);
        let beta = (f[1] - f[2]) / 3f64.sqrt();
        let a = -(p * th.to_radians());
        re += alpha * a.cos() - beta * a.sin();
        im += alpha * a.sin() + beta * a.cos();
    }
    if re.hypot(im) < 1e-12 {
        return Err(Diagnostic::input(
            "the no-load run has no flux (no magnets?): pmsmc cannot place the d axis on it",
        )
        .file(file)
        .line(no_load.lines[0]));
    }
    Ok((im.atan2(re), no_load.lines[0]))
}

/// The median of `xs` (empty: 0).
fn median(mut xs: Vec<f64>) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// A partial last position: after a short step, with phase currents that do not give the
/// point's current at its angle. What was found at one point.
struct Partial {
    line: usize,
    theta: f64,
    step: f64,
    short: f64,
    /// (id, iq) of its currents at its angle, and the point's.
    got: (f64, f64),
    want: (f64, f64),
    /// The currents give the point's current at the next full step's angle.
    next_full: bool,
}

/// Find the operating points whose last position follows a short step and whose phase
/// currents there do not give the point's current; drop the last position of every point
/// with that short step (a FEMAG run moves every point through the same positions), or
/// refuse it with `tables.positions = "strict"`.
fn partial_positions(
    src: &TableSource,
    opts: &IngestOptions,
    pole_pairs: u32,
    run: &mut FemagRun,
    dq: &mut [Dq],
    notes: &mut Vec<Note>,
) -> Result<()> {
    let p = pole_pairs as f64;
    let tol_deg = src.snap_angle.to_degrees() / p;
    let tol_i = src.snap_current;
    // (point index, step, short step) of every point whose last step is short
    let mut short: Vec<(usize, f64, f64)> = Vec::new();
    let mut found: Option<Partial> = None;
    for (n, pt) in run.points.iter().enumerate() {
        let th = &pt.theta_mech_deg;
        let m = th.len();
        if m < 4 {
            continue;
        }
        let h = median(th.windows(2).take(m - 2).map(|w| w[1] - w[0]).collect());
        let last = th[m - 1] - th[m - 2];
        if !(h > 0.0 && last > 0.0 && last < h - tol_deg.max(1e-6 * h)) {
            continue;
        }
        short.push((n, h, last));
        if found.is_some() || max_current(pt) < 1e-3 {
            continue;
        }
        let d = &dq[n];
        let want = (
            median(d.i[..m - 1].iter().map(|x| x.0).collect()),
            median(d.i[..m - 1].iter().map(|x| x.1).collect()),
        );
        let got = d.i[m - 1];
        let off = |x: (f64, f64)| (x.0 - want.0).hypot(x.1 - want.1);
        if off(got) <= tol_i {
            continue;
        }
        let th_next = p * (th[m - 2] + h).to_radians() + (d.th[0] - p * th[0].to_radians());
        let at_next = park(pt.currents[m - 1], th_next);
        found = Some(Partial {
            line: pt.lines[m - 1],
            theta: th[m - 1],
            step: h,
            short: last,
            got,
            want,
            next_full: off(at_next) <= tol_i,
        });
    }
    let Some(f) = found else {
        return Ok(());
    };
    let why = format!(
        "the last position, {} deg mechanical, follows a short step of {} deg (the others \
         are {} deg), and its phase currents give id = {} A, iq = {} A there instead of the \
         operating point's {} A, {} A{}",
        g(f.theta),
        g(f.short),
        g(f.step),
        g(f.got.0),
        g(f.got.1),
        g(f.want.0),
        g(f.want.1),
        if f.next_full {
            format!(
                ": they are the currents of the next full step, {} deg",
                g(f.theta - f.short + f.step)
            )
        } else {
            String::new()
        }
    );
    if opts.positions == Positions::Strict {
        return Err(Diagnostic::input(format!(
            "a partial position: {why}; with tables.positions = \"strict\" it is refused \
             (\"drop-partial\", the default, drops it with a note)"
        ))
        .file(&src.file)
        .line(f.line)
        .field("tables.positions"));
    }
    let mut lines = Vec::new();
    for &(n, _, _) in &short {
        let pt = &mut run.points[n];
        let m = pt.theta_mech_deg.len();
        let l = pt.lines[m - 1];
        let o = pt.other_lines[m - 1];
        lines.push(format!("{l}, {}, {}, {}", o[0], o[1], o[2]));
        pt.lines.pop();
        pt.other_lines.pop();
        pt.theta_mech_deg.pop();
        pt.currents.pop();
        pt.flux.pop();
        pt.torque.pop();
        let d = &mut dq[n];
        d.th.pop();
        d.i.pop();
        d.psi.pop();
    }
    let shown: Vec<&str> = lines.iter().take(3).map(|s| s.as_str()).collect();
    let more = match lines.len().saturating_sub(shown.len()) {
        0 => String::new(),
        k => format!(" and {k} more points"),
    };
    notes.push(Note {
        file: Some(src.file.clone()),
        line: Some(f.line),
        message: format!(
            "dropped a partial position from {} operating points (tables.positions = \
             \"drop-partial\"): {why} (line {}); the rows dropped, with their winding 2, 3 and \
             torque rows: lines {}{more}",
            short.len(),
            f.line,
            shown.join("; ")
        ),
    });
    Ok(())
}

/// The rows of a psid-q run: each row's id, iq.
fn dq_rows(run: &FemagRun, dq: &[Dq]) -> Vec<Sample> {
    let mut rows = Vec::new();
    for (n, (pt, d)) in run.points.iter().zip(dq).enumerate() {
        for k in 0..d.th.len() {
            rows.push(Sample {
                line: pt.lines[k],
                point: Some(n.to_string()),
                id: d.i[k].0,
                iq: d.i[k].1,
                theta: d.th[k],
                vals: [d.psi[k].0, d.psi[k].1, pt.torque[k]],
                extra: 0.0,
            });
        }
    }
    rows
}

/// The rows of an ldq run (the points of its sections; the no-load run before them only
/// placed the d axis): each row's current amplitude I and its section's beta (rad).
fn polar_rows(run: &FemagRun, dq: &[Dq]) -> Vec<Sample> {
    let mut rows = Vec::new();
    for (n, (pt, d)) in run.points.iter().zip(dq).enumerate() {
        let Some((beta, _)) = pt.section else {
            continue;
        };
        for k in 0..d.th.len() {
            rows.push(Sample {
                line: pt.lines[k],
                point: Some(n.to_string()),
                id: d.i[k].0.hypot(d.i[k].1),
                iq: beta.to_radians(),
                theta: d.th[k],
                vals: [d.psi[k].0, d.psi[k].1, pt.torque[k]],
                extra: 0.0,
            });
        }
    }
    rows
}

/// The convention of an ldq run's beta, from its currents: at every point with current,
/// (id, iq) must be I (sin beta, cos beta) (FEMAG's) within the snap tolerances; a spec's
/// `tables.beta` is only ever "femag" for a FEMAG file.
fn ldq_convention(
    src: &TableSource,
    opts: &IngestOptions,
    run: &FemagRun,
    dq: &[Dq],
) -> Result<BetaConvention> {
    let mut worst: Option<(f64, usize, f64, f64, f64, f64)> = None;
    for (pt, d) in run.points.iter().zip(dq) {
        let Some((beta, _)) = pt.section else {
            continue;
        };
        let m = d.i.len();
        let (id, iq) = (
            d.i.iter().map(|x| x.0).sum::<f64>() / m as f64,
            d.i.iter().map(|x| x.1).sum::<f64>() / m as f64,
        );
        let i = id.hypot(iq);
        if i < 10.0 * src.snap_current {
            continue;
        }
        let (wd, wq) = BetaConvention::Femag.to_dq(i, beta.to_radians());
        let off = (id - wd).hypot(iq - wq) / i;
        if worst.is_none_or(|w| off > w.0) {
            worst = Some((off, pt.lines[0], id, iq, i, beta));
        }
    }
    let conv = BetaConvention::Femag;
    if let Some((off, line, id, iq, i, beta)) = worst {
        // within the angle snap tolerance (and a little more for the printed precision)
        if off > src.snap_angle.max(2e-3) {
            let fits: Vec<&str> = BetaConvention::ALL
                .iter()
                .filter(|c| {
                    let (a, b) = c.to_dq(i, beta.to_radians());
                    (id - a).hypot(iq - b) / i <= src.snap_angle.max(2e-3)
                })
                .map(|c| c.name())
                .collect();
            return Err(Diagnostic::input(format!(
                "the phase currents of this ldq point give id = {} A, iq = {} A (I = {} A), \
                 which is not beta = {} deg of its section in FEMAG's convention ({}){}: the \
                 d axis the no-load run places and the file's beta disagree; check the file",
                g(id),
                g(iq),
                g(i),
                g(beta),
                conv.formula(),
                if fits.is_empty() {
                    String::new()
                } else {
                    format!(" (it is in \"{}\")", fits.join("\", \""))
                }
            ))
            .file(&src.file)
            .line(line)
            .field(opts.polar.convention.map_or("Current_K", |_| "tables.beta")));
        }
    }
    Ok(conv)
}

/// The per-position tables against the file's own psi and torque table: the largest
/// difference of the mean over one period, per quantity, as a note.
fn summary_check(src: &TableSource, run: &FemagRun, dq: &[Dq], s: &Summary) -> Vec<Note> {
    let Some(len) = run.length_mm else {
        return vec![];
    };
    let period = TAU;
    let mut worst = [0.0f64; 3];
    let mut scale = [0.0f64; 3];
    let mut matched = 0;
    for (pt, d) in run.points.iter().zip(dq) {
        let m = d.th.len();
        let keep: Vec<usize> = (0..m)
            .filter(|&k| d.th[k] - d.th[0] < period - 1e-9)
            .collect();
        if keep.is_empty() {
            continue;
        }
        let mean =
            |f: &dyn Fn(usize) -> f64| keep.iter().map(|&k| f(k)).sum::<f64>() / keep.len() as f64;
        let (id, iq) = (mean(&|k| d.i[k].0), mean(&|k| d.i[k].1));
        let vals = [
            mean(&|k| d.psi[k].0),
            mean(&|k| d.psi[k].1),
            mean(&|k| pt.torque[k]),
        ];
        let imax = id.hypot(iq).max(1.0);
        let Some(r) = s.rows.iter().find(|r| {
            let (c, _) = s.si(r, len);
            (c[0] - id).hypot(c[1] - iq) <= 0.01 * imax + 0.5
        }) else {
            continue;
        };
        matched += 1;
        let (_, v) = s.si(r, len);
        for q in 0..3 {
            worst[q] = worst[q].max((v[q] - vals[q]).abs());
            scale[q] = scale[q].max(v[q].abs());
        }
    }
    if matched == 0 {
        return vec![];
    }
    let pct = |q: usize| {
        if scale[q] > 0.0 {
            100.0 * worst[q] / scale[q]
        } else {
            0.0
        }
    };
    vec![Note {
        file: Some(src.file.clone()),
        line: Some(s.line),
        message: format!(
            "checked: the file's own psi and torque table (\"{}\", per mm of the armature \
             length {} mm{}) matches the per-position tables' means over one period at {} of \
             {} operating points within psi_d {} Vs, psi_q {} Vs, torque {} Nm ({} %, {} %, {} \
             % of their largest values; the table prints 4 digits)",
            s.function,
            g(len),
            if s.rms { ", RMS values" } else { "" },
            matched,
            run.points.len(),
            g(worst[0]),
            g(worst[1]),
            g(worst[2]),
            g(pct(0)),
            g(pct(1)),
            g(pct(2))
        ),
    }]
}

/// A map without rotor position from the file's psi and torque table (a file without
/// per-position tables): psid-q rows in (id, iq), ldq rows in (I, beta).
fn summary_map(
    src: &TableSource,
    run: &FemagRun,
    s: &Summary,
    notes: &mut Vec<Note>,
) -> Result<(RawTable, Layout)> {
    let Some(len) = run.length_mm else {
        return Err(Diagnostic::input(format!(
            "the file has no per-position tables, and its psi and torque table (\"{}\") is \
             per mm of armature length, but the file gives no `Armature Length [mm]`",
            s.function
        ))
        .file(&src.file)
        .line(s.line));
    };
    let layout = if s.rms {
        Layout::Polar(BetaConvention::Femag)
    } else {
        Layout::Dq
    };
    let k = if s.rms { std::f64::consts::SQRT_2 } else { 1.0 };
    let rows = s
        .rows
        .iter()
        .map(|r| {
            let (c, v) = s.si(r, len);
            let (a, b) = match layout {
                Layout::Dq => (c[0], c[1]),
                Layout::Polar(_) => (r.i * k, r.beta_deg.to_radians()),
            };
            Sample {
                line: r.line,
                point: None,
                id: a,
                iq: b,
                theta: 0.0,
                vals: v,
                extra: 0.0,
            }
        })
        .collect();
    notes.push(Note {
        file: Some(src.file.clone()),
        line: Some(s.line),
        message: format!(
            "FEMAG result file{} without per-position tables: the map (without rotor position) \
             is its psi and torque table \"{}\" ({} operating points, per mm times the armature \
             length {} mm{})",
            run.title
                .as_ref()
                .map_or(String::new(), |t| format!(" (\"{t}\")")),
            s.function,
            s.rows.len(),
            g(len),
            if s.rms {
                "; RMS values times sqrt 2; beta in FEMAG's convention"
            } else {
                ""
            }
        ),
    });
    let col = |name: &str, index: usize| ColRef {
        name: name.to_string(),
        index,
    };
    let (cid, ciq, q) = if s.rms {
        (col("Wdg.-Curr", 1), col("Angle Beta", 2), [6, 7, 8])
    } else {
        (col("Id", 1), col("Iq", 2), [4, 5, 6])
    };
    Ok((
        RawTable {
            rows,
            id: cid,
            iq: ciq,
            theta: None,
            quantities: vec![col("Psi_d", q[0]), col("Psi_q", q[1]), col("Torque", q[2])],
            extra: None,
        },
        layout,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn park_of_a_balanced_set() {
        let th = 0.7;
        let (d0, q0) = (1.5, -0.25);
        let x = [0.0, 1.0, 2.0].map(|k: f64| {
            let a = th - k * TAU / 3.0;
            d0 * a.cos() - q0 * a.sin()
        });
        let (d, q) = park(x, th);
        assert!((d - d0).abs() < 1e-12 && (q - q0).abs() < 1e-12, "{d} {q}");
    }
}
