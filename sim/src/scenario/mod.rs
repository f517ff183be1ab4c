//! The closed-loop scenarios: the paper's experiments on the independent plant,
//! with metrics, time series and plots.
//!
//! Owns: the five scenarios ([`ripple`], [`harmonics`], [`step`], [`mismatch`], [`startup`]),
//! the loop that runs a controller against its own plant instance ([`rig`]), the baselines
//! ([`baseline`]: the conventional PI and the time-optimal bound; [`tuning`]: the PI's
//! bandwidth for the computation delay, limit cycles dropped), the measurements
//! ([`signal`]) and the charts ([`plot`]). Every scenario runs the compiled program through
//! the exact interpreter and, in the same run, the f64 reference controller on the program's
//! stored tables, each against its own plant instance with the same sensor noise, and
//! reports both.
//!
//! Must not: use the controller's derivation (`build`, `quantize`, the model's derived
//! tables or interpolation): the plant ([`crate::plant`]) is built from the raw FEA map and
//! is the truth the controller is measured on. The one use of the compiler is
//! [`crate::drive::program_for`], to compile the current-controller-only variant of the spec.
//! No I/O: the CLI writes what [`Outcome`] holds.

pub mod baseline;
pub mod figure;
pub mod goals;
pub mod harmonics;
pub mod mismatch;
pub mod rig;
pub mod ripple;
pub mod signal;
pub mod startup;
pub mod step;
pub mod tuning;

#[cfg(test)]
mod tests;

use crate::plant::FluxInterp;
use crate::reference::{Reference, Tables};
use baseline::PiDesign;
use pmsmc::error::{Diagnostic, Result};
use pmsmc::ir::Program;
use pmsmc::spec::Spec;
use pmsmc::Compiled;
use rig::{Command, Controller, Fixed, Float, PlantConfig, Rig, Trace};
use serde::Serialize;
use std::borrow::Cow;
use std::sync::OnceLock;

/// A scenario by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scenario {
    Ripple,
    Harmonics,
    Step,
    Mismatch,
    Startup,
}

impl Scenario {
    pub const ALL: [Scenario; 5] = [
        Scenario::Ripple,
        Scenario::Harmonics,
        Scenario::Step,
        Scenario::Mismatch,
        Scenario::Startup,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Ripple => "ripple",
            Scenario::Harmonics => "harmonics",
            Scenario::Step => "step",
            Scenario::Mismatch => "mismatch",
            Scenario::Startup => "startup",
        }
    }
    /// Whether it needs the torque-ripple controller (the others need the current
    /// controller only).
    pub fn needs_torque_controller(self) -> bool {
        matches!(
            self,
            Scenario::Ripple | Scenario::Mismatch | Scenario::Startup
        )
    }
}

/// Run lengths.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Options {
    /// Time from reset before a steady-state window opens, s.
    pub settle_s: f64,
    /// A steady-state window covers at least this many electrical periods ...
    pub min_periods: usize,
    /// ... and at least this many samples.
    pub min_window_samples: usize,
}

impl Default for Options {
    /// What the CLI and the tests run: 0.1 s to settle, windows of at least 2 periods and
    /// 1200 samples (60 ms at 50 us).
    fn default() -> Options {
        Options {
            settle_s: 0.1,
            min_periods: 2,
            min_window_samples: 1200,
        }
    }
}

/// One controller as compiled (a spec and its quantized program).
#[derive(Clone, Debug)]
pub struct Variant {
    pub spec: Spec,
    pub program: Program,
}

/// Everything the scenarios share: the compiled controller, its current-only variant, the
/// plant's interpolant of the FEA data and the conventional PI's design. The PI's tuning
/// ([`Bench::tuning`]) runs on the nominal plant `plant` the first time a scenario needs it:
/// change `plant` before that.
pub struct Bench<'c> {
    pub c: &'c Compiled,
    /// The plant's flux interpolant of the raw FEA map (nominal).
    pub flux: FluxInterp,
    /// The compiled spec (both controllers).
    pub proposed: Variant,
    /// The current controller alone (`emit = ["current"]`).
    pub current: Variant,
    /// The PI designed from the data (grid means, dead-time compensation), before its
    /// bandwidth is chosen by [`tuning`].
    pub pi_data: PiDesign,
    /// The nominal plant.
    pub plant: PlantConfig,
    tuning: OnceLock<tuning::Tuning>,
}

/// A spec error about `controller.emit`, located.
fn emit_error(spec: &Spec, msg: &str) -> Diagnostic {
    spec.diagnostic("controller.emit", msg)
}

impl<'c> Bench<'c> {
    pub fn new(c: &'c Compiled) -> Result<Bench<'c>> {
        let spec = &c.spec;
        if !spec.emit.current || spec.current_controller.is_none() {
            return Err(emit_error(
                spec,
                "the closed-loop scenarios need the current controller: add \"current\" to controller.emit",
            ));
        }
        let flux = FluxInterp::new(&c.map, spec.pole_pairs)?;
        let current = if spec.emit.torque_ripple {
            let mut s = spec.clone();
            s.emit.torque_ripple = false;
            let program = crate::drive::program_for(c, &s)?;
            Variant { spec: s, program }
        } else {
            Variant {
                spec: spec.clone(),
                program: c.program.clone(),
            }
        };
        let mut pi = PiDesign::from_data(
            &c.map,
            &flux,
            spec.resistance,
            spec.vmax(),
            tuning::FORMER_BANDWIDTH_HZ,
        );
        pi.dead_time_v = spec.vdc * spec.dead_time / spec.ts;
        pi.dead_time_band_a = spec.dead_time_band;
        pi.dead_time_advance_s = (spec.delay_samples as f64 + 0.5) * spec.ts;
        Ok(Bench {
            c,
            flux,
            proposed: Variant {
                spec: spec.clone(),
                program: c.program.clone(),
            },
            current,
            pi_data: pi,
            plant: PlantConfig::realistic(spec),
            tuning: OnceLock::new(),
        })
    }

    /// The conventional PI's tuning for the run lengths `o` (computed once for the options
    /// the scenarios use; for others, afresh).
    pub fn tuning(&self, o: &Options) -> Result<Cow<'_, tuning::Tuning>> {
        if let Some(t) = self.tuning.get() {
            if t.options == *o {
                return Ok(Cow::Borrowed(t));
            }
            return Ok(Cow::Owned(tuning::tune(self, o, self.pi_data)?));
        }
        let t = tuning::tune(self, o, self.pi_data)?;
        Ok(Cow::Borrowed(self.tuning.get_or_init(|| t)))
    }

    /// The baseline PI (the tuning's choice).
    pub fn pi(&self, o: &Options) -> Result<PiDesign> {
        Ok(self.tuning(o)?.design)
    }

    pub fn ts(&self) -> f64 {
        self.c.spec.ts
    }

    /// Samples per electrical period at `rpm` (infinite at standstill).
    pub fn samples_per_period(&self, rpm: f64) -> f64 {
        let f = rpm.abs() / 60.0 * self.c.spec.pole_pairs as f64;
        1.0 / (f * self.ts())
    }

    /// Checks that the torque-ripple controller is there.
    pub fn require_torque(&self, what: &str) -> Result<()> {
        let s = &self.c.spec;
        if s.emit.torque_ripple && s.torque_controller.is_some() {
            Ok(())
        } else {
            Err(emit_error(
                s,
                &format!("the {what} scenario needs the torque-ripple controller: add \"torque-ripple\" to controller.emit"),
            ))
        }
    }

    /// The f64 reference of `v` on its program's stored tables.
    pub fn reference(&self, v: &Variant) -> Reference {
        Reference::with_tables(&v.spec, &self.c.model, Tables::compiled(&v.program))
    }

    /// A plant instance.
    pub fn rig(&self, cfg: &PlantConfig, rpm: f64) -> Result<Rig> {
        Rig::new(&self.flux, &self.c.spec, cfg, rpm, 0.0)
    }

    /// Run `ctl` for `n` samples on a fresh plant.
    pub fn run(
        &self,
        label: &str,
        cfg: &PlantConfig,
        rpm: f64,
        ctl: &mut dyn Controller,
        n: usize,
        cmd: &dyn Fn(usize) -> Command,
    ) -> Result<Trace> {
        let mut rig = self.rig(cfg, rpm)?;
        let t = rig::run(label, &mut rig, ctl, n, cmd, None)?;
        check_trace(&t)?;
        Ok(t)
    }

    /// The fixed-point program and the f64 reference of `v`, each on its own plant.
    pub fn pair(
        &self,
        label: &str,
        v: &Variant,
        cfg: &PlantConfig,
        rpm: f64,
        n: usize,
        cmd: &dyn Fn(usize) -> Command,
    ) -> Result<Pair<Trace>> {
        let fixed = self.run(
            &format!("{label} (fixed point)"),
            cfg,
            rpm,
            &mut Fixed::new(&v.program)?,
            n,
            cmd,
        )?;
        let float = self.run(
            &format!("{label} (f64)"),
            cfg,
            rpm,
            &mut Float::new(self.reference(v)),
            n,
            cmd,
        )?;
        Ok(Pair { fixed, float })
    }
}

/// A run's health: the overflow proof promises no interpreter result leaves its format; the
/// plant's continuation promises a regular inductance.
fn check_trace(t: &Trace) -> Result<()> {
    if t.overflows > 0 {
        return Err(Diagnostic::internal(format!(
            "{}: {} interpreter results left their format (the overflow proof says none can)",
            t.label, t.overflows
        )));
    }
    if t.fallbacks > 0 {
        return Err(Diagnostic::internal(format!(
            "{}: the plant met {} irregular inductances (a non-finite state)",
            t.label, t.fallbacks
        )));
    }
    Ok(())
}

/// The same thing for the fixed-point program and for the f64 reference.
#[derive(Clone, Debug, Serialize)]
pub struct Pair<T> {
    pub fixed: T,
    #[serde(rename = "f64")]
    pub float: T,
}

impl<T> Pair<T> {
    pub fn map<U>(&self, f: impl Fn(&T) -> U) -> Pair<U> {
        Pair {
            fixed: f(&self.fixed),
            float: f(&self.float),
        }
    }
}

/// What a scenario hands the CLI: its metrics (JSON), a Markdown table, SVG charts.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub name: &'static str,
    pub metrics: serde_json::Value,
    /// Markdown.
    pub table: String,
    /// `(file name, SVG)`.
    pub plots: Vec<(String, figure::Figure)>,
    /// `(file name, CSV)` of every run's time series, when asked for.
    pub traces: Vec<(String, String)>,
}

/// The CSV files of named traces.
fn csv(list: Vec<(String, &Trace)>) -> Vec<(String, String)> {
    list.into_iter()
        .map(|(name, t)| (format!("{name}.csv"), t.csv()))
        .collect()
}

/// Run one scenario and draw it; with `traces`, also the CSV time series of every run.
pub fn run(b: &Bench, which: Scenario, o: &Options, traces: bool) -> Result<Outcome> {
    let t = |v: Vec<(String, &Trace)>| if traces { csv(v) } else { vec![] };
    let (metrics, table, plots, traces) = match which {
        Scenario::Ripple => {
            let r = ripple::run(b, o, &b.plant)?;
            (
                json(&r.metrics),
                ripple::table(&r.metrics),
                ripple::plots(b, &r),
                t(r.traces()),
            )
        }
        Scenario::Harmonics => {
            let r = harmonics::run(b, o)?;
            (
                json(&r.metrics),
                harmonics::table(&r.metrics),
                harmonics::plots(&r),
                t(r.traces()),
            )
        }
        Scenario::Step => {
            let r = step::run(b, o, &b.plant)?;
            (
                json(&r.metrics),
                step::table(&r.metrics),
                step::plots(b, &r),
                t(r.traces()),
            )
        }
        Scenario::Mismatch => {
            let r = mismatch::run(b, o)?;
            (
                json(&r.metrics),
                mismatch::table(&r.metrics),
                mismatch::plots(b, &r),
                t(r.traces()),
            )
        }
        Scenario::Startup => {
            let r = startup::run(b, o)?;
            (
                json(&r.metrics),
                startup::table(&r.metrics),
                startup::plots(b, &r),
                t(r.traces()),
            )
        }
    };
    Ok(Outcome {
        name: which.name(),
        metrics,
        table,
        plots,
        traces,
    })
}

fn json(v: &impl Serialize) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

/// The metrics file of a set of outcomes: the plant, the PI's tuning (every candidate and
/// the choice), the options, each scenario's metrics.
pub fn metrics_file(b: &Bench, o: &Options, outcomes: &[Outcome]) -> String {
    let pi = match b.tuning(o) {
        Ok(t) => json(&*t),
        Err(e) => serde_json::Value::String(e.to_string()),
    };
    let mut sc = serde_json::Map::new();
    for x in outcomes {
        sc.insert(x.name.to_string(), x.metrics.clone());
    }
    let v = serde_json::json!({
        "spec": b.c.spec.path.display().to_string(),
        "measured_on": "the independent plant (sim/src/plant: bicubic splines in current, trigonometric interpolation in theta, RK4)",
        "plant": b.plant.describe(),
        "conventional_pi": pi,
        "options": o,
        "scenarios": sc,
    });
    serde_json::to_string_pretty(&v).unwrap_or_default() + "\n"
}

/// One paragraph on the plant and the baselines, for the summary (runs the PI's tuning if no
/// scenario has yet, at the default options).
pub fn describe(b: &Bench) -> String {
    let tuned = match b.tuning(&Options::default()) {
        Ok(t) => t.describe(),
        Err(e) => format!("no stable tuning: {e}"),
    };
    let p = &b.plant;
    let s = &p.sensors;
    let enc = match s.encoder {
        Some(e) => format!("a {}-count encoder", e.counts_per_rev),
        None => "the exact angle".to_string(),
    };
    let adc = if s.current.bits == 0 {
        "exact current readings".to_string()
    } else {
        format!(
            "{}-bit current ADCs over +-{} A with {} A rms noise (seed {})",
            s.current.bits, s.current.full_scale, s.current.noise_rms, s.seed
        )
    };
    format!(
        "Plant: the FEA data as bicubic splines in current and trigonometric series in theta, RK4 with {} steps per sample; \
         computation delay {} sample(s); SVM with the hexagon limit at Vdc = {} V, dead time {} us (sign band {} A); {adc}; {enc}; \
         constant speed. Conventional PI: Ld = {:.3} mH, Lq = {:.3} mH, psi_pm = {:.4} Vs (grid means), Kp = L wc, Ki = R wc, \
         {tuned}; decoupling on the measured current, the circle limit {:.1} V, {}.",
        p.substeps,
        p.delay_samples,
        p.inverter.vdc,
        p.inverter.dead_time * 1e6,
        p.inverter.current_band,
        b.pi_data.ld_h * 1e3,
        b.pi_data.lq_h * 1e3,
        b.pi_data.psi_pm_vs,
        b.pi_data.vmax_v,
        if b.pi_data.dead_time_v > 0.0 {
            format!(
                "and the proposed controller's dead-time compensation ({:.1} V per phase, sign band {} A)",
                b.pi_data.dead_time_v, b.pi_data.dead_time_band_a
            )
        } else {
            "no dead-time compensation (the spec has none)".to_string()
        },
    )
}

/// The summary's section on the conventional PI's tuning (runs it if no scenario has yet).
pub fn baseline_section(b: &Bench, o: &Options) -> String {
    match b.tuning(o) {
        Ok(t) => tuning::section(&t),
        Err(e) => format!("No stable tuning of the conventional PI: {e}\n"),
    }
}

/// Markdown number formatting helpers for the tables.
pub(crate) fn f1(x: f64) -> String {
    format!("{x:.1}")
}
pub(crate) fn f2(x: f64) -> String {
    format!("{x:.2}")
}
pub(crate) fn opt(x: Option<usize>) -> String {
    x.map_or("never".to_string(), |v| v.to_string())
}
