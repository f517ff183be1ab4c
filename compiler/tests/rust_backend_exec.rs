//! Runs the Rust back end's snapshots (`tests/out/rust/*.rs` of the programs of
//! `tests/in`, compiled into this test against `pmsmc-runtime`) against the exact
//! interpreter on random inputs and states: every output and next state must agree bit for
//! bit. Also checks the runtime's sine and cosine against the interpreter's on sector edges
//! and random angles.

use pmsmc_testkit as common;

include!("out/rust/angles.rs");
include!("out/rust/synth16.rs");
include!("out/rust/synth32.rs");
include!("out/rust/synth32_m0.rs");
include!("out/rust/synth32_t32.rs");

use common::pmir::program;
use common::{raw_inputs, raw_state, special_angles, Rng};
use pmsmc::back::rust::{source, Options};
use pmsmc::interp::Interpreter;
use pmsmc::ir::Program;
use pmsmc_runtime::fixed::types::{I3F29, I4F28, I5F27, U0F32};

/// Raw inputs (range corners, special angles, values outside the declared ranges included)
/// and a raw state inside its declared range; `special` from `special_angles(p)`.
fn vector(p: &Program, special: &[i64], r: &mut Rng) -> (Vec<i64>, Vec<i64>) {
    (raw_inputs(p, special, r), raw_state(p, false, r))
}

/// The snapshot compiled into this test is the back end's current output for the program.
fn check_fresh(name: &str) {
    let p = program(name);
    let src = source(&p, &Options::default()).unwrap();
    let path = common::root().join(format!("compiler/tests/out/rust/{name}.rs"));
    let fixture = std::fs::read_to_string(path).unwrap();
    assert!(
        src == fixture,
        "the snapshot of {name} is stale, so this test would run old code: PMSMC_BLESS=1 cargo test -p pmsmc --test root snapshots"
    );
}

/// `n` random vectors through the interpreter and the compiled module `$m`, whose program is
/// `tests/in/$name.pmir`.
macro_rules! matches_interpreter {
    ($m:ident, $name:literal, $seed:expr, $n:expr) => {{
        check_fresh($name);
        let p = program($name);
        let mut it = Interpreter::new(&p);
        assert_eq!(it.reset_state(), $m::State::reset().to_raw().to_vec());
        assert_eq!($m::State::default(), $m::State::reset());
        let special = special_angles(&p);
        let mut r = Rng($seed);
        for n in 0..$n {
            let (inp, mut st) = vector(&p, &special, &mut r);
            let mut s = $m::State::from_raw(&st);
            let i = $m::Inputs::from_raw(&inp);
            let want = it.step(&mut st, &inp);
            let o = $m::step(&mut s, &i);
            assert_eq!(
                o.to_raw().to_vec(),
                want,
                "{}: outputs, vector {n}: {i:?}",
                $name
            );
            assert_eq!(
                s.to_raw().to_vec(),
                st,
                "{}: next state, vector {n}: {i:?}",
                $name
            );
        }
        assert_eq!(it.overflows, 0, "{}", $name);
    }};
}

#[test]
fn rust_32_bit_matches_interpreter() {
    matches_interpreter!(synth32, "synth32", 0x1234_5678_9abc_def1, 200_000);
    // the typed fields are the formats' fixed types
    let p = program("synth32");
    let mut it = Interpreter::new(&p);
    let special = special_angles(&p);
    let mut r = Rng(0x5eed);
    for n in 0..10_000 {
        let (inp, mut st) = vector(&p, &special, &mut r);
        let mut s = synth32::State {
            acc: I5F27::from_bits(st[0] as i32),
        };
        let i = synth32::Inputs {
            x: I3F29::from_bits(inp[0] as i32),
            y: I4F28::from_bits(inp[1] as i32),
            theta: U0F32::from_bits(inp[2] as u32),
        };
        assert_eq!(
            (
                synth32::Inputs::from_raw(&inp),
                synth32::State::from_raw(&st)
            ),
            (i, s)
        );
        let want = it.step(&mut st, &inp);
        let o = synth32::step(&mut s, &i);
        assert_eq!(o.to_raw().to_vec(), want, "outputs, vector {n}: {i:?}");
        assert_eq!(s.to_raw().to_vec(), st, "next state, vector {n}: {i:?}");
    }
}

#[test]
fn rust_32_bit_without_64_bit_multiply_matches_interpreter() {
    matches_interpreter!(synth32_m0, "synth32_m0", 0x3141_5926_5358_9793, 100_000);
}

#[test]
fn rust_32_bit_tables_match_interpreter() {
    matches_interpreter!(synth32_t32, "synth32_t32", 0x2718_2818_2845_9045, 50_000);
}

#[test]
fn rust_16_bit_matches_interpreter() {
    matches_interpreter!(synth16, "synth16", 0x0fed_cba9_8765_4321, 200_000);
}

#[test]
fn rust_angles_match_interpreter() {
    matches_interpreter!(angles, "angles", 0xa4c1_e5a4_c1e5, 100_000);
}

#[test]
fn closed_loop_trace_matches_interpreter() {
    // The state evolves through the step (not drawn at random): 10,000 steps.
    let p = program("synth32");
    let mut it = Interpreter::new(&p);
    let mut st = it.reset_state();
    let mut s = synth32::State::reset();
    let special = special_angles(&p);
    let mut r = Rng(7);
    for n in 0..10_000 {
        let (inp, _) = vector(&p, &special, &mut r);
        let i = synth32::Inputs {
            x: I3F29::from_bits(inp[0] as i32),
            y: I4F28::from_bits(inp[1] as i32),
            theta: U0F32::from_bits(inp[2] as u32),
        };
        let want = it.step(&mut st, &inp);
        let o = synth32::step(&mut s, &i);
        assert_eq!(o.sel.to_bits() as i64, want[3], "step {n}");
        assert_eq!(s.acc.to_bits() as i64, st[0], "step {n}");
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
        let ph = if n < 4096 {
            n.wrapping_mul(1 << 20).wrapping_add(n >> 1).wrapping_sub(2)
        } else {
            r.next() as u32
        };
        let (c, s) = pmsmc_runtime::trig16_pair(ph, &t16);
        assert_eq!(
            (c as i128, s as i128),
            trig_exact(ph, TrigMode::Lerp16),
            "Lerp16 at {ph:#x}"
        );
        let (c, s) = pmsmc_runtime::trig32_pair(ph, &t32);
        assert_eq!(
            (c as i128, s as i128),
            trig_exact(ph, TrigMode::Taylor32),
            "Taylor32 at {ph:#x}"
        );
    }
}

#[test]
fn boundary_conversions_saturate_never_wrap() {
    use pmsmc_runtime::fixed::types::{I3F13, I4F12};
    // x is Q2.29 (|x| < 4), declared [-2.5, 2.5]: 285 saturates at the format's maximum
    assert_eq!(synth32::Inputs::x_from_si(285.0), I3F29::MAX);
    assert_eq!(synth32::Inputs::x_from_si(-285.0), I3F29::MIN);
    assert_eq!(synth32::Inputs::x_from_si(f32::NAN), I3F29::MIN);
    assert_eq!(synth32::Inputs::x_from_si(1.5).to_bits(), 3 << 28);
    assert_eq!(synth32::Inputs::x_from_raw(1 << 40), I3F29::MAX);
    assert_eq!(synth32::Inputs::x_from_raw(-(1 << 40)), I3F29::MIN);
    assert_eq!(synth32::Inputs::x_from_raw(-7).to_bits(), -7);
    // an angle wraps: -pi/2 is three quarters of a turn
    let t = synth32::Inputs::theta_from_si(-core::f32::consts::FRAC_PI_2).to_bits();
    assert!((t.wrapping_sub(3 << 30) as i32).abs() < 64, "{t:#x}");
    assert_eq!(
        synth32::Inputs::theta_from_raw((5i64 << 32) + 9).to_bits(),
        9
    );
    let i = synth32::Inputs::from_si(1.0, -0.5, 0.0);
    assert_eq!(i.to_raw(), [1 << 29, -(1 << 27), 0]);
    // the typed fields are the fixed crate's: its arithmetic and conversions work on them
    assert_eq!(i.x.to_num::<f64>(), 1.0);
    assert_eq!(i.y.saturating_add(i.y).to_bits(), -(1 << 28));
    // the step's outputs read back in engineering units
    let mut s = synth32::State::reset();
    let o = synth32::step(&mut s, &i);
    assert!((o.a_si() - (0.75 * 1.0 - 0.5)).abs() < 1e-6, "{}", o.a_si());
    assert_eq!(o.a.to_num::<f32>(), o.a_si());
    // the status word flags an input beyond its declared range (saturated at the boundary
    // or not), not one at its bound
    assert_eq!(o.status, 0);
    let o = synth32::step(&mut s, &synth32::Inputs::from_si(285.0, -0.5, 0.0));
    assert_eq!(o.status, synth32::status::X);
    let o = synth32::step(&mut s, &synth32::Inputs::from_si(-2.6, 4.01, 0.0));
    assert_eq!(o.status, synth32::status::X | synth32::status::Y);
    let o = synth32::step(&mut s, &synth32::Inputs::from_si(2.5, -1.0, 0.0));
    assert_eq!(o.status, 0);
    // 16-bit fields are FixedI16 of their format
    let j = synth16::Inputs::from_si(100.0, -100.0, 0.0);
    let (x, y): (I3F13, I4F12) = (j.x, j.y);
    assert_eq!((x, y), (I3F13::MAX, I4F12::MIN));
}
