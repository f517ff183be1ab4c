#![allow(dead_code)]
//! Shared by the fuzz targets: the example specs' table sources, loaded once.

use pmsmc::spec::{IngestOptions, TableFormat, TableSource};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn load(spec: &str) -> (TableSource, IngestOptions) {
    let (s, o) = pmsmc::spec::load_all(&root().join(spec)).expect("the example spec loads");
    (s.tables, o)
}

/// The PM270L8 CSV mapping.
pub fn csv() -> &'static (TableSource, IngestOptions) {
    static S: OnceLock<(TableSource, IngestOptions)> = OnceLock::new();
    S.get_or_init(|| load("examples/pm270l8/pmsmc.toml"))
}

/// The PM270L8 FEMAG source.
pub fn femag() -> &'static (TableSource, IngestOptions) {
    static S: OnceLock<(TableSource, IngestOptions)> = OnceLock::new();
    S.get_or_init(|| load("examples/pm270l8/pmsmc-femag.toml"))
}

/// The Baldor mapping read as `format` with the variable names of
/// compiler/tests/fixtures/formats/baldor_grid.mat.
pub fn arrays(format: TableFormat) -> (TableSource, IngestOptions) {
    let (mut src, _) = load("examples/baldor/pmsmc.toml");
    src.format = format;
    src.columns.psi_d.name = "psi_d".into();
    src.columns.psi_q.name = "psi_q".into();
    let opts = IngestOptions::from_source(&src);
    (src, opts)
}

/// Every error on fuzzed input must be an input error on one line.
pub fn check(r: pmsmc::error::Result<(pmsmc::model::FluxMap, Vec<pmsmc::error::Note>)>) {
    if let Err(d) = r {
        assert_eq!(d.kind, pmsmc::error::Kind::Input, "{d}");
        assert!(!d.to_string().contains('\n'), "{d}");
    }
}
