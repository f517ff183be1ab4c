//! The f32 C back end: the same program as the fixed-point C (the same nodes, the same stored
//! tables, dequantized), computed in single-precision float. For parts with an FPU, and the
//! baseline the fixed-point step is measured against (`scripts/bench.sh`).
//!
//! Owns: the f32 API and the float helpers' C (templates `templates/c/f32_header.h`,
//! `templates/c/f32_source.c`): sine and cosine from a 64-sector table and a Taylor step (no
//! libm), the disk limit's `1/|v|` by a bit-level seed and three Newton steps (no division,
//! no square root). The step is the float flavour of the shared lowering
//! ([`crate::back::lir::lower_f32`]), printed by the C back end's printer. Must not: depend
//! on the formats `quantize` chose (only the tables' stored values).
//!
//! Accuracy: the float step approximates the same mathematics as the fixed-point one, so it
//! is checked against the f64 reference on the stored tables
//! (`tests/tests/f32_backend.rs`), not bit for bit.
//!
//! The API mirrors the fixed-point one: `foo_inputs_t`, `foo_outputs_t`, `foo_state_t` with
//! one `float` field per input, output and state (in engineering units; angles in rad), the
//! X-macros `FOO_INPUT_FIELDS(X)` etc. with `X(name, float, 0)`, `foo_reset` and `foo_step`.

use std::f64::consts::TAU;

use askama::Template;

use super::c::print::{c_float, comment, Printer};
use super::c::writer::{array, banner, base, CArray};
use super::c::{CFiles, Options};
use super::lir::{self, Helper, Pure};
use super::writer::{with_newline, Base};
use crate::error::{Diagnostic, Result};
use crate::ir::*;

/// One field of a struct.
struct F32Field {
    name: String,
    /// The field's comment.
    doc: String,
}

/// The inputs, outputs or state: the X-macro and the struct.
struct List {
    what: &'static str,
    macro_name: &'static str,
    type_name: &'static str,
    fields: Vec<F32Field>,
}

#[derive(Template)]
#[template(path = "c/f32_header.h", escape = "none")]
struct Header<'a> {
    banner: &'a str,
    guard: String,
    pf: &'a str,
    uc: &'a str,
    lists: Vec<List>,
}

/// The constants of the sine and cosine (float literals) and its table's name.
struct SinCos {
    per_rad: String,
    step: String,
    k24: String,
    k6: String,
    table: String,
}

#[derive(Template)]
#[template(path = "c/f32_source.c", escape = "none")]
struct Source<'a> {
    banner: &'a str,
    header_name: &'a str,
    pf: &'a str,
    uses_clamp: bool,
    uses_min: bool,
    uses_wrap: bool,
    uses_sincos: bool,
    uses_rsqrt: bool,
    sincos: SinCos,
    arrays: Vec<CArray>,
    reset: Vec<String>,
    body: Vec<String>,
}

/// Float values per initializer row.
const ROW: usize = 8;

fn fl(x: f64) -> String {
    c_float(x as f32)
}

/// Emit `p` as float C: the same two files as [`super::c::write`], with float fields.
pub fn write(p: &Program, opts: &Options) -> Result<CFiles> {
    let lir = lir::lower_f32(p)?;
    let helpers = ["clampf", "mini", "wrapf", "sincosf", "rsqrtf"];
    let b = base(p, lir, opts.prefix.as_deref(), &helpers, "f32 C back end")?;
    let header_name = format!("{}.h", b.pf);
    let source_name = format!("{}.c", b.pf);
    let render_err =
        |e: askama::Error| Diagnostic::internal(format!("f32 C back end: template: {e}"));
    let header = Header {
        banner: &file_banner(&b, &header_name, "the API"),
        guard: format!("{}_H", b.uc),
        pf: &b.pf,
        uc: &b.uc,
        lists: lists(&b),
    }
    .render()
    .map_err(render_err)?;
    let mut pr = Printer::new(&b);
    let body = pr.step_body("next state");
    let sincos = SinCos {
        per_rad: fl(64.0 / TAU),
        step: fl(TAU / 64.0),
        k24: fl(1.0 / 24.0),
        k6: fl(1.0 / 6.0),
        table: b
            .helper_array(lir::SECTOR_ARRAY)
            .map(|k| b.names.arrays[k].clone())
            .unwrap_or_default(),
    };
    let source = Source {
        banner: &file_banner(&b, &source_name, "the step"),
        header_name: &header_name,
        pf: &b.pf,
        uses_clamp: pr.pures.contains(&Pure::Clamp),
        uses_min: pr.pures.contains(&Pure::Min),
        uses_wrap: pr.pures.contains(&Pure::Wrap),
        uses_sincos: b.lir.helpers.contains(&Helper::SinCos),
        uses_rsqrt: pr.pures.contains(&Pure::Rsqrt),
        sincos,
        arrays: arrays(&b),
        reset: reset(&b),
        body,
    }
    .render()
    .map_err(render_err)?;
    Ok(CFiles {
        header: with_newline(header),
        header_name,
        source: with_newline(source),
        source_name,
    })
}

fn file_banner(b: &Base, file: &str, what: &str) -> String {
    banner(b.banner_lines(
        file,
        what,
        " (`pmsmc compile --numeric f32`)",
        "Single-precision float: the same program and stored tables as the fixed-point output, \
         in engineering units (angles in rad); no libm, no division. C99, stdint.h only."
            .to_string(),
    ))
}

/// The inputs, outputs and state, each field documented with its unit.
fn lists(b: &Base) -> Vec<List> {
    let p = b.p;
    let with_unit = |doc: &str, unit: &str| format!("{doc} [{unit}]");
    let field = |name: &String, doc: String| F32Field {
        name: name.clone(),
        doc: comment(&doc, ""),
    };
    let inputs = p
        .inputs
        .iter()
        .zip(&b.names.inputs)
        .map(|(i, n)| field(n, with_unit(&i.doc, i.unit)))
        .collect();
    let outputs = p
        .outputs
        .iter()
        .zip(&b.names.outputs)
        .map(|(o, n)| field(n, o.doc.clone()))
        .collect();
    let states = p
        .states
        .iter()
        .zip(&b.names.states)
        .map(|(s, n)| field(n, with_unit(&s.doc, s.unit)))
        .collect();
    let list = |what, macro_name, type_name, fields| List {
        what,
        macro_name,
        type_name,
        fields,
    };
    vec![
        list("input", "INPUT", "inputs", inputs),
        list("output", "OUTPUT", "outputs", outputs),
        list("state", "STATE", "state", states),
    ]
}

/// The arrays: the stored tables (dequantized) and the sine and cosine sectors.
fn arrays(b: &Base) -> Vec<CArray> {
    let p = b.p;
    (0..b.lir.arrays.len())
        .map(|k| {
            let a = &b.lir.arrays[k];
            let text = match a.table {
                Some(t) => {
                    let t = &p.tables[t];
                    let part = if a.part.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", a.part)
                    };
                    format!(
                        "{} [{}]: {}{part}, the stored values",
                        t.name, t.unit, t.choice
                    )
                }
                None => "cos, sin of 2 pi i / 64, i = 0..63".to_string(),
            };
            let lits = (0..a.values.len()).map(|i| c_float(a.float(i))).collect();
            array(b, k, &text, lits, ROW)
        })
        .collect()
}

fn reset(b: &Base) -> Vec<String> {
    let mut out: Vec<String> =
        b.p.states
            .iter()
            .zip(&b.names.states)
            .map(|(s, n)| format!("    s->{n} = {};", fl(s.init)))
            .collect();
    if out.is_empty() {
        out.push("    (void)s;".into());
    }
    out
}
