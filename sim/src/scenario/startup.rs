//! `startup`: the torque command stepping from 0 to [`TORQUE_NM`] at standstill and at
//! 2000 rpm, the whole proposed controller (torque-ripple + current controller), in fixed
//! point and f64, each on its own plant. Does the plant current stay within the spec's
//! declared ranges (and the FEA grid), and how far does the torque overshoot?

use super::figure::{Figure, Line, Lines, Pen};
use super::rig::{Command, Row, Trace};
use super::ripple::ms;
use super::signal::{max, mean, min, pp};
use super::{f1, opt, Bench, Options, Pair};
use pmsmc::error::Result;
use serde::Serialize;

pub const SPEEDS_RPM: [f64; 2] = [0.0, 2000.0];
pub const TORQUE_NM: f64 = 150.0;
/// Zero torque command before the step, s.
pub const PRE_S: f64 = 0.01;
/// After the step, s; the last [`FINAL_S`] of it is the steady state.
pub const POST_S: f64 = 0.04;
pub const FINAL_S: f64 = 0.01;

#[derive(Clone, Copy, Debug, Serialize)]
pub struct StartRun {
    /// Largest |i| of the plant before the step (T* = 0 from reset), A: how still the
    /// plant is when the step comes.
    pub pre_step_peak_abs_i_a: f64,
    /// From the step on: largest |i| of the plant, A.
    pub peak_abs_i_a: f64,
    pub id_min_a: f64,
    pub id_max_a: f64,
    pub iq_min_a: f64,
    pub iq_max_a: f64,
    /// Whether every sample's plant current from the step on lies within `ranges.id_a` x `ranges.iq_a`.
    pub within_declared_ranges: bool,
    /// Whether it lies within the FEA grid.
    pub within_fea_grid: bool,
    pub torque_peak_nm: f64,
    /// `100 (peak / command - 1)`.
    pub torque_overshoot_pct: f64,
    /// The peak beyond the steady state's own peak (its ripple), % of the command.
    pub overshoot_beyond_ripple_pct: f64,
    /// Mean and p-p torque over the last [`FINAL_S`].
    pub final_mean_nm: f64,
    pub final_pp_nm: f64,
    /// Samples from the step to 90 % of the command.
    pub samples_to_90: Option<usize>,
}

fn start_run(b: &Bench, t: &Trace, k0: usize) -> StartRun {
    let k0 = k0.min(t.rows.len());
    let rows = &t.rows[k0..];
    let after = rows;
    let col = |f: fn(&Row) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let (id, iq) = (col(|r| r.id), col(|r| r.iq));
    let rg = &b.c.spec.ranges;
    let (g_d, g_q) = (b.flux.id_range(), b.flux.iq_range());
    let inside = |lo: f64, hi: f64, v: &[f64]| v.iter().all(|&x| x >= lo && x <= hi);
    let n_final = ((FINAL_S / b.ts()).round() as usize).min(after.len());
    let fin: Vec<f64> = after[after.len() - n_final..]
        .iter()
        .map(|r| r.torque)
        .collect();
    let tq: Vec<f64> = after.iter().map(|r| r.torque).collect();
    let peak = max(&tq);
    StartRun {
        pre_step_peak_abs_i_a: t.rows[..k0]
            .iter()
            .map(|r| r.id.hypot(r.iq))
            .fold(0.0, f64::max),
        peak_abs_i_a: rows.iter().map(|r| r.id.hypot(r.iq)).fold(0.0, f64::max),
        id_min_a: min(&id),
        id_max_a: max(&id),
        iq_min_a: min(&iq),
        iq_max_a: max(&iq),
        within_declared_ranges: inside(rg.id.lo, rg.id.hi, &id) && inside(rg.iq.lo, rg.iq.hi, &iq),
        within_fea_grid: inside(g_d.0, g_d.1, &id) && inside(g_q.0, g_q.1, &iq),
        torque_peak_nm: peak,
        torque_overshoot_pct: 100.0 * (peak / TORQUE_NM - 1.0),
        overshoot_beyond_ripple_pct: 100.0 * (peak - max(&fin)) / TORQUE_NM,
        final_mean_nm: mean(&fin),
        final_pp_nm: pp(&fin),
        samples_to_90: tq.iter().position(|&x| x >= 0.9 * TORQUE_NM),
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct AtSpeed {
    pub rpm: f64,
    pub torque_ref_nm: f64,
    /// The declared ranges, A: `[lo, hi]` of id and of iq.
    pub declared_id_a: [f64; 2],
    pub declared_iq_a: [f64; 2],
    pub run: Pair<StartRun>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Metrics {
    pub speeds: Vec<AtSpeed>,
}

pub struct Startup {
    pub metrics: Metrics,
    pub runs: Vec<(f64, usize, Pair<Trace>)>,
}

impl Startup {
    pub fn traces(&self) -> Vec<(String, &Trace)> {
        self.runs
            .iter()
            .flat_map(|(rpm, _, p)| {
                [
                    (format!("startup_{rpm}rpm_fixed"), &p.fixed),
                    (format!("startup_{rpm}rpm_f64"), &p.float),
                ]
            })
            .collect()
    }
}

pub fn run(b: &Bench, _o: &Options) -> Result<Startup> {
    b.require_torque("startup")?;
    let ts = b.ts();
    let k0 = (PRE_S / ts).round() as usize;
    let n = k0 + (POST_S / ts).round() as usize;
    let cmd = move |k: usize| Command {
        torque: if k >= k0 { TORQUE_NM } else { 0.0 },
        ..Command::default()
    };
    let rg = b.c.spec.ranges;
    let mut speeds = vec![];
    let mut runs = vec![];
    for rpm in SPEEDS_RPM {
        let p = b.pair("proposed", &b.proposed, &b.plant, rpm, n, &cmd)?;
        speeds.push(AtSpeed {
            rpm,
            torque_ref_nm: TORQUE_NM,
            declared_id_a: [rg.id.lo, rg.id.hi],
            declared_iq_a: [rg.iq.lo, rg.iq.hi],
            run: p.map(|t| start_run(b, t, k0)),
        });
        runs.push((rpm, k0, p));
    }
    Ok(Startup {
        metrics: Metrics { speeds },
        runs,
    })
}

pub fn table(m: &Metrics) -> String {
    let mut t = format!(
        "startup: torque command 0 -> {TORQUE_NM} Nm after {} ms at 0 Nm from reset (figures from the step on)\n\n| rpm | controller | before the step: peak abs(i) (A) | peak abs(i) (A) | id min / max (A) | iq min / max (A) | within declared ranges | within FEA grid | torque peak (Nm) | overshoot | beyond ripple | samples to 90 % | final mean / p-p (Nm) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        PRE_S * 1e3
    );
    for s in &m.speeds {
        for (name, r) in [("fixed point", &s.run.fixed), ("f64", &s.run.float)] {
            t += &format!(
                "| {} | {name} | {} | {} | {} / {} | {} / {} | {} | {} | {} | {} % | {} % | {} | {} / {} |\n",
                s.rpm,
                f1(r.pre_step_peak_abs_i_a),
                f1(r.peak_abs_i_a),
                f1(r.id_min_a),
                f1(r.id_max_a),
                f1(r.iq_min_a),
                f1(r.iq_max_a),
                if r.within_declared_ranges { "yes" } else { "no" },
                if r.within_fea_grid { "yes" } else { "no" },
                f1(r.torque_peak_nm),
                f1(r.torque_overshoot_pct),
                f1(r.overshoot_beyond_ripple_pct),
                opt(r.samples_to_90),
                f1(r.final_mean_nm),
                f1(r.final_pp_nm),
            );
        }
    }
    t
}

pub fn plots(b: &Bench, r: &Startup) -> Vec<(String, Figure)> {
    let rg = b.c.spec.ranges;
    let mut out = vec![];
    for (rpm, k0, p) in &r.runs {
        let from = 0;
        let _ = k0;
        let f = p.fixed.window(from, usize::MAX);
        let q = p.float.window(from, usize::MAX);
        let col = |rows: &[Row], g: fn(&Row) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
        let span = vec![f[0].t * 1e3, f[f.len() - 1].t * 1e3];
        out.push((
            format!("startup_{rpm}rpm_current.svg"),
            Figure::Lines(Lines {
                title: format!("startup: plant current, T* 0 -> {TORQUE_NM} Nm at {rpm} rpm"),
                x_label: "t (ms)".into(),
                y_label: "current (A)".into(),
                lines: vec![
                    Line::new("iq, fixed point", ms(f), col(f, |w| w.iq), Pen::Solid(0)),
                    Line::new("id, fixed point", ms(f), col(f, |w| w.id), Pen::Solid(1)),
                    Line::new("iq, f64", ms(q), col(q, |w| w.iq), Pen::Dashed(4)),
                    Line::new("iq*", ms(f), col(f, |w| w.iq_ref), Pen::Dashed(5)),
                    Line::new(
                        "behavior-model iq",
                        ms(f),
                        col(f, |w| w.iq_model),
                        Pen::Dashed(2),
                    ),
                    // the declared range of iq, both bounds one line (NaN breaks it)
                    Line::new(
                        "declared iq range",
                        vec![span[0], span[1], f64::NAN, span[0], span[1]],
                        vec![rg.iq.hi, rg.iq.hi, f64::NAN, rg.iq.lo, rg.iq.lo],
                        Pen::Dashed(6),
                    ),
                    Line::new(
                        "declared id max",
                        span.clone(),
                        vec![rg.id.hi; 2],
                        Pen::Dashed(7),
                    ),
                ],
            }),
        ));
        out.push((
            format!("startup_{rpm}rpm_torque.svg"),
            Figure::Lines(Lines {
                title: format!("startup: plant torque, T* 0 -> {TORQUE_NM} Nm at {rpm} rpm"),
                x_label: "t (ms)".into(),
                y_label: "torque (Nm)".into(),
                lines: vec![
                    Line::new(
                        "plant torque, fixed point",
                        ms(f),
                        col(f, |w| w.torque),
                        Pen::Solid(0),
                    ),
                    Line::new(
                        "plant torque, f64",
                        ms(q),
                        col(q, |w| w.torque),
                        Pen::Dashed(1),
                    ),
                    Line::new(
                        "torque estimate",
                        ms(f),
                        col(f, |w| w.torque_est),
                        Pen::Dashed(2),
                    ),
                    Line::new("T*", ms(f), col(f, |w| w.cmd_torque), Pen::Dashed(5)),
                ],
            }),
        ));
    }
    out
}
