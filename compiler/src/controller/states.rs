//! The controllers' state variables (docs/controllers.md, "State"), declared before the
//! step that reads them.
//!
//! Owns: each state's range, reset value and meaning. Must not: set next values (each stage
//! sets the next value of the states it owns).

use super::builder::Builder;
use super::Env;
use crate::ir::V;

/// A state variable: its index and the node that reads it.
pub(super) type State = (usize, V);

pub(super) struct States {
    /// The behavior-model current `x = i_MB` (d, q) and the range it moves in.
    pub x_d: State,
    pub x_q: State,
    pub m_id: (f64, f64),
    pub m_iq: (f64, f64),
    /// The torque PI integrator and its range, with the torque-ripple controller.
    pub torque_integ: Option<State>,
    pub ti: (f64, f64),
    /// The current controller's.
    pub current: Option<CurrentStates>,
}

pub(super) struct CurrentStates {
    pub vi_d: State,
    pub vi_q: State,
    /// The previous command `r = i*[k-1]` (no d-axis state for a constant id*).
    pub r_d: Option<State>,
    pub r_q: State,
    /// With a delay of one sample, the command due now `i*[k-2]`.
    pub due: Option<(Option<State>, State)>,
}

pub(super) fn declare(b: &mut Builder, env: &Env) -> States {
    let (spec, model) = (env.spec, env.model);
    let r = &spec.ranges;
    let emit = spec.emit;
    // The model current ranges over the grid and the declared range together: it follows
    // the plant out of the grid (the lookups clamp their coordinates to the grid, so the
    // tables continue as constants there), and starts at zero current.
    let (gid, giq) = (&model.id, &model.iq);
    let m_id = (gid.start.min(r.id.lo), gid.end().max(r.id.hi));
    let m_iq = (giq.start.min(r.iq.lo), giq.end().max(r.iq.hi));
    let x_d = b.state(
        "id_model",
        "A",
        m_id.0,
        m_id.1,
        0.0f64.clamp(m_id.0, m_id.1),
        "behavior-model current i_MB, d axis",
    );
    let x_q = b.state(
        "iq_model",
        "A",
        m_iq.0,
        m_iq.1,
        0.0f64.clamp(m_iq.0, m_iq.1),
        "behavior-model current i_MB, q axis",
    );
    // With the torque inversion, the integrator holds a correction to the feed-forward: of
    // either sign, up to the whole width of the current range.
    let ti = if env.inversion() {
        (-(r.iq.hi - r.iq.lo), r.iq.hi - r.iq.lo)
    } else {
        (r.iq.lo, r.iq.hi)
    };
    let torque_integ = emit
        .torque_ripple
        .then(|| b.state("torque_integ", "A", ti.0, ti.1, 0.0, "torque PI integrator"));
    let current = emit.current.then(|| current_states(b, env));
    States {
        x_d,
        x_q,
        m_id,
        m_iq,
        torque_integ,
        ti,
        current,
    }
}

fn current_states(b: &mut Builder, env: &Env) -> CurrentStates {
    let spec = env.spec;
    let r = &spec.ranges;
    let vmax = spec.vmax();
    // with the torque controller's constant id* the d-axis command needs no state; the
    // `"mtpa"` reference's does
    let torque_ripple =
        spec.emit.torque_ripple && spec.torque_controller.is_some_and(|t| t.mtpa().is_none());
    let vi_d = b.state(
        "vd_integ",
        "V",
        -vmax,
        vmax,
        0.0,
        "current PI integrator, d axis",
    );
    let vi_q = b.state(
        "vq_integ",
        "V",
        -vmax,
        vmax,
        0.0,
        "current PI integrator, q axis",
    );
    let r_d = (!torque_ripple).then(|| {
        b.state(
            "id_ref_prev",
            "A",
            r.id.lo,
            r.id.hi,
            0.0,
            "previous d-axis command (due now)",
        )
    });
    let r_q = b.state(
        "iq_ref_prev",
        "A",
        r.iq.lo,
        r.iq.hi,
        0.0,
        if spec.delay_samples == 1 {
            "previous q-axis command (due at the next sample, where the voltage computed now starts)"
        } else {
            "previous q-axis command (due now)"
        },
    );
    // With a delay of one sample, the command due now is the one before the previous: the
    // PI compares the measured current with it.
    let due = (spec.delay_samples == 1).then(|| {
        (
            (!torque_ripple).then(|| {
                b.state(
                    "id_ref_due",
                    "A",
                    r.id.lo,
                    r.id.hi,
                    0.0,
                    "the d-axis command due now (two samples old)",
                )
            }),
            b.state(
                "iq_ref_due",
                "A",
                r.iq.lo,
                r.iq.hi,
                0.0,
                "the q-axis command due now (two samples old)",
            ),
        )
    });
    CurrentStates {
        vi_d,
        vi_q,
        r_d,
        r_q,
        due,
    }
}
