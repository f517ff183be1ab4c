//! (a) The interpreter, the emitted C (FFI) and the emitted Rust (proc-macro) give identical
//! bits: on 100,000 random vectors over the declared ranges (corners and out-of-range raw
//! inputs included) and on a 10,000-step closed-loop trace with the float plant.

use pmsmc::interp::Interpreter;
use pmsmc_sim::drive::{drive, output};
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
    assert_eq!(
        it.overflows, 0,
        "the overflow proof promises no result leaves its format"
    );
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
    let n = 10_000;
    // Below the 176 Nm the grid reaches at id = 0 (the example runs id* = 0).
    let t_ref = |k: usize| {
        if k < 1000 {
            0.0
        } else if k < 5000 {
            80.0
        } else {
            150.0
        }
    };
    let mut trace = vec![];
    let mut outs = vec![];
    let mut tail = (0.0, 0.0, 0usize);
    drive(
        &cmp,
        p,
        1000.0,
        n,
        |k| [t_ref(k), 0.0, 0.0],
        |smp| {
            if smp.k >= n - 2000 {
                tail = (
                    tail.0 + output(p, "torque_est", smp.outputs),
                    tail.1 + smp.plant.torque,
                    tail.2 + 1,
                );
            }
            trace.push(smp.inputs.to_vec());
            outs.push((smp.outputs.to_vec(), smp.state.to_vec()));
        },
    );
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
}

/// `n` random vectors of `p` (seed `seed`) through the interpreter, the Rust module `rs` and
/// the C wrapper `c`: outputs and next states agree bit for bit.
macro_rules! random_vectors_agree {
    ($p:expr, $rs:ident, $c:ident, $seed:expr, $n:expr) => {{
        let mut it = Interpreter::new($p);
        let mut r = rng($seed);
        for case in 0..$n {
            let (inp, st) = random_vector($p, &mut r);
            let mut s_i = st.clone();
            let o_i = it.step(&mut s_i, &inp);
            let i = $rs::Inputs::from_raw(&inp);
            let mut s_r = $rs::State::from_raw(&st);
            let o_r = $rs::step(&mut s_r, &i);
            let mut s_c = $rs::State::from_raw(&st);
            let o_c = $c::step(&mut s_c, &i);
            assert_eq!(
                o_r.to_raw()[..],
                o_i[..],
                "Rust vs interpreter, case {case}"
            );
            assert_eq!(o_c.to_raw()[..], o_i[..], "C vs interpreter, case {case}");
            assert_eq!(s_r.to_raw()[..], s_i[..], "Rust next state, case {case}");
            assert_eq!(s_c.to_raw()[..], s_i[..], "C next state, case {case}");
        }
    }};
}

/// The example for a Cortex-M0 (`tests/specs/pm270_m0.toml`): the C and the Rust spell the
/// 64-bit products with a 16-bit operand from 16-bit halves (`back::lir::split_products`);
/// both give the interpreter's bits on 20,000 random vectors. The program is checked to have
/// such products, so the test cannot pass vacuously.
#[test]
fn cortex_m0_products_from_halves_bit_exact() {
    use pmsmc_tests::{c_m0, pm270m0};
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("specs/pm270_m0.toml");
    let cmp = pmsmc::compile(&path).expect("the M0 variant compiles");
    let p = &cmp.program;
    assert!(
        !p.costs.mul_64,
        "the variant is for a core without a 64-bit multiply"
    );
    let files = pmsmc::back::c::write(p, &Default::default()).expect("C");
    assert!(
        files.source.contains(" * INT64_C(65536)) + (int64_t)(("),
        "the C has products from 16-bit halves"
    );
    random_vectors_agree!(p, pm270m0, c_m0, 0x0b0e, 20_000);
}

/// The high-speed example with the d-axis-first voltage limit
/// (`tests/specs/highspeed_dfirst.toml`): its C and its Rust give the interpreter's bits on
/// 20,000 random vectors. The program is checked to have the limit's table.
#[test]
fn d_axis_first_limit_bit_exact() {
    use pmsmc_tests::{c_df, pm270df};
    let path =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("specs/highspeed_dfirst.toml");
    let cmp = pmsmc::compile(&path).expect("the d-axis-first variant compiles");
    let p = &cmp.program;
    assert!(
        p.tables.iter().any(|t| t.name.starts_with("vq_room")),
        "the program has the d-axis-first limit's table"
    );
    random_vectors_agree!(p, pm270df, c_df, 0xdf1a, 20_000);
}
