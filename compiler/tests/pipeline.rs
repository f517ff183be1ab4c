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
