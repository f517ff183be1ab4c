//! (a) The interpreter, the emitted C (FFI) and the emitted Rust (proc-macro) give identical
//! bits: on 100,000 random vectors over the declared ranges (corners and out-of-range raw
//! inputs included) and on a 10,000-step closed-loop trace with the float plant.

use pmsmc::interp::Interpreter;
use pmsmc::ir::binary_angle;
use pmsmc::reference::plant::Plant;
use pmsmc_tests::{c, compiled, pm270, random_vector, rng};

#[test]
fn random_vectors_bit_exact() {
    let cmp = compiled();
    let p = &cmp.program;
    let mut it = Interpreter::new(p);
    let mut r = rng(0x5eed);
    let n = 100_000;
    for case in 0..n {
        let (inp, st) = random_vector(p, &mut r);
        let mut s_i = st.clone();
        let o_i = it.step(&mut s_i, &inp);
        let i = pm270::Inputs::from_raw(&inp);
        let mut s_r = pm270::State::from_raw(&st);
        let o_r = pm270::step(&mut s_r, &i);
        let mut s_c = pm270::State::from_raw(&st);
        let o_c = c::step(&mut s_c, &i);
        assert_eq!(
            o_r.to_raw()[..],
            o_i[..],
            "Rust vs interpreter outputs, case {case}, inputs {inp:?}, state {st:?}"
        );
        assert_eq!(
            o_c.to_raw()[..],
            o_i[..],
            "C vs interpreter outputs, case {case}, inputs {inp:?}, state {st:?}"
        );
        assert_eq!(
            s_r.to_raw()[..],
            s_i[..],
            "Rust vs interpreter next state, case {case}"
        );
        assert_eq!(
            s_c.to_raw()[..],
            s_i[..],
            "C vs interpreter next state, case {case}"
        );
    }
    assert_eq!(it.saturations, 0, "range analysis promises no saturation");
}

#[test]
fn reset_state_agrees() {
    let cmp = compiled();
    let it = Interpreter::new(&cmp.program);
    let want = it.reset_state();
    assert_eq!(pm270::State::reset().to_raw()[..], want[..]);
    assert_eq!(c::reset().to_raw()[..], want[..]);
}

/// A closed loop: the float plant from the full FEA tables, the interpreter as controller;
/// the recorded inputs are replayed through C and Rust.
#[test]
fn closed_loop_trace_bit_exact() {
    let cmp = compiled();
    let p = &cmp.program;
    let spec = &cmp.spec;
    let mut plant = Plant::new(&cmp.model, spec.resistance, spec.ts);
    let mut it = Interpreter::new(p);
    let mut s = it.reset_state();
    let omega = 1000.0 / 60.0 * std::f64::consts::TAU * spec.pole_pairs as f64;
    let fmt_of = |name: &str| p.fmt(p.inputs.iter().find(|x| x.name == name).unwrap().node);
    let out_idx = |name: &str| p.outputs.iter().position(|o| o.name == name).unwrap();
    let (k_vd, k_vq, k_t) = (out_idx("vd"), out_idx("vq"), out_idx("torque_est"));
    let mut trace = vec![];
    let mut outs = vec![];
    let n = 10_000;
    let mut tail = (0.0, 0.0, 0usize);
    for k in 0..n {
        // Below the 176 Nm the grid reaches at id = 0 (the example runs id* = 0).
        let t_ref = if k < 1000 {
            0.0
        } else if k < 5000 {
            80.0
        } else {
            150.0
        };
        let theta = omega * spec.ts * k as f64;
        let st = plant.state();
        let inp: Vec<i64> = p
            .inputs
            .iter()
            .map(|port| match port.name.as_str() {
                "id" => fmt_of("id").quantize(st.id),
                "iq" => fmt_of("iq").quantize(st.iq),
                "theta" => binary_angle(theta) as i64,
                "omega" => fmt_of("omega").quantize(omega),
                "torque_ref" => fmt_of("torque_ref").quantize(t_ref),
                other => panic!("input {other} not driven"),
            })
            .collect();
        let o = it.step(&mut s, &inp);
        let vd = p.fmt(p.outputs[k_vd].value).to_f64(o[k_vd]);
        let vq = p.fmt(p.outputs[k_vq].value).to_f64(o[k_vq]);
        let t_est = p.fmt(p.outputs[k_t].value).to_f64(o[k_t]);
        let ps = plant.step(vd, vq, theta, omega);
        if k >= n - 2000 {
            tail = (tail.0 + t_est, tail.1 + ps.torque, tail.2 + 1);
        }
        trace.push(inp);
        outs.push((o, s.clone()));
    }
    // The loop does what it should: over the last 0.1 s the estimated and the plant's torque
    // settle on the command.
    let (t_est, t_plant) = (tail.0 / tail.2 as f64, tail.1 / tail.2 as f64);
    assert!(
        (t_est - 150.0).abs() < 0.5,
        "mean torque estimate {t_est} Nm, command 150 Nm"
    );
    assert!(
        (t_plant - 150.0).abs() < 1.5,
        "mean plant torque {t_plant} Nm, command 150 Nm"
    );
    let mut s_r = pm270::State::reset();
    let mut s_c = c::reset();
    for (k, inp) in trace.iter().enumerate() {
        let i = pm270::Inputs::from_raw(inp);
        let o_r = pm270::step(&mut s_r, &i);
        let o_c = c::step(&mut s_c, &i);
        assert_eq!(
            o_r.to_raw()[..],
            outs[k].0[..],
            "Rust output differs at step {k}"
        );
        assert_eq!(
            o_c.to_raw()[..],
            outs[k].0[..],
            "C output differs at step {k}"
        );
        assert_eq!(
            s_r.to_raw()[..],
            outs[k].1[..],
            "Rust state differs at step {k}"
        );
        assert_eq!(
            s_c.to_raw()[..],
            outs[k].1[..],
            "C state differs at step {k}"
        );
    }
    assert_eq!(it.saturations, 0);
}
