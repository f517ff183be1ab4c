//! The printer: a [`Program`] as text (the grammar is in the parent module's head).

use super::lex::{quote, word};
use crate::ir::*;
use std::fmt::Write;

/// An `f64` that parses back to the same bits: the shortest decimal that round-trips
/// (Rust's `{:?}`), `inf`, `-inf`; a NaN as `#` and its 16 hex digits.
pub fn float(x: f64) -> String {
    if x.is_nan() {
        format!("#{:016x}", x.to_bits())
    } else {
        format!("{x:?}")
    }
}

/// `Q<int>.<frac>`: the width is `int + frac + 1`.
pub fn fmt(f: Format) -> String {
    format!("Q{}.{}", f.width as i64 - 1 - f.frac as i64, f.frac)
}

fn range(lo: f64, hi: f64) -> String {
    format!("[{}, {}]", float(lo), float(hi))
}

pub fn ty(t: Ty) -> &'static str {
    match t {
        Ty::Fixed => "fixed",
        Ty::Angle => "angle",
        Ty::Loc => "loc",
        Ty::Weights => "weights",
        Ty::Pair => "pair",
    }
}

pub fn budget_kind(b: BudgetKind) -> &'static str {
    match b {
        BudgetKind::Voltage => "voltage",
        BudgetKind::Torque => "torque",
        BudgetKind::Current => "current",
        BudgetKind::ModelCurrent => "model_current",
        BudgetKind::None => "none",
    }
}

fn values(vs: &[V]) -> String {
    vs.iter()
        .map(|v| format!("v{v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The program as text.
pub fn program(p: &Program) -> String {
    let mut o = String::new();
    let quantized = p.nodes.iter().all(|n| n.info.is_some());
    let _ = writeln!(
        o,
        "; {} nodes, {} tables ({} bytes), {} inputs, {} states, {} outputs; {}",
        p.nodes.len(),
        p.tables.len(),
        p.table_bytes(),
        p.inputs.len(),
        p.states.len(),
        p.outputs.len(),
        if quantized {
            "quantized"
        } else {
            "not quantized"
        }
    );
    header(&mut o, p);
    if !p.axes.is_empty() {
        o.push('\n');
    }
    for (a, ax) in p.axes.iter().enumerate() {
        let kind = match ax.kind {
            AxisKind::Linear { start, step } => {
                format!("linear start={} step={}", float(start), float(step))
            }
            AxisKind::Angle { offset, period } => {
                format!("angle offset={} period={period}", float(offset))
            }
        };
        let _ = writeln!(
            o,
            "axis a{a} {} {} {kind} len={}",
            word(&ax.name),
            word(ax.unit),
            ax.len
        );
    }
    for (t, tab) in p.tables.iter().enumerate() {
        o.push('\n');
        table(&mut o, p, t, tab);
    }
    if !p.inputs.is_empty() || !p.states.is_empty() {
        o.push('\n');
    }
    for i in &p.inputs {
        let _ = writeln!(
            o,
            "input {} {} {} range={} node=v{} doc={}",
            word(&i.name),
            word(i.unit),
            ty(i.ty),
            range(i.lo, i.hi),
            i.node,
            quote(&i.doc)
        );
    }
    for s in &p.states {
        let _ = writeln!(
            o,
            "state {} {} range={} init={} node=v{} next=v{} budget={} doc={}",
            word(&s.name),
            word(s.unit),
            range(s.lo, s.hi),
            float(s.init),
            s.node,
            s.next,
            budget_kind(s.budget),
            quote(&s.doc)
        );
    }
    o.push('\n');
    for v in 0..p.nodes.len() {
        o.push_str(&node(p, v));
        o.push('\n');
    }
    if !p.outputs.is_empty() {
        o.push('\n');
    }
    for out in &p.outputs {
        let _ = writeln!(
            o,
            "output {} v{} budget={} doc={}",
            word(&out.name),
            out.value,
            budget_kind(out.budget),
            quote(&out.doc)
        );
    }
    o
}

fn header(o: &mut String, p: &Program) {
    let _ = writeln!(o, "program {} prefix={}", quote(&p.name), word(&p.prefix));
    let c = &p.costs;
    let _ = writeln!(
        o,
        "costs target={} word_bits={} mul_64={}",
        word(&c.target),
        c.word_bits,
        c.mul_64
    );
    let b = &p.budget;
    let _ = writeln!(
        o,
        "budget voltage={} torque={} current={} model_current={}",
        float(b.voltage),
        float(b.torque),
        float(b.current),
        float(b.model_current)
    );
    let _ = writeln!(
        o,
        "settings weight_bits={} trig={} basis_frac={} disk={} mul_hi={}",
        p.weight_bits,
        match p.trig {
            TrigMode::Lerp16 => "lerp16",
            TrigMode::Taylor32 => "taylor32",
        },
        p.basis_frac,
        disk_mode(p.disk),
        p.mul_hi
    );
    for line in &p.provenance {
        let _ = writeln!(o, "provenance {}", quote(line));
    }
}

fn disk_mode(m: DiskMode) -> &'static str {
    match m {
        DiskMode::Narrow => "narrow",
        DiskMode::Wide => "wide",
    }
}

fn table(o: &mut String, p: &Program, t: usize, tab: &Table) {
    let axes: Vec<String> = tab.axes.iter().map(|a| format!("a{a}")).collect();
    let _ = writeln!(
        o,
        "table t{t} {} {} ({}) {{",
        word(&tab.name),
        word(tab.unit),
        axes.join(", ")
    );
    let _ = writeln!(o, "    doc {}", quote(&tab.doc));
    let _ = writeln!(o, "    choice {}", quote(&tab.choice));
    if !tab.quantity.is_empty() {
        let _ = writeln!(o, "    quantity {}", quote(&tab.quantity));
    }
    if let Some(s) = tab.slice {
        let _ = writeln!(o, "    slice {}", float(s));
    }
    let e = &tab.error;
    let mut err = format!(
        "    error bound={} node_max={} node_rms={} max_abs={}",
        float(e.bound),
        float(e.node_max),
        float(e.node_rms),
        float(e.max_abs)
    );
    for (key, v) in [
        ("held_out_theta", e.held_out_theta),
        ("held_out_current", e.held_out_current),
        ("midpoint_max", e.midpoint_max),
        ("between_max", e.between_max),
    ] {
        if let Some(v) = v {
            let _ = write!(err, " {key}={}", float(v));
        }
    }
    let _ = writeln!(o, "{err}");
    // one row per run of the last axis (a grid) or per node record (Fourier)
    let (head, raw, row) = match &tab.repr {
        TableRepr::Grid { fmt: f, raw } => {
            let last = tab.axes.last().map_or(1, |&a| p.axes[a].len.max(1));
            (format!("grid {}", fmt(*f)), raw, last)
        }
        TableRepr::Fourier {
            harmonics,
            origin,
            mean_fmt,
            harm_fmt,
            raw,
        } => {
            let hs: Vec<String> = harmonics
                .iter()
                .map(|h| {
                    if h.cos_only {
                        format!("{} cos_only", h.k)
                    } else {
                        h.k.to_string()
                    }
                })
                .collect();
            (
                format!(
                    "fourier origin={} mean={} harm={} harmonics=({})",
                    float(*origin),
                    fmt(*mean_fmt),
                    fmt(*harm_fmt),
                    hs.join(", ")
                ),
                raw,
                tab.repr.record(),
            )
        }
    };
    let _ = writeln!(o, "    {head} [");
    for chunk in raw.chunks(row.clamp(1, 32)) {
        let line: Vec<String> = chunk.iter().map(|x| x.to_string()).collect();
        let _ = writeln!(o, "        {}", line.join(" "));
    }
    o.push_str("    ]\n}\n");
}

/// The op and its operands (what stands between `=` and `:`).
fn op(o: &Op) -> String {
    match o {
        Op::Input(k) => format!("input {k}"),
        Op::State(k) => format!("state {k}"),
        Op::Const(c) => format!("const {}", float(*c)),
        Op::Add(a, b) | Op::Sub(a, b) | Op::Mul(a, b) => {
            format!("{} v{a}, v{b}", o.mnemonic())
        }
        Op::Neg(a) | Op::Rescale(a) | Op::Trig(a) | Op::Turns(a) => {
            format!("{} v{a}", o.mnemonic())
        }
        Op::Clamp { x, lo, hi } => format!("clamp v{x}, {}, {}", float(*lo), float(*hi)),
        Op::Select {
            a,
            b,
            then,
            otherwise,
        } => format!("select v{a}, v{b}, v{then}, v{otherwise}"),
        Op::Locate { axis, x, params } => {
            let mut s = format!("locate a{axis}, v{x}");
            match params {
                None => {}
                Some(LocateParams::Linear {
                    x0,
                    t_max,
                    s1,
                    k,
                    s2,
                }) => {
                    let _ = write!(s, " {{linear x0={x0} t_max={t_max} s1={s1} k={k} s2={s2}}}");
                }
                Some(LocateParams::Angle {
                    offset,
                    period,
                    pre,
                }) => {
                    let _ = write!(
                        s,
                        " {{angle offset={offset:#010x} period={period} pre={pre}}}"
                    );
                }
            }
            s
        }
        Op::Phase {
            theta,
            k,
            offset,
            exact,
        } => format!(
            "phase v{theta} k={k} offset={offset:#010x} exact={}",
            float(*exact)
        ),
        Op::Advance { theta, turns } => format!("advance v{theta}, v{turns}"),
        Op::Status(vs) | Op::Weights(vs) => {
            if vs.is_empty() {
                o.mnemonic().to_string()
            } else {
                format!("{} {}", o.mnemonic(), values(vs))
            }
        }
        Op::Interp {
            table,
            at,
            basis,
            params,
        } => {
            let mut s = format!("interp t{table}, v{at}");
            if !basis.is_empty() {
                let _ = write!(s, " basis({})", values(basis));
            }
            if let Some(q) = params {
                let _ = write!(
                    s,
                    " {{pre={} post={} wide_corner={} wide={}}}",
                    q.pre, q.post, q.wide_corner, q.wide
                );
            }
            s
        }
        Op::DiskLimit { x, y, r, params } => {
            let mut s = format!("disklimit v{x}, v{y} r={}", float(*r));
            if let Some(d) = params {
                let _ = write!(
                    s,
                    " {{mode={} f={} r_raw={} fr={} r2={} fw={}}}",
                    disk_mode(d.mode),
                    d.f,
                    d.r_raw,
                    d.fr,
                    d.r2,
                    d.fw
                );
            }
            s
        }
        Op::Part(a, k) => format!("part v{a}, {k}"),
    }
}

/// One node's line: `vN = op args : type [format] unit [range] attributes`.
pub fn node(p: &Program, v: V) -> String {
    let n = &p.nodes[v];
    let mut s = format!("v{v} = {} : ", op(&n.op));
    match (n.ty, n.fmt) {
        (Ty::Fixed, Some(f)) => s.push_str(&fmt(f)),
        (t, Some(f)) => {
            let _ = write!(s, "{} {}", ty(t), fmt(f));
        }
        (t, None) => s.push_str(ty(t)),
    }
    let _ = write!(s, " {}", word(n.unit));
    if let Some(i) = n.info {
        let _ = write!(s, " {} err={}", range(i.lo, i.hi), float(i.err));
        // zeros (positive) are the default
        if i.err_tables.to_bits() != 0 {
            let _ = write!(s, " tables={}", float(i.err_tables));
        }
        if i.jump.to_bits() != 0 {
            let _ = write!(s, " jump={}", float(i.jump));
        }
    }
    if let Some(name) = &n.name {
        let _ = write!(s, " name={}", word(name));
    }
    if let Some((lo, hi)) = n.range_hint {
        let _ = write!(s, " hint={}", range(lo, hi));
    }
    if let Some(f) = n.pin {
        let _ = write!(s, " pin={}", fmt(f));
    }
    if let Some(w) = n.width {
        let _ = write!(s, " width={w}");
    }
    if n.basis {
        s.push_str(" basis");
    }
    if n.chain {
        s.push_str(" chain");
    }
    if let Some(d) = &n.doc {
        let _ = write!(s, " doc={}", quote(d));
    }
    s
}
