//! The declared torque range against what the behavior model can reach: a range beyond the
//! largest or smallest torque of the model over the current grid and every rotor angle asks
//! for torques no current of the map gives. That is a warning (a [`Note`]), not an error:
//! the controller still works where the map reaches.
//!
//! Owns: that comparison and its message. Must not: change the spec or the model.

use super::Spec;
use crate::error::Note;
use crate::model::BehaviorModel;

/// How far past the model's torque a declared bound may lie before the note, as a fraction
/// of the model's largest |torque| (a bound rounded up from the map is not beyond it).
const MARGIN: f64 = 0.01;

/// The note about `ranges.torque_nm` when it reaches beyond the torque of `model`, with the
/// key's line and the model's reach.
pub fn torque_reach(spec: &Spec, model: &BehaviorModel) -> Option<Note> {
    let t = &model.torque.samples.data;
    let lo = t.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    let margin = MARGIN * lo.abs().max(hi.abs());
    let r = spec.ranges.torque;
    let (below, above) = (r.lo < lo - margin, r.hi > hi + margin);
    if !below && !above {
        return None;
    }
    let side = match (below, above) {
        (true, true) => "below the smallest and above the largest",
        (true, false) => "below the smallest",
        _ => "above the largest",
    };
    let suggest = (if below { lo } else { r.lo }, if above { hi } else { r.hi });
    let (id, iq) = (&model.id, &model.iq);
    Some(spec.note(
        "ranges.torque_nm",
        format!(
            "warning: `ranges.torque_nm` = [{}, {}] Nm reaches {side} torque of the map: the \
             model gives {lo:.1} to {hi:.1} Nm over its current grid (id {}..{} A, iq {}..{} A) \
             and every rotor angle, so no current of the map meets a torque command beyond \
             that, and the formats sized for the declared range spend resolution on torques \
             the machine never gives; narrow the range to the map's reach (e.g. [{:.1}, {:.1}] \
             Nm), or check its unit",
            r.lo,
            r.hi,
            id.start,
            id.end(),
            iq.start,
            iq.end(),
            suggest.0,
            suggest.1
        ),
    ))
}
