//! Emitted C built with the line-protocol harness `targets/host/harness.c`, and run.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use pmsmc::back::c::CFiles;

/// The flags of the sanitized build (clang).
pub const SANITIZE: &[&str] = &["-fsanitize=undefined,integer", "-fno-sanitize-recover=all"];

/// Write the files to `dir` (made afresh) and build the harness with `cc`, the strict
/// flags and `flags`. Returns the harness binary.
pub fn build(files: &CFiles, dir: &Path, cc: &str, flags: &[&str]) -> PathBuf {
    let defines = crate::write_c(files, dir);
    let exe = dir.join("harness");
    let mut c = Command::new(cc);
    c.args(crate::STRICT_C)
        .args(flags)
        .args(&defines)
        .arg("-I")
        .arg(dir)
        .arg(crate::root().join("targets/host/harness.c"))
        .arg(dir.join(&files.source_name))
        .arg("-o")
        .arg(&exe);
    crate::run(&mut c, &format!("{cc} {}", dir.display()));
    exe
}

/// The compilers to build with: `gcc -O2`, and clang with the sanitizers where it is there
/// (a notice when it is not; a panic when `CI` or `PMSMC_REQUIRE_CLANG` is set).
pub fn compilers(what: &str) -> Vec<(&'static str, Vec<&'static str>)> {
    let mut v = vec![("gcc", vec!["-O2"])];
    if crate::tools_available(
        &["clang"],
        "PMSMC_REQUIRE_CLANG",
        &format!("the sanitizer run of {what}"),
        "apt-get install clang libclang-rt-14-dev",
    ) {
        v.push(("clang", [&["-O1", "-g"], SANITIZE].concat()));
    }
    v
}

/// Feed `input` (commands) to the harness on stdin; its answers.
pub fn run(exe: &Path, input: String, what: &str) -> String {
    let mut child = Command::new(exe)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: cannot start the harness: {e}"));
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || stdin.write_all(input.as_bytes()));
    let out = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(
        out.status.success(),
        "{what}: harness failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}
