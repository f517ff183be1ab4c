//! The Verilog back end against the interpreter, bit for bit, under Verilator.
//!
//! Each emitted folder is built as its user would (`verilator --cc --exe --build` of
//! `<prefix>.v`, `<prefix>_tb.v` and `tb_<prefix>.cpp`, after a `verilator --lint-only` of
//! the RTL), and the testbench, run in that folder, must print PASS and exit with 0: every
//! output and next state of the area core (`start`/`done`, `done` exactly at the declared
//! latency) and of the pipeline (a record per clock, each result exactly at its latency)
//! on random vectors (corners and out-of-range raw inputs included,
//! `pmsmc::vectors::random`), and every output and state register of the area top along a
//! closed-loop trace from its reset (`pmsmc_sim::drive::closed_loop`), equals the
//! interpreter's; for the example and the Baldor map, and for the 32-bit program without a
//! 64-bit multiply of `compiler/tests/in` (Lerp16 sine and cosine, the narrow disk limit).
//! Then one expected bit is flipped in each vector file and the testbench, replaying the
//! first [`FLIP_AT`] records, must FAIL with exactly that value.
//!
//! The examples replay 100,000 vectors and 10,000 trace steps each (the Verilator build of
//! the model, C++ at `-O1`, takes most of the time: about two minutes for the example). Without
//! Verilator the tests print a notice and pass, unless `CI` or `PMSMC_REQUIRE_VERILATOR` is
//! set (`scripts/test.sh` sets it and installs Verilator).

use pmsmc_testkit as common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::Instant;

use common::pmir::program_as;
use common::{example_spec, root, Rng, Script};
use pmsmc::back::verilog::{self, Options};
use pmsmc::ir::Program;
use pmsmc::vectors::{self, Vectors};

const SEED: u64 = 0x5652_4c47;
/// The flipped bits are in the first this many records (the reruns replay only these).
const FLIP_AT: usize = 1_000;
/// One Verilator build at a time (each uses both cores).
static BUILD: Mutex<()> = Mutex::new(());

fn verilator() -> bool {
    common::tools_available(
        &["verilator"],
        "PMSMC_REQUIRE_VERILATOR",
        "the Verilator run of the emitted Verilog",
        "apt-get install verilator",
    )
}

/// Write the folder, lint it and build the testbench. Returns the folder and the binary.
fn build(files: &[(String, String)], pf: &str, tag: &str) -> (PathBuf, PathBuf) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("verilog_{tag}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text) in files {
        std::fs::write(dir.join(name), text).unwrap();
    }
    let _guard = BUILD.lock().unwrap_or_else(|e| e.into_inner());
    let rtl = [format!("{pf}.v"), format!("{pf}_tb.v")];
    // the lint: every warning class but unused bits (the lowering keeps whole words) and
    // the file name (one file holds the three modules)
    let mut lint = Command::new("verilator");
    lint.current_dir(&dir)
        .args([
            "--lint-only",
            "-Wall",
            "-Wno-UNUSEDSIGNAL",
            "-Wno-DECLFILENAME",
            "--top-module",
        ])
        .arg(format!("{pf}_tb"))
        .args(&rtl);
    common::run(&mut lint, &format!("verilator --lint-only of {tag}"));
    let t0 = Instant::now();
    let mut v = Command::new("verilator");
    v.current_dir(&dir)
        .args(["--cc", "--exe", "--build", "-j", "2", "--top-module"])
        .arg(format!("{pf}_tb"))
        .args(&rtl)
        .arg(format!("tb_{pf}.cpp"))
        .args(["-MAKEFLAGS", "OPT_FAST=-O1 OPT_SLOW=-O0 OPT_GLOBAL=-O1"]);
    common::run(&mut v, &format!("verilator --build of {tag}"));
    eprintln!(
        "{tag}: verilator built the testbench in {:.1?}",
        t0.elapsed()
    );
    let exe = dir.join("obj_dir").join(format!("V{pf}_tb"));
    (dir, exe)
}

/// Run the testbench in its folder: (exit success, stdout).
fn run_tb(dir: &Path, exe: &Path, args: &[&str]) -> (bool, String) {
    let t0 = Instant::now();
    let out = Command::new(exe)
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run the testbench");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    eprintln!(
        "{}: ran in {:.1?}: {}",
        dir.display(),
        t0.elapsed(),
        stdout.trim()
    );
    if !out.status.success() {
        eprintln!("{}", String::from_utf8_lossy(&out.stderr));
    }
    (out.status.success(), stdout)
}

/// Flip the lowest bit of value `col` of record `rec` in the vector file `path`.
fn flip(path: &Path, rec: usize, col: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    let mut out = String::new();
    let mut r = None;
    for line in text.lines() {
        if line.starts_with("pmsmc-vectors") {
            r = Some(0usize);
            out.push_str(line);
        } else if let (Some(k), false) = (r, line.starts_with('#')) {
            if k == rec {
                let mut v: Vec<i64> = line
                    .split_whitespace()
                    .map(|x| x.parse().unwrap())
                    .collect();
                v[col] ^= 1;
                out.push_str(
                    &v.iter()
                        .map(|x| x.to_string())
                        .collect::<Vec<_>>()
                        .join(" "),
                );
            } else {
                out.push_str(line);
            }
            r = Some(k + 1);
        } else {
            out.push_str(line);
        }
        out.push('\n');
    }
    std::fs::write(path, &out).unwrap();
    text
}

fn check(p: &Program, v: &Vectors, t: &Vectors, tag: &str, multipliers: Option<u32>) {
    if !verilator() {
        return;
    }
    let opts = Options {
        prefix: None,
        multipliers,
    };
    let files = verilog::folder(p, &opts, v, t).unwrap_or_else(|e| panic!("{tag}: {e}"));
    assert_eq!(
        files,
        verilog::folder(p, &opts, v, t).unwrap(),
        "{tag}: the output is deterministic"
    );
    let pf = &p.prefix;
    let (dir, exe) = build(&files, pf, tag);
    let (ok, line) = run_tb(&dir, &exe, &[]);
    let want = format!(
        "PASS {pf}: {pf}_vectors.txt: {} records through {pf}_area_core and {pf}_pipe, {pf}_trace.txt: {} steps through {pf}_area; 0 bits differ",
        v.records.len(),
        t.records.len()
    );
    assert!(
        ok && line.trim() == want,
        "{tag}: the testbench says {line:?}, expected {want:?}"
    );
    // one flipped expected bit fails it: an output of a random record, a state of the trace
    let (ns, ni) = (p.states.len(), p.inputs.len());
    // (the random records go through the core and the pipeline, the trace through the top)
    for (file, rec, col, says) in [
        (
            format!("{pf}_vectors.txt"),
            v.records.len().min(FLIP_AT) / 2,
            ns + ni,
            format!("FAIL {pf}: 2 values differ (1 {pf}_area_core, 1 {pf}_pipe, 0 {pf}_area)"),
        ),
        (
            format!("{pf}_trace.txt"),
            t.records.len().min(FLIP_AT) - 1,
            0,
            format!("FAIL {pf}: 1 values differ (0 {pf}_area_core, 0 {pf}_pipe, 1 {pf}_area)"),
        ),
    ] {
        let path = dir.join(&file);
        let orig = flip(&path, rec, col);
        let (ok, line) = run_tb(&dir, &exe, &[&FLIP_AT.to_string()]);
        std::fs::write(&path, orig).unwrap();
        assert!(
            !ok && line.starts_with(&says),
            "{tag}: with a flipped bit in {file} the testbench says {line:?}"
        );
    }
}

fn check_compiled(c: &pmsmc::Compiled, tag: &str, n: usize, steps: usize) {
    let p = &c.program;
    let v = vectors::random(p, n, true, SEED);
    let t = pmsmc_sim::drive::closed_loop(c, p, steps).unwrap_or_else(|e| panic!("{e}"));
    let m = c.spec.hls.as_ref().and_then(|h| h.multipliers_max);
    check(p, &v, &t, tag, m);
}

/// The steps of a smooth sequence from reset, as a trace.
fn smooth_trace(p: &Program, n: usize, seed: u64) -> Vectors {
    let mut s = Script::new(p);
    s.smooth(1e-4, n, &mut Rng(seed));
    let inputs = s.cmds.iter().filter_map(|c| match c {
        common::Cmd::Step(v) => Some(v.clone()),
        _ => None,
    });
    vectors::sequence(
        p,
        inputs,
        &format!("{n} steps from reset with smooth inputs"),
    )
}

#[test]
fn example_pm270l8() {
    let c = pmsmc::compile(&example_spec()).unwrap_or_else(|e| panic!("{e}"));
    check_compiled(&c, "pm270l8", 100_000, 10_000);
}

#[test]
fn example_baldor_2d_map() {
    let c = pmsmc::compile(&root().join("examples/baldor/pmsmc.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    check_compiled(&c, "baldor", 100_000, 10_000);
}

/// Lerp16 sine and cosine, the narrow disk limit, products from 16-bit halves; on two
/// shared multipliers.
#[test]
fn synthetic_32_bit_words_without_64_bit_multiply() {
    let p = program_as("synth32_m0", "vbt");
    let v = vectors::random(&p, 10_000, true, SEED ^ 1);
    let t = smooth_trace(&p, 1_000, SEED ^ 2);
    check(&p, &v, &t, "w32m0", Some(2));
}
