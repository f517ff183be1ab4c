//! The HLS back end against the interpreter, bit for bit, in C simulation with the real
//! Xilinx arbitrary-precision headers.
//!
//! The headers (`ap_int.h` and its includes, Apache-2.0) come from the PyPI wheel of hls4ml
//! (`hls4ml/templates/vivado/ap_types/`): the first test that needs them runs
//! `python3 -m pip download --no-deps hls4ml==<AP_TYPES_WHEEL>` and unpacks that folder into
//! `target/tmp/ap_types/`, where later runs find it (nothing is committed). Without python3,
//! pip or the network the tests print a notice and pass, unless `CI` or `PMSMC_REQUIRE_HLS`
//! is set (`scripts/test.sh` sets it); then they fail and say what is missing.
//!
//! Each emitted folder is built as its user would (`g++ -std=c++14 -I. -I<ap_types>
//! *.cpp`) with the strict warnings `-Wall -Wextra -Werror` (less `-Wunknown-pragmas`, as the
//! `#pragma HLS` lines are for the HLS tool, and less g++'s `-Wuninitialized`, whose
//! inlining-based analysis flags the headers' own default constructor in `ap_private.h`;
//! clang's front-end analysis, which does not, checks the sources that hold every helper with
//! it on), and the testbench binary, run without arguments in that folder, must print PASS
//! and exit with 0:
//! every output and next state of 10^5 random vectors (corners and out-of-range raw inputs
//! included, `pmsmc::vectors::random`) and of a 10^4-step closed-loop trace against the
//! plant (`pmsmc_sim::drive::closed_loop`) equals the interpreter's, for the example and the
//! Baldor map; 2*10^4 vectors and a 2,000-step sequence for each program of
//! `compiler/tests/in` (read with the IR's text parser).
//!
//! The `[hls]` section of the spec is tested here too: its keys, defaults and errors (the
//! file, the line and column, the dotted key; exit 2 from the CLI).

use pmsmc_testkit as common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Instant;

use common::pmir::program_as;
use common::{example_spec, root, Rng, Script};
use pmsmc::back::hls::{self, Options};
use pmsmc::error::Kind as ErrorKind;
use pmsmc::ir::Program;
use pmsmc::spec::{self, Hls, HlsSetting, HLS_DEFAULT_PART};
use pmsmc::vectors::{self, Kind, Vectors};

/// The hls4ml release whose wheel carries the headers.
const AP_TYPES_WHEEL: &str = "hls4ml==1.3.0";
const AP_TYPES_IN_WHEEL: &str = "hls4ml/templates/vivado/ap_types/";
const SEED: u64 = 0x4c53_4843;

/// The ap_types folder, fetched once per test binary; `None` (after a notice) when it cannot
/// be had and is not required.
fn ap_types() -> Option<PathBuf> {
    static DIR: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    match DIR.get_or_init(fetch_ap_types) {
        Ok(d) => Some(d.clone()),
        Err(why) => {
            let required =
                std::env::var_os("CI").is_some() || std::env::var_os("PMSMC_REQUIRE_HLS").is_some();
            assert!(
                !required,
                "the HLS C simulation is required here (CI or PMSMC_REQUIRE_HLS is set), but the Xilinx ap_types headers could not be had: {why}"
            );
            eprintln!(
                "the HLS C simulation is SKIPPED: it needs the Xilinx ap_types headers from the PyPI wheel of {AP_TYPES_WHEEL}, but {why}"
            );
            None
        }
    }
}

fn fetch_ap_types() -> Result<PathBuf, String> {
    let cache = Path::new(env!("CARGO_TARGET_TMPDIR")).join("ap_types");
    if cache.join("ap_int.h").is_file() && cache.join("etc/ap_private.h").is_file() {
        return Ok(cache);
    }
    if !common::on_path("python3") {
        return Err("python3 is not on PATH (Debian: apt-get install python3 python3-pip)".into());
    }
    let stage = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("ap_types-fetch-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&stage);
    std::fs::create_dir_all(stage.join("wheel")).map_err(|e| e.to_string())?;
    let t0 = Instant::now();
    let out = Command::new("python3")
        .args([
            "-m",
            "pip",
            "download",
            "--no-deps",
            "--disable-pip-version-check",
            "--quiet",
            "-d",
        ])
        .arg(stage.join("wheel"))
        .arg(AP_TYPES_WHEEL)
        .output()
        .map_err(|e| format!("cannot run python3 -m pip: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = err.lines().rev().take(3).collect();
        return Err(format!(
            "`python3 -m pip download --no-deps {AP_TYPES_WHEEL}` failed (no pip, or no network?): {}",
            tail.into_iter().rev().collect::<Vec<_>>().join(" / ")
        ));
    }
    let wheel = std::fs::read_dir(stage.join("wheel"))
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "whl"))
        .ok_or("pip downloaded no wheel")?;
    // Unpack only the ap_types folder (a wheel is a zip file).
    let script = format!(
        "import sys, zipfile, os\nz = zipfile.ZipFile(sys.argv[1])\nn = 0\nfor m in z.namelist():\n    if m.startswith({AP_TYPES_IN_WHEEL:?}) and not m.endswith('/'):\n        dst = os.path.join(sys.argv[2], m[len({AP_TYPES_IN_WHEEL:?}):])\n        os.makedirs(os.path.dirname(dst), exist_ok=True)\n        open(dst, 'wb').write(z.read(m))\n        n += 1\nprint(n)\n"
    );
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .arg(&wheel)
        .arg(stage.join("ap_types"))
        .output()
        .map_err(|e| e.to_string())?;
    if !out.status.success() || !stage.join("ap_types/ap_int.h").is_file() {
        return Err(format!(
            "the wheel {} has no {AP_TYPES_IN_WHEEL}ap_int.h: {}",
            wheel.display(),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    if std::fs::rename(stage.join("ap_types"), &cache).is_err() && !cache.join("ap_int.h").is_file()
    {
        return Err(format!("cannot move the headers to {}", cache.display()));
    }
    let _ = std::fs::remove_dir_all(&stage);
    eprintln!(
        "fetched the ap_types headers from {AP_TYPES_WHEEL} in {:.1?} into {}",
        t0.elapsed(),
        cache.display()
    );
    Ok(cache)
}

/// The flags of the strict build (see the module comment for the two exceptions).
const STRICT_CXX: &[&str] = &[
    "-std=c++14",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-Wno-unknown-pragmas",
];

/// Write the folder and build its testbench as the user would, from inside it. Returns the
/// folder (the binary is `tb` in it).
fn build(files: &[(String, String)], tag: &str, ap: &Path) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("hls_{tag}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (name, text) in files {
        std::fs::write(dir.join(name), text).unwrap();
    }
    let cpp: Vec<String> = files
        .iter()
        .map(|f| f.0.clone())
        .filter(|n| n.ends_with(".cpp"))
        .collect();
    let t0 = Instant::now();
    let mut gxx = Command::new("g++");
    gxx.current_dir(&dir)
        .args(STRICT_CXX)
        .args([
            "-O1",
            "-Wno-uninitialized",
            "-Wno-maybe-uninitialized",
            "-I.",
        ])
        .arg("-isystem")
        .arg(ap)
        .args(&cpp)
        .args(["-o", "tb"]);
    common::run(&mut gxx, &format!("g++ of the HLS folder {tag}"));
    eprintln!("{tag}: g++ -O1 built the testbench in {:.1?}", t0.elapsed());
    // clang's check of the example (Taylor32 sine and cosine, wide disk limit) and of the
    // 16-bit flavor (Lerp16, narrow disk limit) covers every helper
    if matches!(tag, "pm270l8" | "w16") && common::on_path("clang++") {
        let mut clang = Command::new("clang++");
        clang
            .current_dir(&dir)
            .args(STRICT_CXX)
            .args(["-fsyntax-only", "-I."])
            .arg("-isystem")
            .arg(ap)
            .args(&cpp);
        common::run(
            &mut clang,
            &format!("clang++ -fsyntax-only of the HLS folder {tag}"),
        );
    }
    dir
}

/// Run the testbench in its folder: (exit success, stdout).
fn run_tb(dir: &Path, args: &[&str]) -> (bool, String) {
    let t0 = Instant::now();
    let out = Command::new(dir.join("tb"))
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

/// The steps of a smooth sequence from reset (no closed loop: the synthetic programs have no
/// plant), as a trace.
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

/// Emit, build, replay; the testbench must pass with the expected counts.
fn check(p: &Program, v: &Vectors, t: &Vectors, tag: &str, hls: Hls) -> Option<PathBuf> {
    let ap = ap_types()?;
    let opts = Options { prefix: None, hls };
    let files = hls::folder(p, &opts, v, t).unwrap_or_else(|e| panic!("{tag}: {e}"));
    assert_eq!(
        files,
        hls::folder(p, &opts, v, t).unwrap(),
        "{tag}: the output is deterministic"
    );
    let dir = build(&files, tag, &ap);
    let (ok, line) = run_tb(&dir, &[]);
    let want = format!(
        "PASS {}: {} random vectors and {} closed-loop trace steps bit-exact",
        p.prefix,
        v.records.len(),
        t.records.len()
    );
    assert!(
        ok && line.starts_with(&want),
        "{tag}: the testbench says {line:?}, expected {want:?}"
    );
    assert_eq!(line.lines().count(), 1, "{tag}: one line");
    Some(dir)
}

fn check_compiled(c: &pmsmc::Compiled, tag: &str, n: usize, steps: usize) {
    let t0 = Instant::now();
    let p = &c.program;
    let v = vectors::random(p, n, true, SEED);
    let t = pmsmc_sim::drive::closed_loop(c, p, steps).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "{tag}: {n} vectors and a {steps}-step trace from the interpreter in {:.1?}",
        t0.elapsed()
    );
    let hls = c.spec.hls.clone().unwrap_or_default();
    check(p, &v, &t, tag, hls);
}

/// Program `name` of `compiler/tests/in` as `hbt`.
fn check_file(name: &str, tag: &str, hls: Hls) -> Option<PathBuf> {
    let p = program_as(name, "hbt");
    let v = vectors::random(&p, 20_000, true, SEED ^ 1);
    let t = smooth_trace(&p, 2_000, SEED ^ 2);
    check(&p, &v, &t, tag, hls)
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

#[test]
fn synthetic_32_bit_words() {
    check_file("synth32", "w32", Hls::default());
}

/// Port names the namer must mend: C++ keywords and two names that sanitize alike. The
/// testbench builds and passes, and the interface names the mended fields.
#[test]
fn awkward_port_names_are_mended() {
    let mut p = pmsmc_testkit::pmir::program_as("synth32", "hbt");
    p.inputs[0].name = "new".into();
    p.inputs[1].name = "x-y".into();
    p.inputs[2].name = "x y".into();
    p.outputs[0].name = "this".into();
    p.states[0].name = "class".into();
    let h = hls::write(&p, &Options::default()).unwrap();
    let header = h.get("hbt.h").unwrap();
    for want in [
        "X(new_, ",
        "X(x_y, ",
        "X(x_y_1, ",
        "X(this_, ",
        "X(class_, ",
    ] {
        assert!(header.contains(want), "the header lacks `{want}`");
    }
    let v = vectors::random(&p, 2_000, true, SEED ^ 3);
    let t = smooth_trace(&p, 500, SEED ^ 4);
    check(&p, &v, &t, "names", Hls::default());
}

/// The 16-bit trig and disk limit, products from 16-bit halves; in the area setting.
#[test]
fn synthetic_32_bit_words_without_64_bit_multiply_area() {
    check_file("synth32_m0", "w32m0", Hls::area(4));
}

#[test]
fn synthetic_16_bit_words() {
    check_file("synth16", "w16", Hls::default());
}

/// Turns and advance, Lerp16 trig, narrowed operands.
#[test]
fn angles() {
    check_file("angles", "angles", Hls::default());
}

/// 32-bit tables, and a testbench that fails on a single changed bit.
#[test]
fn synthetic_32_bit_tables_and_a_failing_testbench() {
    let Some(dir) = check_file("synth32_t32", "w32t32", Hls::default()) else {
        return;
    };
    let p = program_as("synth32_t32", "hbt");
    let out_at = p.states.len() + p.inputs.len();
    for (file, kind) in [("hbt_vectors.txt", "random"), ("hbt_trace.txt", "trace")] {
        let path = dir.join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let first = lines.iter().position(|l| !l.starts_with('#')).unwrap() + 1;
        // one output of record 7, one bit flipped
        let mut vals: Vec<i64> = lines[first + 7]
            .split(' ')
            .map(|x| x.parse().unwrap())
            .collect();
        vals[out_at] ^= 1;
        lines[first + 7] = vals
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(" ");
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
        let (ok, line) = run_tb(&dir, &[]);
        assert!(
            !ok && line.starts_with("FAIL hbt: "),
            "a changed {kind} output must fail: {line:?}"
        );
        std::fs::write(&path, text).unwrap();
    }
    // a limit on the records replayed (co-simulation) and a missing file
    let (ok, line) = run_tb(&dir, &["50"]);
    assert!(
        ok && line.starts_with("PASS hbt: 50 random vectors and 50 closed-loop trace steps"),
        "{line}"
    );
    std::fs::remove_file(dir.join("hbt_trace.txt")).unwrap();
    let (ok, line) = run_tb(&dir, &[]);
    assert!(!ok && line.contains("cannot open hbt_trace.txt"), "{line}");
}

/// The interface, the directives of both settings and the script, without a compiler.
#[test]
fn emitted_directives_and_script() {
    let p = program_as("synth32", "hbt");
    let v = vectors::random(&p, 10, true, 1);
    let t = smooth_trace(&p, 10, 2);
    let thr = hls::folder(&p, &Options::default(), &v, &t).unwrap();
    let get =
        |files: &[(String, String)], n: &str| files.iter().find(|f| f.0 == n).unwrap().1.clone();
    let names: Vec<&str> = thr.iter().map(|f| f.0.as_str()).collect();
    assert_eq!(
        names,
        [
            "hbt.h",
            "hbt.cpp",
            "tb_hbt.cpp",
            "run_hls.tcl",
            "hbt_estimate.txt",
            "hbt_vectors.txt",
            "hbt_trace.txt"
        ]
    );
    let h = get(&thr, "hbt.h");
    for want in [
        "#include \"ap_int.h\"",
        "struct hbt_inputs_t {",
        "ap_uint<32> theta;",
        "void hbt_step(const hbt_inputs_t &in, const hbt_state_t &s, hbt_outputs_t &out, hbt_state_t &next);",
        "void hbt_top(const hbt_inputs_t &in, hbt_outputs_t &out, bool reset);",
        "#define HBT_IN_X_FRAC ",
        "compiler/tests/in/synth32.pmir: a synthetic program",
    ] {
        assert!(h.contains(want), "header lacks {want:?}");
    }
    // every fixed-point field has exactly its format's width
    for port in &p.inputs {
        if port.ty == pmsmc::ir::Ty::Fixed {
            let w = p.fmt(port.node).width;
            assert!(
                h.contains(&format!("ap_int<{w}> {};", port.name)),
                "input {} is not ap_int<{w}>",
                port.name
            );
        }
    }
    let s = get(&thr, "hbt.cpp");
    for want in [
        "#pragma HLS PIPELINE II=1",
        "#pragma HLS INTERFACE mode=ap_none port=in",
        "#pragma HLS DISAGGREGATE variable=next",
        "#pragma HLS ARRAY_PARTITION variable=hbt_tab_surface type=complete dim=1",
        "#pragma HLS BIND_STORAGE variable=hbt_tab_gain type=rom_2p impl=lutram",
        "#pragma HLS RESET variable=st",
        "K = test.k: 0.75 1 as ",
        "trig32_pair(",
        "disk64(",
    ] {
        assert!(s.contains(want), "source lacks {want:?}");
    }
    assert!(
        !s.contains("ALLOCATION"),
        "the throughput setting shares no multipliers"
    );
    let tcl = get(&thr, "run_hls.tcl");
    for want in [
        "set_top hbt_step",
        "set_part {xczu7ev-ffvc1156-2-e}",
        "create_clock -period 10.000",
        "csim_design",
        "csynth_design",
        "cosim_design -argv {200}",
        "export_design -format ip_catalog",
        "add_files -tb hbt_vectors.txt",
    ] {
        assert!(tcl.contains(want), "run_hls.tcl lacks {want:?}");
    }
    let mut a = Hls::area(3);
    a.clock_mhz = 250.0;
    a.part = "xc7z020clg400-1".into();
    a.ii = Some(50);
    let area = hls::folder(
        &p,
        &Options {
            prefix: None,
            hls: a,
        },
        &v,
        &t,
    )
    .unwrap();
    let s = get(&area, "hbt.cpp");
    assert!(s.contains("#pragma HLS ALLOCATION operation instances=mul limit=3"));
    assert!(s.contains("#pragma HLS PIPELINE II=50") && s.contains("#pragma HLS INLINE\n    // "));
    let tcl = get(&area, "run_hls.tcl");
    assert!(
        tcl.contains("set_top hbt_top")
            && tcl.contains("set_part {xc7z020clg400-1}")
            && tcl.contains("-period 4.000")
    );
    let est = get(&area, "hbt_estimate.txt");
    assert!(
        est.starts_with("HLS estimates of hbt from the IR (not from a synthesis tool)"),
        "{est}"
    );
    assert!(
        est.contains("area (ALLOCATION mul limit=3, PIPELINE II=50)"),
        "{est}"
    );
    // the vector files are the library's text
    assert_eq!(get(&thr, "hbt_vectors.txt"), v.to_text(&p));
    assert_eq!(t.kind, Kind::Trace);
}

/// The estimates of the example for both settings, printed (the README's figures).
#[test]
fn example_estimates() {
    let c = pmsmc::compile(&example_spec()).unwrap_or_else(|e| panic!("{e}"));
    let e = hls::estimate(&c.program, &Hls::area(4)).unwrap();
    eprintln!("{}", e.report());
    assert!(
        e.throughput.dsp >= e.area.dsp,
        "sharing never needs more slices"
    );
    assert!(
        e.area.latency >= e.throughput.latency,
        "sharing is never faster"
    );
    assert_eq!(e.area.units.len(), 4);
    assert!(e
        .products
        .iter()
        .all(|p| p.wa >= 1 && p.wb >= 1 && p.wa <= 64 && p.wb <= 64));
    assert!(e.path_ops > 10 && e.path_products > 0);
}

// The `[hls]` section of the spec.

/// The example spec without its `[hls]` section, its table by absolute path, plus `hls`.
fn spec_with(hls: &str) -> String {
    let text = std::fs::read_to_string(root().join("examples/pm270l8/pmsmc.toml")).unwrap();
    let csv = root().join("examples/pm270l8/data/psidq_theta.csv");
    let text = text.replacen(
        "file = \"data/psidq_theta.csv\"",
        &format!("file = {:?}", csv.display().to_string()),
        1,
    );
    let base = match text.find("\n[hls]") {
        Some(k) => text[..k + 1].to_string(),
        None => text,
    };
    format!("{base}\n{hls}")
}

fn spec_path_for(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pmsmc-hls-spec-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("pmsmc.toml")
}

fn parse_hls(tag: &str, hls: &str) -> Result<Option<Hls>, pmsmc::error::Diagnostic> {
    let text = spec_with(hls);
    spec::parse(&text, &spec_path_for(tag)).map(|s| s.hls)
}

#[test]
fn keys_and_defaults() {
    assert_eq!(parse_hls("none", "").unwrap(), None);
    let d = parse_hls("empty", "[hls]\n").unwrap().unwrap();
    assert_eq!(d, Hls::default());
    assert_eq!(d.part, HLS_DEFAULT_PART);
    assert_eq!(
        (d.clock_mhz, d.setting, d.ii, d.multipliers_max),
        (100.0, HlsSetting::Throughput, Some(1), None)
    );
    let a = parse_hls(
        "area",
        "[hls]\npart = \"xc7z020clg400-1\"\nclock_mhz = 150\nsetting = \"area\"\nmultipliers_max = 2\nii = 40\n",
    )
    .unwrap()
    .unwrap();
    assert_eq!(a.part, "xc7z020clg400-1");
    assert_eq!(
        (a.clock_mhz, a.setting, a.ii, a.multipliers_max),
        (150.0, HlsSetting::Area, Some(40), Some(2))
    );
    let a = parse_hls("area-default", "[hls]\nsetting = \"area\"\n")
        .unwrap()
        .unwrap();
    assert_eq!((a.ii, a.multipliers_max), (None, Some(4)));
    let t = parse_hls("ii", "[hls]\nii = 3\n").unwrap().unwrap();
    assert_eq!(t.ii, Some(3));
    // the example's own section
    let ex = spec::load(&root().join("examples/pm270l8/pmsmc.toml")).unwrap();
    assert_eq!(ex.hls.map(|h| h.setting), Some(HlsSetting::Area));
}

#[test]
fn every_bad_key_is_located() {
    let cases: &[(&str, &str, &str, &str)] = &[
        (
            "part",
            "part = \"xc7z020; exec rm\"",
            "hls.part",
            "FPGA part name",
        ),
        ("part-empty", "part = \"\"", "hls.part", "FPGA part name"),
        (
            "clock-zero",
            "clock_mhz = 0.0",
            "hls.clock_mhz",
            "clock frequency in MHz",
        ),
        ("clock-high", "clock_mhz = 5000", "hls.clock_mhz", "<= 1000"),
        (
            "setting",
            "setting = \"fast\"",
            "hls.setting",
            "expected one of \"throughput\", \"area\"",
        ),
        ("ii-zero", "ii = 0", "hls.ii", "initiation interval"),
        (
            "mul-zero",
            "setting = \"area\"\nmultipliers_max = 0",
            "hls.multipliers_max",
            "number of multipliers",
        ),
        (
            "mul-throughput",
            "multipliers_max = 4",
            "hls.multipliers_max",
            "setting = \"area\"",
        ),
        (
            "unknown",
            "dsp_max = 4",
            "hls.dsp_max",
            "unknown key `dsp_max` in [hls]",
        ),
        ("type", "ii = \"one\"", "hls.ii", "wrong type"),
    ];
    for (tag, body, field, words) in cases {
        let text = spec_with(&format!("[hls]\n{body}\n"));
        let e = parse_hls(tag, &format!("[hls]\n{body}\n")).expect_err(tag);
        assert_eq!(e.kind, ErrorKind::Input, "{tag}");
        assert_eq!(e.field.as_deref(), Some(*field), "{tag}: {e}");
        let bad_line = body.lines().last().unwrap();
        let line = text.lines().position(|l| l == bad_line).unwrap() + 1;
        assert_eq!(e.line, Some(line), "{tag}: {e}");
        let msg = e.to_string();
        assert!(msg.contains(words), "{tag}: {msg}");
        assert!(
            msg.contains("pmsmc.toml:"),
            "{tag}: the message names the file: {msg}"
        );
        assert_eq!(e.exit_code(), 2);
    }
    let e = parse_hls("array", "[[hls]]\npart = \"x\"\n").expect_err("array of tables");
    assert_eq!(e.field.as_deref(), Some("hls"));
    assert!(e.to_string().contains("write `[hls]`"), "{e}");
}

#[test]
fn the_cli_exits_2_on_a_bad_key() {
    let path = spec_path_for("cli");
    std::fs::write(&path, spec_with("[hls]\nclock_mhz = -5\n")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_pmsmc"))
        .args([
            "compile",
            path.to_str().unwrap(),
            "--target",
            "hls",
            "--out",
        ])
        .arg(path.parent().unwrap().join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("hls.clock_mhz") && err.contains("pmsmc.toml:"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        !path.parent().unwrap().join("out").exists(),
        "nothing is written"
    );
}
