//! Runs the Rust back end's snapshots (`tests/fixtures/_expected_synthetic*.rs`, compiled
//! into this test against `pmsmc-runtime`) against the exact interpreter on random inputs
//! and states: every output and next state must agree bit for bit. Also checks the runtime's
//! sine and cosine against the interpreter's on sector edges and random angles.

mod common;
mod synthetic;

include!("fixtures/_expected_synthetic.rs");
include!("fixtures/_expected_synthetic16.rs");

use common::{raw_inputs, raw_state, special_angles, Rng};
use pmsmc::back::rust::{source, Options};
use pmsmc::interp::Interpreter;
use pmsmc::ir::Program;

/// Raw inputs (range corners, special angles, values outside the declared ranges included)
/// and a raw state inside its declared range; `special` from `special_angles(p)`.
fn vector(p: &Program, special: &[i64], r: &mut Rng) -> (Vec<i64>, Vec<i64>) {
    (raw_inputs(p, special, r), raw_state(p, false, r))
}

fn check_fresh(word_bits: u32) {
    let p = synthetic::program(word_bits);
    let src = source(&p, &Options::default()).unwrap();
    let fixture = std::fs::read_to_string(synthetic::fixture(word_bits)).unwrap();
    assert!(
        src == fixture,
        "the snapshot is stale, so this test would run old code: PMSMC_BLESS=1 cargo test -p pmsmc --test rust_backend"
    );
}

#[test]
fn rust_32_bit_matches_interpreter() {
    check_fresh(32);
    let p = synthetic::program(32);
    let mut it = Interpreter::new(&p);
    assert_eq!(it.reset_state(), vec![synth::State::reset().acc as i64]);
    assert_eq!(synth::State::default(), synth::State::reset());
    let special = special_angles(&p);
    let mut r = Rng(0x1234_5678_9abc_def1);
    for n in 0..200_000 {
        let (inp, mut st) = vector(&p, &special, &mut r);
        let mut s = synth::State { acc: st[0] as i32 };
        let i = synth::Inputs {
            x: inp[0] as i32,
            y: inp[1] as i32,
            theta: inp[2] as u32,
        };
        assert_eq!(
            (synth::Inputs::from_raw(&inp), synth::State::from_raw(&st)),
            (i, s)
        );
        let want = it.step(&mut st, &inp);
        let o = synth::step(&mut s, &i);
        assert_eq!(o.to_raw().to_vec(), want, "outputs, vector {n}: {i:?}");
        assert_eq!(s.to_raw().to_vec(), st, "next state, vector {n}: {i:?}");
    }
    assert_eq!(it.overflows, 0);
}

#[test]
fn rust_16_bit_matches_interpreter() {
    check_fresh(16);
    let p = synthetic::program(16);
    let mut it = Interpreter::new(&p);
    assert_eq!(it.reset_state(), vec![synth16::State::reset().acc as i64]);
    let special = special_angles(&p);
    let mut r = Rng(0x0fed_cba9_8765_4321);
    for n in 0..200_000 {
        let (inp, mut st) = vector(&p, &special, &mut r);
        let mut s = synth16::State::from_raw(&st);
        let i = synth16::Inputs::from_raw(&inp);
        let want = it.step(&mut st, &inp);
        let o = synth16::step(&mut s, &i);
        assert_eq!(o.to_raw().to_vec(), want, "outputs, vector {n}: {i:?}");
        assert_eq!(s.to_raw().to_vec(), st, "next state, vector {n}: {i:?}");
    }
}

#[test]
fn closed_loop_trace_matches_interpreter() {
    // The state evolves through the step (not drawn at random): 10,000 steps.
    let p = synthetic::program(32);
    let mut it = Interpreter::new(&p);
    let mut st = it.reset_state();
    let mut s = synth::State::reset();
    let special = special_angles(&p);
    let mut r = Rng(7);
    for n in 0..10_000 {
        let (inp, _) = vector(&p, &special, &mut r);
        let i = synth::Inputs {
            x: inp[0] as i32,
            y: inp[1] as i32,
            theta: inp[2] as u32,
        };
        let want = it.step(&mut st, &inp);
        let o = synth::step(&mut s, &i);
        assert_eq!(o.sel as i64, want[3], "step {n}");
        assert_eq!(s.acc as i64, st[0], "step {n}");
    }
}

#[test]
fn runtime_trig_matches_interpreter() {
    use pmsmc::ir::format::{trig_exact, trig_table16, trig_table32};
    use pmsmc::ir::TrigMode;
    let mut t16 = [0i16; 257];
    for (d, s) in t16.iter_mut().zip(trig_table16()) {
        *d = s as i16;
    }
    let mut t32 = [0i32; 128];
    for (k, (c, s)) in trig_table32().into_iter().enumerate() {
        t32[2 * k] = c as i32;
        t32[2 * k + 1] = s as i32;
    }
    let mut r = Rng(99);
    for n in 0..400_000u32 {
        let ph = if n < 4096 { n.wrapping_mul(1 << 20).wrapping_add(n >> 1).wrapping_sub(2) } else { r.next() as u32 };
        let (c, s) = pmsmc_runtime::trig16_pair(ph, &t16);
        assert_eq!((c as i128, s as i128), trig_exact(ph, TrigMode::Lerp16), "Lerp16 at {ph:#x}");
        let (c, s) = pmsmc_runtime::trig32_pair(ph, &t32);
        assert_eq!((c as i128, s as i128), trig_exact(ph, TrigMode::Taylor32), "Taylor32 at {ph:#x}");
    }
}
