//! `step`: a q-axis current step from 0 to [`STEP_A`] under the voltage limit at 1000 and
//! 2000 rpm (the counterpart of the paper's Fig. 10): the inverse-model current controller
//! alone, in fixed point and f64, the conventional PI, and the time-optimal bound, each on its
//! own plant.
//!
//! Every run holds `i* = 0` for [`PRE_S`], then steps `iq*` at sample `k0`. Sample counts are
//! from `k0` (the first sample whose command is the step) to the first sample at which the
//! plant's iq has reached 90 % (100 %) of the step; the bound ([`FullVoltage`]) applies the
//! full voltage in the direction that raises iq fastest from `k0` on, through the same
//! inverter and the same computation delay, so it is the least count any controller can
//! reach on this plant.

use super::baseline::{ConventionalPi, FullVoltage};
use super::figure::{Figure, Line, Lines, Pen};
use super::rig::{self, Command, PlantConfig, Row, Trace};
use super::signal::{step_figures, StepFigures};
use super::{f1, opt, Bench, Options, Pair};
use pmsmc::error::Result;
use serde::Serialize;

pub const SPEEDS_RPM: [f64; 2] = [1000.0, 2000.0];
/// The step height: the rated q-axis current of the example (about 150 Nm), A.
pub const STEP_A: f64 = 150.0;
/// Time at zero current before the step, s.
pub const PRE_S: f64 = 0.02;
/// Time after the step, s.
pub const POST_S: f64 = 0.03;

#[derive(Clone, Copy, Debug, Serialize)]
pub struct StepRun {
    pub figures: StepFigures,
    /// Largest |id| after the step, A.
    pub id_peak_abs_a: f64,
    /// Samples after the step with the command on the voltage limit (|v| >= 99.9 % Vmax).
    pub saturated_samples: usize,
    /// Largest |iq_model - iq_plant| after the step, A (the controllers with a model).
    pub model_lag_max_a: f64,
}

fn step_run(t: &Trace, k0: usize, vmax: f64) -> StepRun {
    let after = &t.rows[k0.min(t.rows.len())..];
    let iq: Vec<f64> = after.iter().map(|r| r.iq).collect();
    StepRun {
        figures: step_figures(&iq, 0.0, STEP_A),
        id_peak_abs_a: after.iter().map(|r| r.id.abs()).fold(0.0, f64::max),
        saturated_samples: after
            .iter()
            .filter(|r| r.vd.hypot(r.vq) >= 0.999 * vmax)
            .count(),
        model_lag_max_a: after
            .iter()
            .map(|r| (r.iq_model - r.iq).abs())
            .fold(f64::NAN, f64::max),
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct AtSpeed {
    pub rpm: f64,
    pub step_a: f64,
    pub proposed: Pair<StepRun>,
    pub conventional_pi: StepRun,
    /// The PI's bandwidth (the tuning's baseline), Hz.
    pub pi_bandwidth_hz: f64,
    /// The bound's samples to 90 % and 100 %.
    pub bound: StepFigures,
    /// Proposed (fixed point) samples to 90 % minus the bound's.
    pub proposed_minus_bound_90: Option<i64>,
    pub pi_minus_bound_90: Option<i64>,
    /// Fixed against f64: difference of the samples to 90 %, and of the overshoot (points of
    /// %).
    pub fixed_vs_f64_samples_90: Option<i64>,
    pub fixed_vs_f64_overshoot_points: f64,
}

pub struct Runs {
    pub rpm: f64,
    /// The PI's bandwidth, Hz.
    pub pi_bandwidth_hz: f64,
    pub k0: usize,
    pub proposed: Pair<Trace>,
    pub pi: Trace,
    pub bound: Trace,
}

#[derive(Clone, Debug, Serialize)]
pub struct Metrics {
    pub speeds: Vec<AtSpeed>,
}

pub struct Step {
    pub metrics: Metrics,
    pub runs: Vec<Runs>,
}

impl Runs {
    pub fn traces(&self, tag: &str) -> Vec<(String, &Trace)> {
        vec![
            (format!("{tag}_inverse_model_fixed"), &self.proposed.fixed),
            (format!("{tag}_inverse_model_f64"), &self.proposed.float),
            (format!("{tag}_conventional_pi"), &self.pi),
            (format!("{tag}_bound"), &self.bound),
        ]
    }
}

impl Step {
    pub fn traces(&self) -> Vec<(String, &Trace)> {
        self.runs
            .iter()
            .flat_map(|r| r.traces(&format!("step_{}rpm", r.rpm)))
            .collect()
    }
}

fn diff(a: Option<usize>, b: Option<usize>) -> Option<i64> {
    Some(a? as i64 - b? as i64)
}

/// One speed on the plant `cfg`.
pub fn at_speed(b: &Bench, o: &Options, cfg: &PlantConfig, rpm: f64) -> Result<(AtSpeed, Runs)> {
    let ts = b.ts();
    let k0 = (PRE_S / ts).round() as usize;
    let n = k0 + (POST_S / ts).round() as usize;
    let cmd = move |k: usize| Command {
        torque: 0.0,
        id: 0.0,
        iq: if k >= k0 { STEP_A } else { 0.0 },
    };
    let vmax = b.c.spec.vmax();
    let design = b.pi(o)?;
    let prop = b.pair("inverse model", &b.current, cfg, rpm, n, &cmd)?;
    let pi = b.run(
        "conventional PI",
        cfg,
        rpm,
        &mut ConventionalPi::new(design, ts),
        n,
        &cmd,
    )?;
    let mut rig = b.rig(cfg, rpm)?;
    let plant_flux = rig.machine().flux().clone();
    let mut full = FullVoltage::new(&plant_flux, vmax, k0, ConventionalPi::new(design, ts));
    let bound = rig::run(
        "time-optimal bound",
        &mut rig,
        &mut full,
        n,
        &cmd,
        Some(&|r: &Row| r.k >= k0 && r.iq >= STEP_A),
    )?;
    let p = prop.map(|t| step_run(t, k0, vmax));
    let q = step_run(&pi, k0, vmax);
    let bd = step_run(&bound, k0, vmax).figures;
    let m = AtSpeed {
        rpm,
        step_a: STEP_A,
        proposed_minus_bound_90: diff(p.fixed.figures.samples_to_90, bd.samples_to_90),
        pi_minus_bound_90: diff(q.figures.samples_to_90, bd.samples_to_90),
        fixed_vs_f64_samples_90: diff(p.fixed.figures.samples_to_90, p.float.figures.samples_to_90),
        fixed_vs_f64_overshoot_points: p.fixed.figures.overshoot_pct
            - p.float.figures.overshoot_pct,
        proposed: p,
        conventional_pi: q,
        pi_bandwidth_hz: design.bandwidth_hz(),
        bound: StepFigures {
            samples_to_90: bd.samples_to_90,
            samples_to_100: bd.samples_to_100,
            overshoot_pct: 0.0,
            settling_2pct: None,
        },
    };
    Ok((
        m,
        Runs {
            rpm,
            pi_bandwidth_hz: design.bandwidth_hz(),
            k0,
            proposed: prop,
            pi,
            bound,
        },
    ))
}

pub fn run(b: &Bench, o: &Options, cfg: &PlantConfig) -> Result<Step> {
    let mut speeds = vec![];
    let mut runs = vec![];
    for rpm in SPEEDS_RPM {
        let (m, r) = at_speed(b, o, cfg, rpm)?;
        speeds.push(m);
        runs.push(r);
    }
    Ok(Step {
        metrics: Metrics { speeds },
        runs,
    })
}

pub fn table_head(first: &str) -> String {
    format!(
        "| {first} | controller | samples to 90 % | to 100 % | overshoot | settling to 2 % (samples) | peak abs(id) (A) | model lag max (A) |\n|---|---|---|---|---|---|---|---|\n"
    )
}

pub fn table_rows(first: &str, s: &AtSpeed) -> String {
    let row = |name: &str, r: &StepRun| {
        format!(
            "| {first} | {name} | {} | {} | {} % | {} | {} | {} |\n",
            opt(r.figures.samples_to_90),
            opt(r.figures.samples_to_100),
            f1(r.figures.overshoot_pct),
            opt(r.figures.settling_2pct),
            f1(r.id_peak_abs_a),
            if r.model_lag_max_a.is_finite() {
                f1(r.model_lag_max_a)
            } else {
                "-".into()
            },
        )
    };
    let mut t = row("inverse model, fixed point", &s.proposed.fixed);
    t += &row("inverse model, f64", &s.proposed.float);
    t += &row(
        &format!("conventional PI, {:.0} Hz", s.pi_bandwidth_hz),
        &s.conventional_pi,
    );
    t += &format!(
        "| {first} | time-optimal bound | {} | {} | - | - | - | - |\n",
        opt(s.bound.samples_to_90),
        opt(s.bound.samples_to_100)
    );
    t
}

pub fn table(m: &Metrics) -> String {
    let mut t =
        format!("step: iq* 0 -> {STEP_A} A under the voltage limit (samples from the step)\n\n");
    t += &table_head("rpm");
    for s in &m.speeds {
        t += &table_rows(&format!("{}", s.rpm), s);
    }
    t
}

/// The charts of one speed; `tag` goes into the file names.
pub fn speed_plots(b: &Bench, r: &Runs, tag: &str, what: &str) -> Vec<(String, Figure)> {
    let show = 160usize;
    let from = r.k0.saturating_sub(10);
    let k = |t: &Trace| -> Vec<Row> { t.window(from, show + 10).to_vec() };
    let x = |rows: &[Row]| {
        rows.iter()
            .map(|w| w.k as f64 - r.k0 as f64)
            .collect::<Vec<f64>>()
    };
    let col = |rows: &[Row], f: fn(&Row) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let (pf, pq, pi, bd) = (
        k(&r.proposed.fixed),
        k(&r.proposed.float),
        k(&r.pi),
        k(&r.bound),
    );
    let vmax = b.c.spec.vmax();
    let pi_name = format!("conventional PI, {:.0} Hz", r.pi_bandwidth_hz);
    let mag = |rows: &[Row]| rows.iter().map(|w| w.vd.hypot(w.vq)).collect::<Vec<f64>>();
    vec![
        (
            format!("{tag}_iq.svg"),
            Figure::Lines(Lines {
                title: format!("{what}: q-axis current step 0 -> {STEP_A} A, {} rpm", r.rpm),
                x_label: "samples after the step".into(),
                y_label: "plant iq (A)".into(),
                lines: vec![
                    Line::new(
                        "inverse model, fixed point",
                        x(&pf),
                        col(&pf, |w| w.iq),
                        Pen::Solid(0),
                    ),
                    Line::new(
                        "inverse model, f64",
                        x(&pq),
                        col(&pq, |w| w.iq),
                        Pen::Dashed(1),
                    ),
                    Line::new(pi_name.clone(), x(&pi), col(&pi, |w| w.iq), Pen::Solid(2)),
                    Line::new(
                        "time-optimal bound",
                        x(&bd),
                        col(&bd, |w| w.iq),
                        Pen::Solid(3),
                    ),
                    Line::new(
                        "behavior-model iq",
                        x(&pf),
                        col(&pf, |w| w.iq_model),
                        Pen::Dashed(4),
                    ),
                    Line::new("iq*", x(&pf), col(&pf, |w| w.iq_ref), Pen::Dashed(5)),
                ],
            }),
        ),
        (
            format!("{tag}_id.svg"),
            Figure::Lines(Lines {
                title: format!("{what}: d-axis current during the step, {} rpm", r.rpm),
                x_label: "samples after the step".into(),
                y_label: "plant id (A)".into(),
                lines: vec![
                    Line::new(
                        "inverse model, fixed point",
                        x(&pf),
                        col(&pf, |w| w.id),
                        Pen::Solid(0),
                    ),
                    Line::new(pi_name.clone(), x(&pi), col(&pi, |w| w.id), Pen::Solid(2)),
                    Line::new(
                        "time-optimal bound",
                        x(&bd),
                        col(&bd, |w| w.id),
                        Pen::Solid(3),
                    ),
                ],
            }),
        ),
        (
            format!("{tag}_voltage.svg"),
            Figure::Lines(Lines {
                title: format!("{what}: voltage command during the step, {} rpm", r.rpm),
                x_label: "samples after the step".into(),
                y_label: "V".into(),
                lines: vec![
                    Line::new(
                        "vd, inverse model",
                        x(&pf),
                        col(&pf, |w| w.vd),
                        Pen::Solid(0),
                    ),
                    Line::new(
                        "vq, inverse model",
                        x(&pf),
                        col(&pf, |w| w.vq),
                        Pen::Solid(1),
                    ),
                    Line::new("|v|, inverse model", x(&pf), mag(&pf), Pen::Solid(4)),
                    Line::new(format!("|v|, {pi_name}"), x(&pi), mag(&pi), Pen::Solid(2)),
                    Line::new("|v|, bound", x(&bd), mag(&bd), Pen::Dashed(3)),
                    Line::new(
                        "limit Vdc/sqrt(3)",
                        vec![-10.0, show as f64],
                        vec![vmax, vmax],
                        Pen::Dashed(5),
                    ),
                ],
            }),
        ),
    ]
}

pub fn plots(b: &Bench, r: &Step) -> Vec<(String, Figure)> {
    let mut out = vec![];
    for x in &r.runs {
        out.extend(speed_plots(b, x, &format!("step_{}rpm", x.rpm), "step"));
    }
    out
}
