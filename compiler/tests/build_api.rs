//! `pmsmc::Build` on the bundled example, as a build script would use it: the emitted
//! files, the rerun-if-changed directives for the spec and the table file, and an
//! unchanged second build that rewrites nothing.

use std::path::PathBuf;

#[test]
fn example_build_writes_rust_and_c_once() {
    let spec = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/pm270l8/pmsmc.toml");
    let dir = std::env::temp_dir().join(format!("pmsmc-build-example-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut b = pmsmc::Build::new(&spec);
    b.out_dir(&dir).emit_c(true).emit_rerun_if_changed(true);
    let mut cargo = vec![];
    let o = b.compile_with(&mut cargo).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<String> = o
        .files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["pm270.rs", "pm270.h", "pm270.c"]);
    assert_eq!(o.written, o.files);
    let rs = std::fs::read_to_string(dir.join("pm270.rs")).unwrap();
    assert!(rs.contains("pub mod pm270 {"));
    syn::parse_file(&rs).unwrap();
    let cargo = String::from_utf8(cargo).unwrap();
    let lines: Vec<&str> = cargo.lines().collect();
    assert_eq!(lines.len(), 2, "{cargo}");
    assert!(
        lines[0].starts_with("cargo:rerun-if-changed=") && lines[0].ends_with("pmsmc.toml"),
        "{cargo}"
    );
    assert!(
        lines[1].starts_with("cargo:rerun-if-changed=") && lines[1].ends_with("psidq_theta.csv"),
        "{cargo}"
    );
    for l in &lines {
        let path = l.trim_start_matches("cargo:rerun-if-changed=");
        assert!(std::path::Path::new(path).exists(), "{path} does not exist");
    }
    // Nothing changed: nothing is written.
    let o = b.compile_with(&mut std::io::sink()).unwrap();
    assert!(o.written.is_empty(), "{:?}", o.written);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn spec_error_is_a_diagnostic() {
    let dir = std::env::temp_dir().join(format!("pmsmc-build-missing-{}", std::process::id()));
    let e = pmsmc::Build::new("/nonexistent/pmsmc.toml")
        .out_dir(&dir)
        .compile_with(&mut std::io::sink())
        .unwrap_err();
    assert!(e.to_string().contains("pmsmc.toml"), "{e}");
    assert!(!dir.exists(), "nothing written on error");
}
