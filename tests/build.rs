//! Compiles the bundled example spec to C with pmsmc and builds it with `cc`, so the
//! differential tests can call the emitted C through FFI.

use std::path::PathBuf;

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("..");
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    // the example (dq interface), its drop-in variant (counts in, compare values out), and
    // the example for a core without a 64-bit multiply, and the high-speed example with the
    // d-axis-first voltage limit
    for (spec, lib) in [
        ("examples/pm270l8/pmsmc.toml", "pm270_c"),
        ("examples/pm270l8/drive.toml", "pm270drive_c"),
        ("tests/specs/pm270_m0.toml", "pm270m0_c"),
        ("tests/specs/highspeed_dfirst.toml", "pm270df_c"),
    ] {
        let spec = root.join(spec);
        let c = match pmsmc::compile(&spec) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(1);
            }
        };
        for f in c.spec.inputs() {
            println!("cargo:rerun-if-changed={}", f.display());
        }
        let files = pmsmc::back::c::write(&c.program, &Default::default()).unwrap_or_else(|e| {
            eprintln!("{e}");
            std::process::exit(1);
        });
        std::fs::write(out.join(&files.header_name), &files.header).unwrap();
        std::fs::write(out.join(&files.source_name), &files.source).unwrap();
        cc::Build::new()
            .file(out.join(&files.source_name))
            .include(&out)
            .flag_if_supported("-std=c99")
            .warnings(true)
            .opt_level(2)
            .compile(lib);
    }
}
