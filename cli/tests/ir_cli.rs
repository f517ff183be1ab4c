//! `pmsmc ir`: a program in the IR's text form, from a spec (quantized, or before
//! quantize) or from a .pmir file; located errors with exit code 2.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use pmsmc::ir::text;

fn pmsmc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pmsmc"))
        .args(args)
        .output()
        .expect("run pmsmc")
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn example() -> PathBuf {
    root().join("examples/pm270l8/pmsmc.toml")
}

fn stdout(o: &Output) -> String {
    assert!(
        o.status.success(),
        "pmsmc failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout.clone()).unwrap()
}

/// The spec's quantized program, read back, is the library's; before quantize it is the
/// builder's, and quantizing that gives the same program.
#[test]
fn the_program_of_a_spec() {
    let c = pmsmc::compile(&example()).unwrap();
    let q = stdout(&pmsmc(&["ir", example().to_str().unwrap()]));
    assert_eq!(text::parse(&q).unwrap(), c.program);
    let snapshot = root().join("compiler/tests/out/ir/pm270.pmir");
    assert_eq!(
        q,
        std::fs::read_to_string(snapshot).unwrap(),
        "the snapshot of the example's program"
    );
    let b = stdout(&pmsmc(&[
        "ir",
        example().to_str().unwrap(),
        "--before-quantize",
    ]));
    let mut p = text::parse(&b).unwrap();
    assert!(p.nodes.iter().all(|n| n.fmt.is_none() && n.info.is_none()));
    assert!(b.starts_with("; ") && b.contains("; not quantized\n"));
    pmsmc::quantize::quantize(&mut p).unwrap();
    assert_eq!(p, c.program);
}

#[test]
fn out_writes_the_file() {
    let d = std::env::temp_dir().join(format!("pmsmc-cli-ir-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let file = d.join("angles.pmir");
    let input = root().join("compiler/tests/in/angles.pmir");
    let o = pmsmc(&[
        "ir",
        input.to_str().unwrap(),
        "--out",
        file.to_str().unwrap(),
    ]);
    assert!(stdout(&o).starts_with("wrote "));
    let written = std::fs::read_to_string(&file).unwrap();
    // the .pmir input is quantized: the snapshot of the back-end tests
    let snapshot = root().join("compiler/tests/out/ir/angles.pmir");
    assert_eq!(written, std::fs::read_to_string(snapshot).unwrap());
    // a folder is not a file name
    let o = pmsmc(&["ir", input.to_str().unwrap(), "--out", d.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    // a file test's `test` lines are skipped
    let ft = root().join("compiler/tests/filetests/arith.pmir");
    let t = stdout(&pmsmc(&["ir", ft.to_str().unwrap()]));
    assert!(t.contains("prefix=arith") && t.contains("; quantized\n"));
    let _ = std::fs::remove_dir_all(&d);
}

/// A malformed program: exit 2, the file, line and column on one line, nothing written.
#[test]
fn a_bad_program_is_located() {
    let d = std::env::temp_dir().join(format!("pmsmc-cli-irbad-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let src = std::fs::read_to_string(root().join("compiler/tests/in/angles.pmir")).unwrap();
    let k = src.lines().position(|l| l.starts_with("v6 = ")).unwrap();
    let bad: String = src
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == k {
                l.replace("sub v3, v5", "sub v3, v50")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let input = d.join("bad.pmir");
    std::fs::write(&input, bad).unwrap();
    let out = d.join("out.pmir");
    let o = pmsmc(&[
        "ir",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    let col = src.lines().nth(k).unwrap().find("v5").unwrap() + 1;
    assert!(
        err.contains(&format!("bad.pmir:{}:{col}: ", k + 1))
            && err.contains("`v50` is not defined above"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}
