//! Back ends: each consumes a quantized [`Program`] and writes source code. They trust the
//! program (`quantize` checked it) and never re-derive formats or constants.
//!
//! Owns: what all printing back ends share. One walk of the IR, [`lir`] (fixed point for C,
//! Rust and HLS C++; single-precision float for the f32 C of [`cf32`]); one namer,
//! [`namer`] with the keyword lists of [`keywords`]; the C-family writers' shared pieces
//! (`writer.rs`); and here the comments that make every constant traceable. Must not: hold
//! a language's spelling (each back end's folder does).
//!
//! Each back end is a folder: `mod.rs` holds its `Options` and one entry function.

pub mod c;
pub mod cf32;
pub mod hls;
pub mod keywords;
pub mod lir;
pub mod namer;
pub mod rust;
pub mod verilog;
mod writer;

pub use namer::sanitize;

use crate::ir::*;

/// The label of node `v`'s locals: `n<index>_<name>` (unique, stable for a given program;
/// each back end's [`namer::Names`] makes the identifiers from it).
pub fn local_name(p: &Program, v: V) -> String {
    match &p.nodes[v].name {
        Some(n) => format!("n{v}_{}", sanitize(n)),
        None => format!("n{v}"),
    }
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

/// The traceability comment of a stored table (or of one of its arrays): name, unit, axes,
/// representation, storage formats, bytes, its error against the model, provenance.
pub fn table_comment(p: &Program, t: &Table, part: &str) -> String {
    let dims: Vec<String> = t
        .axes
        .iter()
        .map(|&a| format!("{} {}", p.axes[a].len, p.axes[a].name))
        .collect();
    let e = &t.error;
    let rel = |x: f64| {
        if e.max_abs > 0.0 {
            format!("{:.3} %", 100.0 * x / e.max_abs)
        } else {
            "-".to_string()
        }
    };
    let part = if part.is_empty() {
        String::new()
    } else {
        format!(" ({part})")
    };
    format!(
        "{}{part} [{}] over {}: {}; {}, {} bytes. Against the model: {:.3e} {} ({}) at the FEA samples, bound {:.3e} {} anywhere. {}",
        t.name,
        t.unit,
        dims.join(" x "),
        t.choice,
        crate::compress::storage_note(&t.repr),
        t.bytes(),
        e.node_max,
        t.unit,
        rel(e.node_max),
        e.bound,
        t.unit,
        t.doc
    )
}

/// A node for a comment of float code: op, name, unit, and where a constant comes from.
pub fn describe_plain(p: &Program, v: V) -> String {
    let n = &p.nodes[v];
    let mut s = format!("{} {}", n.op.mnemonic(), p.value_name(v));
    if !n.unit.is_empty() && n.unit != "1" {
        s.push_str(&format!(" [{}]", n.unit));
    }
    match &n.op {
        Op::Const(c) => s.push_str(&format!(
            ": {} = {c}",
            n.doc.as_deref().unwrap_or("constant")
        )),
        Op::Locate { axis, .. } => s.push_str(&format!(
            ": on axis {} ({} nodes)",
            p.axes[*axis].name, p.axes[*axis].len
        )),
        Op::Interp { table, .. } => s.push_str(&format!(": table {}", p.tables[*table].name)),
        _ => {}
    }
    s
}

/// What a node computes, for the comment above its statement: op, name, unit, format,
/// proven range and error bound.
pub fn describe(p: &Program, v: V) -> String {
    let n = &p.nodes[v];
    let head = format!("{} {}", n.op.mnemonic(), p.value_name(v));
    match (n.ty, n.fmt, n.info) {
        (Ty::Fixed, Some(f), Some(i)) => {
            let unit = if n.unit.is_empty() || n.unit == "1" {
                String::new()
            } else {
                format!(" {}", n.unit)
            };
            let c = match n.op {
                Op::Const(_) => format!(": {}", const_comment(p, v)),
                _ => String::new(),
            };
            format!(
                "{head}{c}:{unit} as {}, range [{:.6e}, {:.6e}], |err| <= {:.3e}",
                f.q(),
                i.lo,
                i.hi,
                i.err
            )
        }
        _ => match &n.op {
            Op::Locate { axis, .. } => {
                let a = &p.axes[*axis];
                format!("{head}: on axis {} ({} nodes)", a.name, a.len)
            }
            Op::Interp { table, .. } => format!("{head}: table {}", p.tables[*table].name),
            _ => head,
        },
    }
}

/// One-line description of a port or state field: unit, format, declared range, doc.
pub fn field_comment(p: &Program, v: V, lo: f64, hi: f64, doc: &str) -> String {
    let n = &p.nodes[v];
    if let Op::Status(cs) = &n.op {
        let names = status_flags(p);
        let bits: Vec<String> = names
            .iter()
            .enumerate()
            .map(|(k, f)| format!("bit {k} {f}"))
            .collect();
        return format!(
            "{doc}; status word of {} flags: {}",
            cs.len(),
            bits.join(", ")
        );
    }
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

/// An integer field: counts (ADC readings, encoder counts, compare values: unit `counts`,
/// 0 fraction bits) or a status word. Back ends give these plain integer types.
pub fn is_integer_field(p: &Program, v: V) -> bool {
    let n = &p.nodes[v];
    matches!(n.op, Op::Status(_))
        || (n.ty == Ty::Fixed && n.unit == "counts" && n.fmt.is_some_and(|f| f.frac == 0))
}

/// The flags of the status output, if the program has one: per bit, the name of the input
/// whose clamp sets it (bit `k` is the `k`-th entry).
pub fn status_flags(p: &Program) -> Vec<String> {
    for o in &p.outputs {
        if let Op::Status(cs) = &p.nodes[o.value].op {
            return cs
                .iter()
                .map(|&c| match p.nodes[c].op {
                    Op::Clamp { x, .. } => p
                        .inputs
                        .iter()
                        .find(|i| i.node == x)
                        .map(|i| i.name.clone())
                        .unwrap_or_else(|| p.value_name(x)),
                    _ => p.value_name(c),
                })
                .collect();
        }
    }
    vec![]
}
