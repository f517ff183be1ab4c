//! Physical checks of an assembled flux map, and the documented repairs of noisy maps.
//!
//! Owns: the inductance form's conversion to flux, the flux magnitude against its declared
//! unit, the torque identity, the positive definite incremental inductance (every node, with
//! the lines of the values the failing difference used), the declared ranges against the grid,
//! and the `tables.repair` smoothing and monotone repairs. Each check is an error by default
//! and names the key that relaxes it. Must not: change a map except through a repair the spec
//! asked for, or derive controller tables (that is `model`).

use super::grid::{g, RawTable};
use crate::error::{Diagnostic, Note, Result};
use crate::model::{FluxMap, Grid3};
use crate::spec::{
    BetaConvention, Currents, GridCheck, IngestOptions, Repair, Spec, TableSource, Values,
};

fn note(src: &TableSource, line: Option<usize>, message: String) -> Note {
    Note {
        file: Some(src.file.clone()),
        line,
        message,
    }
}

/// The inductance form (Ld, Lq, Psi per row) into flux linkages: psi_d = Ld id + Psi,
/// psi_q = Lq iq. Notes where the reverse conversion (the apparent Ld the `"inductance"`
/// feed-forward uses) is ill-conditioned.
pub(super) fn inductance_to_flux(
    src: &TableSource,
    opts: &IngestOptions,
    t: &mut RawTable,
    notes: &mut Vec<Note>,
) -> Result<()> {
    let to_dq = |a: f64, b: f64| match &opts.currents {
        Currents::Dq { .. } => (a, b),
        Currents::Polar { .. } => opts
            .polar
            .convention
            .unwrap_or(BetaConvention::FromQ)
            .to_dq(a, b),
    };
    let (mut at_zero, mut ill, mut ill_max, mut first_line) = (0usize, 0usize, 0.0f64, None);
    for r in t.rows.iter_mut() {
        let (id, iq) = to_dq(r.id, r.iq);
        let (ld, lq, psi_m) = (r.vals[0], r.vals[1], r.extra);
        r.vals[0] = ld * id + psi_m;
        r.vals[1] = lq * iq;
        // 0.1 mVs of flux error changes the apparent Ld by 1e-4 / (|Ld| |id|) (relative).
        if id.abs() < 1e-9 {
            at_zero += 1;
        } else if ld != 0.0 && 1e-4 / (ld.abs() * id.abs()) > 0.1 {
            ill += 1;
            ill_max = ill_max.max(id.abs());
            first_line.get_or_insert(r.line);
        }
    }
    let mut msg = format!(
        "inductance form converted to flux linkages: psi_d = Ld id + Psi, psi_q = Lq iq (Ld, Lq \
         apparent inductances); {at_zero} rows at id = 0 take psi_d = Psi \
         there, so their Ld does not enter the map"
    );
    if ill > 0 {
        msg.push_str(&format!(
            "; warning: the reverse conversion (the apparent Ld of the \"inductance\" \
             feed-forward) is ill-conditioned at {ill} rows with 0 < |id| <= {} A, where 0.1 mVs \
             of flux changes Ld by more than 10 %",
            g(ill_max)
        ));
    }
    notes.push(note(src, first_line, msg));
    Ok(())
}

/// Lines `first-last` of the rows of operating point (a, b).
fn node_lines(map: &FluxMap, lines: &[usize], a: usize, b: usize) -> String {
    let n = map.theta.len;
    let base = (a * map.iq.len + b) * n;
    let ls = &lines[base..base + n];
    let (lo, hi) = (
        ls.iter().copied().min().unwrap_or(0),
        ls.iter().copied().max().unwrap_or(0),
    );
    if lo == hi {
        format!("line {lo}")
    } else {
        format!("lines {lo}-{hi}")
    }
}

fn node_text(map: &FluxMap, a: usize, b: usize, c: Option<usize>) -> String {
    let mut s = format!("id = {} A, iq = {} A", g(map.id.node(a)), g(map.iq.node(b)));
    if let (Some(c), true) = (c, map.theta.len > 1) {
        s.push_str(&format!(
            ", theta = {} deg",
            g(map.theta.node(c).to_degrees())
        ));
    }
    s
}

/// Flux magnitude, repair, positive definite inductance, torque identity; then a note with
/// the assumptions made. A map pmsmc `resampled` from an (I, beta) grid (whose own nodes
/// `polar.rs` checked) is not refused as the user's data: its torque identity holds by
/// construction, and an inductance that is not positive definite is the resampling's.
pub(super) fn physical(
    src: &TableSource,
    opts: &IngestOptions,
    pole_pairs: u32,
    resampled: bool,
    map: &mut FluxMap,
    lines: &[usize],
    notes: &mut Vec<Note>,
) -> Result<()> {
    flux_magnitude(src, opts, map, lines, notes)?;
    if !resampled {
        torque_identity(src, opts, pole_pairs, map, lines, None, notes)?;
    }
    match opts.repair {
        Repair::None => {}
        Repair::Smooth => smooth(src, map, lines, notes)?,
        Repair::Monotone => monotone(src, map, lines, notes)?,
    }
    positive_definite(src, opts, map, lines, resampled)?;
    Ok(())
}

fn flux_unit(opts: &IngestOptions) -> String {
    match &opts.values {
        Values::Flux { psi_d, .. } => format!("\"{}\"", psi_d.unit),
        Values::Inductance { psi_m, ld, .. } => {
            format!("\"{}\" (psi_m) and \"{}\" (ld, lq)", psi_m.unit, ld.unit)
        }
    }
}

fn flux_magnitude(
    src: &TableSource,
    opts: &IngestOptions,
    map: &FluxMap,
    lines: &[usize],
    notes: &mut Vec<Note>,
) -> Result<()> {
    let (mut max, mut at) = (0.0f64, 0usize);
    for (k, (d, q)) in map.psi_d.data.iter().zip(&map.psi_q.data).enumerate() {
        let m = d.hypot(*q);
        if m > max {
            max = m;
            at = k;
        }
    }
    // The no-load flux: at the node nearest to zero current, mean over the period.
    let (a0, b0) = (map.id.nearest_to_zero(), map.iq.nearest_to_zero());
    let n = map.theta.len;
    let mean = |grid: &Grid3| (0..n).map(|c| grid.at(a0, b0, c)).sum::<f64>() / n as f64;
    let no_load = mean(&map.psi_d).hypot(mean(&map.psi_q));
    let r = opts.flux_range_vs;
    if !(r.lo..=r.hi).contains(&max) {
        let (c, rest) = (at % n, at / n);
        let (a, b) = (rest / map.iq.len, rest % map.iq.len);
        let mut d = Diagnostic::input(format!(
            "the largest flux linkage in the map is {} Vs (at {}), read with the unit {} \
             declared in the spec; that is outside tables.flux_range_vs = [{}, {}] Vs, the \
             plausible range for an electrical machine: check the unit of the flux columns \
             (Vs against mVs), or set tables.flux_range_vs if the machine really is that small \
             or large",
            g(max),
            node_text(map, a, b, Some(c)),
            flux_unit(opts),
            g(r.lo),
            g(r.hi)
        ))
        .file(&src.file)
        .field("tables.flux_range_vs");
        if let Some(&l) = lines.get(at) {
            d = d.line(l);
        }
        return Err(d);
    }
    notes.push(note(
        src,
        None,
        format!(
            "assumed: currents and flux linkages are peak values in amplitude-invariant dq, \
             flux read as {} (largest |psi| {} Vs; no-load |psi| {} Vs at {}), within \
             tables.flux_range_vs = [{}, {}] Vs",
            flux_unit(opts),
            g(max),
            g(no_load),
            node_text(map, a0, b0, None),
            g(r.lo),
            g(r.hi)
        ),
    ));
    Ok(())
}

/// Mean torque over the period against 1.5 p (psi_d iq - psi_q id) at every operating point;
/// with `polar`, the map is over (I, beta) in that convention.
pub(super) fn torque_identity(
    src: &TableSource,
    opts: &IngestOptions,
    pole_pairs: u32,
    map: &FluxMap,
    lines: &[usize],
    polar: Option<BetaConvention>,
    notes: &mut Vec<Note>,
) -> Result<()> {
    let Some(t) = &map.torque else {
        notes.push(note(
            src,
            None,
            format!(
                "assumed: no torque column, so the torque is 1.5 p (psi_d iq - psi_q id) with \
                 p = {pole_pairs} (machine.pole_pairs); nothing checks the flux against a torque"
            ),
        ));
        return Ok(());
    };
    let r = match polar {
        None => identity_residuals(map, t, pole_pairs),
        Some(c) => identity_with(map, t, pole_pairs, |a, b| {
            c.to_dq(map.id.node(a), map.iq.node(b))
        }),
    };
    let node_text = |map: &FluxMap, a: usize, b: usize, c: Option<usize>| match polar {
        None => node_text(map, a, b, c),
        Some(_) => format!(
            "I = {} A, beta = {} deg",
            g(map.id.node(a)),
            g(map.iq.node(b).to_degrees())
        ),
    };
    let tol = opts.torque_tolerance_pct / 100.0;
    let scale = r.iter().fold(0.0f64, |s, x| s.max(x.mean.abs()));
    let allowed = |x: &Residual| (tol * x.mean.abs().max(0.1 * scale)).max(x.scatter);
    let mut bad: Vec<&Residual> = r
        .iter()
        .filter(|x| (x.mean - x.ident).abs() > allowed(x))
        .collect();
    let widest = r.iter().fold(0.0f64, |s, x| s.max(x.scatter));
    // Least-squares factor between the column and the identity, for the hint.
    let (sxy, syy) = r.iter().fold((0.0, 0.0), |(a, b), x| {
        (a + x.mean * x.ident, b + x.ident * x.ident)
    });
    let k = if syy > 0.0 { sxy / syy } else { f64::NAN };
    let worst_ratio = r
        .iter()
        .map(|x| (x.mean - x.ident).abs() / allowed(x).max(f64::MIN_POSITIVE))
        .fold(0.0f64, f64::max);
    if bad.is_empty() {
        notes.push(note(
            src,
            None,
            format!(
                "checked: the mean torque over the period matches 1.5 p (psi_d iq - psi_q id) \
                 (p = {pole_pairs}) at all {} operating points within {} % of their mean torque \
                 (at least {} Nm, a tenth of the largest mean torque{}; \
                 tables.torque_tolerance_pct = {}); the worst uses {} % of that tolerance",
                r.len(),
                g(100.0 * tol),
                g(0.1 * scale * tol),
                scatter_text(widest, 0.1 * scale * tol),
                g(100.0 * tol),
                g(100.0 * worst_ratio)
            ),
        ));
        return Ok(());
    }
    bad.sort_by(|x, y| {
        let ex = (x.mean - x.ident).abs() / allowed(x);
        let ey = (y.mean - y.ident).abs() / allowed(y);
        ey.total_cmp(&ex)
    });
    let w = bad[0];
    // What the pattern says comes first: a sign or a factor at every node is a convention
    // or a unit, not noise at a few points.
    let lead = if (k + 1.0).abs() < 0.05 {
        "the torque column is the negative of the identity at every node: is its sign \
         convention (motor/generator) or the angle direction reversed? It does not match"
            .to_string()
    } else if k.is_finite() && (k - 1.0).abs() > 0.05 && fits_factor(&r, k, tol, scale) {
        match likely_causes(k, pole_pairs) {
            Some(why) => format!(
                "the torque column is {} times the identity at every node, {why}. It does not \
                 match",
                g(k)
            ),
            None => format!(
                "the torque column is {} times the identity at every node: check the torque \
                 and flux units (Nm/kNm, Vs/mVs) and machine.pole_pairs = {pole_pairs}. It \
                 does not match",
                g(k)
            ),
        }
    } else {
        "the torque column does not match".to_string()
    };
    let first_line = lines[(w.a * map.iq.len + w.b) * map.theta.len];
    Err(Diagnostic::input(format!(
        "{lead} the flux linkages at {} of {} operating points: the worst is {} ({}), mean \
         torque {} Nm against 1.5 p (psi_d iq - psi_q id) = {} Nm (p = {pole_pairs}), more than \
         tables.torque_tolerance_pct = {} % of the mean (at least {} Nm{}){}. Fix the data, or \
         raise tables.torque_tolerance_pct if the difference is real",
        bad.len(),
        r.len(),
        node_text(map, w.a, w.b, None),
        node_lines(map, lines, w.a, w.b),
        g(w.mean),
        g(w.ident),
        g(100.0 * tol),
        g(0.1 * scale * tol),
        scatter_text(w.scatter, 0.1 * scale * tol),
        also(bad[1..].iter().map(|x| {
            format!(
                "{} ({})",
                node_text(map, x.a, x.b, None),
                node_lines(map, lines, x.a, x.b)
            )
        }))
    ))
    .file(&src.file)
    .line(first_line)
    .field("tables.torque_tolerance_pct"))
}

/// The most places a message lists after its worst one.
const LISTED: usize = 4;

/// `; also at a, b, c, d and 26 more` for the places after the worst (empty when none).
fn also(places: impl ExactSizeIterator<Item = String>) -> String {
    let n = places.len();
    if n == 0 {
        return String::new();
    }
    let shown: Vec<String> = places.take(LISTED).collect();
    let more = if n > LISTED {
        format!(" and {} more", n - LISTED)
    } else {
        String::new()
    };
    format!("; also at {}{more}", shown.join(", "))
}

/// Whether `mean = k * ident` holds at every node within the tolerance.
/// What a torque column `k` times the identity at every node most likely means: the ratios
/// of small integers and roots that a wrong constant or convention gives, each within 1.5 %.
/// `None` when `k` is near none of them.
fn likely_causes(k: f64, pole_pairs: u32) -> Option<String> {
    let r2 = std::f64::consts::SQRT_2;
    let r3 = 3f64.sqrt();
    let mut known: Vec<(f64, String, String)> = vec![
        (2.0 / 3.0, "2/3".into(), "currents and flux linkages of the power-invariant dq transform (sqrt(3/2) times the amplitude-invariant ones pmsmc expects)".into()),
        (1.5, "3/2".into(), "the 3/2 of the dq transform: amplitude-invariant currents and flux linkages expected".into()),
        (r2, "sqrt(2)".into(), "rms currents or rms flux linkages where peak values are expected".into()),
        (1.0 / r2, "1/sqrt(2)".into(), "peak currents or flux linkages where the torque is of rms ones".into()),
        (2.0, "2".into(), "both currents and flux linkages rms where peak values are expected".into()),
        (0.5, "1/2".into(), "both currents and flux linkages peak where the torque is of rms ones".into()),
        (r3, "sqrt(3)".into(), "line-to-line quantities where phase quantities are expected".into()),
        (1.0 / r3, "1/sqrt(3)".into(), "phase quantities where the torque is of line-to-line ones".into()),
        (1000.0, "1000".into(), "check the torque and flux units: flux linkages in Vs mapped as mVs, or a torque in Nm mapped as kNm".into()),
        (0.001, "1/1000".into(), "check the torque and flux units: flux linkages in mVs mapped as Vs, or a torque in kNm mapped as Nm".into()),
    ];
    for n in (1..=64u32).filter(|&n| n != pole_pairs) {
        known.push((
            n as f64 / pole_pairs as f64,
            format!("{n}/{pole_pairs}"),
            format!("machine.pole_pairs = {n}, not {pole_pairs}"),
        ));
    }
    let near: Vec<String> = known
        .iter()
        .filter(|(v, _, _)| (k / v - 1.0).abs() <= 0.015)
        .map(|(_, frac, why)| format!("{frac}: {why}"))
        .collect();
    (!near.is_empty()).then(|| format!("close to {}", near.join("; or ")))
}

/// The scatter floor in a message, when it is the wider one.
fn scatter_text(scatter: f64, floor: f64) -> String {
    if scatter > floor {
        format!(
            ", and no less than the standard error of the period mean where the torque \
             scatters from position to position: up to {} Nm",
            g(scatter)
        )
    } else {
        String::new()
    }
}

fn fits_factor(r: &[Residual], k: f64, tol: f64, scale: f64) -> bool {
    r.iter()
        .all(|x| (x.mean - k * x.ident).abs() <= tol * x.mean.abs().max(0.1 * scale))
}

pub(super) struct Residual {
    pub a: usize,
    pub b: usize,
    pub mean: f64,
    pub ident: f64,
    /// The standard error of `mean` from the torque's position-to-position scatter (Nm):
    /// a robust sigma from the median |second difference| around the period
    /// (1.4826 median / sqrt 6, the white-noise ratio), over sqrt(positions). A solver's
    /// torque (Maxwell stress, mesh moving step by step) scatters from one position to the
    /// next; its period mean is known no better than that. One wild value leaves it alone.
    pub scatter: f64,
}

/// The standard error of the mean of a periodic series from its scatter; see
/// [`Residual::scatter`].
fn scatter_of_mean(v: &[f64]) -> f64 {
    let n = v.len();
    if n < 3 {
        return 0.0;
    }
    let mut d2: Vec<f64> = (0..n)
        .map(|k| (v[(k + n - 1) % n] - 2.0 * v[k] + v[(k + 1) % n]).abs())
        .collect();
    d2.sort_by(f64::total_cmp);
    let median = if n % 2 == 1 {
        d2[n / 2]
    } else {
        0.5 * (d2[n / 2 - 1] + d2[n / 2])
    };
    1.4826 * median / 6f64.sqrt() / (n as f64).sqrt()
}

/// Mean torque and the identity at every operating point of `map` (id, iq from its axes).
pub(super) fn identity_residuals(map: &FluxMap, t: &Grid3, pole_pairs: u32) -> Vec<Residual> {
    identity_with(map, t, pole_pairs, |a, b| (map.id.node(a), map.iq.node(b)))
}

/// [`identity_residuals`] with the currents of node (a, b) given by `dq`.
pub(super) fn identity_with(
    map: &FluxMap,
    t: &Grid3,
    pole_pairs: u32,
    dq: impl Fn(usize, usize) -> (f64, f64),
) -> Vec<Residual> {
    let n = map.theta.len;
    let mut out = Vec::with_capacity(map.id.len * map.iq.len);
    for a in 0..map.id.len {
        for b in 0..map.iq.len {
            let mean = |grid: &Grid3| (0..n).map(|c| grid.at(a, b, c)).sum::<f64>() / n as f64;
            let (id, iq) = dq(a, b);
            let ident = 1.5 * pole_pairs as f64 * (mean(&map.psi_d) * iq - mean(&map.psi_q) * id);
            let series: Vec<f64> = (0..n).map(|c| t.at(a, b, c)).collect();
            out.push(Residual {
                a,
                b,
                mean: mean(t),
                ident,
                scatter: scatter_of_mean(&series),
            });
        }
    }
    out
}

/// The incremental inductance at a node, as `model` computes it (central differences inside,
/// one-sided at the ends), with the node indices each difference used.
struct Incremental {
    ldd: f64,
    ldq: f64,
    lqd: f64,
    lqq: f64,
    /// Nodes (along the axis) of the d and q differences.
    d_nodes: (usize, usize),
    q_nodes: (usize, usize),
}

fn span(k: usize, n: usize) -> (usize, usize) {
    if n < 2 {
        (0, 0)
    } else if k == 0 {
        (0, 1)
    } else if k == n - 1 {
        (n - 2, n - 1)
    } else {
        (k - 1, k + 1)
    }
}

fn incremental(map: &FluxMap, a: usize, b: usize, c: usize) -> Incremental {
    let (n0, n1) = (map.id.len, map.iq.len);
    let (a0, a1) = span(a, n0);
    let (b0, b1) = span(b, n1);
    let hd = map.id.step * (a1 - a0).max(1) as f64;
    let hq = map.iq.step * (b1 - b0).max(1) as f64;
    let (pd, pq) = (&map.psi_d, &map.psi_q);
    Incremental {
        ldd: (pd.at(a1, b, c) - pd.at(a0, b, c)) / hd,
        ldq: (pd.at(a, b1, c) - pd.at(a, b0, c)) / hq,
        lqd: (pq.at(a1, b, c) - pq.at(a0, b, c)) / hd,
        lqq: (pq.at(a, b1, c) - pq.at(a, b0, c)) / hq,
        d_nodes: (a0, a1),
        q_nodes: (b0, b1),
    }
}

fn pd_ok(l: &Incremental) -> bool {
    l.ldd > 0.0 && l.lqq > 0.0 && l.ldd * l.lqq - l.ldq * l.lqd > 0.0
}

/// Every node whose incremental inductance matrix is not positive definite.
fn bad_nodes(map: &FluxMap) -> Vec<(usize, usize, usize, Incremental)> {
    let mut bad = Vec::new();
    for a in 0..map.id.len {
        for b in 0..map.iq.len {
            for c in 0..map.theta.len {
                let l = incremental(map, a, b, c);
                if !pd_ok(&l) {
                    bad.push((a, b, c, l));
                }
            }
        }
    }
    bad
}

fn positive_definite(
    src: &TableSource,
    opts: &IngestOptions,
    map: &FluxMap,
    lines: &[usize],
    resampled: bool,
) -> Result<()> {
    let bad = bad_nodes(map);
    if bad.is_empty() {
        return Ok(());
    }
    let (n1, n2) = (map.iq.len, map.theta.len);
    let line = |a: usize, b: usize, c: usize| lines[(a * n1 + b) * n2 + c];
    let mut first_line = None;
    // The first few nodes in grid order (the first one's lines locate the error).
    let items: Vec<String> = bad
        .iter()
        .take(LISTED + 1)
        .map(|(a, b, c, l)| {
            let mut why = Vec::new();
            let (d0, d1) = l.d_nodes;
            let (q0, q1) = l.q_nodes;
            if l.ldd <= 0.0 {
                let (x, y) = (line(d0, *b, *c), line(d1, *b, *c));
                first_line.get_or_insert(x.min(y));
                why.push(format!("dpsi_d/did = {:.3e} H (lines {x}, {y})", l.ldd));
            }
            if l.lqq <= 0.0 {
                let (x, y) = (line(*a, q0, *c), line(*a, q1, *c));
                first_line.get_or_insert(x.min(y));
                why.push(format!("dpsi_q/diq = {:.3e} H (lines {x}, {y})", l.lqq));
            }
            if why.is_empty() {
                let ls = [
                    line(d0, *b, *c),
                    line(d1, *b, *c),
                    line(*a, q0, *c),
                    line(*a, q1, *c),
                ];
                first_line.get_or_insert(ls.iter().copied().min().unwrap_or(0));
                why.push(format!(
                    "det = {:.3e} H^2 <= 0 (cross terms {:.3e}, {:.3e} H; lines {}, {}, {}, {})",
                    l.ldd * l.lqq - l.ldq * l.lqd,
                    l.ldq,
                    l.lqd,
                    ls[0],
                    ls[1],
                    ls[2],
                    ls[3]
                ));
            }
            format!("{}: {}", node_text(map, *a, *b, Some(*c)), why.join(", "))
        })
        .collect();
    let total = map.id.len * map.iq.len * map.theta.len;
    if resampled {
        return Err(resample_not_positive(
            src, opts, map, &bad, &items, first_line,
        ));
    }
    let repair = match opts.repair {
        Repair::None => ": fix the data, or set tables.repair = \"smooth\" or \"monotone\" \
                         (docs/spec.md says what each changes)"
            .to_string(),
        r => format!(
            " even after tables.repair = \"{}\": fix the data",
            if r == Repair::Smooth {
                "smooth"
            } else {
                "monotone"
            }
        ),
    };
    let more = match bad.len().saturating_sub(items.len()) {
        0 => String::new(),
        n => format!("; and {n} more"),
    };
    let mut d = Diagnostic::input(format!(
        "the flux map is not physically consistent at {} of {total} nodes: the incremental \
         inductance matrix [[dpsi_d/did, dpsi_d/diq], [dpsi_q/did, dpsi_q/diq]] must be positive \
         definite (psi_d rising with id, psi_q with iq, positive determinant){repair}; it is not \
         at {}{more}",
        bad.len(),
        items.join("; ")
    ))
    .file(&src.file)
    .field("tables.repair");
    if let Some(l) = first_line {
        d = d.line(l);
    }
    Err(d)
}

/// The map resampled from an (I, beta) grid whose own nodes passed the inductance check is
/// not positive definite between them: the resampling's doing, not the data's.
fn resample_not_positive(
    src: &TableSource,
    opts: &IngestOptions,
    map: &FluxMap,
    bad: &[(usize, usize, usize, Incremental)],
    items: &[String],
    first_line: Option<usize>,
) -> Diagnostic {
    let total = map.id.len * map.iq.len * map.theta.len;
    let repair = match opts.repair {
        Repair::None => ", or set tables.repair = \"monotone\" or \"smooth\"",
        _ => "",
    };
    let more = match bad.len().saturating_sub(items.len()) {
        0 => String::new(),
        n => format!("; and {n} more"),
    };
    let mut d = Diagnostic::input(format!(
        "the map resampled from the (I, beta) grid is not positive definite at {} of {total} \
         (id, iq) nodes although the (I, beta) data are at their own nodes: the resampling \
         overshoots between them (a sharp saturation knee between the file's current steps); \
         resample onto fewer or other nodes (tables.resample, now id = {}..{} A with {} nodes, \
         iq = {}..{} A with {} nodes){repair}; it is not at {}{more}",
        bad.len(),
        g(map.id.start),
        g(map.id.end()),
        map.id.len,
        g(map.iq.start),
        g(map.iq.end()),
        map.iq.len,
        items.join("; ")
    ))
    .file(&src.file)
    .field("tables.resample");
    if let Some(l) = first_line {
        d = d.line(l);
    }
    d
}

/// One pass of the linear-preserving [1 2 1]/4 filter along id (axis 0) or iq (axis 1).
fn filter_pass(grid: &mut Grid3, axis: usize) {
    let [n0, n1, n2] = grid.dims;
    let n = if axis == 0 { n0 } else { n1 };
    if n < 3 {
        return;
    }
    let old = grid.clone();
    for a in 0..n0 {
        for b in 0..n1 {
            for c in 0..n2 {
                let k = if axis == 0 { a } else { b };
                if k == 0 || k == n - 1 {
                    continue; // linear extrapolation at the ends leaves them unchanged
                }
                let at = |j: usize| {
                    if axis == 0 {
                        old.at(j, b, c)
                    } else {
                        old.at(a, j, c)
                    }
                };
                grid.set(a, b, c, 0.25 * at(k - 1) + 0.5 * at(k) + 0.25 * at(k + 1));
            }
        }
    }
}

/// The largest change between two grids and where (data index).
fn largest_change(before: &Grid3, after: &Grid3) -> (f64, usize) {
    before
        .data
        .iter()
        .zip(&after.data)
        .enumerate()
        .fold((0.0, 0), |(m, at), (k, (x, y))| {
            if (x - y).abs() > m {
                ((x - y).abs(), k)
            } else {
                (m, at)
            }
        })
}

fn repair_note(
    src: &TableSource,
    map: &FluxMap,
    lines: &[usize],
    before: (&Grid3, &Grid3),
    what: String,
) -> Note {
    let (cd, kd) = largest_change(before.0, &map.psi_d);
    let (cq, kq) = largest_change(before.1, &map.psi_q);
    let describe = |k: usize| {
        let n = map.theta.len;
        let (c, rest) = (k % n, k / n);
        node_text(map, rest / map.iq.len, rest % map.iq.len, Some(c))
    };
    let (md, mq) = (map.psi_d.max_abs(), map.psi_q.max_abs());
    let pct = |x: f64, m: f64| if m > 0.0 { 100.0 * x / m } else { 0.0 };
    let line = lines.get(if cd >= cq { kd } else { kq }).copied();
    note(
        src,
        line,
        format!(
            "{what}; largest change psi_d {} Vs ({} % of max, at {}), psi_q {} Vs ({} % of max, \
             at {}); the torque column is left as it was",
            g(cd),
            g(pct(cd, md)),
            describe(kd),
            g(cq),
            g(pct(cq, mq)),
            describe(kq)
        ),
    )
}

/// `tables.repair = "smooth"`: passes of the [1 2 1]/4 filter along id and iq on psi_d and
/// psi_q until every node is positive definite (at most 50 passes).
fn smooth(
    src: &TableSource,
    map: &mut FluxMap,
    lines: &[usize],
    notes: &mut Vec<Note>,
) -> Result<()> {
    let before = (map.psi_d.clone(), map.psi_q.clone());
    let initially = bad_nodes(map).len();
    let mut passes = 0;
    while passes < 50 && !bad_nodes(map).is_empty() {
        for grid in [&mut map.psi_d, &mut map.psi_q] {
            filter_pass(grid, 0);
            filter_pass(grid, 1);
        }
        passes += 1;
    }
    let what = format!(
        "tables.repair = \"smooth\": {passes} passes of the [1 2 1]/4 filter along id and iq \
         (ends kept) on psi_d and psi_q; {initially} nodes were not positive definite before"
    );
    notes.push(repair_note(src, map, lines, (&before.0, &before.1), what));
    Ok(())
}

/// Pool-adjacent-violators: the non-decreasing sequence nearest to `y` in least squares.
fn isotonic(y: &[f64]) -> Vec<f64> {
    // Blocks of (mean, weight).
    let mut blocks: Vec<(f64, usize)> = Vec::with_capacity(y.len());
    for &v in y {
        blocks.push((v, 1));
        while blocks.len() > 1 {
            let (m2, w2) = blocks[blocks.len() - 1];
            let (m1, w1) = blocks[blocks.len() - 2];
            if m1 <= m2 {
                break;
            }
            blocks.pop();
            let w = w1 + w2;
            if let Some(last) = blocks.last_mut() {
                *last = ((m1 * w1 as f64 + m2 * w2 as f64) / w as f64, w);
            }
        }
    }
    blocks
        .iter()
        .flat_map(|&(m, w)| (0..w).map(move |_| m))
        .collect()
}

/// Make `f` rise along its line with a slope of at least `smin` per node, changing it as
/// little as possible (least squares).
fn monotone_line(f: &[f64], smin: f64) -> Vec<f64> {
    let shifted: Vec<f64> = f
        .iter()
        .enumerate()
        .map(|(k, v)| v - smin * k as f64)
        .collect();
    isotonic(&shifted)
        .iter()
        .enumerate()
        .map(|(k, v)| v + smin * k as f64)
        .collect()
}

/// `tables.repair = "monotone"`: psi_d rising along id and psi_q along iq with at least 5 %
/// of the median slope, by the least change (isotonic regression).
fn monotone(
    src: &TableSource,
    map: &mut FluxMap,
    lines: &[usize],
    notes: &mut Vec<Note>,
) -> Result<()> {
    let before = (map.psi_d.clone(), map.psi_q.clone());
    let initially = bad_nodes(map).len();
    let [n0, n1, n2] = map.psi_d.dims;
    let median_slope = |grid: &Grid3, axis: usize| {
        let mut s: Vec<f64> = Vec::new();
        for a in 0..n0 {
            for b in 0..n1 {
                for c in 0..n2 {
                    if axis == 0 && a + 1 < n0 {
                        s.push(grid.at(a + 1, b, c) - grid.at(a, b, c));
                    }
                    if axis == 1 && b + 1 < n1 {
                        s.push(grid.at(a, b + 1, c) - grid.at(a, b, c));
                    }
                }
            }
        }
        s.sort_by(f64::total_cmp);
        s.get(s.len() / 2).copied().unwrap_or(0.0).max(0.0)
    };
    let sd = 0.05 * median_slope(&map.psi_d, 0);
    let sq = 0.05 * median_slope(&map.psi_q, 1);
    for b in 0..n1 {
        for c in 0..n2 {
            let f: Vec<f64> = (0..n0).map(|a| map.psi_d.at(a, b, c)).collect();
            for (a, v) in monotone_line(&f, sd).into_iter().enumerate() {
                map.psi_d.set(a, b, c, v);
            }
        }
    }
    for a in 0..n0 {
        for c in 0..n2 {
            let f: Vec<f64> = (0..n1).map(|b| map.psi_q.at(a, b, c)).collect();
            for (b, v) in monotone_line(&f, sq).into_iter().enumerate() {
                map.psi_q.set(a, b, c, v);
            }
        }
    }
    let what = format!(
        "tables.repair = \"monotone\": psi_d made to rise along id and psi_q along iq with at \
         least 5 % of the median step ({} and {} Vs per node) by isotonic regression; {initially} \
         nodes were not positive definite before",
        g(sd),
        g(sq)
    );
    notes.push(repair_note(src, map, lines, (&before.0, &before.1), what));
    Ok(())
}

/// Declared ranges against the grid: a range entirely outside it is an error
/// (`ranges.grid_check = "warn"` makes it a warning); a range that ends at the grid's edge
/// where an operating point sits gets a warning that explains the clamping.
pub(super) fn ranges(
    spec: &Spec,
    opts: &IngestOptions,
    map: &FluxMap,
    _lines: &[usize],
    notes: &mut Vec<Note>,
) -> Result<()> {
    let tol = spec.tables.snap_current.max(1e-9);
    let id_ref = spec.torque_controller.map(|t| t.id_ref);
    let axes = [
        ("ranges.id_a", "id", &map.id, spec.ranges.id),
        ("ranges.iq_a", "iq", &map.iq, spec.ranges.iq),
    ];
    for (key, name, axis, r) in axes {
        let (g0, g1) = (axis.start, axis.end());
        if r.hi < g0 - tol || r.lo > g1 + tol {
            let msg = format!(
                "{key} = [{}, {}] A lies entirely outside the table's grid {name} = {}..{} A: the \
                 model would be clamped to the grid's edge for every input; declare the range \
                 the machine runs in (or set ranges.grid_check = \"warn\")",
                g(r.lo),
                g(r.hi),
                g(g0),
                g(g1)
            );
            match opts.grid_check {
                GridCheck::Error => return Err(spec.diagnostic(key, msg)),
                GridCheck::Warn => notes.push(spec.note(key, format!("warning: {msg}"))),
            }
            continue;
        }
        // Operating points: zero current, and the d-axis command of the torque controller.
        let mut points: Vec<(f64, &str)> = vec![(0.0, "zero current")];
        if name == "id" {
            if let Some(x) = id_ref {
                points.push((x, "torque_controller.id_ref_a"));
            }
        }
        for (bound, edge, side) in [(r.hi, g1, "upper"), (r.lo, g0, "lower")] {
            if (bound - edge).abs() > tol {
                continue;
            }
            let here: Vec<&(f64, &str)> = points
                .iter()
                .filter(|(p, _)| (p - bound).abs() <= tol)
                .collect();
            let Some((p, _)) = here.first() else {
                continue;
            };
            let what = here.iter().map(|(_, w)| *w).collect::<Vec<_>>().join(", ");
            let width = (r.hi - r.lo).abs();
            let (lo, hi) = if side == "upper" {
                (r.lo, r.hi + 0.1 * width)
            } else {
                (r.lo - 0.1 * width, r.hi)
            };
            notes.push(spec.note(
                key,
                format!(
                    "warning: `{key}` = [{}, {}] A ends at the grid's {side} edge {name} = {} A, \
                     and the operating point {name} = {} A ({what}) sits there: the measured \
                     {name} is clamped to {} A, so the PI never sees the current overshoot past \
                     it and the loop can hold a steady offset; widen the range past the edge \
                     (e.g. [{}, {}] A)",
                    g(r.lo),
                    g(r.hi),
                    g(edge),
                    g(*p),
                    g(bound),
                    g(lo),
                    g(hi)
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::likely_causes;

    #[test]
    fn a_torque_factor_names_its_likely_cause() {
        let c = likely_causes(4.0 / 3.0 * 0.998, 3).unwrap();
        assert!(c.contains("machine.pole_pairs = 4, not 3"), "{c}");
        let c = likely_causes(2.0 / 3.0, 4).unwrap();
        assert!(c.contains("power-invariant"), "{c}");
        // 3/2 with 4 pole pairs is also 6/4: both are said
        let c = likely_causes(1.5, 4).unwrap();
        assert!(
            c.contains("3/2: the 3/2") && c.contains("machine.pole_pairs = 6"),
            "{c}"
        );
        assert!(likely_causes(std::f64::consts::SQRT_2, 4)
            .unwrap()
            .contains("rms"));
        assert!(likely_causes(1.2345, 7).is_none());
    }

    use super::*;

    #[test]
    fn isotonic_regression() {
        assert_eq!(isotonic(&[1.0, 3.0, 2.0, 4.0]), vec![1.0, 2.5, 2.5, 4.0]);
        assert_eq!(isotonic(&[3.0, 2.0, 1.0]), vec![2.0, 2.0, 2.0]);
        let m = monotone_line(&[0.0, 1.0, 0.9, 3.0], 0.1);
        assert!(m.windows(2).all(|w| w[1] - w[0] >= 0.1 - 1e-12), "{m:?}");
    }

    #[test]
    fn filter_keeps_linear_functions() {
        let mut grid = Grid3::zeros("x", "Vs", [5, 4, 1]);
        for a in 0..5 {
            for b in 0..4 {
                grid.set(a, b, 0, 2.0 * a as f64 - 0.5 * b as f64 + 1.0);
            }
        }
        let before = grid.clone();
        filter_pass(&mut grid, 0);
        filter_pass(&mut grid, 1);
        assert_eq!(largest_change(&before, &grid).0, 0.0);
    }
}
