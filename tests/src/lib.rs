//! Shared pieces of the cross-crate differential tests: the example program compiled three
//! ways (interpreter, C through FFI, Rust through the proc-macro), random vectors over the
//! declared ranges, and the mapping to the f64 reference.

use pmsmc::ir::{angle_rad, binary_angle, Program, Ty};
use pmsmc_sim::reference::{RefInputs, RefOutputs, RefState};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

/// A module `$m` of safe wrappers around the emitted C of the controller module `$ctl`
/// (linked by build.rs; its structs are layout-compatible with the Rust ones).
macro_rules! c_ffi {
    ($m:ident, $ctl:ident, $reset:ident, $step:ident) => {
        pub mod $m {
            use super::$ctl::{Inputs, Outputs, State};
            extern "C" {
                pub fn $reset(s: *mut State);
                pub fn $step(s: *mut State, i: *const Inputs, o: *mut Outputs);
            }
            pub fn reset() -> State {
                let mut s = State::default();
                unsafe { $reset(&mut s) };
                s
            }
            pub fn step(s: &mut State, i: &Inputs) -> Outputs {
                let mut o = Outputs::default();
                unsafe { $step(s, i, &mut o) };
                o
            }
        }
    };
}

pmsmc_macros::controller!("../examples/pm270l8/pmsmc.toml");
c_ffi!(c, pm270, pm270_reset, pm270_step);

// The drop-in variant (`examples/pm270l8/drive.toml`).
pmsmc_macros::controller!("../examples/pm270l8/drive.toml");
c_ffi!(c_drive, pm270drive, pm270drive_reset, pm270drive_step);

// The example for a Cortex-M0 (`tests/specs/pm270_m0.toml`: no 32x32 -> 64 multiply, the
// 64-bit products with a 16-bit operand from 16-bit halves).
pmsmc_macros::controller!("specs/pm270_m0.toml");
c_ffi!(c_m0, pm270m0, pm270m0_reset, pm270m0_step);

// The high-speed example with the d-axis-first voltage limit
// (`tests/specs/highspeed_dfirst.toml`).
pmsmc_macros::controller!("specs/highspeed_dfirst.toml");
c_ffi!(c_df, pm270df, pm270df_reset, pm270df_step);

pub fn spec_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/pm270l8/pmsmc.toml")
}

pub fn compiled() -> pmsmc::Compiled {
    pmsmc::compile(&spec_path()).expect("the example compiles")
}

/// A deterministic RNG for the vector generators.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A raw value for an input port or state: mostly uniform over the declared range, with
/// range corners (and, for inputs, raw values outside the declared range) mixed in.
fn raw_value(p: &Program, node: usize, lo: f64, hi: f64, outside: bool, r: &mut ChaCha8Rng) -> i64 {
    match p.nodes[node].ty {
        Ty::Angle => match r.gen_range(0..10) {
            0 => [
                0u32,
                u32::MAX,
                1 << 31,
                binary_angle(std::f64::consts::FRAC_PI_3),
            ][r.gen_range(0..4)] as i64,
            _ => r.gen::<u32>() as i64,
        },
        _ => {
            let f = p.fmt(node);
            let (l, h) = (
                f.quantize(lo).max(f.min_raw()),
                f.quantize(hi).min(f.max_raw()),
            );
            match r.gen_range(0..20) {
                0 => l,
                1 => h,
                2 => f.quantize(0.0).clamp(l, h),
                3 if outside => [f.min_raw(), f.max_raw()][r.gen_range(0..2)],
                _ => r.gen_range(l..=h),
            }
        }
    }
}

/// Random raw inputs (port order) and state (state order); one state in 16 is the reset
/// state.
pub fn random_vector(p: &Program, r: &mut ChaCha8Rng) -> (Vec<i64>, Vec<i64>) {
    let inputs = p
        .inputs
        .iter()
        .map(|port| raw_value(p, port.node, port.lo, port.hi, true, r))
        .collect();
    let state = if r.gen_range(0..16) == 0 {
        pmsmc::interp::Interpreter::new(p).reset_state()
    } else {
        p.states
            .iter()
            .map(|s| raw_value(p, s.node, s.lo, s.hi, false, r))
            .collect()
    };
    (inputs, state)
}

/// Engineering value of raw input `k`.
pub fn input_value(p: &Program, k: usize, raw: i64) -> f64 {
    let port = &p.inputs[k];
    match port.ty {
        Ty::Angle => angle_rad(raw as u32),
        _ => p.fmt(port.node).to_f64(raw),
    }
}

/// The reference's inputs for raw IR inputs (by port name).
pub fn ref_inputs(p: &Program, raw: &[i64]) -> RefInputs {
    let mut i = RefInputs {
        id: 0.0,
        iq: 0.0,
        theta: 0.0,
        omega: 0.0,
        torque_ref: 0.0,
        id_ref: 0.0,
        iq_ref: 0.0,
        vd_applied: 0.0,
        vq_applied: 0.0,
        vdc: 0.0,
    };
    for (k, port) in p.inputs.iter().enumerate() {
        let v = input_value(p, k, raw[k]);
        match port.name.as_str() {
            "id" => i.id = v,
            "iq" => i.iq = v,
            "theta" => i.theta = v,
            "omega" => i.omega = v,
            "torque_ref" => i.torque_ref = v,
            "id_ref" => i.id_ref = v,
            "iq_ref" => i.iq_ref = v,
            "vd_applied" => i.vd_applied = v,
            "vq_applied" => i.vq_applied = v,
            other => panic!("unknown input {other}"),
        }
    }
    i
}

/// The reference's state for a raw IR state.
pub fn ref_state(p: &Program, raw: &[i64]) -> RefState {
    let mut s = RefState::default();
    for (k, st) in p.states.iter().enumerate() {
        let v = p.state_fmt(k).to_f64(raw[k]);
        *state_field(&mut s, &st.name) = v;
    }
    s
}

pub fn state_field<'a>(s: &'a mut RefState, name: &str) -> &'a mut f64 {
    match name {
        "id_model" => &mut s.id_model,
        "iq_model" => &mut s.iq_model,
        "torque_integ" => &mut s.torque_integ,
        "vd_integ" => &mut s.vd_integ,
        "vq_integ" => &mut s.vq_integ,
        "id_ref_prev" => &mut s.id_ref_prev,
        "iq_ref_prev" => &mut s.iq_ref_prev,
        "id_ref_due" => &mut s.id_ref_due,
        "iq_ref_due" => &mut s.iq_ref_due,
        "torque_ref_prev" => &mut s.torque_ref_prev,
        "id_model_prev" => &mut s.id_model_prev,
        "iq_model_prev" => &mut s.iq_model_prev,
        other => panic!("unknown state {other}"),
    }
}

pub fn ref_output(o: &RefOutputs, name: &str) -> f64 {
    match name {
        "vd" => o.vd,
        "vq" => o.vq,
        "id_ref" => o.id_ref,
        "iq_ref" => o.iq_ref,
        "torque_est" => o.torque_est,
        "id_model" => o.id_model,
        "iq_model" => o.iq_model,
        "status" => o.status as f64,
        other => panic!("unknown output {other}"),
    }
}

/// The example spec with whole-line edits (`(key, new line)` replaces the line of `key`),
/// written to a temporary folder with the table path made absolute; compiled.
pub fn variant(tag: &str, edits: &[(&str, &str)]) -> pmsmc::Compiled {
    variant_of(&spec_path(), tag, edits)
}

/// [`variant`] of another spec of `examples/pm270l8/` (one that names the same table file).
pub fn variant_of(base: &std::path::Path, tag: &str, edits: &[(&str, &str)]) -> pmsmc::Compiled {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = std::env::temp_dir().join(format!("pmsmc-variant-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let data = root.join("examples/pm270l8/data/psidq_theta.csv");
    let mut text = std::fs::read_to_string(base).unwrap().replace(
        "\"data/psidq_theta.csv\"",
        &format!("{:?}", data.display().to_string()),
    );
    for (key, line) in edits {
        text = edit_line(&text, key, line);
    }
    let spec = dir.join("pmsmc.toml");
    std::fs::write(&spec, text).unwrap();
    pmsmc::compile(&spec).unwrap_or_else(|e| panic!("variant {tag}: {e}"))
}

/// One vector through the interpreter and the f64 reference on the program's stored
/// tables: per bound entry (outputs, then next states), |fixed - f64|, and whether the
/// reference's voltage is near the limit (within `margin` V), where the anti-windup switch
/// may decide differently and the reported jump applies.
pub struct Compare<'a> {
    p: &'a Program,
    reference: pmsmc_sim::reference::Reference,
    it: pmsmc::interp::Interpreter<'a>,
    margin: f64,
}

impl<'a> Compare<'a> {
    pub fn new(cmp: &'a pmsmc::Compiled) -> Compare<'a> {
        let p = &cmp.program;
        let reference = pmsmc_sim::reference::Reference::with_tables(
            &cmp.spec,
            &cmp.model,
            pmsmc_sim::reference::Tables::compiled(p),
        );
        // the switch may flip where |v| is within its own error of the limit
        let b = pmsmc::quantize::bounds(p);
        let v_err = b
            .iter()
            .filter(|x| x.name == "vd" || x.name == "vq")
            .map(|x| x.total)
            .sum::<f64>();
        let margin = 0.01 * reference.vmax() + 2.0 * v_err;
        Compare {
            p,
            reference,
            it: pmsmc::interp::Interpreter::new(p),
            margin,
        }
    }

    /// (|fixed - f64| per bound entry, fixed values, f64 values, near the switch).
    pub fn eval(&mut self, inp: &[i64], st: &[i64]) -> (Vec<f64>, Vec<f64>, Vec<f64>, bool) {
        let p = self.p;
        let mut s_fix = st.to_vec();
        let o_fix = self.it.step(&mut s_fix, inp);
        let mut s_ref = ref_state(p, st);
        let o_ref = self.reference.step(&mut s_ref, &ref_inputs(p, inp));
        let near = (o_ref.v_mag - self.reference.vmax()).abs() <= self.margin;
        let mut fixed = vec![];
        let mut want = vec![];
        for (k, out) in p.outputs.iter().enumerate() {
            fixed.push(p.fmt(out.value).to_f64(o_fix[k]));
            want.push(ref_output(&o_ref, &out.name));
        }
        for (k, sv) in p.states.iter().enumerate() {
            fixed.push(p.state_fmt(k).to_f64(s_fix[k]));
            want.push(*state_field(&mut s_ref, &sv.name));
        }
        let d = fixed
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .collect();
        (d, fixed, want, near)
    }

    pub fn overflows(&self) -> u64 {
        self.it.overflows
    }
}

/// Run `n` random vectors through the interpreter and the f64 reference on the program's
/// stored tables; assert every output and next state within the computed bound (plus the
/// reported jump of a state whose anti-windup switch may decide differently, where the
/// reference's |v| is within its error of the limit). Returns the largest |fixed - f64| per
/// bound entry, away from the switch.
pub fn check_against_reference(cmp: &pmsmc::Compiled, n: usize, seed: u64) -> Vec<f64> {
    let p = &cmp.program;
    let b = pmsmc::quantize::bounds(p);
    let mut c = Compare::new(cmp);
    let mut r = rng(seed);
    let mut worst = vec![0.0f64; b.len()];
    for case in 0..n {
        let (inp, st) = random_vector(p, &mut r);
        let (d, fixed, want, near) = c.eval(&inp, &st);
        for j in 0..b.len() {
            let allowed = b[j].total + if near { b[j].jump } else { 0.0 };
            if !near {
                worst[j] = worst[j].max(d[j]);
            }
            assert!(
                d[j] <= allowed * (1.0 + 1e-9) + 1e-12 * want[j].abs(),
                "{}: case {case}: {} = {} vs reference {}: |diff| {:.3e} > bound {allowed:.3e} {}; inputs {inp:?} state {st:?}",
                p.name, b[j].name, fixed[j], want[j], d[j], b[j].unit
            );
        }
    }
    assert_eq!(
        c.overflows(),
        0,
        "the overflow proof promises no result leaves its format"
    );
    worst
}

/// A random local search for the largest |fixed - f64| of each budgeted bound entry: from
/// `restarts` random vectors, `steps` perturbations each (one input or state at a time, by
/// a log-uniform number of LSBs up to a quarter of its range, or to a range corner), each
/// kept when it raises that entry's error. Every vector visited is also checked against
/// the bound, like [`check_against_reference`]. Returns the largest error found per entry,
/// away from the anti-windup switch.
pub fn search_worst(cmp: &pmsmc::Compiled, restarts: usize, steps: usize, seed: u64) -> Vec<f64> {
    let p = &cmp.program;
    let b = pmsmc::quantize::bounds(p);
    let mut c = Compare::new(cmp);
    let mut r = rng(seed);
    let mut worst = vec![0.0f64; b.len()];
    let targets: Vec<usize> = (0..b.len())
        .filter(|&j| p.budget.of(b[j].budget).is_some() && b[j].total > 0.0)
        .collect();
    let ranges: Vec<(i64, i64)> = p
        .inputs
        .iter()
        .map(|port| (port.node, port.lo, port.hi))
        .chain(p.states.iter().map(|s| (s.node, s.lo, s.hi)))
        .map(|(node, lo, hi)| match p.nodes[node].ty {
            Ty::Angle => (0, u32::MAX as i64),
            _ => {
                let f = p.fmt(node);
                (
                    f.quantize(lo).max(f.min_raw()),
                    f.quantize(hi).min(f.max_raw()),
                )
            }
        })
        .collect();
    let ni = p.inputs.len();
    let check = |c: &mut Compare,
                 inp: &[i64],
                 st: &[i64],
                 worst: &mut Vec<f64>|
     -> (Vec<f64>, bool) {
        let (d, fixed, want, near) = c.eval(inp, st);
        for j in 0..b.len() {
            let allowed = b[j].total + if near { b[j].jump } else { 0.0 };
            assert!(
                d[j] <= allowed * (1.0 + 1e-9) + 1e-12 * want[j].abs(),
                "{}: {} = {} vs reference {}: |diff| {:.3e} > bound {allowed:.3e} {}; inputs {inp:?} state {st:?}",
                p.name, b[j].name, fixed[j], want[j], d[j], b[j].unit
            );
            if !near {
                worst[j] = worst[j].max(d[j]);
            }
        }
        (d, near)
    };
    for &j in &targets {
        for _ in 0..restarts {
            let (mut inp, mut st) = random_vector(p, &mut r);
            let (d, near) = check(&mut c, &inp, &st, &mut worst);
            let mut best = if near { 0.0 } else { d[j] };
            for _ in 0..steps {
                let (mut i2, mut s2) = (inp.clone(), st.clone());
                let k = r.gen_range(0..ni + p.states.len());
                let (lo, hi) = ranges[k];
                let slot = if k < ni { &mut i2[k] } else { &mut s2[k - ni] };
                *slot = match r.gen_range(0..8) {
                    0 => lo,
                    1 => hi,
                    _ => {
                        let span = ((hi - lo) / 4).max(1) as f64;
                        let m = span.powf(r.gen::<f64>()).round() as i64;
                        let m = if r.gen::<bool>() { m } else { -m };
                        if k < ni && p.nodes[p.inputs[k].node].ty == Ty::Angle {
                            (*slot + m).rem_euclid(1 << 32)
                        } else {
                            (*slot + m).clamp(lo, hi)
                        }
                    }
                };
                let (d, near) = check(&mut c, &i2, &s2, &mut worst);
                if !near && d[j] >= best {
                    best = d[j];
                    inp = i2;
                    st = s2;
                }
            }
        }
    }
    assert_eq!(
        c.overflows(),
        0,
        "the overflow proof promises no result leaves its format"
    );
    worst
}

pub use pmsmc_testkit::edit_line;
