//! The `pmsmc check` summary: grid, ranges, formats, table bytes, error bounds.
//!
//! Owns: formatting what the compiler knows about a compiled spec for a person. Must not:
//! compute anything the IR or the analysis does not already hold.

use crate::ir::*;
use crate::Compiled;
use std::fmt::Write;

/// Counts of the arithmetic a step performs (for the summary).
pub fn op_counts(p: &Program) -> Vec<(&'static str, usize)> {
    let mut names: Vec<&'static str> = vec![];
    let mut counts: Vec<usize> = vec![];
    for n in &p.nodes {
        let m = n.op.mnemonic();
        if matches!(m, "input" | "state") {
            continue;
        }
        match names.iter().position(|x| *x == m) {
            Some(i) => counts[i] += 1,
            None => {
                names.push(m);
                counts.push(1);
            }
        }
    }
    names.into_iter().zip(counts).collect()
}

fn fmt_field(p: &Program, v: V) -> String {
    match p.nodes[v].ty {
        Ty::Angle => "u32 binary angle".to_string(),
        Ty::Loc => "loc".to_string(),
        Ty::Pair => "pair".to_string(),
        Ty::Fixed => {
            let f = p.fmt(v);
            format!("{:<8} LSB {:.3e}", f.q(), f.lsb())
        }
    }
}

/// The full summary text.
pub fn check_summary(c: &Compiled) -> String {
    let p = &c.program;
    let m = &c.model;
    let s = &c.spec;
    let mut o = String::new();
    let _ = writeln!(o, "pmsmc {}: {}", env!("CARGO_PKG_VERSION"), s.name);
    let _ = writeln!(o, "spec     {}", s.path.display());
    let _ = writeln!(
        o,
        "tables   {} ({} rows, fnv64 {:016x})",
        m.source.file.display(),
        m.source.rows,
        m.source.fnv64
    );
    for n in &c.notes {
        let _ = writeln!(o, "  {n}");
    }
    let _ = writeln!(o, "\ngrid");
    let _ = writeln!(
        o,
        "  id     {} .. {} A, step {} A, {} nodes",
        m.id.start,
        m.id.end(),
        m.id.step,
        m.id.len
    );
    let _ = writeln!(
        o,
        "  iq     {} .. {} A, step {} A, {} nodes",
        m.iq.start,
        m.iq.end(),
        m.iq.step,
        m.iq.len
    );
    if m.theta.len > 1 {
        let _ = writeln!(
            o,
            "  theta  {} positions per electrical revolution, step {:.3} deg, first at {:.3} deg",
            m.theta.len,
            m.theta.step().to_degrees(),
            m.theta.offset.to_degrees()
        );
    } else {
        let _ = writeln!(o, "  theta  none: a 2-D map without position dependence");
    }
    let _ = writeln!(
        o,
        "\ntarget   {} (word {} bits, tables {} bits, weights {} bits)",
        s.target.name, p.word_bits, p.table_bits, p.weight_bits
    );
    let _ = writeln!(
        o,
        "machine  p = {}, R = {} ohm, Ts = {} us, Vdc = {} V (Vmax = {:.1} V)",
        s.pole_pairs,
        s.resistance,
        s.ts * 1e6,
        s.vdc,
        s.vmax()
    );
    let _ = writeln!(o, "\ninputs (clamped to the declared range)");
    for port in &p.inputs {
        let _ = writeln!(
            o,
            "  {:<12} {:<6} [{:>9.2}, {:>9.2}]  {}",
            port.name,
            port.unit,
            port.lo,
            port.hi,
            fmt_field(p, port.node)
        );
    }
    let _ = writeln!(o, "\nstate");
    for st in &p.states {
        let _ = writeln!(
            o,
            "  {:<12} {:<6} [{:>9.2}, {:>9.2}]  {}",
            st.name,
            st.unit,
            st.lo,
            st.hi,
            fmt_field(p, st.node)
        );
    }
    let bounds = crate::quantize::bounds(p);
    let _ = writeln!(
        o,
        "\noutputs and next state: format, proven range, error bound against the f64 reference"
    );
    for (k, out) in p.outputs.iter().enumerate() {
        let i = p.info(out.value);
        let (_, unit, e) = &bounds[k];
        let _ = writeln!(
            o,
            "  {:<14} {:<6} [{:>9.2}, {:>9.2}]  {}  |err| <= {:.3e} {}",
            out.name,
            unit,
            i.lo,
            i.hi,
            fmt_field(p, out.value),
            e,
            unit
        );
    }
    for (k, st) in p.states.iter().enumerate() {
        let (name, unit, e) = &bounds[p.outputs.len() + k];
        let _ = writeln!(
            o,
            "  {:<14} {:<6} {:>23}  {}  |err| <= {:.3e} {}",
            name,
            unit,
            "",
            fmt_field(p, st.node),
            e,
            unit
        );
    }
    let _ = writeln!(o, "\ntables");
    for t in &p.tables {
        let TableRepr::Grid { fmt, values, raw } = &t.repr;
        let f = fmt.expect("quantized");
        let q = values
            .iter()
            .zip(raw)
            .map(|(&v, &r)| (f.to_f64(r) - v).abs())
            .fold(0.0, f64::max);
        let _ = writeln!(
            o,
            "  {:<16} {:<5} {:>5} values  {:<8} {:>6} bytes  quantization <= {:.2e} {}",
            t.name,
            t.unit,
            values.len(),
            f.q(),
            t.bytes(),
            q,
            t.unit
        );
    }
    let _ = writeln!(
        o,
        "  total            {} bytes in {} tables",
        p.table_bytes(),
        p.tables.len()
    );
    let ops: Vec<String> = op_counts(p)
        .iter()
        .map(|(n, c)| format!("{c} {n}"))
        .collect();
    let _ = writeln!(o, "\nstep     {} nodes: {}", p.nodes.len(), ops.join(", "));
    let _ = writeln!(
        o,
        "         no division; no result saturates for states within their ranges (formats from range analysis)"
    );
    o
}

/// One line per node: name, op, format, proven range and error bound (`pmsmc check
/// --nodes`). Works on a partly quantized program too (unknown fields print as `?`).
pub fn dump_nodes(p: &Program) -> String {
    let mut o = String::new();
    for (v, n) in p.nodes.iter().enumerate() {
        let operands: Vec<String> = n.op.operands().iter().map(|&x| p.value_name(x)).collect();
        let f = n.fmt.map(|f| f.q()).unwrap_or_else(|| "-".into());
        let i = n
            .info
            .map(|i| format!("[{:.4e}, {:.4e}] err {:.3e}", i.lo, i.hi, i.err))
            .unwrap_or_else(|| "?".into());
        let _ = writeln!(
            o,
            "{v:>4} {:<18} {:<7} {:<40} {:<9} {:<6} {i}",
            p.value_name(v),
            n.op.mnemonic(),
            operands.join(", "),
            f,
            n.unit
        );
    }
    o
}
