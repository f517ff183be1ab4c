//! The C back end against the interpreter, bit for bit.
//!
//! The programs of `tests/in/*.pmir` (every op kind, for 16- and 32-bit words, with and
//! without a 64-bit multiply, 8-, 16- and 32-bit grids; read with `pmsmc::ir::text` and
//! quantized) and the bundled examples are emitted as C, compiled with the system `gcc`
//! under the strict warning set (and, where `clang` exists, with
//! `-fsanitize=undefined,integer`), linked with the generic line-protocol harness
//! `targets/host/harness.c`, and run on ~20,000 random raw vectors (range corners, raw
//! values outside the declared ranges, special angles, reset states and states carried from
//! step to step included; see `common::Script::random`). Every output and every next state
//! must equal the interpreter's.

use pmsmc_testkit as common;

use std::path::Path;
use std::process::Command;

use common::pmir::{program, program_as};
use common::{c_harness, example_spec, example_variant, root, Rng, Script};
use pmsmc::back::c::{self, Options};
use pmsmc::ir::Program;

const VECTORS: usize = 20_000;

/// C source without its `/* */` comments.
fn strip_comments(c: &str) -> String {
    let mut out = String::new();
    let mut rest = c;
    while let Some(k) = rest.find("/*") {
        out.push_str(&rest[..k]);
        rest = rest[k..].find("*/").map_or("", |e| &rest[k + e + 2..]);
    }
    out.push_str(rest);
    out
}

/// Emit, compile (gcc strict; clang sanitized when available) and compare.
fn check(p: &Program, tag: &str, vectors: usize) {
    let files = c::write(p, &Options::default()).expect("the C back end accepts the program");
    assert_eq!(
        files,
        c::write(p, &Options::default()).unwrap(),
        "output is deterministic"
    );
    // the float conversions of the header are the caller's, behind <PF>_NO_FLOAT
    let uc = files
        .header_name
        .trim_end_matches(".h")
        .to_ascii_uppercase();
    let guard = format!("#ifndef {uc}_NO_FLOAT");
    let header = match (
        files.header.find(&guard),
        files.header.find(&format!("#endif /* {uc}_NO_FLOAT */")),
    ) {
        (Some(a), Some(b)) => format!("{}{}", &files.header[..a], &files.header[b..]),
        _ => files.header.clone(),
    };
    for text in [&header, &files.source] {
        let code = strip_comments(text);
        for bad in ["float", "double", "malloc", "math.h", "stdlib.h"] {
            assert!(!code.contains(bad), "{tag}: the emitted C uses `{bad}`");
        }
    }
    let mut s = Script::new(p);
    // States outside their declared ranges too (the C must not rely on them).
    s.random(
        vectors,
        true,
        &mut Rng(0x9E37_79B9_7F4A_7C15 ^ vectors as u64),
    );
    for (cc, flags) in c_harness::compilers(tag) {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("c_backend_{tag}_{cc}"));
        let exe = c_harness::build(&files, &dir, cc, &flags);
        let what = format!("{tag} ({cc} {})", flags.join(" "));
        let got = c_harness::run(&exe, s.stdin_text(), &what);
        common::compare(&got, &s.expect, &what, "C");
    }
}

/// The synthetic programs really reach the contract's corner cases.
#[test]
fn synthetic_programs_reach_the_contract_corners() {
    for name in ["synth32", "synth32_m0", "synth16"] {
        let p = program(name);
        let narrow = p.nodes.iter().any(|n| match n.op {
            pmsmc::ir::Op::Clamp { lo, hi, x } => {
                let f = p.fmt(x);
                let (l, h) = pmsmc::ir::clamp_bounds(lo, hi, f);
                l == h
                    && (lo * (f.frac as f64).exp2()).ceil() > (hi * (f.frac as f64).exp2()).floor()
            }
            _ => false,
        });
        assert!(narrow, "{name}: no clamp narrower than an LSB");
        // on a core without a 64-bit multiply, operands are narrowed to 16 bits
        let narrowed = p.nodes.iter().any(|n| n.width == Some(16));
        assert_eq!(narrowed, !p.costs.mul_64, "{name}: narrowed operands");
    }
    // both trig modes, both disk-limit modes, Fourier and grid lookups, every op kind
    let all: Vec<Program> = common::pmir::names().iter().map(|n| program(n)).collect();
    use pmsmc::ir::{DiskMode, Op, TableRepr, TrigMode};
    for trig in [TrigMode::Lerp16, TrigMode::Taylor32] {
        assert!(
            all.iter()
                .any(|p| p.trig == trig && p.nodes.iter().any(|n| matches!(n.op, Op::Trig(_)))),
            "{trig:?}"
        );
    }
    for disk in [DiskMode::Narrow, DiskMode::Wide] {
        assert!(
            all.iter()
                .any(|p| p.disk == disk
                    && p.nodes.iter().any(|n| matches!(n.op, Op::DiskLimit { .. }))),
            "{disk:?}"
        );
    }
    assert!(all.iter().any(|p| p
        .tables
        .iter()
        .any(|t| matches!(t.repr, TableRepr::Fourier { .. }))));
    for word in [16, 32] {
        assert!(all.iter().any(|p| p.costs.word_bits == word));
    }
    for op in [
        "input",
        "state",
        "const",
        "add",
        "sub",
        "neg",
        "mul",
        "rescale",
        "clamp",
        "select",
        "locate",
        "phase",
        "advance",
        "turns",
        "status",
        "weights",
        "trig",
        "interp",
        "disklimit",
        "part",
    ] {
        assert!(
            all.iter()
                .any(|p| p.nodes.iter().any(|n| n.op.mnemonic() == op)),
            "no program of tests/in has a `{op}`"
        );
    }
}

#[test]
fn synthetic_32_bit_words() {
    check(&program_as("synth32", "cbt"), "w32", VECTORS);
}

#[test]
fn synthetic_32_bit_words_without_64_bit_multiply() {
    check(&program_as("synth32_m0", "cbt"), "w32m0", VECTORS);
}

#[test]
fn synthetic_16_bit_words() {
    check(&program_as("synth16", "cbt"), "w16", VECTORS);
}

#[test]
fn synthetic_32_bit_tables() {
    check(&program_as("synth32_t32", "cbt"), "w32t32", VECTORS / 4);
}

/// Turns and advance (an encoder count to an angle, advanced by the speed), Lerp16 trig.
#[test]
fn angles() {
    check(&program_as("angles", "cbt"), "angles", VECTORS);
}

/// Port names the namer must mend: a C keyword, two names that sanitize alike, a leading
/// digit. The C builds under the strict flags, names the mended fields in its API and still
/// matches the interpreter.
#[test]
fn awkward_port_names_are_mended() {
    let mut p = pmsmc_testkit::pmir::program_as("synth32", "cbt");
    p.inputs[0].name = "int".into();
    p.inputs[1].name = "x-y".into();
    p.inputs[2].name = "x y".into();
    p.outputs[0].name = "return".into();
    p.outputs[1].name = "2neg".into();
    p.states[0].name = "in".into();
    let f = c::write(&p, &Options::default()).unwrap();
    for want in [
        "X(int_, int32_t",
        "X(x_y, int32_t",
        "X(x_y_1, uint32_t",
        "X(return_, int32_t",
        "X(_2neg, int32_t",
        "X(in, int32_t",
        "cbt_in_int__from_raw",
        "#define CBT_STATUS_INT (1u << 0)",
        "#define CBT_STATUS_X_Y (1u << 1)",
    ] {
        assert!(f.header.contains(want), "the header lacks `{want}`");
    }
    check(&p, "names", VECTORS / 10);
}

#[test]
fn emitted_api_is_documented() {
    let p = program_as("synth32", "cbt");
    let f = c::write(&p, &Options::default()).unwrap();
    assert_eq!(
        (f.header_name.as_str(), f.source_name.as_str()),
        ("cbt.h", "cbt.c")
    );
    let h = &f.header;
    for decl in [
        "} cbt_inputs_t;",
        "} cbt_outputs_t;",
        "} cbt_state_t;",
        "void cbt_reset(cbt_state_t *s);",
        "void cbt_step(cbt_state_t *s, const cbt_inputs_t *in, cbt_outputs_t *out);",
        "uint32_t theta;",
        "#define CBT_IN_X_FRAC ",
        "#define CBT_OUT_SERIES_FRAC ",
        "#define CBT_STATE_ACC_FRAC ",
        env!("CARGO_PKG_VERSION"),
        "Do not edit",
        "compiler/tests/in/synth32.pmir: a synthetic program",
    ] {
        assert!(h.contains(decl), "header lacks `{decl}`:\n{h}");
    }
    assert!(!h.contains("CBT_IN_THETA_FRAC"), "angles have no FRAC");
    let s = &f.source;
    for text in [
        "K = test.k: 0.75 1 as ",
        "static const int16_t cbt_tab_surface[216]",
        "static const int16_t cbt_tab_series_mean[36]",
        "locate ",
        "axis theta",
        "cbt_trig32_pair(",
        "cbt_disk64(",
    ] {
        assert!(s.contains(text), "source lacks `{text}`");
    }
    // Another prefix renames every symbol and the files.
    let g = c::write(
        &p,
        &Options {
            prefix: Some("other".into()),
        },
    )
    .unwrap();
    assert_eq!(g.source_name, "other.c");
    assert!(g.source.contains("void other_step(other_state_t *s") && !g.source.contains("cbt_"));
}

/// The bundled example (needs the spec loader and the table ingest).
#[test]
fn example_pm270l8() {
    let c = pmsmc::compile(&example_spec())
        .unwrap_or_else(|e| panic!("the example does not compile: {e}"));
    check(&c.program, "pm270l8", VECTORS);
}

/// Every controller configuration of the example, emitted and run against the interpreter.
#[test]
fn example_variants() {
    let variants: &[(&str, &[(&str, &str)])] = &[
        ("tables_wide", &[("table_bits", "table_bits = 32")]),
        ("speed", &[("optimize", "optimize = \"speed\"")]),
        (
            "inductance_ff",
            &[("feedforward", "feedforward = \"inductance\"")],
        ),
        (
            "no_compensation",
            &[("compensation", "compensation = false")],
        ),
        ("current_only", &[("emit", "emit = [\"current\"]")]),
        ("torque_only", &[("emit", "emit = [\"torque-ripple\"]")]),
        // the status word over the other input sets (the example itself has both controllers)
        (
            "current_status",
            &[("emit", "emit = [\"current\", \"status\"]")],
        ),
        (
            "torque_status",
            &[("emit", "emit = [\"torque-ripple\", \"status\"]")],
        ),
        (
            "word16",
            &[
                ("profile", "word_bits = 16"),
                ("budget.voltage_v", "voltage_v = 1e4"),
                ("budget.torque_nm", "torque_nm = 1e3"),
                ("budget.current_a", "current_a = 1e3"),
                ("budget.model_current_a", "model_current_a = 1e4"),
            ],
        ),
        (
            "cortex_m0",
            &[
                ("profile", "profile = \"cortex-m0\""),
                ("budget.voltage_v", "voltage_v = 40.0"),
                ("budget.torque_nm", "torque_nm = 0.5"),
                ("budget.current_a", "current_a = 0.5"),
                ("budget.model_current_a", "model_current_a = 5.0"),
            ],
        ),
        // Ranges that exclude zero: the reset state is clamped into them.
        (
            "ranges_without_zero",
            &[
                ("iq_a", "iq_a = [20.0, 300.0]"),
                ("kp_q_v_per_a", "kp_q_v_per_a = 1.75"),
            ],
        ),
        ("constant_id_ref", &[("id_ref_a", "id_ref_a = -1e-6")]),
        (
            "model_voltage_applied",
            &[(
                "compensation",
                "compensation = true\nmodel_voltage = \"applied\"",
            )],
        ),
    ];
    for (tag, edits) in variants {
        let c = example_variant(tag, edits);
        check(&c.program, &format!("pm270l8-{tag}"), 3_000);
    }
}

/// The second example: a measured 2-D flux map (no rotor position), no torque column.
#[test]
fn example_baldor_2d_map() {
    let c = pmsmc::compile(&root().join("examples/baldor/pmsmc.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    check(&c.program, "baldor", 5_000);
}

/// The drop-in example: counts in, compare values out ([sensors], [pwm]), strict and under
/// UBSan, against the interpreter.
#[test]
fn example_drive_counts_and_compare_values() {
    let c = pmsmc::compile(&root().join("examples/pm270l8/drive.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    check(&c.program, "pm270drive", 5_000);
}

/// The header's caller-side conversions: saturating, never wrapping, rounding to nearest
/// (also where adding 0.5f would round wrongly), angles wrapping; compiled under the strict
/// flags (with and without the float part) and run under UBSan.
#[test]
fn input_conversions_saturate() {
    for (name, tag, max, bits) in [
        ("synth32", "cbc", "INT32_MAX", 29),
        ("synth16", "cbd", "INT16_MAX", 13),
    ] {
        let p = program_as(name, tag);
        assert_eq!(
            p.fmt(p.inputs[0].node).frac,
            bits,
            "{tag}: x's format moved; update this test"
        );
        let f = c::write(&p, &Options::default()).unwrap();
        // comment lines joined
        let h = &f.header.replace("\n     * ", " ");
        for decl in [
            format!("static inline {} {tag}_in_x_from_raw(int64_t x)", if bits == 29 { "int32_t" } else { "int16_t" }),
            format!("{tag}_in_x_from_si(float x)"),
            format!("static inline uint32_t {tag}_in_theta_from_si(float rad)"),
            format!("#ifndef {}_NO_FLOAT", tag.to_ascii_uppercase()),
            format!("set with {tag}_in_x_from_raw(int64_t, saturates) or {tag}_in_x_from_si(float A, saturates)"),
        ] {
            assert!(h.contains(&decl), "{tag}: header lacks `{decl}`");
        }
        let min = max.replace("MAX", "MIN");
        let test = format!(
            r#"#include <stdio.h>
#include "{tag}.h"
#define CHECK(c) do {{ if (!(c)) {{ printf("failed: %s\n", #c); return 1; }} }} while (0)
int main(void)
{{
    {tag}_state_t st;
    {tag}_inputs_t in;
    {tag}_outputs_t out;
    CHECK({tag}_in_x_from_raw((int64_t)1 << 40) == {max});
    CHECK({tag}_in_x_from_raw(-((int64_t)1 << 40)) == {min});
    CHECK({tag}_in_x_from_raw(-7) == -7);
    CHECK({tag}_in_theta_from_raw(((int64_t)5 << 32) + 9) == 9u);
#ifndef {uc}_NO_FLOAT
    CHECK({tag}_in_x_from_si(285.0f) == {max});
    CHECK({tag}_in_x_from_si(-285.0f) == {min});
    CHECK({tag}_in_x_from_si(__builtin_nanf("")) == {min});
    CHECK({tag}_in_x_from_si(__builtin_inff()) == {max});
    CHECK({tag}_in_x_from_si(1.5f) == 3 << ({bits} - 1));
    CHECK({tag}_in_x_from_si(-1.5f) == -(3 << ({bits} - 1)));
    /* one LSB: rounding to nearest, ties away from zero */
    CHECK({tag}_in_x_from_si(0x1p-{bits}f * 2.5f) == 3);
    CHECK({tag}_in_x_from_si(0x1p-{bits}f * -2.5f) == -3);
    CHECK({tag}_in_x_from_si(0x1p-{bits}f * 0.49999997f) == 0);
    CHECK({tag}_in_x_from_si(0x1p-{bits}f * 2.4999998f) == 2);
    {{
        /* the angle wraps: -pi/2 is three quarters of a turn, 7 turns + 1 rad is 1 rad */
        const uint32_t t = {tag}_in_theta_from_si(-1.57079633f);
        const uint32_t d = t > (3u << 30) ? t - (3u << 30) : (3u << 30) - t;
        CHECK(d < 512u);
        CHECK({tag}_in_theta_from_si(__builtin_nanf("")) == 0u);
        const int64_t e = (int64_t){tag}_in_theta_from_si(43.9822972f + 1.0f) - (int64_t){tag}_in_theta_from_si(1.0f);
        CHECK(e > -16384 && e < 16384);
    }}
    in.x = {tag}_in_x_from_si(1.0f);
    in.y = {tag}_in_y_from_si(-0.5f);
    in.theta = {tag}_in_theta_from_si(0.0f);
    {tag}_reset(&st);
    {tag}_step(&st, &in, &out);
    CHECK({tag}_out_a_to_si(out.a) > 0.2499f && {tag}_out_a_to_si(out.a) < 0.2501f);
    CHECK(out.status == 0u);
    in.x = {tag}_in_x_from_si(285.0f);
    {tag}_step(&st, &in, &out);
    CHECK(out.status == {uc}_STATUS_X);
    in.y = {tag}_in_y_from_si(-1.01f);
    {tag}_step(&st, &in, &out);
    CHECK(out.status == ({uc}_STATUS_X | {uc}_STATUS_Y));
#endif
    (void)st; (void)in; (void)out;
    return 0;
}}
"#,
            uc = tag.to_ascii_uppercase()
        );
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("c_conv_{tag}"));
        common::write_c(&f, &dir);
        std::fs::write(dir.join("conv.c"), test).unwrap();
        let mut builds: Vec<(&str, Vec<String>)> = vec![
            ("gcc", vec!["-O2".into()]),
            (
                "gcc",
                vec![
                    "-O2".into(),
                    format!("-D{}_NO_FLOAT", tag.to_ascii_uppercase()),
                ],
            ),
        ];
        if common::tools_available(
            &["clang"],
            "PMSMC_REQUIRE_CLANG",
            "the sanitizer run of the conversions",
            "apt-get install clang libclang-rt-14-dev",
        ) {
            builds.push((
                "clang",
                [&["-O1", "-g"], c_harness::SANITIZE]
                    .concat()
                    .iter()
                    .map(|s| s.to_string())
                    .collect(),
            ));
        }
        for (k, (cc, flags)) in builds.iter().enumerate() {
            let exe = dir.join(format!("conv{k}"));
            let mut c = Command::new(cc);
            c.args(common::STRICT_C)
                .args(flags)
                .arg("-I")
                .arg(&dir)
                .arg(dir.join("conv.c"))
                .arg(dir.join(&f.source_name))
                .arg("-o")
                .arg(&exe);
            common::run(&mut c, &format!("{cc} {flags:?} conversions {tag}"));
            let out = Command::new(&exe).output().unwrap();
            assert!(
                out.status.success(),
                "{tag} {cc} {flags:?}: {}{}",
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
}
