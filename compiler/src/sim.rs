//! Closed loops of the compiled program (run by the exact interpreter) with the float
//! plant, at a constant speed: the experiments of BRIEF §1, with their statistics.
//!
//! Owns: driving the program's inputs from the plant and a command, collecting the signals
//! of the last tenth of a run. Must not: know about any back end (the interpreter is bit
//! for bit what they run). The full simulator (scenarios, metrics, plots) grows here.

use crate::interp::Interpreter;
use crate::ir::{binary_angle, Program};
use crate::reference::plant::Plant;
use crate::Compiled;

/// The signals of the last tenth of a run.
#[derive(Clone, Debug, Default)]
pub struct Run {
    /// The plant's torque, Nm.
    pub torque: Vec<f64>,
    /// The q-axis current command, A.
    pub iq_ref: Vec<f64>,
    /// Plant current minus the command due at that sample, A.
    pub iq_err: Vec<f64>,
    pub id_err: Vec<f64>,
    pub mean_id_ref: f64,
    pub mean_iq_ref: f64,
}

/// Run `p` (a quantized program of `c`'s model and spec, possibly of a variant of the spec)
/// for `n` samples at `rpm` against the plant, with the commands `[torque_ref, id_ref,
/// iq_ref]` held constant (each used when the program has that input). Panics if an
/// arithmetic result saturates (range analysis promises none).
pub fn simulate(c: &Compiled, p: &Program, rpm: f64, cmd: [f64; 3], n: usize) -> Run {
    let spec = &c.spec;
    let mut plant = Plant::new(&c.model, spec.resistance, spec.ts);
    let mut it = Interpreter::new(p);
    let mut s = it.reset_state();
    let omega = rpm / 60.0 * std::f64::consts::TAU * spec.pole_pairs as f64;
    let fin = |name: &str| {
        p.fmt(
            p.inputs
                .iter()
                .find(|x| x.name == name)
                .expect("input")
                .node,
        )
    };
    let out = |name: &str, raw: &[i64]| {
        let k = p
            .outputs
            .iter()
            .position(|o| o.name == name)
            .expect("output");
        p.fmt(p.outputs[k].value).to_f64(raw[k])
    };
    let tail = (n / 10).max(1);
    let mut r = Run::default();
    let mut due = (0.0, 0.0);
    for k in 0..n {
        let theta = omega * spec.ts * k as f64;
        let st = plant.state();
        let inp: Vec<i64> = p
            .inputs
            .iter()
            .map(|port| match port.name.as_str() {
                "id" => fin("id").quantize(st.id),
                "iq" => fin("iq").quantize(st.iq),
                "theta" => binary_angle(theta) as i64,
                "omega" => fin("omega").quantize(omega),
                "torque_ref" => fin("torque_ref").quantize(cmd[0]),
                "id_ref" => fin("id_ref").quantize(cmd[1]),
                "iq_ref" => fin("iq_ref").quantize(cmd[2]),
                other => panic!("input {other} is not driven by this experiment"),
            })
            .collect();
        let o = it.step(&mut s, &inp);
        let (id_ref, iq_ref) = (out("id_ref", &o), out("iq_ref", &o));
        if k >= n - tail {
            r.torque.push(st.torque);
            r.iq_ref.push(iq_ref);
            r.iq_err.push(st.iq - due.1);
            r.id_err.push(st.id - due.0);
            r.mean_id_ref += id_ref / tail as f64;
            r.mean_iq_ref += iq_ref / tail as f64;
        }
        due = (id_ref, iq_ref);
        plant.step(out("vd", &o), out("vq", &o), theta, omega);
    }
    assert_eq!(it.saturations, 0, "range analysis promises no saturation");
    r
}

/// Peak-to-peak.
pub fn pp(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - v.iter().cloned().fold(f64::INFINITY, f64::min)
}
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}
pub fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
}

/// Build and quantize the program for a variant of the spec on the same model.
pub fn program_for(c: &Compiled, spec: &crate::spec::Spec) -> crate::error::Result<Program> {
    let mut p = crate::build::build(spec, &c.model);
    crate::quantize::quantize(&mut p)?;
    Ok(p)
}
