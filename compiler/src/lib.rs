//! pmsmc: compiles a PMSM finite-element behavior model and a controller spec into
//! fixed-point controllers (C, Rust), bit-exact against an exact interpreter.
//!
//! Pipeline: `spec` + `ingest` (front ends) -> `model` (f64 tables) -> `build` (IR) ->
//! `quantize` (ranges, formats, error bounds) -> `back` (C, Rust). `interp` is the oracle;
//! `reference` is the independent f64 controller and plant. See ARCHITECTURE.md.

pub mod back;
pub mod build_api;
pub mod compress;
pub mod controller;
pub mod error;
pub mod ingest;
pub mod interp;
pub mod ir;
pub mod model;
pub mod output;
pub mod progress;
pub mod quantize;
pub mod report;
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
pub fn compile_with(
    spec_path: &Path,
    edit: impl FnOnce(&mut spec::Spec) -> error::Result<()>,
) -> error::Result<Compiled> {
    compile_reporting(spec_path, edit, &progress::Silent)
}

/// [`compile_with`], reporting its stages and tables to `progress` as it goes (the CLI's
/// progress bar). With the environment variable `PMSMC_TIMING` set, each stage's end time
/// goes to stderr too.
pub fn compile_reporting(
    spec_path: &Path,
    edit: impl FnOnce(&mut spec::Spec) -> error::Result<()>,
    progress: &dyn progress::Progress,
) -> error::Result<Compiled> {
    let t0 = std::time::Instant::now();
    let timing = std::env::var_os("PMSMC_TIMING").is_some();
    let mark = |done: &str, next: Option<&str>| {
        if timing {
            eprintln!("timing: {done} at {:.3} s", t0.elapsed().as_secs_f64());
        }
        if let Some(n) = next {
            progress.event(progress::Event::Stage(n));
        }
    };
    progress.event(progress::Event::Stage("reading the tables"));
    let (spec, map, notes, model) = front(spec_path, edit, &mark)?;
    let mut program = controller::build_reporting(&spec, &model, progress).map_err(|e| {
        let key = e
            .field
            .clone()
            .unwrap_or_else(|| "target.table_bytes_max".to_string());
        spec.locate(e, &key)
    })?;
    mark("build (tables chosen)", Some("quantizing"));
    quantize_against_spec(&spec, &model, &mut program)?;
    mark("quantize", None);
    bounds_within_ranges(&spec, &model, &program)?;
    Ok(Compiled {
        spec,
        map,
        model,
        program,
        notes,
    })
}

/// The spec's program as the builder makes it, before `quantize` (no formats, ranges or
/// bounds yet): what `pmsmc ir --before-quantize` prints.
pub fn build_program(spec_path: &Path) -> error::Result<ir::Program> {
    let (spec, _, _, model) = front(spec_path, |_| Ok(()), &|_: &str, _: Option<&str>| {})?;
    controller::build(&spec, &model).map_err(|e| {
        let key = e
            .field
            .clone()
            .unwrap_or_else(|| "target.table_bytes_max".to_string());
        spec.locate(e, &key)
    })
}

/// The front ends: the spec (changed by `edit`), the tables, the behavior model, the gains
/// checked against it, and the notes (with the warning of a torque range beyond the map).
#[allow(clippy::type_complexity)]
fn front(
    spec_path: &Path,
    edit: impl FnOnce(&mut spec::Spec) -> error::Result<()>,
    mark: &dyn Fn(&str, Option<&str>),
) -> error::Result<(
    spec::Spec,
    model::FluxMap,
    Vec<error::Note>,
    model::BehaviorModel,
)> {
    let (mut spec, ingest_options) = spec::load_all(spec_path)?;
    edit(&mut spec)?;
    let (map, mut notes) = ingest::load(&spec, &ingest_options)?;
    mark("ingest", Some("deriving the behavior model"));
    let model = model::BehaviorModel::derive_with(&map, spec.pole_pairs, &spec.model)?;
    mark("model", Some("choosing the tables"));
    spec::check_gains(&spec, &model)?;
    spec::check_magnitudes(&spec, &model)?;
    notes.extend(spec::torque_reach(&spec, &model));
    Ok((spec, map, notes, model))
}

/// Quantize, with what quantize refuses because of the spec (an input-kind error) reported
/// against the spec: a budget that cannot be met names its key and line; a magnitude refusal
/// says the spec's numbers are too far apart. Anything else is a bug of the builder (exit 1).
fn quantize_against_spec(
    spec: &spec::Spec,
    model: &model::BehaviorModel,
    program: &mut ir::Program,
) -> error::Result<()> {
    quantize::quantize(program).map_err(|e| match (e.kind, &e.field) {
        (error::Kind::Input, Some(key)) => {
            let key = key.clone();
            spec.locate(e, &key)
        }
        (error::Kind::Input, None) => {
            let d = error::Diagnostic::input(format!(
                "{}; the spec's ranges, gains and machine constants are too far apart in magnitude \
                 for {}-bit fixed point (check their units)",
                e.message, spec.target.word_bits
            ))
            .file(&spec.path);
            // name the declared range whose magnitude causes it, where shrinking one helps
            match blame_range(spec, model, true, f64::INFINITY, |_| 0.0) {
                Some(key) => spec.locate(d, key),
                None => d,
            }
        }
        (error::Kind::Internal, _) => e,
    })
}

/// A bound larger than its output's whole range says nothing about the output: refused,
/// with the declared range whose magnitude drives it.
fn bounds_within_ranges(
    spec: &spec::Spec,
    model: &model::BehaviorModel,
    program: &ir::Program,
) -> error::Result<()> {
    let Some((name, bound, width, unit)) = worst_bound(program).filter(|w| w.1 > w.2) else {
        return Ok(());
    };
    let d = error::Diagnostic::input(format!(
        "the error bound of {name}, {bound:.3e} {unit}, is larger than its whole range ({width:.3e} {unit}): the fixed point \
         could not say anything about it; a declared range far beyond the machine's (check its magnitude and unit) \
         or a loose budget causes it"
    ))
    .file(&spec.path);
    let ratio = |p: &ir::Program| worst_bound(p).map_or(0.0, |w| w.1 / w.2);
    // blamed only where shrinking it at least halves the bound's share of the range
    Err(
        match blame_range(spec, model, false, 0.5 * bound / width, ratio) {
            Some(key) => spec.locate(d, key),
            None => d,
        },
    )
}

/// The output with a budget whose bound is the largest share of its range: (name, bound,
/// its range's width, unit); for a constant output (a range of zero width) its budget.
fn worst_bound(p: &ir::Program) -> Option<(String, f64, f64, &'static str)> {
    let bounds = quantize::bounds(p);
    p.outputs
        .iter()
        .enumerate()
        .filter_map(|(k, o)| {
            let budget = p.budget.of(bounds[k].budget)?;
            let i = p.info(o.value);
            let w = i.hi - i.lo;
            let scale = if w > 0.0 {
                w
            } else {
                budget.max(f64::MIN_POSITIVE)
            };
            Some((o.name.clone(), bounds[k].arithmetic, scale, bounds[k].unit))
        })
        .max_by(|a, b| (a.1 / a.2).total_cmp(&(b.1 / b.2)))
}

/// The declared range whose magnitude drives a refusal or a bound: each range shrunk
/// toward zero in turn (tenfold, then a millionfold) and the program rebuilt; `score` rates a program that
/// quantizes (lower is better); with `magnitude` a refusal of a budget (the magnitudes fit)
/// counts as 1, another refusal does not count. Only a key scoring at most `limit` is named. The key whose shrinking helps
/// most, or none.
fn blame_range(
    spec: &spec::Spec,
    model: &model::BehaviorModel,
    magnitude: bool,
    limit: f64,
    score: impl Fn(&ir::Program) -> f64,
) -> Option<&'static str> {
    // tenfold first; a range many orders too large (a unit slip) needs more
    for factor in [0.1, 1e-6] {
        if let Some(k) = blame_range_by(spec, model, &score, magnitude, limit, factor) {
            return Some(k);
        }
    }
    None
}

fn blame_range_by(
    spec: &spec::Spec,
    model: &model::BehaviorModel,
    score: &impl Fn(&ir::Program) -> f64,
    magnitude: bool,
    limit: f64,
    factor: f64,
) -> Option<&'static str> {
    let mut best: Option<(&'static str, f64)> = None;
    for key in [
        "ranges.speed_rpm",
        "ranges.torque_nm",
        "ranges.id_a",
        "ranges.iq_a",
    ] {
        let mut s = spec.clone();
        let r = match key {
            "ranges.speed_rpm" => &mut s.ranges.omega,
            "ranges.torque_nm" => &mut s.ranges.torque,
            "ranges.id_a" => &mut s.ranges.id,
            _ => &mut s.ranges.iq,
        };
        r.lo *= factor;
        r.hi *= factor;
        let Ok(mut p) = controller::build(&s, model) else {
            continue;
        };
        let v = match quantize::quantize(&mut p) {
            Ok(()) => score(&p),
            // for a magnitude refusal (`score` None), a budget refusal means the magnitudes fit
            Err(e) if magnitude && e.kind == error::Kind::Input && e.field.is_some() => 1.0,
            Err(_) => continue,
        };
        if best.is_none_or(|b| v < b.1) {
            best = Some((key, v));
        }
    }
    best.filter(|b| b.1 <= limit).map(|b| b.0)
}
