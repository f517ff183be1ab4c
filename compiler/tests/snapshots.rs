//! Snapshots of the generated code in naga's layout, and cppcheck on every kind of emitted
//! C and C++.
//!
//! Every program of `tests/in/*.pmir` (quantized) and the example spec
//! `examples/pm270l8/pmsmc.toml` (as `pm270`) is emitted by every back end into
//! `tests/out/<backend>/<name>.<ext>`: `ir/<name>.pmir` (the quantized program in the IR's
//! text form), `c/<name>.h` and `.c`, `rust/<name>.rs`, `hls/<name>.h`, `.cpp`, `_tb.cpp`,
//! `_run_hls.tcl` and `_estimate.txt`; each must equal its snapshot, and no other file may
//! be there, so every change to generated code shows in review. After an intended change:
//! `PMSMC_BLESS=1 cargo test -p pmsmc --test root snapshots`, and review the diff.
//!
//! cppcheck (`--enable=warning,style,performance,portability`) must find nothing in the
//! emitted C, the HLS C++ and its testbench, and the golden-vector harnesses. One check is
//! suppressed for the C: `ctuuninitvar`, whose cross-function analysis takes the step's frame
//! (a struct the step fills member by member before each out-of-line lookup reads those
//! members) for an uninitialized variable. Without cppcheck the test prints a notice and
//! passes, unless `CI` or `PMSMC_REQUIRE_CPPCHECK` is set.

use pmsmc_testkit as common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::example_spec;
use common::pmir::{self, program_as};
use pmsmc::back::{c, hls, rust};
use pmsmc::ir::{text, Program};

fn out_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/out")
}

fn example() -> pmsmc::Compiled {
    pmsmc::compile(&example_spec()).unwrap_or_else(|e| panic!("{e}"))
}

/// Every back end's files for `p`, under the names of `tests/out`.
fn outputs(name: &str, p: &Program, setting: pmsmc::spec::Hls) -> Vec<(PathBuf, String)> {
    let out = out_dir();
    let mut v = vec![(out.join(format!("ir/{name}.pmir")), text::print(p))];
    let f = c::write(p, &Default::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(f.header_name, format!("{name}.h"), "the prefix is the name");
    v.push((out.join(format!("c/{}", f.header_name)), f.header));
    v.push((out.join(format!("c/{}", f.source_name)), f.source));
    let r = rust::source(p, &Default::default()).unwrap_or_else(|e| panic!("{name}: {e}"));
    syn::parse_file(&r).unwrap_or_else(|e| panic!("{name}: the emitted Rust does not parse: {e}"));
    v.push((out.join(format!("rust/{name}.rs")), r));
    let opts = hls::Options {
        prefix: None,
        hls: setting,
    };
    let h = hls::write(p, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
    for (file, ext) in [
        (format!("{name}.h"), ".h"),
        (format!("{name}.cpp"), ".cpp"),
        (format!("tb_{name}.cpp"), "_tb.cpp"),
        ("run_hls.tcl".to_string(), "_run_hls.tcl"),
        (format!("{name}_estimate.txt"), "_estimate.txt"),
    ] {
        let t = h
            .get(&file)
            .unwrap_or_else(|| panic!("{name}: no HLS file {file}"));
        v.push((out.join(format!("hls/{name}{ext}")), t.to_string()));
    }
    v
}

#[test]
fn every_back_end_on_every_input() {
    let mut all = vec![];
    for name in pmir::names() {
        let p = pmir::program(&name);
        // the quantized program reads back as itself
        assert_eq!(text::parse(&text::print(&p)).unwrap(), p, "{name}");
        all.extend(outputs(&name, &p, pmsmc::spec::Hls::default()));
    }
    let c = example();
    assert_eq!(c.program.prefix, "pm270");
    all.extend(outputs(
        "pm270",
        &c.program,
        c.spec.hls.clone().unwrap_or_default(),
    ));
    common::snapshot::check_all(&all, Some(&out_dir()));
}

/// The example's quantized program (front ends, builder, quantize) reads back from its
/// snapshot exactly.
#[test]
fn the_example_program_reads_back_from_its_snapshot() {
    let c = example();
    let path = out_dir().join("ir/pm270.pmir");
    if common::snapshot::blessing() {
        return;
    }
    let p = pmir::parse_file(&path);
    assert!(
        p == c.program,
        "{} does not read back as the example's program (stale? PMSMC_BLESS=1)",
        path.display()
    );
}

fn cppcheck(lang: &str, files: &[PathBuf], dir: &Path, extra: &[&str]) {
    let std_flag = if lang == "c" {
        "--std=c99"
    } else {
        "--std=c++14"
    };
    let mut cmd = Command::new("cppcheck");
    cmd.args([
        std_flag,
        &format!("--language={lang}"),
        "--enable=warning,style,performance,portability",
        "--error-exitcode=1",
        "--quiet",
        "--inline-suppr",
    ])
    .args(extra)
    .arg(format!("-I{}", dir.display()))
    .args(files);
    let out = cmd.output().expect("run cppcheck");
    let report = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && report.trim().is_empty(),
        "cppcheck ({lang}) finds:\n{report}"
    );
}

#[test]
fn cppcheck_is_clean() {
    if !common::tools_available(
        &["cppcheck"],
        "PMSMC_REQUIRE_CPPCHECK",
        "the cppcheck run",
        "apt-get install cppcheck",
    ) {
        return;
    }
    let c = example();
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cppcheck");
    let _ = std::fs::remove_dir_all(&dir);
    // the C of the example and of the synthetic program (16- and 32-bit words), the harnesses
    let mut c_files = vec![];
    for (tag, p) in [
        ("example", c.program.clone()),
        ("w32", program_as("synth32", "cpc")),
        ("w16", program_as("synth16", "cpc")),
        ("angles", program_as("angles", "cpc")),
    ] {
        let d = dir.join(tag);
        let f = c::write(&p, &Default::default()).unwrap();
        common::write_c(&f, &d);
        c_files.push((d.clone(), vec![d.join(&f.source_name)]));
        if tag == "example" {
            let v = pmsmc::vectors::random(&p, 10, true, 1);
            for (name, text) in pmsmc::vectors::harness::files(&p, &v).unwrap() {
                std::fs::write(d.join(&name), text).unwrap();
                if name.ends_with(".c") {
                    c_files.last_mut().unwrap().1.push(d.join(name));
                }
            }
        }
    }
    for (d, files) in &c_files {
        cppcheck("c", files, d, &["--suppress=ctuuninitvar"]);
    }
    // the HLS C++ and testbench of the example (area) and of a synthetic program (throughput)
    for (tag, p, setting) in [
        (
            "hls_example",
            c.program.clone(),
            c.spec.hls.clone().unwrap_or_default(),
        ),
        (
            "hls_w32",
            program_as("synth32_m0", "cpc"),
            pmsmc::spec::Hls::default(),
        ),
    ] {
        let d = dir.join(tag);
        std::fs::create_dir_all(&d).unwrap();
        let h = hls::write(
            &p,
            &hls::Options {
                prefix: None,
                hls: setting,
            },
        )
        .unwrap();
        let mut files = vec![];
        for (name, text) in &h.files {
            std::fs::write(d.join(name), text).unwrap();
            if name.ends_with(".cpp") {
                files.push(d.join(name));
            }
        }
        cppcheck("c++", &files, &d, &[]);
    }
}
