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

/// The note about `ranges.torque_nm` of a compile, if any.
fn torque_note(c: &pmsmc::Compiled) -> Option<&pmsmc::error::Note> {
    c.notes
        .iter()
        .find(|n| n.message.contains("`ranges.torque_nm`"))
}

#[test]
fn a_torque_range_beyond_the_map_is_a_warning_with_the_maps_reach() {
    // The example's range lies within what its map gives: no note.
    assert!(torque_note(&example()).is_none());
    // The FEA torque column itself, read independently of the model's series: the reach
    // the note must report (the series meets every sample within 0.2 % of max |T|).
    let fea = example()
        .map
        .torque
        .expect("the example has a torque column");
    let (lo, hi) = fea
        .data
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &t| {
            (l.min(t), h.max(t))
        });
    let close = |x: f64, want: f64| (x - want).abs() <= 0.005 * lo.abs().max(hi.abs());
    for (tag, range, side) in [
        ("above", "[-20.0, 1000.0]", "above the largest"),
        ("below", "[-1000.0, 420.0]", "below the smallest"),
    ] {
        let line = format!("torque_nm = {range}");
        let c = pmsmc_testkit::example_variant(&format!("reach-{tag}"), &[("torque_nm", &line)]);
        let n = torque_note(&c).unwrap_or_else(|| panic!("{tag}: no note about ranges.torque_nm"));
        let text = std::fs::read_to_string(&c.spec.path).unwrap();
        let at = text.lines().position(|l| l == line).expect("edited line") + 1;
        assert_eq!(n.line, Some(at), "{tag}: {n}");
        assert_eq!(n.file.as_deref(), Some(c.spec.path.as_path()), "{tag}: {n}");
        assert!(n.message.starts_with("warning: "), "{tag}: {n}");
        assert!(n.message.contains(side), "{tag}: {n}");
        // "the model gives LO to HI Nm"
        let reach: Vec<f64> = n
            .message
            .split_once("the model gives ")
            .and_then(|(_, r)| r.split_once(" Nm"))
            .map(|(r, _)| r.split(" to ").filter_map(|x| x.parse().ok()).collect())
            .unwrap_or_default();
        assert_eq!(reach.len(), 2, "{tag}: {n}");
        assert!(
            close(reach[0], lo) && close(reach[1], hi),
            "{tag}: {reach:?} against the FEA's {lo} to {hi} Nm: {n}"
        );
    }
}
