//! The C back end against the interpreter, bit for bit.
//!
//! A synthetic program that uses every op (built with `pmsmc::build::Builder`, quantized
//! for several word and table widths) and the bundled example are emitted as C, compiled
//! with the system `gcc` under the strict warning set (and, where `clang` exists, with
//! `-fsanitize=undefined,integer`), linked with the generic line-protocol harness
//! `targets/host/harness.c`, and run on ~20,000 random raw vectors (range corners and raw
//! values outside the declared ranges included). Every output and every next state must
//! equal the interpreter's.

use std::f64::consts::TAU;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use pmsmc::back::c::{self, CFiles, Options};
use pmsmc::build::Builder;
use pmsmc::interp::Interpreter;
use pmsmc::ir::{binary_angle, AxisKind, Program, Ty};

const STRICT: &[&str] = &[
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Wconversion",
    "-Wsign-conversion",
    "-Werror",
    "-pedantic",
];
const SANITIZE: &[&str] = &["-fsanitize=undefined,integer", "-fno-sanitize-recover=all"];
const VECTORS: usize = 20_000;

/// xorshift64*: a small deterministic generator for the vectors.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    /// Uniform in `[lo, hi]`.
    fn range(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.next() % ((hi - lo) as u64 + 1)) as i64
    }
    fn pick(&mut self, v: &[i64]) -> i64 {
        v[self.below(v.len() as u64) as usize]
    }
}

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
        ("theta_out", theta),
    ] {
        b.output(name, &format!("test output {name}"), v);
    }
    let mut p = b.p;
    pmsmc::quantize::quantize(&mut p).expect("the synthetic program quantizes");
    p
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn on_path(tool: &str) -> bool {
    Command::new(tool)
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok()
}

fn run(cmd: &mut Command, what: &str) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot run: {e}"));
    assert!(
        out.status.success(),
        "{what} failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Write the files to a fresh directory, compile the source alone under the strict flags
/// with gcc, then build the harness with `cc` and `flags`. Returns the harness binary.
fn build(files: &CFiles, tag: &str, cc: &str, flags: &[&str]) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("c_backend_{tag}_{cc}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(&files.header_name), &files.header).unwrap();
    std::fs::write(dir.join(&files.source_name), &files.source).unwrap();
    let prefix = files.header_name.trim_end_matches(".h").to_string();
    let exe = dir.join("harness");
    let mut c = Command::new(cc);
    c.args(STRICT)
        .args(flags)
        .arg(format!("-DPMSMC_PREFIX={prefix}"))
        .arg(format!("-DPMSMC_PREFIX_UC={}", prefix.to_ascii_uppercase()))
        .arg(format!("-DPMSMC_HEADER=\"{}\"", files.header_name))
        .arg("-I")
        .arg(&dir)
        .arg(root().join("targets/host/harness.c"))
        .arg(dir.join(&files.source_name))
        .arg("-o")
        .arg(&exe);
    run(&mut c, &format!("{cc} {tag}"));
    exe
}

/// A raw value for a fixed-point port or state with declared range `[lo, hi]`: corners,
/// values just outside the declared range, the format's extremes (`outside`), uniform.
fn raw_fixed(p: &Program, node: usize, lo: f64, hi: f64, outside: bool, r: &mut Rng) -> i64 {
    let f = p.fmt(node);
    let (l, h) = (f.quantize(lo), f.quantize(hi));
    match r.below(16) {
        0 | 1 => r.pick(&[l, h, f.quantize(0.0), 1, -1]),
        2 if outside => r.pick(&[
            f.min_raw(),
            f.max_raw(),
            (l - 1).max(f.min_raw()),
            (h + 1).min(f.max_raw()),
        ]),
        3 | 4 if outside => r.range(f.min_raw(), f.max_raw()),
        _ => r.range(l, h),
    }
}

fn raw_angle(r: &mut Rng, special: &[i64]) -> i64 {
    match r.below(8) {
        0 => r.pick(special),
        _ => (r.next() >> 32) as i64,
    }
}

/// The harness script and the interpreter's expected answers.
fn script(p: &Program, n: usize, seed: u64) -> (String, Vec<String>) {
    let mut r = Rng(seed);
    let mut it = Interpreter::new(p);
    let mut state = it.reset_state();
    let join = |v: &[i64]| v.iter().map(|x| format!(" {x}")).collect::<String>();
    let mut special = vec![
        0i64,
        u32::MAX as i64,
        1 << 31,
        1,
        binary_angle(TAU / 3.0) as i64,
    ];
    for a in &p.axes {
        if let AxisKind::Angle { offset } = a.kind {
            let off = binary_angle(offset) as i64;
            special.extend([
                off,
                (off + 1) % (1 << 32),
                (off + (1 << 32) - 1) % (1 << 32),
            ]);
            for k in 0..a.len as i64 {
                special.push((off + k * (1i64 << 32) / a.len as i64) % (1 << 32));
            }
        }
    }
    let mut cmds = String::from("r\n");
    let mut expect = vec![format!("r{}", join(&state))];
    for _ in 0..n {
        if r.below(2) == 0 {
            state = p
                .states
                .iter()
                .map(|s| raw_fixed(p, s.node, s.lo, s.hi, r.below(8) == 0, &mut r))
                .collect();
            cmds.push_str(&format!("s{}\n", join(&state)));
        }
        let inputs: Vec<i64> = p
            .inputs
            .iter()
            .map(|port| match port.ty {
                Ty::Angle => raw_angle(&mut r, &special),
                _ => raw_fixed(p, port.node, port.lo, port.hi, true, &mut r),
            })
            .collect();
        cmds.push_str(&format!("i{}\n", join(&inputs)));
        let out = it.step(&mut state, &inputs);
        expect.push(format!("o{}{}", join(&out), join(&state)));
    }
    (cmds, expect)
}

fn run_harness(exe: &Path, cmds: &str, expect: &[String], what: &str) {
    let mut child = Command::new(exe)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: cannot start the harness: {e}"));
    let mut stdin = child.stdin.take().unwrap();
    let input = cmds.to_string();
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
    let got: Vec<&str> = got.lines().collect();
    assert_eq!(got.len(), expect.len(), "{what}: number of answers");
    for (k, (g, e)) in got.iter().zip(expect).enumerate() {
        assert_eq!(
            *g,
            e.as_str(),
            "{what}: answer {k} differs (C, then interpreter)"
        );
    }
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
    let (cmds, expect) = script(p, vectors, 0x9E37_79B9_7F4A_7C15 ^ vectors as u64);
    let gcc = build(&files, tag, "gcc", &["-O2"]);
    run_harness(&gcc, &cmds, &expect, &format!("{tag} (gcc -O2)"));
    if on_path("clang") {
        let clang = build(&files, tag, "clang", &[&["-O1", "-g"], SANITIZE].concat());
        run_harness(&clang, &cmds, &expect, &format!("{tag} (clang, sanitized)"));
    } else if std::env::var_os("PMSMC_REQUIRE_CLANG").is_some() || std::env::var_os("CI").is_some()
    {
        panic!("clang not found, but the sanitizer run is required here (PMSMC_REQUIRE_CLANG or CI is set)");
    } else {
        eprintln!("clang not found: the sanitizer run of {tag} is skipped");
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
    let spec = root().join("examples/pm270l8/pmsmc.toml");
    let c = pmsmc::compile(&spec).unwrap_or_else(|e| panic!("the example does not compile: {e}"));
    check(&c.program, "pm270l8", VECTORS);
}

/// The example spec with whole-line edits (`key = value` replaces the line of `key`), in a
/// temporary folder, its table path made absolute.
fn example_variant(tag: &str, edits: &[(&str, &str)]) -> pmsmc::Compiled {
    let dir = std::env::temp_dir().join(format!("pmsmc-cvariant-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let data = root().join("examples/pm270l8/data/psidq_theta.csv");
    let mut text = std::fs::read_to_string(root().join("examples/pm270l8/pmsmc.toml"))
        .unwrap()
        .replace(
            "\"data/psidq_theta.csv\"",
            &format!("{:?}", data.display().to_string()),
        );
    for (key, line) in edits {
        let old = text
            .lines()
            .find(|l| l.split('=').next().map(str::trim) == Some(*key))
            .unwrap_or_else(|| panic!("no key {key} in the example"))
            .to_string();
        text = text.replacen(&old, line, 1);
    }
    let spec = dir.join("pmsmc.toml");
    std::fs::write(&spec, text).unwrap();
    pmsmc::compile(&spec).unwrap_or_else(|e| panic!("variant {tag}: {e}"))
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
