//! Front ends: FEA and measured tables on disk into the model's [`FluxMap`], checked against
//! physics.
//!
//! Owns: reading table files (`csv.rs`; `femag.rs` for FEMAG result files; `arrays.rs` for
//! MATLAB .mat and JSON), unit conversion to SI, the inductance form (converted to flux),
//! (I, beta) grids (`polar.rs`, resampled onto (id, iq)), the format-independent grid checks in
//! `grid.rs` (jitter snapping, uniform axes, angle order and wrap, the repeated period-end
//! position, duplicate operating points, missing nodes) and the physical checks in `checks.rs`
//! (flux magnitude, the torque identity, positive definite incremental inductance, declared
//! ranges against the grid, and the documented repairs). Must not: derive tables (that is
//! [`crate::model::BehaviorModel::derive`]) or know about the IR.
//!
//! Every problem is a [`Diagnostic`] naming the table file, the 1-based line and column and the
//! column name (or the spec key, for a mapping problem). Findings that do not stop compilation
//! (snapped jitter, a dropped repeated position, a resolved duplicate, a repair, every
//! assumption made) are [`Note`]s.

mod angles;
mod arrays;
mod checks;
mod csv;
mod curves;
mod femag;
mod grid;
mod json;
mod mat;
mod open_step;
mod polar;

use crate::error::{Diagnostic, Note, Result};
use crate::model::{FluxMap, Source};
use crate::spec::{
    BetaConvention, Currents, IngestOptions, Spec, TableFormat, TableSource, Values,
};
use femag::Layout;

pub use femag::{parse as parse_femag, FemagPoint, FemagRun, RunKind, Summary, SummaryRow};

/// The largest table file read, bytes.
pub const MAX_TABLE_BYTES: u64 = 256 << 20;

/// Read the tables of `spec` into a flux map, check them against physics and against the
/// declared ranges, and return the notes about what was adjusted or assumed.
pub fn load(spec: &Spec, opts: &IngestOptions) -> Result<(FluxMap, Vec<Note>)> {
    let (map, mut notes, lines) = load_checked(&spec.tables, opts, spec.pole_pairs)?;
    checks::ranges(spec, opts, &map, &lines, &mut notes)?;
    Ok((map, notes))
}

/// Read the tables named by `src` into a flux map, with the notes about what was adjusted.
/// `pole_pairs` converts a mechanical angle column to electrical. The default options of
/// [`IngestOptions::from_source`] apply (a flux map in (id, iq), every check at its default).
pub fn load_flux_map(src: &TableSource, pole_pairs: u32) -> Result<(FluxMap, Vec<Note>)> {
    load_with(src, &IngestOptions::from_source(src), pole_pairs)
}

/// [`load_flux_map`] with explicit options (no check of declared ranges: that needs the spec).
pub fn load_with(
    src: &TableSource,
    opts: &IngestOptions,
    pole_pairs: u32,
) -> Result<(FluxMap, Vec<Note>)> {
    load_checked(src, opts, pole_pairs).map(|(m, n, _)| (m, n))
}

fn read_limited(file: &std::path::Path) -> Result<Vec<u8>> {
    use std::io::Read;
    let cannot = |e: std::io::Error| {
        Diagnostic::input(format!("cannot read the table file: {e}")).file(file)
    };
    let f = std::fs::File::open(file).map_err(cannot)?;
    let mut bytes = Vec::new();
    f.take(MAX_TABLE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > MAX_TABLE_BYTES {
        return Err(Diagnostic::input(format!(
            "the table file is larger than {} MiB; pmsmc reads tables of at most that size",
            MAX_TABLE_BYTES >> 20
        ))
        .file(file));
    }
    Ok(bytes)
}

/// Read, assemble, convert, resample and check; the map with the file line of every node.
fn load_checked(
    src: &TableSource,
    opts: &IngestOptions,
    pole_pairs: u32,
) -> Result<(FluxMap, Vec<Note>, Vec<usize>)> {
    let bytes = read_limited(&src.file)?;
    process(src, opts, pole_pairs, &bytes)
}

fn process(
    src: &TableSource,
    opts: &IngestOptions,
    pole_pairs: u32,
    bytes: &[u8],
) -> Result<(FluxMap, Vec<Note>, Vec<usize>)> {
    let mut notes = Vec::new();
    let polar_layout = || match &opts.currents {
        Currents::Dq { .. } => Layout::Dq,
        Currents::Polar { .. } => {
            Layout::Polar(opts.polar.convention.unwrap_or(BetaConvention::FromQ))
        }
    };
    let (mut table, layout) = match src.format {
        TableFormat::Csv => (csv::read(src, opts, pole_pairs, bytes)?, polar_layout()),
        TableFormat::Femag => femag::read(src, opts, pole_pairs, bytes, &mut notes)?,
        TableFormat::Mat => (
            arrays::read_mat(src, opts, pole_pairs, bytes)?,
            polar_layout(),
        ),
        TableFormat::Json => (
            arrays::read_json(src, opts, pole_pairs, bytes)?,
            polar_layout(),
        ),
    };
    if table.rows.len() > MAX_ROWS {
        return Err(Diagnostic::input(format!(
            "the table has {} rows, more than {MAX_ROWS}",
            table.rows.len()
        ))
        .file(&src.file));
    }
    let source = Source {
        file: src.file.clone(),
        rows: table.rows.len(),
        fnv64: fnv1a64(bytes),
    };
    if let Values::Inductance { .. } = &opts.values {
        checks::inductance_to_flux(src, opts, &mut table, &mut notes)?;
    }
    theta_note(src, pole_pairs, &mut notes);
    let (mut map, lines, resampled) = match layout {
        Layout::Dq => {
            if let (TableFormat::Femag, Some(_)) = (src.format, &opts.polar.resample) {
                return Err(Diagnostic::input(
                    "tables.resample applies to a run over current amplitude and angle (an ldq \
                     run); this FEMAG file is a psid-q run, already on an (id, iq) grid: remove \
                     tables.resample",
                )
                .file(&src.file)
                .field("tables.resample"));
            }
            let a = grid::assemble(
                src,
                opts,
                table,
                source,
                [grid::ID_AXIS, grid::IQ_AXIS],
                [src.snap_current, src.snap_current],
                pole_pairs,
            )?;
            notes.extend(a.notes);
            (a.map, a.lines, false)
        }
        Layout::Polar(convention) => {
            let mut a = grid::assemble(
                src,
                opts,
                table,
                source,
                [polar::I_AXIS, polar::BETA_AXIS],
                [src.snap_current, src.snap_angle],
                pole_pairs,
            )?;
            notes.append(&mut a.notes);
            // A current amplitude is not negative: an I axis fitted to start a hair below
            // zero (the no-load run's phase currents are zero to the file's digits, the fit's
            // rounding is not) starts at zero.
            if a.map.id.start < 0.0 && a.map.id.start.abs() <= 1e-2 * src.snap_current {
                a.map.id.start = 0.0;
            }
            let (m, l) = polar::resample(
                src,
                &a.map,
                &a.lines,
                convention,
                opts.polar.resample.as_ref(),
                pole_pairs,
                opts,
                &mut notes,
            )?;
            (m, l, true)
        }
    };
    checks::physical(
        src, opts, pole_pairs, resampled, &mut map, &lines, &mut notes,
    )?;
    Ok((map, notes, lines))
}

/// The note on the rotor angle column: its frame and offset, or that there is none.
fn theta_note(src: &TableSource, pole_pairs: u32, notes: &mut Vec<Note>) {
    if let (Some(t), false) = (&src.columns.theta, src.format == TableFormat::Femag) {
        let frame = match src.columns.theta_frame {
            crate::spec::AngleFrame::Electrical => "electrical".to_string(),
            crate::spec::AngleFrame::Mechanical => {
                format!("mechanical (times machine.pole_pairs = {pole_pairs})")
            }
        };
        notes.push(Note {
            file: Some(src.file.clone()),
            line: None,
            message: format!(
                "assumed: rotor angle `{}` in {} is {frame}, plus offset_deg = {} electrical \
                 deg, in the frame of the tables (d axis where the file has it)",
                t.name,
                t.unit,
                grid::g(src.columns.theta_offset.to_degrees())
            ),
        });
    } else if src.columns.theta.is_none() {
        notes.push(Note {
            file: Some(src.file.clone()),
            line: None,
            message: "assumed: no rotor angle column, so a 2-D map without position dependence"
                .to_string(),
        });
    }
}

/// The most rows a table may have.
pub const MAX_ROWS: usize = 4_000_000;

/// FNV-1a, 64 bit, of `bytes` (names the exact input in emitted code).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Parse table bytes with the front end of `src.format` and assemble and check them, without
/// reading a file: for fuzzing and property tests. Never panics.
pub fn parse_bytes(
    src: &TableSource,
    opts: &IngestOptions,
    pole_pairs: u32,
    bytes: &[u8],
) -> Result<(FluxMap, Vec<Note>)> {
    process(src, opts, pole_pairs, bytes).map(|(m, n, _)| (m, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_reference_values() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
