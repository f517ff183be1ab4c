//! The controller gains checked against the machine: a gain that makes its loop unstable
//! at every operating point of the map is a wrong unit or a typo, not a tuning choice, and
//! is refused with its key and line.
//!
//! The limits are the discrete-time ones for a loop closed once per sample with no extra
//! delay: the current loop `i(k+1) = i(k) + Ts/L v(k)` with `v = kp e` is unstable for
//! `kp Ts / L > 2`; the torque loop `T = kt iq*` with `iq* = kp e` for `kp kt > 2`. An
//! integrator alone adds `ki Ts` per sample and is held to the same limit. They are taken at
//! the machine's most forgiving operating point (largest inductance, smallest torque
//! constant), so a refused gain is unstable everywhere; a real loop with the computation
//! delay needs about half these values (docs/controllers.md, "Tuning").

use super::Spec;
use crate::error::{Diagnostic, Result};
use crate::model::BehaviorModel;

/// The loop gain beyond which a loop closed once per sample is unstable.
const LIMIT: f64 = 2.0;

fn refuse(spec: &Spec, key: &str, message: String) -> Diagnostic {
    spec.diagnostic(key, message)
}

/// Per-sample loop gains of each controller gain, at the most forgiving operating point.
pub fn check(spec: &Spec, model: &BehaviorModel) -> Result<()> {
    let ts = spec.ts;
    let max =
        |q: &crate::model::Quantity| q.samples.data.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if let Some(cc) = &spec.current_controller {
        for (axis, l, kp, ki) in [
            ("d", max(&model.l_dd), cc.kp_d, cc.ki_d),
            ("q", max(&model.l_qq), cc.kp_q, cc.ki_q),
        ] {
            let deadbeat = l / ts;
            for (key, g, unit) in [
                (format!("current_controller.kp_{axis}_v_per_a"), kp, "V/A"),
                (
                    format!("current_controller.ki_{axis}_v_per_a_s"),
                    ki * ts,
                    "V/(A s)",
                ),
            ] {
                let shown = if unit == "V/A" { g } else { g / ts };
                if g / deadbeat > LIMIT {
                    return Err(refuse(
                        spec,
                        &key,
                        format!(
                            "{shown:e} {unit} makes the {axis}-axis current loop unstable at \
                             every operating point: its gain per sample is {:.3e} at the largest \
                             incremental inductance ({:.3e} H, Ts = {ts:e} s), over {LIMIT}; the \
                             deadbeat proportional gain is L/Ts = {deadbeat:.3e} V/A (check the unit)",
                            g / deadbeat,
                            l
                        ),
                    ));
                }
            }
        }
    }
    if let Some(tc) = &spec.torque_controller {
        let kt = torque_constant(model);
        if kt > 0.0 {
            for (key, g, unit) in [
                ("torque_controller.kp_a_per_nm", tc.kp, "A/Nm"),
                ("torque_controller.ki_a_per_nm_s", tc.ki * ts, "A/(Nm s)"),
            ] {
                let shown = if unit == "A/Nm" { g } else { g / ts };
                if g * kt > LIMIT {
                    return Err(refuse(
                        spec,
                        key,
                        format!(
                            "{shown:e} {unit} makes the torque loop unstable at every \
                             operating point: its gain per sample is {:.3e} at the smallest torque \
                             constant of the map ({kt:.3e} Nm/A), over {LIMIT} (check the unit)",
                            g * kt
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The smallest positive `d T / d iq` of the angle-averaged torque between neighbouring
/// q-axis nodes, Nm/A (0 if the map has one q-axis node).
fn torque_constant(model: &BehaviorModel) -> f64 {
    let [n0, n1, _] = model.torque.dims();
    let mut kt = f64::INFINITY;
    for a in 0..n0 {
        for b in 1..n1 {
            let d = (model.torque.node(a, b)[0] - model.torque.node(a, b - 1)[0]) / model.iq.step;
            if d > 0.0 {
                kt = kt.min(d);
            }
        }
    }
    if kt.is_finite() {
        kt
    } else {
        0.0
    }
}
