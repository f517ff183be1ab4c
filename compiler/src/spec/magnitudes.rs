//! The machine constants and the DC link checked against the machine and the declared
//! ranges: a value orders of magnitude away from what the machine can use is a unit slip
//! (ohm for milliohm, V for mV), refused with its key and line before it turns into a
//! fixed-point budget that cannot be met.
//!
//! Owns: the two magnitude rules below. Must not: refuse a value a real drive could have
//! (each rule leaves a factor of 10 or more of slack).

use super::Spec;
use crate::error::Result;
use crate::model::BehaviorModel;

/// The resistive drop at the declared currents may reach this many times the inverter's
/// largest voltage (declared ranges are often generous) before the resistance is refused.
const RESISTANCE_SLACK: f64 = 10.0;

/// The inverter's largest voltage may be this many times the largest voltage the machine
/// needs over the declared ranges before the DC link is refused.
const DC_LINK_SLACK: f64 = 100.0;

/// The resistance against the inverter's voltage, the DC link against the machine's need.
pub fn check(spec: &Spec, model: &BehaviorModel) -> Result<()> {
    let r = &spec.ranges;
    let i_max =
        r.id.lo
            .abs()
            .max(r.id.hi.abs())
            .hypot(r.iq.lo.abs().max(r.iq.hi.abs()));
    let vmax = spec.vmax();
    let drop = spec.resistance * i_max;
    if drop > RESISTANCE_SLACK * vmax {
        return Err(spec.diagnostic(
            "machine.resistance_ohm",
            format!(
                "{} ohm drops R i = {drop:.4e} V at the declared currents' largest magnitude \
                 ({i_max:.4} A, ranges.id_a and ranges.iq_a), {:.0}x the inverter's largest \
                 voltage ({vmax:.4} V): the machine could not carry its current range (check the \
                 unit: ohm, not milliohm)",
                spec.resistance,
                drop / vmax
            ),
        ));
    }
    let max_abs =
        |q: &crate::model::Quantity| q.samples.data.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let psi = max_abs(&model.psi_d).hypot(max_abs(&model.psi_q));
    let omega = r.omega.lo.abs().max(r.omega.hi.abs());
    let need = omega * psi + drop;
    if spec.sensors.and_then(|s| s.dc_link).is_none() && need > 0.0 && vmax > DC_LINK_SLACK * need {
        return Err(spec.diagnostic(
            "inverter.dc_link_v",
            format!(
                "{} V gives a largest phase voltage of {vmax:.4e} V, {:.0}x the most the machine \
                 needs over the declared ranges (omega psi + R i = {need:.4} V at {:.4} rad/s, \
                 {psi:.4} Vs, {i_max:.4} A): check the unit (V, not mV), or declare the speed and current ranges the drive runs at",
                spec.vdc,
                vmax / need,
                omega
            ),
        ));
    }
    Ok(())
}
