//! The JSON table reader (through `serde_json`), behind the `json` feature: the named
//! numeric arrays of a file's top-level object, for the array front end (`arrays.rs`).
//!
//! Owns: the shape of nested arrays (rectangular, numbers only). Must not: map arrays to
//! columns.

use super::arrays::NamedArray;
use crate::error::{Diagnostic, Result};

/// The numeric arrays of a JSON object (`{"id_A": [...], "psi_d_Vs": [[...], ...], ...}`).
#[cfg(feature = "json")]
pub(crate) fn arrays(file: &std::path::Path, bytes: &[u8]) -> Result<Vec<NamedArray>> {
    let v: serde_json::Value = serde_json::from_slice(bytes).map_err(|e| {
        Diagnostic::input(format!("cannot read the file as JSON: {e}"))
            .file(file)
            .at(e.line().max(1), e.column().max(1))
    })?;
    let serde_json::Value::Object(obj) = v else {
        return Err(Diagnostic::input(
            "expected a JSON object whose members are the named arrays (e.g. {\"id_A\": [...], \
             \"psi_d_Vs\": [[...]]})",
        )
        .file(file)
        .line(1));
    };
    let mut out = Vec::new();
    for (name, val) in obj {
        let mut dims = Vec::new();
        let mut data = Vec::new();
        // Non-numeric members are not arrays of the map: skip them (metadata), unless mapped.
        if shape(&val, 0, &mut dims).is_err() {
            out.push(NamedArray {
                name: format!("{name}\u{0}not numeric"),
                dims: vec![],
                data: vec![],
                column_major: false,
            });
            continue;
        }
        flatten(&val, &mut data);
        if dims.is_empty() {
            dims.push(1);
        }
        out.push(NamedArray {
            name,
            dims,
            data,
            column_major: false,
        });
    }
    Ok(out)
}

/// The dimensions of a rectangular nested array of numbers.
#[cfg(feature = "json")]
fn shape(
    v: &serde_json::Value,
    depth: usize,
    dims: &mut Vec<usize>,
) -> std::result::Result<(), ()> {
    match v {
        serde_json::Value::Number(_) => {
            if depth < dims.len() {
                return Err(());
            }
            Ok(())
        }
        serde_json::Value::Array(items) => {
            if depth == dims.len() {
                dims.push(items.len());
            } else if dims.get(depth) != Some(&items.len()) {
                return Err(());
            }
            for it in items {
                shape(it, depth + 1, dims)?;
            }
            if items.is_empty() {
                return Err(());
            }
            Ok(())
        }
        _ => Err(()),
    }
}

#[cfg(feature = "json")]
fn flatten(v: &serde_json::Value, out: &mut Vec<f64>) {
    match v {
        serde_json::Value::Number(n) => out.push(n.as_f64().unwrap_or(f64::NAN)),
        serde_json::Value::Array(items) => items.iter().for_each(|x| flatten(x, out)),
        _ => {}
    }
}

/// Without the `json` feature: an input error that says how to get it.
#[cfg(not(feature = "json"))]
pub(crate) fn arrays(file: &std::path::Path, _bytes: &[u8]) -> Result<Vec<NamedArray>> {
    Err(Diagnostic::input(
        "this build of pmsmc reads no JSON table files: enable the `json` feature of the pmsmc crate \
         (features = [\"json\"]; the pmsmc command line has it), or export the tables as CSV",
    )
    .file(file)
    .field("tables.format"))
}
