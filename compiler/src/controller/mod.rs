//! Builds the controller step as an IR program from the spec and the behavior model.
//!
//! Owns: the structure of the two controllers (docs/controllers.md, step by step), one
//! stage per part, each in its own module: the inputs and commands ([`inputs`], with
//! `[sensors]` [`sensors`]), the state variables ([`states`]), the torque estimate and the
//! torque-ripple controller ([`torque`]), the inverse-model current controller
//! ([`current`], with [`deadtime`] and the voltage limit and modulator [`limit`]), and the
//! behavior-model step ([`model_step`]); the tables the stages read (scaled at compile time:
//! `Ts * Gamma`, `Linc / Ts`) through [`lookup`], and their provenance. Must not: choose
//! fixed-point formats (that is `quantize`), or evaluate anything at run time that can be
//! folded now.

mod builder;
mod current;
mod deadtime;
mod inputs;
mod limit;
mod lookup;
mod model_step;
pub mod mtpa;
mod sensors;
mod states;
mod torque;

pub use builder::Builder;
pub use mtpa::{trajectory, Trajectory};
pub use torque::inverse as torque_inverse;

use crate::compress;
use crate::error::{Diagnostic, Result};
use crate::ir::*;
use crate::model::{BehaviorModel, Quantity};
use crate::spec::Spec;
use lookup::{Key, Lookups, Point, Selection};

/// A file's name without its folder: emitted code must not depend on where the build ran.
fn file_name(p: &std::path::Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// What every stage reads: the spec and the behavior model.
#[derive(Clone, Copy)]
struct Env<'a> {
    spec: &'a Spec,
    model: &'a BehaviorModel,
}

impl Env<'_> {
    /// The map depends on the rotor position (its lookups read an angle).
    fn has_angle(&self) -> bool {
        self.model.theta.len > 1
    }
    /// The step reads an angle: for the lookups, or for `[sensors]` and `[pwm]`.
    fn needs_angle(&self) -> bool {
        self.has_angle() || self.spec.sensors.is_some() || self.spec.pwm.is_some()
    }
    /// The torque-ripple controller has the torque-inversion feed-forward.
    fn inversion(&self) -> bool {
        self.spec.torque_controller.is_some_and(|t| t.inversion)
    }
}

/// The measured signals the controller takes, each clamped to its declared range.
struct Measured {
    id: V,
    iq: V,
    /// The rotor angle (none for a map without position dependence and no `[sensors]` or
    /// `[pwm]`).
    theta: Option<V>,
    omega: V,
    /// The measured DC link (`[sensors]` with `dc_link_v_per_count`).
    vdc: Option<V>,
}

/// A step under construction once the angles exist: the nodes, the lookups and the bus.
struct Ctx<'a> {
    b: Builder,
    lk: Lookups<'a>,
    env: Env<'a>,
    bus: limit::Bus,
}

impl Ctx<'_> {
    fn table(
        &mut self,
        name: &str,
        q: &Quantity,
        scale: f64,
        unit: &'static str,
        how: &str,
    ) -> Key {
        self.lk.table(name, q, scale, unit, how)
    }
    fn look(&mut self, t: Key, pt: &Point, name: &str) -> V {
        self.lk.look(&mut self.b, t, pt, name)
    }
    /// The back-EMF tables, shared by the feed-forward and the model step.
    fn ke_tables(&mut self) -> (Key, Key) {
        let m = self.env.model;
        (
            self.table(
                "ke_d",
                &m.ke_d,
                1.0,
                "Vs",
                "ke_d = dpsi_d/dtheta - psi_q (spectral derivative of the flux series)",
            ),
            self.table(
                "ke_q",
                &m.ke_q,
                1.0,
                "Vs",
                "ke_q = dpsi_q/dtheta + psi_d (spectral derivative of the flux series)",
            ),
        )
    }
}

/// The rate limit of the current commands, A per sample: the spec's, or the largest change
/// the inverter can make in one sample at the smallest incremental inductance of the model.
pub fn current_step(spec: &Spec, model: &BehaviorModel) -> f64 {
    spec.ranges.current_step.unwrap_or_else(|| {
        let lmin = model
            .l_dd
            .samples
            .data
            .iter()
            .chain(&model.l_qq.samples.data)
            .cloned()
            .fold(f64::INFINITY, f64::min);
        spec.vmax() * spec.ts / lmin
    })
}

/// Build the step program (formats not chosen yet; run `quantize::quantize` next). With
/// `target.optimize = "speed"` and `target.table_bytes_max`, the tables are chosen jointly:
/// a first pass collects every table's candidates (cached, so the second pass recomputes
/// none) and, if the fastest ones do not fit, [`fit_bytes`] picks per table and a second
/// pass builds with that pick. Tables that fit no limit are an input error naming
/// `target.table_bytes_max`.
pub fn build(spec: &Spec, model: &BehaviorModel) -> Result<Program> {
    build_reporting(spec, model, &crate::progress::Silent)
}

/// [`build`], reporting each table's search to `progress`.
pub fn build_reporting(
    spec: &Spec,
    model: &BehaviorModel,
    progress: &dyn crate::progress::Progress,
) -> Result<Program> {
    let traj = match spec.torque_controller.and_then(|t| t.mtpa()) {
        Some(_) if spec.emit.torque_ripple => Some(mtpa::trajectory(spec, model)?),
        _ => None,
    };
    let traj = traj.as_ref();
    let (p, sel) = build_pass(spec, model, Selection::default(), traj, progress);
    let p = match (spec.target.optimize, spec.target.table_bytes_max) {
        (crate::spec::Optimize::Speed, Some(max)) if p.table_bytes() > max => {
            let plan = fit_bytes(&sel, max);
            let sel = Selection {
                cache: sel.cache,
                plan,
                made: vec![],
            };
            build_pass(spec, model, sel, traj, progress).0
        }
        _ => p,
    };
    match spec.target.table_bytes_max {
        Some(max) if p.table_bytes() > max => Err(Diagnostic::input(format!(
            "the tables need {} bytes within budget.tables_percent = {} %, more than target.table_bytes_max = {max}; raise the limit or the table budget",
            p.table_bytes(),
            spec.budget.tables_percent
        ))
        .field("target.table_bytes_max")),
        _ => Ok(p),
    }
}

/// The fewest estimated instructions with all tables within `max` bytes: from the fastest
/// candidate of every table, repeatedly take the change that saves the most bytes per
/// instruction added, until the tables fit (or nothing saves more).
fn fit_bytes(sel: &Selection, max: usize) -> std::collections::HashMap<String, usize> {
    let mut pick: std::collections::HashMap<String, usize> =
        sel.made.iter().map(|n| (n.clone(), 0)).collect();
    let total = |pick: &std::collections::HashMap<String, usize>| -> usize {
        pick.iter()
            .map(|(n, &k)| {
                let c = &sel.cache[n];
                if c.passing.is_empty() {
                    c.finish(0).bytes()
                } else {
                    c.cost(k).0
                }
            })
            .sum()
    };
    while total(&pick) > max {
        let mut best: Option<(String, usize, f64)> = None;
        for (n, &k) in &pick {
            let c = &sel.cache[n];
            if c.passing.is_empty() {
                continue;
            }
            let (b0, i0) = c.cost(k);
            for k2 in 0..c.passing.len() {
                let (b1, i1) = c.cost(k2);
                if b1 >= b0 {
                    continue;
                }
                let saved = (b0 - b1) as f64;
                let score = saved / (i1 - i0).max(1e-3);
                if best.as_ref().is_none_or(|b| score > b.2) {
                    best = Some((n.clone(), k2, score));
                }
            }
        }
        match best {
            Some((n, k, _)) => {
                pick.insert(n, k);
            }
            None => break,
        }
    }
    pick
}

/// One pass of the builder: the stages in the order the step runs them (`traj`: the tables
/// of the `"mtpa"` current reference).
fn build_pass(
    spec: &Spec,
    model: &BehaviorModel,
    sel: Selection,
    traj: Option<&Trajectory>,
    progress: &dyn crate::progress::Progress,
) -> (Program, Selection) {
    let env = Env { spec, model };
    let mut b = new_program(spec, model);
    // the clamps whose action the status word reports, in order
    let mut flags: Vec<V> = vec![];
    let m = match spec.sensors {
        Some(sn) => sensors::stage(&mut b, spec, &sn, &mut flags),
        None => inputs::measured_dq(&mut b, &env, &mut flags),
    };
    let bus = limit::Bus::new(&mut b, spec, m.vdc);
    let angles = inputs::angles(&mut b, &env, &m);
    let cmd = inputs::commands(&mut b, &env);
    // the status word of the input clamps, here; with the `"mtpa"` reference's saturation
    // flag it waits for that flag
    let early_status =
        (spec.emit.status && traj.is_none()).then(|| inputs::status(&mut b, &flags, &cmd, &[]));
    let st = states::declare(&mut b, &env);
    // the angle the lookups read (none for a map without position dependence)
    let theta = m.theta.filter(|_| env.has_angle());
    let mut cx = Ctx {
        b,
        lk: Lookups::new(model, compress_options(spec), theta, sel, progress),
        env,
        bus,
    };

    // 1. Torque estimate at the model current.
    let x = (st.x_d.1, st.x_q.1);
    let at_est = Point {
        id: x.0,
        iq: x.1,
        theta: angles.est,
    };
    let t_est = torque::estimate(&mut cx, &at_est);
    // 2. Torque-ripple controller, or the current commands as inputs.
    let mut saturated = None;
    let (cmds, tpi) = match (cmd.torque, st.torque_integ) {
        (Some((_, taken)), Some(integ)) => {
            let (c, t, flag) =
                torque::pi(&mut cx, taken, t_est, integ, angles.cmd, (m.omega, traj));
            saturated = flag;
            (c, Some(t))
        }
        _ => (
            cmd.currents
                .expect("spec: current commands are inputs without the torque controller"),
            None,
        ),
    };
    let refs = current::rate_limit(&mut cx, cmds, st.current.as_ref());
    let id_ref = cx.b.name(refs.id, "id_ref");
    let iq_ref = cx.b.name(refs.iq, "iq_ref");
    // with the d-axis-first limit the torque integrator reads the voltage limit's scale: its
    // update follows the current controller
    let d_first = st.current.is_some()
        && spec
            .current_controller
            .is_some_and(|c| c.voltage_limit == crate::spec::LimitPriority::DAxisFirst);
    let mut tpi = tpi;
    if !d_first {
        if let Some(t) = tpi.take() {
            torque::integrator_next(&mut cx, t, iq_ref, st.ti, None);
        }
    }
    // 3. Inverse-model current controller, or the applied voltage as an input.
    let rc = cx.b.c(spec.resistance, "ohm", "R = machine.resistance_ohm");
    let (v_model, track, scale) = match (&st.current, spec.current_controller) {
        (Some(cs), Some(cc)) => {
            let (v, t, s) = current::controller(&mut cx, cc, cs, &refs, &m, x, &angles, rc);
            (v, t, Some(s))
        }
        _ => (
            cmd.v_applied
                .expect("spec: applied voltage is an input without the current controller"),
            None,
            None,
        ),
    };
    if let Some(t) = tpi {
        torque::integrator_next(&mut cx, t, iq_ref, st.ti, scale);
    }
    // 4. Behavior-model step, driven by the applied voltage.
    model_step::step(&mut cx, &st, v_model, track, &m, angles.v, rc);
    let status = early_status.or_else(|| {
        (spec.emit.status && traj.is_some())
            .then(|| inputs::status(&mut cx.b, &flags, &cmd, saturated.as_slice()))
    });
    outputs(&mut cx.b, (id_ref, iq_ref), t_est, x, status);
    let mut p = cx.b.p;
    crate::ir::remove_dead(&mut p);
    (p, cx.lk.sel)
}

/// An empty program for the spec's target and budget, with its provenance.
fn new_program(spec: &Spec, model: &BehaviorModel) -> Builder {
    let costs = Costs {
        target: spec.target.name.clone(),
        word_bits: spec.target.word_bits,
        mul_64: spec.target.mul_64,
    };
    let budget = Budget {
        voltage: spec.budget.voltage_v,
        torque: spec.budget.torque_nm,
        current: spec.budget.current_a,
        model_current: spec.budget.model_current_a,
    };
    let mut b = Builder::new(&spec.name, &spec.prefix, costs, budget);
    b.p.provenance = vec![
        format!("spec: {}", file_name(&spec.path)),
        format!(
            "tables: {} ({} rows, fnv64 {:016x})",
            file_name(&model.source.file),
            model.source.rows,
            model.source.fnv64
        ),
    ];
    b
}

/// What the spec asks of the table compression.
fn compress_options(spec: &Spec) -> compress::Options {
    compress::Options {
        tables_percent: spec.budget.tables_percent,
        prefer: match spec.target.optimize {
            crate::spec::Optimize::Size => compress::Prefer::Size,
            crate::spec::Optimize::Speed => compress::Prefer::Speed,
        },
        mul_64: spec.target.mul_64,
        max_bits: spec.target.table_bits,
        fea_grid: spec.target.tables != crate::spec::TableForms::Auto,
        exact_bits: spec.target.tables == crate::spec::TableForms::Raw,
        // the joint choice under the byte limit picks among every passing candidate
        rank_all: spec.target.table_bytes_max.is_some(),
        ..compress::Options::default()
    }
}

/// The outputs every step has: the commands, the torque estimate, the model current and
/// the status word.
fn outputs(
    b: &mut Builder,
    (id_ref, iq_ref): (V, V),
    t_est: V,
    (x_d, x_q): (V, V),
    status: Option<V>,
) {
    b.output(
        "id_ref",
        "d-axis current command",
        id_ref,
        BudgetKind::Current,
    );
    b.output(
        "iq_ref",
        "q-axis current command (pulsating with the torque-ripple controller)",
        iq_ref,
        BudgetKind::Current,
    );
    b.output(
        "torque_est",
        "torque estimated from the behavior model at i_MB",
        t_est,
        BudgetKind::Torque,
    );
    b.output(
        "id_model",
        "behavior-model current i_MB, d axis (before this step's update)",
        x_d,
        BudgetKind::None,
    );
    b.output(
        "iq_model",
        "behavior-model current i_MB, q axis (before this step's update)",
        x_q,
        BudgetKind::None,
    );
    if let Some(s) = status {
        b.output(
            "status",
            "input saturation flags: bit k set when the k-th clamped input (see the status bit list) was outside its declared range and the step clamped it",
            s,
            BudgetKind::None,
        );
    }
}
