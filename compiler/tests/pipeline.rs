//! The whole middle end on the bundled example: spec + tables -> quantized program.

use pmsmc::interp::Interpreter;
use std::path::Path;

fn example() -> pmsmc::Compiled {
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pm270l8/pmsmc.toml");
    pmsmc::compile(&spec).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn example_compiles_and_reports() {
    let c = example();
    let s = pmsmc::report::check_summary(&c);
    println!("{s}");
    for want in [
        "grid",
        "id     -200 .. 0 A",
        "iq     0 .. 200 A",
        "36 positions",
        "|err| <=",
        "total",
        "bytes",
    ] {
        assert!(s.contains(want), "summary lacks {want:?}");
    }
}

#[test]
fn reset_step_is_quiet() {
    let c = example();
    let p = &c.program;
    let mut it = Interpreter::new(p);
    let mut st = it.reset_state();
    let inputs: Vec<i64> = vec![0; p.inputs.len()];
    let out = it.step(&mut st, &inputs);
    assert_eq!(out.len(), p.outputs.len());
    assert_eq!(it.overflows, 0);
}

/// A map without rotor position (the measured Baldor map) gives a controller without an
/// angle input, in the IR and in the emitted C and Rust.
#[test]
fn a_2d_map_has_no_angle_input() {
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/baldor/pmsmc.toml");
    let c = pmsmc::compile(&spec).expect("the Baldor example compiles");
    let names: Vec<&str> = c.program.inputs.iter().map(|p| p.name.as_str()).collect();
    assert!(!names.contains(&"theta"), "inputs {names:?}");
    assert!(
        names.contains(&"id") && names.contains(&"omega"),
        "inputs {names:?}"
    );
    let files = pmsmc::back::c::write(&c.program, &Default::default()).expect("C");
    let inputs = files
        .header
        .split("_inputs_t;")
        .next()
        .expect("the input struct");
    assert!(
        inputs.contains(" omega;"),
        "the C input struct is where expected"
    );
    assert!(
        !inputs.contains(" theta;"),
        "the C input struct has no theta"
    );
    let rust = pmsmc::back::rust::source(&c.program, &Default::default()).expect("Rust");
    let inp = rust
        .split("pub struct Inputs")
        .nth(1)
        .and_then(|s| s.split('}').next())
        .expect("Inputs");
    assert!(
        !inp.contains("theta"),
        "the Rust Inputs have no theta: {inp}"
    );
}
