//! The `"mtpa"` current reference of the torque-ripple controller (docs/controllers.md, "The
//! current reference"): the torque command saturated at the voltage- and current-limited
//! envelope, the d-axis command from the least-current trajectory and, above base speed,
//! from the field-weakening current, and the q-axis feed-forward at that d-axis command.
//!
//! Owns: the tables of the reference (solved at compile time on the behavior model by
//! [`crate::model::operating`], over the torque command, the speed scaled to the reference
//! bus and the d-axis current), their checks between nodes, and the nodes that read them.
//! Must not: solve anything at run time (every table is a lookup), or limit the commands'
//! rate (the current controller does).

use super::builder::Builder;
use super::Ctx;
use crate::compress;
use crate::error::{Diagnostic, Result};
use crate::ir::*;
use crate::model::operating::{Drive, Solver};
use crate::model::{spectral, AngleAxis, Axis, BehaviorModel};
use crate::spec::{Modulation, Mtpa, Spec};

/// Nodes of the feed-forward's d-axis axis and of the speed axis.
const ID_NODES: usize = 6;
const SPEED_NODES: usize = 33;
/// The table budget of the reference's tables, a fraction of each one's largest |value|
/// (tighter than the spec's where that is looser: their errors move the voltage in field
/// weakening by the d-axis inductance times the speed).
const TABLE_TOLERANCE: f64 = 5e-4;
/// How far above the least current's id the field-weakening table goes, a share of the
/// d-axis span.
const FW_ABOVE: f64 = 0.25;
/// Torques scanned for the envelope's bracket.
const ENVELOPE_SCAN: usize = 40;

/// The reference's tables, solved on the model for the spec's drive.
#[derive(Clone, Debug)]
pub struct Trajectory {
    /// The torque axis of the d-axis tables (`ranges.torque_nm`, `8 (n_iq - 1) + 1` nodes).
    pub torque: Axis,
    /// The torque axis of the feed-forward (the torque inversion's: `4 (n_iq - 1) + 1` nodes).
    pub ff_torque: Axis,
    /// `id*` of the least current for the mean torque at each torque node, A.
    pub id_mtpa: Vec<f64>,
    /// The mean torque at the current limit (MTPA at `current_max_a`), Nm.
    pub torque_cap: f64,
    /// The axis of the speed scaled to the reference bus, `|omega| vref / vdc`, rad/s.
    pub speed: Axis,
    /// The envelope's speed axis: the same span, four times the nodes.
    pub envelope_speed: Axis,
    /// The envelope over its speed axis above the corner speed (the largest mean torque
    /// within both limits), continued below the corner on the line through the first two
    /// nodes above it, Nm; `None` where the corner lies beyond the declared speeds. The
    /// envelope is `min(torque_cap, torque_max(u))`: the corner is the minimum's, exact, not
    /// the table's interpolation.
    pub torque_max: Option<Vec<f64>>,
    /// The field-weakening `id` over (torque, speed), row-major, A; `None` where the least
    /// current keeps the voltage within the limit at every declared speed and reachable
    /// torque.
    pub id_fw: Option<Vec<f64>>,
    /// The d-axis axis of the feed-forward table.
    pub id_axis: Axis,
    /// The drive's numbers the solves used.
    pub drive: Drive,
    /// The bus the tables are computed for, V.
    pub vref: f64,
    /// The tables' interpolation against the exact solve at the cells' midpoints.
    pub midpoints: Midpoints,
}

/// The modulator's steady-state limit for a bus of `vdc`: the circle `Vdc/sqrt(3)` (without
/// `[pwm]`, and the circle inscribed in the hexagon of space-vector PWM), `Vdc/2` for sine
/// PWM.
pub fn steady_limit(spec: &Spec, vdc: f64) -> f64 {
    match spec.pwm.map(|p| p.modulation) {
        Some(Modulation::Sine) => vdc / 2.0,
        _ => vdc / 3f64.sqrt(),
    }
}

/// The bus the reference's tables are computed for: the lowest measured one, or the
/// constant `inverter.dc_link_v`.
pub fn reference_bus(spec: &Spec) -> f64 {
    match spec.sensors.and_then(|s| s.dc_link) {
        Some(d) => d.min_v,
        None => spec.vdc,
    }
}

/// The drive of the solves: the spec's resistance, the dead-time compensation's largest
/// magnitude `(4/3) vref td / Ts` (three phases of `vref td / Ts` with their signs, Clarke
/// transformed), the steady-state limit less the margin, the current limit, and the spans of
/// the grid and the declared ranges (`id <= 0`, `iq >= 0`).
pub fn drive(spec: &Spec, model: &BehaviorModel, m: &Mtpa) -> Result<Drive> {
    let vref = reference_bus(spec);
    let r = &spec.ranges;
    let id_span = (
        model.id.start.max(r.id.lo),
        model.id.end().min(r.id.hi).min(0.0),
    );
    let iq_span = (
        model.iq.start.max(r.iq.lo).max(0.0),
        model.iq.end().min(r.iq.hi),
    );
    if id_span.0 >= id_span.1 || iq_span.0 >= iq_span.1 {
        return Err(Diagnostic::input(format!(
            "the minimum-current reference searches id <= 0 and iq >= 0 within the map's grid (id {}..{} A, iq {}..{} A) and the declared ranges; they leave id {:.1}..{:.1} A, iq {:.1}..{:.1} A: widen ranges.id_a and ranges.iq_a",
            model.id.start, model.id.end(), model.iq.start, model.iq.end(), id_span.0, id_span.1, iq_span.0, iq_span.1
        ))
        .field("torque_controller.current_reference"));
    }
    Ok(Drive {
        resistance: spec.resistance,
        dead_time_v: 4.0 / 3.0 * vref * spec.dead_time / spec.ts,
        v_limit: (1.0 - m.voltage_margin) * steady_limit(spec, vref),
        current_max: m.current_max,
        id_span,
        iq_span,
    })
}

/// Solve the reference's tables (docs/controllers.md, "The current reference").
pub fn trajectory(spec: &Spec, model: &BehaviorModel) -> Result<Trajectory> {
    let m = spec
        .torque_controller
        .and_then(|t| t.mtpa())
        .expect("the mtpa reference is asked for");
    let d = drive(spec, model, &m)?;
    let s = Solver::new(model, d);
    let r = &spec.ranges;
    let n_t = 8 * (model.iq.len - 1) + 1;
    let torque = Axis {
        name: "torque".to_string(),
        unit: "Nm",
        start: r.torque.lo,
        step: (r.torque.hi - r.torque.lo) / (n_t - 1) as f64,
        len: n_t,
    };
    // the least current at each node; none reached below zero torque (the grid has iq >= 0):
    // zero torque's, and beyond the grid's reach the last reached node's
    let zero_id = 0f64.clamp(d.id_span.0, d.id_span.1);
    if r.torque.hi <= 0.0 || s.mtpa(1e-3 * r.torque.hi).is_none() {
        return Err(Diagnostic::input(
            "the map's mean torque does not rise above zero for id <= 0, iq >= 0: no minimum-current trajectory; check the torque column's sign or use current_reference = \"constant\"",
        )
        .field("torque_controller.current_reference"));
    }
    let torque_cap = s.torque_at_current_limit(r.torque.hi);
    // above the current limit's torque the least current at that torque: the d-axis tables
    // are read at the command before the envelope limits it (docs/controllers.md)
    let id_cap = s.mtpa(torque_cap).map_or(zero_id, |p| p.0);
    let id_mtpa: Vec<f64> = (0..n_t)
        .map(|j| {
            let t = torque.node(j);
            if t <= 0.0 {
                zero_id
            } else if t >= torque_cap {
                id_cap
            } else {
                s.mtpa(t).map_or(id_cap, |p| p.0)
            }
        })
        .collect();
    // the speed axis starts a little below the lowest base speed of the torques within the
    // current limit (below it every table is the least current's): its nodes go where the
    // field weakening acts
    let w_max = r.omega.lo.abs().max(r.omega.hi.abs());
    let base = (1..n_t)
        .map(|j| torque.node(j))
        .filter(|&t| t > 0.0 && t <= torque_cap)
        .chain([torque_cap])
        .filter_map(|t| s.base_speed(t))
        .fold(f64::INFINITY, f64::min);
    let w0 = (0.98 * base).min(w_max).max(0.0);
    let n_u = SPEED_NODES;
    let speed = Axis {
        name: "omega_vref".to_string(),
        unit: "rad/s",
        start: w0,
        step: ((w_max - w0) / (n_u - 1) as f64).max(1e-6),
        len: n_u,
    };
    // the envelope above the corner speed (where the current limit's torque needs more
    // voltage than there is); below it the line through the first two nodes above, which the
    // minimum with the current limit's torque cuts off exactly at the corner
    let corner = s.base_speed(torque_cap).unwrap_or(0.0);
    let n_e = 4 * (n_u - 1) + 1;
    let envelope_speed = Axis {
        len: n_e,
        step: speed.step / 4.0,
        ..speed.clone()
    };
    let torque_max = (corner < w_max).then(|| {
        let speed = &envelope_speed;
        let above: Vec<usize> = (0..n_e).filter(|&k| speed.node(k) >= corner).collect();
        let ws: Vec<f64> = above.iter().map(|&k| speed.node(k)).collect();
        let mut t: Vec<f64> = vec![0.0; n_e];
        for (&k, v) in above
            .iter()
            .zip(s.torque_envelope(&ws, torque_cap, ENVELOPE_SCAN))
        {
            t[k] = v;
        }
        let (k0, k1) = (above[0], *above.get(1).unwrap_or(&above[0]));
        let (w0, t0) = (corner, torque_cap);
        let slope = if k1 != k0 {
            ((t[k1] - t0) / (speed.node(k1) - w0)).min(0.0)
        } else {
            0.0
        };
        for (k, v) in t.iter_mut().enumerate().take(k0) {
            *v = t0 + slope * (speed.node(k) - w0);
        }
        t
    });
    let t_max: Vec<f64> = (0..n_u)
        .map(|k| match &torque_max {
            Some(v) => v[4 * k].min(torque_cap),
            None => torque_cap,
        })
        .collect();
    // field weakening at each node: within the envelope the largest id on the
    // constant-torque curve within the voltage limit, at most FW_ABOVE of the d-axis span
    // above the least current's (the minimum with it picks the least current there anyway;
    // the bound keeps the table's slopes those of the field weakening); above the envelope
    // the value at its edge (the maximum-torque-per-voltage point, or where the voltage
    // limit meets the current limit), so a cell across the edge interpolates between
    // currents within the limits
    let above = FW_ABOVE * (d.id_span.1 - d.id_span.0);
    let mtpa_id = |t: f64| {
        if t <= 0.0 {
            zero_id
        } else {
            s.mtpa(t).map_or(zero_id, |p| p.0)
        }
    };
    let edges: Vec<f64> = (0..n_u)
        .map(|k| {
            let t = t_max[k].max(0.0);
            let id_m = mtpa_id(t);
            s.weaken(&s.curve(t), speed.node(k))
                .map_or(id_m, |w| w.id.min(id_m + above))
        })
        .collect();
    let mut id_fw = Vec::with_capacity(n_t * n_u);
    let mut needed = false;
    for (j, &id_m) in id_mtpa.iter().enumerate() {
        let t = torque.node(j).max(0.0);
        let c = s.curve(t);
        for k in 0..n_u {
            let v = if t > t_max[k] {
                edges[k]
            } else {
                s.weaken(&c, speed.node(k))
                    .map_or(edges[k], |w| w.id.min(id_m + above))
            };
            needed |= t <= t_max[k] && v < id_m - 1e-6;
            id_fw.push(v);
        }
    }
    let ff_len = 4 * (model.iq.len - 1) + 1;
    let ff_torque = Axis {
        len: ff_len,
        step: (r.torque.hi - r.torque.lo) / (ff_len - 1) as f64,
        ..torque.clone()
    };
    let mut tr = Trajectory {
        torque,
        ff_torque,
        id_mtpa,
        torque_cap,
        speed,
        envelope_speed,
        torque_max,
        id_fw: needed.then_some(id_fw),
        id_axis: Axis {
            name: "id".to_string(),
            unit: "A",
            start: d.id_span.0,
            step: (d.id_span.1 - d.id_span.0) / (ID_NODES - 1) as f64,
            len: ID_NODES,
        },
        drive: d,
        vref: reference_bus(spec),
        midpoints: Midpoints::default(),
    };
    tr.midpoints = midpoint_errors(&tr, &s);
    Ok(tr)
}

/// Linear interpolation of `v` on `a` at `x` (clamped).
fn lerp(a: &Axis, v: &[f64], x: f64) -> f64 {
    let p = a.position(x);
    let i = (p.floor() as usize).min(a.len - 2);
    let f = p - i as f64;
    v[i] + (v[i + 1] - v[i]) * f
}

impl Trajectory {
    /// The envelope at the scaled speed `u`, as the tables give it.
    pub fn torque_max_at(&self, u: f64) -> f64 {
        match &self.torque_max {
            Some(v) => lerp(&self.envelope_speed, v, u).min(self.torque_cap),
            None => self.torque_cap,
        }
    }
    /// `id*` at the torque `t` (within the envelope) and the scaled speed `u`, as the tables
    /// give it: `min(id_mtpa(t), id_fw(t, u))`.
    pub fn id_at(&self, t: f64, u: f64) -> f64 {
        let m = lerp(&self.torque, &self.id_mtpa, t);
        let Some(fw) = &self.id_fw else { return m };
        let (a, b) = (&self.torque, &self.speed);
        let (p, q) = (a.position(t), b.position(u));
        let (i, j) = (
            (p.floor() as usize).min(a.len - 2),
            (q.floor() as usize).min(b.len - 2),
        );
        let (f, g) = (p - i as f64, q - j as f64);
        let at = |x: usize, y: usize| fw[x * b.len + y];
        let lo = at(i, j) + (at(i, j + 1) - at(i, j)) * g;
        let hi = at(i + 1, j) + (at(i + 1, j + 1) - at(i + 1, j)) * g;
        m.min(lo + (hi - lo) * f)
    }
}

/// The tables' interpolation against the exact solve at the midpoints of their cells,
/// where the torque is within the envelope.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Midpoints {
    /// The largest difference of `id*`, A.
    pub id_a: f64,
    /// The largest excess of the current magnitude on the constant-torque curve at the
    /// tables' `id*` over the exact `id*`'s, A.
    pub current_a: f64,
    /// The largest excess of the steady-state voltage at the tables' `id*` over the limit
    /// the solves keep, % of that limit (the margin below the modulator's limit absorbs it).
    pub voltage_pct: f64,
    /// The largest difference of the envelope, Nm.
    pub torque_nm: f64,
}

fn midpoint_errors(tr: &Trajectory, s: &Solver) -> Midpoints {
    let (ta, ua) = (&tr.torque, &tr.speed);
    let mut out = Midpoints::default();
    if tr.torque_max.is_some() {
        let ea = &tr.envelope_speed;
        let us: Vec<f64> = (0..ea.len - 1)
            .map(|k| ea.node(k) + 0.5 * ea.step)
            .collect();
        let exact = s.torque_envelope(&us, tr.torque_cap, ENVELOPE_SCAN);
        for (&u, x) in us.iter().zip(exact) {
            out.torque_nm = out.torque_nm.max((tr.torque_max_at(u) - x).abs());
        }
    }
    let speeds: Vec<f64> = if tr.id_fw.is_some() {
        (0..ua.len - 1)
            .map(|k| ua.node(k) + 0.5 * ua.step)
            .collect()
    } else {
        vec![ua.end()]
    };
    let lim = tr.drive.v_limit;
    for j in 0..ta.len - 1 {
        let t = ta.node(j) + 0.5 * ta.step;
        if t <= 0.0 {
            continue;
        }
        let Some((id_m, _)) = s.mtpa(t) else { continue };
        let c = s.curve(t);
        for &u in &speeds {
            if t > tr.torque_max_at(u) {
                continue;
            }
            let exact = match s.weaken(&c, u) {
                Some(w) if tr.id_fw.is_some() => id_m.min(w.id),
                _ => id_m,
            };
            let id = tr.id_at(t, u);
            out.id_a = out.id_a.max((id - exact).abs());
            let (Some(iq), Some(iq_x)) = (s.iq_on_curve(t, id), s.iq_on_curve(t, exact)) else {
                continue;
            };
            out.current_a = out.current_a.max(id.hypot(iq) - exact.hypot(iq_x));
            let v = s.point(id, iq).voltage(&tr.drive, u);
            out.voltage_pct = out.voltage_pct.max(100.0 * (v / lim - 1.0));
        }
    }
    out
}

/// A field of node values without an angle.
pub(super) fn plain_field(
    name: &str,
    unit: &'static str,
    axes: Vec<Axis>,
    v: &[f64],
) -> compress::Field {
    compress::Field {
        name: name.to_string(),
        unit,
        axes,
        theta: AngleAxis {
            offset: 0.0,
            len: 1,
        },
        coef: v.iter().map(|&x| vec![x]).collect(),
        cache: Default::default(),
    }
}

/// The q-axis current with the model's torque `T(id, iq, theta) = t` at every torque node,
/// d-axis node and angle sample (the torque inversion of [`super::torque_inverse`] at a
/// variable `id`).
pub fn iq_feedforward(model: &BehaviorModel, tr: &Trajectory) -> compress::Field {
    let (ta, ia) = (&tr.ff_torque, &tr.id_axis);
    let mut coef = Vec::with_capacity(ta.len * ia.len);
    // the torque along iq at each d-axis node and angle, evaluated once for every torque node
    let along: Vec<Vec<_>> = (0..ia.len)
        .map(|k| {
            (0..model.theta.len)
                .map(|c| model.eval_along_iq(&model.torque, ia.node(k), model.theta.node(c)))
                .collect()
        })
        .collect();
    for j in 0..ta.len {
        for row in &along {
            let samples: Vec<f64> = row
                .iter()
                .map(|t| super::torque::iq_for(model, t, ta.node(j)))
                .collect();
            coef.push(spectral::dft(&samples));
        }
    }
    compress::Field {
        name: "iq_for_torque_id".to_string(),
        unit: "A",
        axes: vec![ta.clone(), ia.clone()],
        theta: model.theta.clone(),
        coef,
        cache: Default::default(),
    }
}

/// What the torque controller takes from the reference.
pub(super) struct Reference {
    /// The torque command within the envelope.
    pub torque: V,
    /// The d-axis command.
    pub id: V,
    /// The q-axis feed-forward at (torque, id, theta_cmd), with the inversion.
    pub iq_ff: Option<V>,
    /// The clamp whose action is the torque-saturation flag of the status word.
    pub flag: Option<V>,
}

/// `|omega| vref / vdc`: the speed at which the reference bus has the voltage-to-speed ratio
/// the measured bus has now (the constant bus: `|omega|`).
fn scaled_speed(b: &mut Builder, spec: &Spec, omega: V, bus: &super::limit::Bus) -> V {
    let a = if spec.ranges.omega.lo < 0.0 {
        let zero = b.c(0.0, "rad/s", "the speed's sign (|omega|)");
        let neg = b.neg(omega);
        b.select(omega, zero, omega, neg)
    } else {
        omega
    };
    let u = match bus.norm {
        Some((r, _)) => b.mul(r, a, "rad/s"),
        None => a,
    };
    b.name(u, "omega_vref")
}

/// The reference's nodes: the envelope at the scaled speed, the command within it (the
/// clamp of the excess sets the status flag), `id* = min(id_mtpa(T), id_fw(T, u))`, the
/// feed-forward at `(T, id*, theta_cmd)`.
pub(super) fn stage(
    cx: &mut Ctx,
    tr: &Trajectory,
    torque_cmd: V,
    omega: V,
    theta_cmd: Option<V>,
) -> Reference {
    let spec = cx.env.spec;
    let r = &spec.ranges;
    let bus_doc = if cx.bus.norm.is_some() {
        "the measured bus scaled to sensors.dc_link_min_v"
    } else {
        "inverter.dc_link_v"
    };
    let how = format!(
        "solved on the behavior model at compile time: mean torque over the period, steady-state voltage max over theta |R i + v_dt i/|i| + omega ke| <= {:.2} V ({} % below the modulator's limit at {} V, {bus_doc}), |i| <= {} A; between the nodes (the exact solve at the cells' midpoints): id* within {:.2} A, the current magnitude at most {:.2} A and the voltage at most {:.2} % above the exact id*'s, the envelope within {:.2} Nm",
        tr.drive.v_limit,
        100.0 * spec.torque_controller.and_then(|t| t.mtpa()).map_or(0.0, |m| m.voltage_margin),
        tr.vref,
        tr.drive.current_max,
        tr.midpoints.id_a,
        tr.midpoints.current_a,
        tr.midpoints.voltage_pct.max(0.0),
        tr.midpoints.torque_nm,
    );
    let needs_u = tr.torque_max.is_some() || tr.id_fw.is_some();
    let u = needs_u.then(|| scaled_speed(&mut cx.b, spec, omega, &cx.bus));
    // the envelope and the command within it
    let cap_const = (tr.torque_cap < r.torque.hi).then(|| {
        cx.b.c(
            tr.torque_cap,
            "Nm",
            "the mean torque of the least current at torque_controller.current_max_a",
        )
    });
    let cap = match (&tr.torque_max, u) {
        (Some(v), Some(u)) => {
            let k = cx.lk.table_field_within(
                plain_field("torque_max", "Nm", vec![tr.envelope_speed.clone()], v),
                &format!("the torque envelope above the corner speed: the largest mean torque within the voltage and current limits at the speed scaled to the reference bus, continued below the corner on a line above the current limit's torque (the minimum's other operand); {how}"),
                TABLE_TOLERANCE,
            );
            let t = cx
                .lk
                .look_at(&mut cx.b, k, None, &[u], None, "torque_max_v");
            Some(match cap_const {
                Some(c) => {
                    let m = cx.b.select(t, c, c, t);
                    cx.b.name(m, "torque_max")
                }
                None => t,
            })
        }
        _ => cap_const,
    };
    let (t_lim, flag) = match cap {
        Some(cap) => {
            let b = &mut cx.b;
            let excess = b.sub(torque_cmd, cap);
            b.name(excess, "torque_envelope");
            // acts only when the command is above the envelope: the status flag
            let e = b.clamp(excess, r.torque.lo - r.torque.hi - 1.0, 0.0);
            let t = b.add(cap, e);
            (b.name(t, "torque_lim"), Some(e))
        }
        None => (torque_cmd, None),
    };
    let k = cx.lk.table_field_within(
        plain_field("id_mtpa", "A", vec![tr.torque.clone()], &tr.id_mtpa),
        &format!("the d-axis current of the least current for the mean torque (MTPA); {how}"),
        TABLE_TOLERANCE,
    );
    // read at the command before the envelope (the tables hold the envelope's currents above
    // it), so the envelope's own rounding does not reach id*
    let mut id = cx
        .lk
        .look_at(&mut cx.b, k, None, &[torque_cmd], None, "id_mtpa");
    if let (Some(fw), Some(u)) = (&tr.id_fw, u) {
        let k = cx.lk.table_field_within(
            plain_field("id_fw", "A", vec![tr.torque.clone(), tr.speed.clone()], fw),
            &format!("the field-weakening d-axis current: the largest id on the constant-mean-torque curve within the voltage limit (above the envelope, the current at its edge); {how}"),
            TABLE_TOLERANCE,
        );
        let f = cx
            .lk
            .look_at(&mut cx.b, k, None, &[torque_cmd, u], None, "id_fw");
        id = cx.b.select(id, f, f, id);
    }
    let id = cx.b.name(id, "id_cmd");
    let iq_ff = spec.torque_controller.is_some_and(|t| t.inversion).then(|| {
        let f = iq_feedforward(cx.env.model, tr);
        let k = cx.lk.table_field(
            f,
            "the q-axis current for which the model's torque T(id, iq, theta) equals the torque axis' value at the d-axis axis' value (the torque inversion at a variable id)",
        );
        cx.lk
            .look_at(&mut cx.b, k, None, &[t_lim, id], theta_cmd, "iq_ff")
    });
    Reference {
        torque: t_lim,
        id,
        iq_ff,
        flag,
    }
}
