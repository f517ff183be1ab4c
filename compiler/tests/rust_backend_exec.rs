//! Runs the Rust back end's snapshots (`tests/fixtures/_expected_synthetic*.rs`, compiled
//! into this test against `pmsmc-runtime`) against the exact interpreter on random inputs
//! and states: every output and next state must agree bit for bit. Also checks that the
//! runtime's rsqrt seed table is the compiler's.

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
        let got = [
            o.a as i64,
            o.neg as i64,
            o.r as i64,
            o.sel as i64,
            o.dx as i64,
            o.dy as i64,
            o.ds as i64,
            o.big_tiny as i64,
            o.pinned as i64,
            o.theta_out as i64,
            o.acc as i64,
        ];
        assert_eq!(got, o.to_raw());
        assert_eq!(got.to_vec(), want, "outputs, vector {n}: {i:?}");
        assert_eq!(s.to_raw().to_vec(), st, "next state, vector {n}: {i:?}");
    }
    assert_eq!(it.saturations, 0);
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
fn runtime_seed_is_the_compilers() {
    assert_eq!(pmsmc_runtime::RSQRT_SEED, pmsmc::ir::rsqrt_seed());
    assert_eq!(pmsmc_runtime::RSQRT_FRAC, pmsmc::ir::RSQRT_FRAC);
}

#[test]
fn runtime_primitives_match_interpreter() {
    use pmsmc::interp::{locate_exact, rsqrt_exact, Val};
    use pmsmc::ir::LocateParams;
    let mut r = Rng(99);
    // rsqrt over every magnitude and format offset.
    for _ in 0..200_000 {
        let bits = r.range(0, 62) as u32;
        let x = (r.next() >> (63 - bits)) as i64 * if r.next() & 15 == 0 { -1 } else { 1 };
        let fx = r.range(-20, 60) as i32;
        let fo = r.range(0, 60) as i32;
        let want = rsqrt_exact(x as i128, fx, fo);
        let got = pmsmc_runtime::rsqrt(x, fx, fo);
        if want > i64::MAX as i128 {
            assert_eq!(got, i64::MAX, "rsqrt({x}, {fx}, {fo})");
        } else {
            assert_eq!(got as i128, want, "rsqrt({x}, {fx}, {fo})");
        }
    }
    // Locate on linear and angle axes.
    for _ in 0..100_000 {
        let len = r.range(1, 50) as usize;
        let k = r.range(1, 1 << 30);
        let shift = r.range(0, 30) as u32;
        let t_max = r.range(1, (1i64 << 61) / k);
        let x0 = r.range(-(1 << 31), 1 << 31);
        let x = r.range(-(1 << 32), 1 << 32);
        let lin = locate_exact(
            x as i128,
            len,
            LocateParams::Linear {
                x0,
                t_max,
                k,
                shift,
            },
            20,
        );
        let got = pmsmc_runtime::locate_linear(x, x0, t_max, k, shift, len, 20);
        assert_eq!(
            lin,
            Val::Loc {
                i: got.i,
                j: got.j,
                w: got.w as i64
            }
        );
        let (theta, offset) = (r.next() as u32, r.next() as u32);
        let ang = locate_exact(theta as i128, len, LocateParams::Angle { offset }, 20);
        let got = pmsmc_runtime::locate_angle(theta, offset, len, 20);
        assert_eq!(
            ang,
            Val::Loc {
                i: got.i,
                j: got.j,
                w: got.w as i64
            }
        );
    }
}
