//! The programs of `compiler/tests/in/*.pmir`, the inputs of the back-end tests, read
//! through the IR's text parser (`pmsmc::ir::text`).
//!
//! Each file is one program (unquantized, as a builder would make it, or already
//! quantized); its prefix is its file name. [`program`] returns it quantized, the way every
//! back end reads it. The outputs emitted from them are the snapshots in
//! `compiler/tests/out/<backend>/<name>.<ext>` (`compiler/tests/snapshots.rs`).

use std::path::{Path, PathBuf};

use pmsmc::ir::Program;

/// `compiler/tests/in`.
pub fn dir() -> PathBuf {
    crate::root().join("compiler/tests/in")
}

/// The names of the programs (file stems), sorted.
pub fn names() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir())
        .unwrap_or_else(|e| panic!("{}: {e}", dir().display()))
        .filter_map(|e| {
            let p = e.ok()?.path();
            let stem = p.file_stem()?.to_string_lossy().into_owned();
            (p.extension()? == "pmir").then_some(stem)
        })
        .collect();
    names.sort();
    names
}

/// The program of a `.pmir` file as written (a panic names the file, line and column).
pub fn parse_file(path: &Path) -> Program {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    pmsmc::ir::text::parse(&text).unwrap_or_else(|e| panic!("{}", e.file(path)))
}

/// Whether `quantize` has run on `p` (every node has its proven range).
pub fn is_quantized(p: &Program) -> bool {
    p.nodes.iter().all(|n| n.info.is_some())
}

/// Program `name` of `compiler/tests/in`, quantized.
pub fn program(name: &str) -> Program {
    let path = dir().join(format!("{name}.pmir"));
    let mut p = parse_file(&path);
    assert_eq!(
        p.prefix,
        name,
        "{}: the prefix is the file's name",
        path.display()
    );
    if !is_quantized(&p) {
        pmsmc::quantize::quantize(&mut p).unwrap_or_else(|e| panic!("{}", e.file(&path)));
    }
    p
}

/// [`program`] with another symbol prefix (the emitted files and symbols are named by it).
pub fn program_as(name: &str, prefix: &str) -> Program {
    let mut p = program(name);
    p.prefix = prefix.to_string();
    p
}
