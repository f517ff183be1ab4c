//! Back ends: each consumes a quantized [`Program`] and writes source code. They trust the
//! program (`quantize` checked it) and never re-derive formats or constants.
//!
//! Each back end is a folder: `mod.rs` holds its `Options` and one entry function. What all
//! back ends share (names, the comments that make every constant traceable) is here.

pub mod c;
pub mod rust;

use crate::ir::*;

/// A C/Rust identifier for node `v`: `n<index>_<name>` (unique, stable for a given program).
pub fn local_name(p: &Program, v: V) -> String {
    match &p.nodes[v].name {
        Some(n) => format!("n{v}_{}", sanitize(n)),
        None => format!("n{v}"),
    }
}

/// Lower-case identifier characters only.
pub fn sanitize(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect()
}

/// The traceability comment of a constant node: provenance, engineering value, unit,
/// format, raw value and relative quantization error, e.g.
/// `R = machine.resistance_ohm: 0.03 ohm as Q-5.36 = 2061584302 (-1.2e-9 %)`.
pub fn const_comment(p: &Program, v: V) -> String {
    let n = &p.nodes[v];
    let Op::Const(c) = n.op else {
        return String::new();
    };
    let f = p.fmt(v);
    let raw = f.quantize(c);
    let rel = if c != 0.0 {
        (f.to_f64(raw) - c) / c * 100.0
    } else {
        0.0
    };
    format!(
        "{}: {} {} as {} = {} ({:+.2e} %)",
        n.doc.as_deref().unwrap_or("constant"),
        c,
        n.unit,
        f.q(),
        raw,
        rel
    )
}

/// The traceability comment of a table: provenance, format, size, quantization error.
pub fn table_comment(p: &Program, t: &Table) -> String {
    let TableRepr::Grid { values, fmt, raw } = &t.repr;
    let f = fmt.expect("quantized");
    let qerr = values
        .iter()
        .zip(raw)
        .map(|(&v, &r)| (f.to_f64(r) - v).abs())
        .fold(0.0, f64::max);
    let dims: Vec<String> = t
        .axes
        .iter()
        .map(|&a| format!("{} {}", p.axes[a].len, p.axes[a].name))
        .collect();
    format!(
        "{} [{}], {} x {} = {} values as {} ({} bytes); max quantization error {:.3e} {}. {}",
        t.name,
        t.unit,
        dims.join(" x "),
        "",
        values.len(),
        f.q(),
        t.bytes(),
        qerr,
        t.unit,
        t.doc
    )
    .replace(" x  = ", " = ")
}

/// One-line description of a port or state field: unit, format, declared range, doc.
pub fn field_comment(p: &Program, v: V, lo: f64, hi: f64, doc: &str) -> String {
    let n = &p.nodes[v];
    match n.ty {
        Ty::Angle => format!("{doc}; binary angle, 2^32 = one electrical revolution"),
        _ => {
            let f = p.fmt(v);
            format!(
                "{doc}; {} as {} (LSB {:.3e} {}), range [{}, {}]",
                n.unit,
                f.q(),
                f.lsb(),
                n.unit,
                lo,
                hi
            )
        }
    }
}
