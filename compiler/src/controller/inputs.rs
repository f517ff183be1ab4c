//! The step's inputs: the measured currents, angle and speed (or, with `[sensors]`, the
//! readings they come from), the rotor angle where each part of the step acts, the
//! commands, the applied voltage of a user's own current loop, and the status word.
//!
//! Owns: the input ports, their clamps to the declared ranges, and which clamps the status
//! word reports. Must not: compute anything of the controllers.

use super::builder::Builder;
use super::{Env, Measured};
use crate::ir::*;

/// The measured signals from dq inputs (`[sensors]` absent), each clamped to its declared
/// range; a map without position dependence has no angle input unless `[pwm]` needs one.
pub(super) fn measured_dq(b: &mut Builder, env: &Env, flags: &mut Vec<V>) -> Measured {
    let r = &env.spec.ranges;
    let id_in = b.input(
        "id",
        "A",
        Ty::Fixed,
        r.id.lo,
        r.id.hi,
        "measured d-axis current",
    );
    let iq_in = b.input(
        "iq",
        "A",
        Ty::Fixed,
        r.iq.lo,
        r.iq.hi,
        "measured q-axis current",
    );
    let theta = env.needs_angle().then(|| {
        b.input(
            "theta",
            "rad",
            Ty::Angle,
            0.0,
            std::f64::consts::TAU,
            "electrical rotor angle, binary angle (2^32 = one revolution), frame of the tables",
        )
    });
    let omega_in = b.input(
        "omega",
        "rad/s",
        Ty::Fixed,
        r.omega.lo,
        r.omega.hi,
        "electrical angular speed",
    );
    let id = b.clamp(id_in, r.id.lo, r.id.hi);
    let iq = b.clamp(iq_in, r.iq.lo, r.iq.hi);
    let omega = b.clamp(omega_in, r.omega.lo, r.omega.hi);
    b.name(omega, "omega_c");
    flags.extend([id, iq, omega]);
    Measured {
        id,
        iq,
        theta,
        omega,
        vdc: None,
    }
}

/// The rotor angle where each part of the step acts (docs/controllers.md, "Where each part
/// acts"): the voltage computed now applies over `[k + d, k + d + 1]` (`d =
/// sampling.delay_samples`), so the model and the feed-forward use the angle at its middle,
/// the torque estimate the angle at `k + d` (where the model current stands), and the
/// torque inversion the angle at `k + d + 1` (where the new command is due).
#[derive(Clone, Copy)]
pub(super) struct Angles {
    /// Where the model current stands (the lookups' angle; none without position
    /// dependence).
    pub est: Option<V>,
    /// The middle of the interval the voltage acts over: the lookups' ...
    pub v: Option<V>,
    /// ... and the dead-time compensation's and the modulator's (which need it even for a
    /// map without position dependence).
    pub v_any: Option<V>,
    /// Where the new command is due.
    pub cmd: Option<V>,
}

pub(super) fn angles(b: &mut Builder, env: &Env, m: &Measured) -> Angles {
    let ts = env.spec.ts;
    let d = env.spec.delay_samples as f64;
    let has_angle = env.has_angle();
    let advanced = |b: &mut Builder, samples: f64, name: &str| -> Option<V> {
        let th = m.theta?;
        if samples == 0.0 {
            return Some(th);
        }
        let k = b.c(
            samples * ts / std::f64::consts::TAU,
            "turn s/rad",
            &format!(
                "{samples} Ts / (2 pi): the turns the rotor moves in {samples} samples per rad/s"
            ),
        );
        let t = b.mul(m.omega, k, "turn");
        let a = b.advance(th, t);
        Some(b.name(a, name))
    };
    let est = advanced(b, d, "theta_est").filter(|_| has_angle);
    let v_any = advanced(b, d + 0.5, "theta_v");
    let cmd = advanced(b, d + 1.0, "theta_cmd").filter(|_| has_angle);
    Angles {
        est,
        v: v_any.filter(|_| has_angle),
        v_any,
        cmd,
    }
}

/// The commands the step takes.
pub(super) struct Commands {
    /// The torque command: the clamped input (its status flag) and the one taken (after the
    /// slew limit), with the torque-ripple controller.
    pub torque: Option<(V, V)>,
    /// The current commands (clamped), without the torque-ripple controller.
    pub currents: Option<(V, V)>,
    /// The voltage a user's own current loop applied (clamped), without the current
    /// controller.
    pub v_applied: Option<(V, V)>,
}

pub(super) fn commands(b: &mut Builder, env: &Env) -> Commands {
    let (spec, r) = (env.spec, &env.spec.ranges);
    let emit = spec.emit;
    let vmax = spec.vmax();
    let torque = emit.torque_ripple.then(|| torque_command(b, env));
    let currents = (!emit.torque_ripple).then(|| {
        let d = b.input(
            "id_ref",
            "A",
            Ty::Fixed,
            r.id.lo,
            r.id.hi,
            "d-axis current command",
        );
        let q = b.input(
            "iq_ref",
            "A",
            Ty::Fixed,
            r.iq.lo,
            r.iq.hi,
            "q-axis current command",
        );
        (b.clamp(d, r.id.lo, r.id.hi), b.clamp(q, r.iq.lo, r.iq.hi))
    });
    let v_applied = (!emit.current).then(|| {
        let d = b.input(
            "vd_applied",
            "V",
            Ty::Fixed,
            -vmax,
            vmax,
            "d-axis voltage applied by the inverter in this sample",
        );
        let q = b.input(
            "vq_applied",
            "V",
            Ty::Fixed,
            -vmax,
            vmax,
            "q-axis voltage applied by the inverter in this sample",
        );
        (b.clamp(d, -vmax, vmax), b.clamp(q, -vmax, vmax))
    });
    Commands {
        torque,
        currents,
        v_applied,
    }
}

/// The torque command, clamped, then slew-limited: the command taken moves at most
/// `ranges.torque_step_nm` per sample. Returns (the clamped input, the command taken).
fn torque_command(b: &mut Builder, env: &Env) -> (V, V) {
    let r = &env.spec.ranges;
    let t = b.input(
        "torque_ref",
        "Nm",
        Ty::Fixed,
        r.torque.lo,
        r.torque.hi,
        "torque command",
    );
    let t = b.clamp(t, r.torque.lo, r.torque.hi);
    let Some(step) = r.torque_step else {
        return (t, t);
    };
    let (k, prev) = b.state(
        "torque_ref_prev",
        "Nm",
        r.torque.lo,
        r.torque.hi,
        0.0f64.clamp(r.torque.lo, r.torque.hi),
        "the torque command taken at the previous sample (slew-limited)",
    );
    let dt = b.sub(t, prev);
    let dt = b.clamp(dt, -step, step);
    let n = b.add(prev, dt);
    // prev + d lies between prev and the (in-range) command: the clamp keeps the state's
    // range exact
    let n = b.clamp(n, r.torque.lo, r.torque.hi);
    b.name(n, "torque_cmd");
    b.set_next(k, n);
    b.state_budget(k, BudgetKind::Torque);
    (t, n)
}

/// The status word (`controller.emit` has "status"): a bit per clamped input, in input
/// order (the angle is periodic and has no clamp), set when the input lay outside its
/// declared range and the clamp acted; then a bit per controller clamp in `controller`
/// (with the `"mtpa"` reference: the torque command saturated at the envelope).
pub(super) fn status(b: &mut Builder, flags: &[V], c: &Commands, controller: &[V]) -> V {
    let mut cs = flags.to_vec();
    cs.extend(c.torque.map(|t| t.0));
    if let Some((d, q)) = c.currents {
        cs.extend([d, q]);
    }
    if let Some((d, q)) = c.v_applied {
        cs.extend([d, q]);
    }
    cs.extend_from_slice(controller);
    let s = b.status(cs);
    b.name(s, "status")
}
