//! Front ends: FEA tables on disk into the model's [`FluxMap`].
//!
//! Owns: reading table files (today CSV; FEMAG result files and MATLAB .mat would be new
//! siblings of `csv.rs`), unit conversion to SI, and the format-independent grid checks in
//! `grid.rs` (jitter snapping, uniform axes, angle order and wrap, the repeated period-end
//! position, duplicate operating points, missing nodes). Must not: derive tables (that is
//! [`crate::model::BehaviorModel::derive`]) or know about the IR.
//!
//! Every problem is a [`Diagnostic`] naming the table file, the 1-based line and column and the
//! column name (or the spec key, for a mapping problem). Findings that do not stop compilation
//! (snapped jitter, a dropped repeated position, a resolved duplicate) are [`Note`]s.

mod csv;
mod grid;

use crate::error::{Diagnostic, Note, Result};
use crate::model::{FluxMap, Source};
use crate::spec::{TableFormat, TableSource};

/// Read the tables named by `src` into a flux map, with the notes about what was adjusted.
/// `pole_pairs` converts a mechanical angle column to electrical.
pub fn load_flux_map(src: &TableSource, pole_pairs: u32) -> Result<(FluxMap, Vec<Note>)> {
    let bytes = std::fs::read(&src.file).map_err(|e| {
        Diagnostic::input(format!("cannot read the table file: {e}")).file(&src.file)
    })?;
    let table = match src.format {
        TableFormat::Csv => csv::read(src, pole_pairs, &bytes)?,
    };
    let source = Source {
        file: src.file.clone(),
        rows: table.rows.len(),
        fnv64: fnv1a64(&bytes),
    };
    grid::assemble(src, table, source)
}

/// FNV-1a, 64 bit, of `bytes` (names the exact input in emitted code).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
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
