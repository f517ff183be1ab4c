//! The C back end against the interpreter, bit for bit.
//!
//! A synthetic program that uses every op (built with `pmsmc::build::Builder`, quantized
//! for several word and table widths) and the bundled example are emitted as C, compiled
//! with the system `gcc` under the strict warning set (and, where `clang` exists, with
//! `-fsanitize=undefined,integer`), linked with the generic line-protocol harness
//! `targets/host/harness.c`, and run on ~20,000 random raw vectors (range corners, raw
//! values outside the declared ranges, special angles, reset states and states carried from
//! step to step included; see `common::Script::random`). Every output and every next state
//! must equal the interpreter's.

mod common;

use std::f64::consts::TAU;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::{example_spec, example_variant, root, Rng, Script};
use pmsmc::back::c::{self, CFiles, Options};
use pmsmc::build::Builder;
use pmsmc::ir::{AxisKind, Program, Ty};

const SANITIZE: &[&str] = &["-fsanitize=undefined,integer", "-fno-sanitize-recover=all"];
const VECTORS: usize = 20_000;

/// A program with every op: clamp, const, add, sub, neg, mul, select, rsqrt, a disk limit,
/// a 3-axis table over (linear, linear, angle) axes and a 1-axis table, two states, and an
/// angle passed through to an output.
fn synthetic(word_bits: u32, table_bits: u32) -> Program {
    let mut b = Builder::new("c back-end test program", "cbt", word_bits, table_bits);
    b.p.provenance = vec![format!(
        "synthetic program of compiler/tests/c_backend.rs ({word_bits}-bit words, {table_bits}-bit tables)"
    )];
    let ax_a = b.axis(
        "a",
        "A",
        AxisKind::Linear {
            start: -10.0,
            step: 2.5,
        },
        9,
    );
    let ax_b = b.axis(
        "b",
        "A",
        AxisKind::Linear {
            start: -4.0,
            step: 1.0,
        },
        9,
    );
    let ax_th = b.axis("theta", "rad", AxisKind::Angle { offset: 0.3 }, 12);
    let ax_u = b.axis(
        "u",
        "V",
        AxisKind::Linear {
            start: 0.0,
            step: 0.5,
        },
        17,
    );

    let a_in = b.input("a", "A", Ty::Fixed, -10.0, 10.0, "current a");
    let b_in = b.input("b", "A", Ty::Fixed, -4.0, 4.0, "current b");
    let theta = b.input("theta", "rad", Ty::Angle, 0.0, TAU, "electrical angle");
    let u_in = b.input(
        "u",
        "V",
        Ty::Fixed,
        -1.0,
        9.0,
        "voltage u, partly outside its axis",
    );
    let (kx, x) = b.state("x", "A", -12.0, 12.0, 0.3, "state x");
    let (ky, y) = b.state("y", "V", -3.0, 3.0, -0.7, "state y");

    let a = b.clamp(a_in, -10.0, 10.0);
    let bc = b.clamp(b_in, -4.0, 4.0);
    let u = b.clamp(u_in, -1.0, 9.0);
    let k = b.c(0.731, "1", "k = test gain");
    let m = b.mul(k, a, "A");
    b.name(m, "ka");
    let s = b.add(m, x);
    b.name(s, "sum");
    let d = b.sub(bc, y);
    b.name(d, "diff");
    let n = b.neg(d);
    let sq = b.mul(n, n, "A^2");
    let sqc = b.clamp(sq, 0.25, 30.0);
    let r = b.rsqrt(sqc, "1/A");
    b.name(r, "inv_norm");
    let sel = b.select(s, n, m, bc);
    b.name(sel, "sel");

    let grid3: Vec<f64> = (0..9)
        .flat_map(|i| (0..9).flat_map(move |j| (0..12).map(move |t| (i, j, t))))
        .map(|(i, j, t)| {
            let (a, b, th) = (
                -10.0 + 2.5 * i as f64,
                -4.0 + j as f64,
                0.3 + TAU * t as f64 / 12.0,
            );
            0.05 * a * th.sin() + 0.2 * (th + 0.3 * b).cos() + 0.01 * a * b
        })
        .collect();
    let t3 = b.table(
        "flux",
        "Vs",
        "synthetic smooth function of (a, b, theta)".into(),
        vec![ax_a, ax_b, ax_th],
        grid3,
    );
    let t1 = b.table(
        "gain",
        "1",
        "synthetic: 1 + u^2 / 20".into(),
        vec![ax_u],
        (0..17)
            .map(|i| 1.0 + (0.5 * i as f64).powi(2) / 20.0)
            .collect(),
    );
    let la = b.locate(ax_a, a);
    let lb = b.locate(ax_b, bc);
    let lt = b.locate(ax_th, theta);
    let lu = b.locate(ax_u, u);
    let f = b.interp(t3, vec![la, lb, lt]);
    b.name(f, "flux");
    let g = b.interp(t1, vec![lu]);
    b.name(g, "gain");
    let (vx, vy, vs) = b.disk_limit(s, d, 5.0);
    b.name(vx, "lim_x");
    b.name(vy, "lim_y");
    b.name(vs, "lim_scale");

    let half = b.c(0.5, "1", "one half");
    let hs = b.mul(half, s, "A");
    let gv = b.mul(g, f, "A");
    let xn = b.add(hs, gv);
    let xn = b.clamp(xn, -12.0, 12.0);
    b.set_next(kx, xn);
    let q = b.c(-0.25, "1", "minus a quarter");
    let qy = b.mul(q, y, "V");
    let yn = b.add(qy, vy);
    let yn = b.clamp(yn, -3.0, 3.0);
    b.set_next(ky, yn);

    // Contract corner cases: operand scales more than 30 bits apart (`align` rounds the
    // finer one) and a clamp narrower than one LSB (both bounds collapse onto one raw value).
    let big_k = b.c(1.0e4, "1", "ten thousand");
    let big = b.mul(big_k, s, "A");
    b.name(big, "big");
    let tiny = b.c(3.0e-13, "A", "a tiny offset");
    b.name(tiny, "tiny");
    let big_tiny = b.add(big, tiny);
    let pinned = b.clamp(s, 0.1, 0.1 + 1e-12);
    for (name, v) in [
        ("ka", m),
        ("sum", s),
        ("diff", d),
        ("neg", n),
        ("inv_norm", r),
        ("sel", sel),
        ("flux", f),
        ("gain", g),
        ("lim_x", vx),
        ("lim_y", vy),
        ("lim_scale", vs),
        ("big_tiny", big_tiny),
        ("pinned", pinned),
        ("theta_out", theta),
    ] {
        b.output(name, &format!("test output {name}"), v);
    }
    let mut p = b.p;
    pmsmc::quantize::quantize(&mut p).expect("the synthetic program quantizes");
    p
}

/// Write the files to a fresh directory and build the harness with `cc`, the strict flags
/// and `flags`. Returns the harness binary.
fn build(files: &CFiles, tag: &str, cc: &str, flags: &[&str]) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("c_backend_{tag}_{cc}"));
    let defines = common::write_c(files, &dir);
    let exe = dir.join("harness");
    let mut c = Command::new(cc);
    c.args(common::STRICT_C)
        .args(flags)
        .args(&defines)
        .arg("-I")
        .arg(&dir)
        .arg(root().join("targets/host/harness.c"))
        .arg(dir.join(&files.source_name))
        .arg("-o")
        .arg(&exe);
    common::run(&mut c, &format!("{cc} {tag}"));
    exe
}

/// Feed the commands to the harness on stdin and compare its answers.
fn run_harness(exe: &Path, s: &Script, what: &str) {
    let mut child = Command::new(exe)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: cannot start the harness: {e}"));
    let mut stdin = child.stdin.take().unwrap();
    let input = s.stdin_text();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(
        out.status.success(),
        "{what}: harness failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let got = String::from_utf8(out.stdout).unwrap();
    common::compare(&got, &s.expect, what, "C");
}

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
    for text in [&files.header, &files.source] {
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
    let gcc = build(&files, tag, "gcc", &["-O2"]);
    run_harness(&gcc, &s, &format!("{tag} (gcc -O2)"));
    let sanitizer_run = format!("the sanitizer run of {tag}");
    if common::tools_available(
        &["clang"],
        "PMSMC_REQUIRE_CLANG",
        &sanitizer_run,
        "apt-get install clang libclang-rt-14-dev",
    ) {
        let clang = build(&files, tag, "clang", &[&["-O1", "-g"], SANITIZE].concat());
        run_harness(&clang, &s, &format!("{tag} (clang, sanitized)"));
    }
}

/// The synthetic programs really reach the contract's corner cases.
#[test]
fn synthetic_programs_reach_the_contract_corners() {
    for w in [32, 16] {
        let p = synthetic(w, 16);
        let find = |name: &str| {
            (0..p.nodes.len())
                .find(|&v| p.nodes[v].name.as_deref() == Some(name))
                .unwrap()
        };
        let (big, tiny) = (p.fmt(find("big")).frac, p.fmt(find("tiny")).frac);
        assert!(
            tiny - big > 30,
            "{w}-bit: scales {big} and {tiny} are not more than 30 bits apart"
        );
        let narrow = p.nodes.iter().enumerate().any(|(v, n)| match n.op {
            pmsmc::ir::Op::Clamp { lo, hi, .. } => {
                let (l, h) = pmsmc::ir::clamp_bounds(lo, hi, p.fmt(v));
                l == h
                    && (lo * (p.fmt(v).frac as f64).exp2()).ceil()
                        > (hi * (p.fmt(v).frac as f64).exp2()).floor()
            }
            _ => false,
        });
        assert!(narrow, "{w}-bit: no clamp narrower than an LSB");
    }
}

#[test]
fn synthetic_32_bit_words_16_bit_tables() {
    check(&synthetic(32, 16), "w32t16", VECTORS);
}

#[test]
fn synthetic_16_bit_words_16_bit_tables() {
    check(&synthetic(16, 16), "w16t16", VECTORS);
}

#[test]
fn synthetic_32_bit_words_32_bit_tables() {
    check(&synthetic(32, 32), "w32t32", VECTORS / 4);
}

#[test]
fn synthetic_16_bit_words_8_bit_tables() {
    check(&synthetic(16, 8), "w16t8", VECTORS / 4);
}

#[test]
fn emitted_api_is_documented() {
    let p = synthetic(32, 16);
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
        "#define CBT_IN_A_FRAC ",
        "#define CBT_OUT_FLUX_FRAC ",
        "#define CBT_STATE_X_FRAC ",
        env!("CARGO_PKG_VERSION"),
        "Do not edit",
        "synthetic program of compiler/tests/c_backend.rs",
    ] {
        assert!(h.contains(decl), "header lacks `{decl}`:\n{h}");
    }
    assert!(!h.contains("CBT_IN_THETA_FRAC"), "angles have no FRAC");
    let s = &f.source;
    for text in [
        "k = test gain: 0.731 1 as ",
        "static const int16_t cbt_tab_flux[972]",
        "locate n",
        "axis theta",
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
        ("tables16", &[("table_bits", "table_bits = 16")]),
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
        (
            "word16",
            &[
                ("profile", "word_bits = 16"),
                ("table_bits", "table_bits = 16"),
            ],
        ),
        ("cortex_m0", &[("profile", "profile = \"cortex-m0\"")]),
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
