//! Compiles the controller from `../pmsmc.toml` (and the FEA table file it names) into
//! `$OUT_DIR/pm270.rs`, which `src/lib.rs` includes. pmsmc tells cargo to rerun this only
//! when the spec or the tables change, and leaves the output untouched when it is the same.

fn main() {
    if let Err(e) = pmsmc::Build::new("../pmsmc.toml").compile() {
        eprintln!("{e}");
        std::process::exit(1);
    }
}
