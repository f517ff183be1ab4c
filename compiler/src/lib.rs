//! pmsmc: compiles a PMSM finite-element behavior model and a controller spec into
//! fixed-point controllers (C, Rust), bit-exact against an exact interpreter.
//!
//! Pipeline: `spec` + `ingest` (front ends) -> `model` (f64 tables) -> `build` (IR) ->
//! `quantize` (ranges, formats, error bounds) -> `back` (C, Rust). `interp` is the oracle;
//! `reference` is the independent f64 controller and plant. See ARCHITECTURE.md.

pub mod back;
pub mod build;
pub mod build_api;
pub mod compress;
pub mod error;
pub mod ingest;
pub mod interp;
pub mod ir;
pub mod model;
pub mod plant;
pub mod output;
pub mod quantize;
pub mod reference;
pub mod scenario;
pub mod report;
pub mod sim;
pub mod spec;
pub mod vectors;

pub use build_api::Build;

use std::path::Path;

/// Everything compiled from one spec: the spec, the behavior model, the quantized program
/// and the notes the front end reported.
#[derive(Clone, Debug)]
pub struct Compiled {
    pub spec: spec::Spec,
    /// The FEA data as the front end read it (the plant's input).
    pub map: model::FluxMap,
    pub model: model::BehaviorModel,
    pub program: ir::Program,
    pub notes: Vec<error::Note>,
}

/// Load a spec, ingest its tables, build and quantize the controller program.
pub fn compile(spec_path: &Path) -> error::Result<Compiled> {
    compile_with(spec_path, |_| Ok(()))
}

/// [`compile`] with the loaded spec changed by `edit` first (tools that compile one spec
/// for several targets: the benchmark).
pub fn compile_with(spec_path: &Path, edit: impl FnOnce(&mut spec::Spec) -> error::Result<()>) -> error::Result<Compiled> {
    let t0 = std::time::Instant::now();
    let timing = std::env::var_os("PMSMC_TIMING").is_some();
    let mark = |what: &str| {
        if timing {
            eprintln!("timing: {what} at {:.3} s", t0.elapsed().as_secs_f64());
        }
    };
    let (mut spec, ingest_options) = spec::load_all(spec_path)?;
    edit(&mut spec)?;
    let (map, notes) = ingest::load(&spec, &ingest_options)?;
    mark("ingest");
    let model = model::BehaviorModel::derive_with(
        &map,
        spec.pole_pairs,
        &model::ModelOptions {
            fit_tolerance: spec.model.fit_tolerance,
        },
    )?;
    mark("model");
    spec::check_gains(&spec, &model)?;
    let mut program = build::build(&spec, &model);
    mark("build (tables chosen)");
    if let Some(max) = spec.target.table_bytes_max {
        if program.table_bytes() > max {
            let d = error::Diagnostic::input(format!(
                "the tables need {} bytes within budget.tables_percent = {} %, more than target.table_bytes_max = {max}; raise the limit or the table budget",
                program.table_bytes(),
                100.0 * spec.budget.tables
            ))
            .file(&spec.path)
            .field("target.table_bytes_max");
            return Err(match spec::key_line(&spec.path, "target.table_bytes_max") {
                Some(l) => d.line(l),
                None => d,
            });
        }
    }
    // What quantize refuses because of the spec (an input-kind error) is reported against
    // the spec: a budget that cannot be met names its key and line; a magnitude refusal says
    // the spec's numbers are too far apart. Anything else is a bug of the builder (exit 1).
    quantize::quantize(&mut program).map_err(|e| match (e.kind, &e.field) {
        (error::Kind::Input, Some(key)) => {
            let line = spec::key_line(&spec.path, key);
            let d = e.clone().file(&spec.path);
            match line {
                Some(l) => d.line(l),
                None => d,
            }
        }
        (error::Kind::Input, None) => error::Diagnostic::input(format!(
            "{}; the spec's ranges, gains and machine constants are too far apart in magnitude \
             for {}-bit fixed point (check their units)",
            e.message, spec.target.word_bits
        ))
        .file(&spec.path),
        (error::Kind::Internal, _) => e,
    })?;
    Ok(Compiled {
        spec,
        map,
        model,
        program,
        notes,
    })
}
