//! Compiles the controllers from `../pmsmc.toml` (dq interface) and `../drive.toml` (counts
//! in, compare values out), with the FEA table file they name, into `$OUT_DIR/pm270.rs` and
//! `$OUT_DIR/pm270drive.rs`, which `src/lib.rs` and `src/drive.rs` include. pmsmc tells cargo
//! to rerun this only when a spec or the tables change, and leaves an output untouched when
//! it is the same.

fn main() {
    for spec in ["../pmsmc.toml", "../drive.toml"] {
        if let Err(e) = pmsmc::Build::new(spec).compile() {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
}
