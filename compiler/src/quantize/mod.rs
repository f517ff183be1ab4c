//! Range analysis, error bounds, word lengths and formats: the pass that makes a built
//! program final (the role Naga's `valid/` plays).
//!
//! Owns: the ideal value range of every node over the declared inputs and states
//! ([`ranges`]); a first-order error form of every node over the elementary error sources,
//! with interval sensitivities and a second-order remainder ([`forms`]), from which every
//! bound is a dot product; the word length of every multiplication operand on targets
//! without a 32x32 -> 64 multiply, chosen against the error budget ([`narrow`]); every
//! format, and the derived constants of locate, interpolation and disk limit ([`params`]);
//! and the proof, by raw-integer interval propagation over every raw input and state value,
//! that no result leaves its format and no 32-bit intermediate overflows ([`safety`]).
//! Must not: change what the program computes (`narrow` only inserts rescales that the
//! analysis accounts for).
//!
//! The rules are in `docs/numeric-contract.md` ("Error bounds").

pub mod check;
pub mod forms;
mod narrow;
pub mod params;
pub mod ranges;
pub mod safety;
pub mod tables;

use crate::error::{Diagnostic, Result};
use crate::ir::*;
use forms::{Form, Src};
use tables::{Facts, Iv};

/// What the analysis found for one output or next state.
#[derive(Clone, Debug, PartialEq)]
pub struct Bound {
    pub name: String,
    pub unit: &'static str,
    /// The whole bound against the f64 reference on the model.
    pub total: f64,
    /// The part the tables' representation error contributes.
    pub tables: f64,
    /// The fixed-point arithmetic's part (what the budget limits).
    pub arithmetic: f64,
    /// A possible jump where a comparison may go the other way (reported on its own).
    pub jump: f64,
    pub budget: BudgetKind,
}

/// How precisely the lookups, sines and disk limits compute: the cheap class has 15-bit
/// weights, the 16-bit trig and disk limit and 32-bit products throughout; the precise
/// classes have 24-bit weights, the 32-bit Taylor trig and the 64-bit disk limit, and need
/// 64-bit products (one instruction on a core with a 32x32 -> 64 multiply). `Precise21`
/// rounds the basis values of the Fourier lookups to 21 fraction bits, so a corner's sum of
/// 8-bit coefficients fits a 32-bit accumulator; `Precise30` keeps 30 (64-bit sums).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    Cheap,
    /// For cores without a 32x32 -> 64 multiply: the 32-bit Taylor trig, its values rounded
    /// to 16-bit basis values (15 fraction bits), 15-bit weights and the 16-bit disk limit,
    /// so every lookup product is 16x16 -> 32.
    Mixed15,
    /// `Precise21` with the high word of every 32x32 product where it costs at most
    /// `MUL_HI_LOSS` bits (no shift after the multiply).
    Precise21Hi,
    Precise21,
    Precise30,
}

fn precision(p: &mut Program, class: Precision) {
    p.mul_hi = class == Precision::Precise21Hi;
    match class {
        Precision::Precise21Hi | Precision::Precise21 | Precision::Precise30 => {
            p.weight_bits = 24;
            p.trig = TrigMode::Taylor32;
            p.disk = DiskMode::Wide;
            p.basis_frac = if class == Precision::Precise30 {
                30
            } else {
                21
            };
        }
        Precision::Cheap => {
            p.weight_bits = 15;
            p.trig = TrigMode::Lerp16;
            p.disk = DiskMode::Narrow;
            p.basis_frac = 15;
        }
        Precision::Mixed15 => {
            p.weight_bits = 15;
            p.trig = TrigMode::Taylor32;
            p.disk = DiskMode::Narrow;
            p.basis_frac = 15;
        }
    }
    let bf = p.basis_format();
    let cf = p.trig.chain_format();
    let sf = Format::new(32, p.disk.scale_frac());
    let scales: Vec<V> = p
        .nodes
        .iter()
        .enumerate()
        .filter(|(_, n)| matches!(n.op, Op::Part(a, 2) if matches!(p.nodes[a].op, Op::DiskLimit { .. })))
        .map(|(v, _)| v)
        .collect();
    for n in &mut p.nodes {
        if n.basis {
            n.pin = Some(bf);
        }
        if n.chain {
            n.pin = Some(cf);
        }
    }
    for v in scales {
        p.nodes[v].pin = Some(sf);
    }
}

/// The classes tried, cheapest first: on a core with a 32x32 -> 64 multiply the cheap
/// class saves nothing over the precise ones, so it is not tried there.
fn classes(p: &Program) -> Vec<Precision> {
    if p.costs.mul_64 && p.costs.word_bits >= 32 {
        vec![
            Precision::Precise21Hi,
            Precision::Precise21,
            Precision::Precise30,
        ]
    } else if p.costs.word_bits < 32 {
        vec![Precision::Cheap]
    } else {
        vec![
            Precision::Cheap,
            Precision::Mixed15,
            Precision::Precise21,
            Precision::Precise30,
        ]
    }
}

/// Quantize `p` in place: the cheapest precision class whose bounds meet the budget. Errors
/// of kind `Input` are magnitudes or budgets the spec asks for that cannot be met (a budget
/// error names its key in `field`); `Internal` ones are bugs of the builder.
pub fn quantize(p: &mut Program) -> Result<()> {
    check::types(p)?;
    let mut last = None;
    for class in classes(p) {
        let mut q = p.clone();
        quantize_class(&mut q, class)?;
        let over = over_budget(&q);
        if std::env::var_os("PMSMC_EXPLAIN_CLASS").is_some() {
            eprintln!("class {class:?}: {} nodes", q.nodes.len());
            for b in bounds(&q) {
                eprintln!(
                    "  {:<16} arithmetic {:.3e} tables {:.3e} jump {:.3e} {}",
                    b.name, b.arithmetic, b.tables, b.jump, b.unit
                );
            }
            if std::env::var("PMSMC_EXPLAIN_CLASS").as_deref() == Ok("nodes") {
                for (v, n) in q.nodes.iter().enumerate() {
                    if let (Some(i), Some(f)) = (n.info, n.fmt) {
                        let ops: Vec<String> =
                            n.op.operands().iter().map(|o| format!("{o}")).collect();
                        eprintln!(
                            "  {v:4} {:<9} {:<22} {:<8} w{} [{:.3e}, {:.3e}] err {:.3e}  <- {}",
                            n.op.mnemonic(),
                            q.value_name(v),
                            f.q(),
                            f.width,
                            i.lo,
                            i.hi,
                            i.err,
                            ops.join(",")
                        );
                    }
                }
            }
        }
        if over.is_empty() {
            *p = q;
            return Ok(());
        }
        last = Some(budget_error(&q, &over));
    }
    Err(last.expect("at least one precision class"))
}

/// Quantize in the most precise class the target is tried in, without the budget check (for
/// tools that show what a spec would give).
pub fn quantize_unchecked(p: &mut Program) -> Result<()> {
    check::types(p)?;
    let class = *classes(p).last().expect("a class");
    quantize_class(p, class)
}

fn quantize_class(p: &mut Program, class: Precision) -> Result<()> {
    precision(p, class);
    if !p.costs.mul_64 {
        narrow::narrow(p)?;
        check::types(p)?;
    }
    finalize(p)
}

/// The analysis state of one pass over a program.
pub(crate) struct Analysis {
    pub facts: Vec<Facts>,
    pub decl: Vec<Iv>,
    pub forms: Vec<Form>,
    pub bound: Vec<f64>,
    pub rem: Vec<f64>,
    pub jump: Vec<f64>,
    pub delta: Vec<Iv>,
}

impl Analysis {
    fn delta_of(&self, p: &Program, s: Src) -> Iv {
        match s {
            Src::Node(v) => self.delta[v],
            Src::Table(t) => Iv::sym(p.tables[t].error.bound),
        }
    }
    /// The error interval of node `v`, from the sources `keep` selects, first order only.
    pub fn first_order(&self, p: &Program, v: V, keep: impl Fn(Src) -> bool) -> Iv {
        self.forms[v].eval(|s| {
            if keep(s) {
                self.delta_of(p, s)
            } else {
                Iv::ZERO
            }
        })
    }
}

fn widths(p: &Program) -> Vec<u32> {
    p.nodes
        .iter()
        .map(|n| match (n.pin, n.width) {
            (Some(f), _) => f.width,
            (None, Some(w)) => w,
            (None, None) => p.costs.word_bits,
        })
        .collect()
}

/// The most fraction bits an op's exact result has (a format never needs more).
fn exact_frac(p: &Program, v: V) -> i32 {
    let f = |o: V| p.fmt(o).frac;
    match &p.nodes[v].op {
        Op::Add(a, b) | Op::Sub(a, b) => f(*a).max(f(*b)),
        Op::Mul(a, b) => {
            let s = f(*a) + f(*b);
            let (wa, wb) = (p.fmt(*a).width, p.fmt(*b).width);
            if !p.costs.mul_64 && wa + wb > 32 && wa.min(wb) <= 16 {
                // the 32x16 product from 16-bit halves drops at least 16 bits
                s - 16
            } else {
                s
            }
        }
        Op::Neg(a) | Op::Rescale(a) => f(*a),
        Op::Clamp { x, .. } => f(*x),
        Op::Select {
            then, otherwise, ..
        } => f(*then).max(f(*otherwise)),
        Op::Interp {
            table,
            params: Some(q),
            ..
        } => params::interp_frac(&p.tables[*table], *q, p.basis_frac, p.weight_bits),
        _ => i32::MAX,
    }
}

/// Analyse and quantize: formats, parameters, bounds, the overflow proof.
pub(crate) fn finalize(p: &mut Program) -> Result<()> {
    let facts: Vec<Facts> = p.tables.iter().map(|t| tables::facts(p, t)).collect();
    let w = widths(p);
    // Port and state formats first: they fix the domains.
    for k in 0..p.inputs.len() {
        let port = p.inputs[k].clone();
        if port.ty == Ty::Fixed {
            // an input pinned to a format (integer counts) keeps it
            let f = match p.nodes[port.node].pin {
                Some(f) => f,
                None => Format::fitting(w[port.node], port.lo, port.hi)
                    .ok_or_else(|| magnitude(format!("input {}: unbounded range", port.name)))?,
            };
            p.nodes[port.node].fmt = Some(f);
        }
    }
    let mut state_fmt = vec![];
    for s in p.states.clone() {
        // a state pinned to a format (integer counts) keeps it
        let f = match p.nodes[s.node].pin {
            Some(f) => f,
            None => Format::fitting(w[s.node], s.lo, s.hi)
                .ok_or_else(|| magnitude(format!("state {}: unbounded range", s.name)))?,
        };
        p.nodes[s.node].fmt = Some(f);
        state_fmt.push(f);
    }
    let decl = ranges::analyse(p, &facts, ranges::Domain::Declared, &state_fmt);
    let safe = ranges::analyse(p, &facts, ranges::Domain::Safety, &state_fmt);
    for (v, r) in decl.iter().enumerate() {
        if p.nodes[v].ty == Ty::Fixed && !(r.lo.is_finite() && r.hi.is_finite()) {
            return Err(magnitude(format!(
                "{}: unbounded value range",
                p.value_name(v)
            )));
        }
    }
    let fm = forms::forms(p, &decl, &facts);
    let n = p.nodes.len();
    let mut coarsen = vec![0i32; n];
    let mut bound = vec![0.0f64; n];
    let mut an = Analysis {
        facts,
        decl,
        forms: fm,
        bound: vec![],
        rem: vec![],
        jump: vec![],
        delta: vec![],
    };
    let mut last: Option<Vec<Option<Format>>> = None;
    for round in 0..60 {
        choose_formats(p, &an, &safe, &bound, &coarsen, &w)?;
        let (b, rem, jump, delta) = bounds_of(p, &an);
        an.bound = b.clone();
        an.rem = rem;
        an.jump = jump;
        an.delta = delta;
        bound = b;
        let now: Vec<Option<Format>> = p.nodes.iter().map(|x| x.fmt).collect();
        if last.as_ref() != Some(&now) {
            last = Some(now);
            continue;
        }
        match safety::verify(p, &an.facts) {
            Ok(_) => {
                if let Ok(list) = std::env::var("PMSMC_EXPLAIN") {
                    for name in list.split(',') {
                        explain(p, &an, name);
                    }
                }
                write_info(p, &an);
                check_assumptions(p, &an)?;
                return Ok(());
            }
            Err(f) => {
                if round > 50 || p.nodes[f.node].pin.is_some() {
                    return Err(Diagnostic::internal(format!(
                        "no format found for {}: {}",
                        p.value_name(f.node),
                        f.what
                    )));
                }
                coarsen[f.node] += 1;
                last = None;
            }
        }
    }
    Err(Diagnostic::internal("formats did not settle".to_string()))
}

/// A refusal caused by the magnitudes in the spec: bad input.
fn magnitude(message: impl Into<String>) -> Diagnostic {
    Diagnostic::input(message)
}

fn choose_formats(
    p: &mut Program,
    an: &Analysis,
    safe: &[Iv],
    bound: &[f64],
    coarsen: &[i32],
    w: &[u32],
) -> Result<()> {
    let mul_64 = p.costs.mul_64;
    for v in 0..p.nodes.len() {
        let node = &p.nodes[v];
        match node.ty {
            Ty::Fixed | Ty::Pair => {}
            _ => continue,
        }
        if matches!(node.op, Op::Input(_) | Op::State(_)) {
            continue;
        }
        if let Some(pin) = node.pin {
            p.nodes[v].fmt = Some(pin);
        } else {
            let e = bound.get(v).copied().unwrap_or(0.0);
            let mut need = safe[v].hull(an.decl[v].widen(2.0 * e));
            if let Op::Const(c) = node.op {
                need = Iv::point(c);
                if let Some((l, h)) = node.range_hint {
                    need = need.hull(Iv::new(l, h));
                }
            }
            if let Op::DiskLimit { r, .. } = node.op {
                need = Iv::sym(r * 1.002 + 2.0 * e);
            }
            if let Op::Part(a, _) = node.op {
                if matches!(p.nodes[a].op, Op::Trig(_)) {
                    need = Iv::sym(1.0 + 1e-3);
                }
            }
            let need = need.widen(1e-9 * need.mag());
            let f = Format::fitting(w[v], need.lo, need.hi)
                .ok_or_else(|| magnitude(format!("{}: unbounded value range", p.value_name(v))))?;
            let cap = if matches!(node.op, Op::Const(_) | Op::DiskLimit { .. }) {
                i32::MAX
            } else {
                exact_frac(p, v)
            };
            let mut best = f.frac.min(cap);
            if let Op::Mul(a, b) = node.op {
                let (fa, fb) = (p.fmt(a), p.fmt(b));
                let hi = fa.frac + fb.frac - 32;
                if p.mul_hi
                    && fa.width == 32
                    && fb.width == 32
                    && w[v] == 32
                    && hi < best
                    && best - hi <= MUL_HI_LOSS
                {
                    best = hi;
                }
            }
            let frac = best - coarsen[v];
            p.nodes[v].fmt = Some(Format::new(w[v], frac));
        }
        // the derived constants of the node, for the formats just chosen
        let node = &p.nodes[v];
        match node.op.clone() {
            Op::Interp { table, .. } => {
                let wide_ok = mul_64 || p.weight_bits > 15;
                let pr = params::interp(
                    &p.tables[table],
                    &an.facts[table],
                    wide_ok,
                    p.weight_bits,
                    p.basis_frac,
                );
                if let Op::Interp { params: slot, .. } = &mut p.nodes[v].op {
                    *slot = Some(pr);
                }
                // the format may not be finer than the weighted sum's own scale
                let fv = params::interp_frac(&p.tables[table], pr, p.basis_frac, p.weight_bits);
                if let Some(f) = p.nodes[v].fmt {
                    if p.nodes[v].pin.is_none() && f.frac > fv {
                        p.nodes[v].fmt = Some(Format::new(f.width, fv));
                    }
                }
            }
            Op::DiskLimit { x, y, r, .. } => {
                let fo = p.fmt(v).frac;
                let d = params::disk(p.fmt(x).frac, p.fmt(y).frac, fo, r, p.disk)?;
                if let Op::DiskLimit { params: slot, .. } = &mut p.nodes[v].op {
                    *slot = Some(d);
                }
            }
            Op::Part(a, k) if k < 2 && matches!(p.nodes[a].op, Op::DiskLimit { .. }) => {
                p.nodes[v].fmt = p.nodes[a].fmt;
            }
            _ => {}
        }
    }
    // locate parameters, once the input formats are known (inputs precede them)
    for v in 0..p.nodes.len() {
        if let Op::Locate { axis, x, .. } = p.nodes[v].op {
            let ax = p.axes[axis].clone();
            let prm = match ax.kind {
                AxisKind::Linear { start, step } => {
                    params::locate_linear(
                        start,
                        step,
                        ax.len,
                        p.fmt(x).frac,
                        !mul_64 && p.weight_bits <= 15,
                        p.weight_bits,
                    )
                    .map_err(|e| {
                        magnitude(format!(
                            "{} (the locate of {} on axis {})",
                            e.message,
                            p.value_name(x),
                            ax.name
                        ))
                    })?
                    .0
                }
                AxisKind::Angle { offset, period } => {
                    params::locate_angle(offset, period, ax.len, p.weight_bits).0
                }
            };
            if let Op::Locate { params: slot, .. } = &mut p.nodes[v].op {
                *slot = Some(prm);
            }
        }
    }
    Ok(())
}

/// Bounds of every node: (total bound, remainder, jump, own error intervals).
fn bounds_of(p: &Program, an: &Analysis) -> (Vec<f64>, Vec<f64>, Vec<f64>, Vec<Iv>) {
    let n = p.nodes.len();
    // locate errors (cells) from the parameters
    let mut loc_err = vec![0.0; n];
    for (v, node) in p.nodes.iter().enumerate() {
        if let Op::Locate { axis, x, .. } = node.op {
            let ax = &p.axes[axis];
            loc_err[v] = match ax.kind {
                AxisKind::Linear { start, step } => params::locate_linear(
                    start,
                    step,
                    ax.len,
                    p.fmt(x).frac,
                    !p.costs.mul_64 && p.weight_bits <= 15,
                    p.weight_bits,
                )
                .map(|r| r.1)
                .unwrap_or(f64::INFINITY),
                AxisKind::Angle { offset, period } => {
                    params::locate_angle(offset, period, ax.len, p.weight_bits).1
                }
            };
        }
    }
    let delta: Vec<Iv> = (0..n)
        .map(|v| {
            let lin_own = !matches!(
                p.nodes[v].op,
                Op::Input(_) | Op::State(_) | Op::Weights(_) | Op::DiskLimit { .. }
            );
            if lin_own {
                params::own_error(p, v, &an.facts, &loc_err)
            } else {
                Iv::ZERO
            }
        })
        .collect();
    let dl = |s: Src| match s {
        Src::Node(v) => delta[v],
        Src::Table(t) => Iv::sym(p.tables[t].error.bound),
    };
    let mut bound = vec![0.0; n];
    let mut rem = vec![0.0; n];
    let mut jump = vec![0.0; n];
    for v in 0..n {
        let lin = forms::linearize(p, v, &an.decl, &an.facts);
        let mut r2 = 0.0;
        let mut jp = 0.0;
        for &(o, j) in &lin.parts {
            r2 += j.mag() * rem[o];
            jp += j.mag() * jump[o];
        }
        match &p.nodes[v].op {
            Op::Mul(a, b) => r2 += bound[*a] * bound[*b],
            Op::Interp {
                table, at, basis, ..
            } => {
                let f = &an.facts[*table];
                let locs = p.weight_locs(*at);
                for (j, &bv) in basis.iter().enumerate() {
                    for (k, &l) in locs.iter().enumerate() {
                        r2 += f.coef_slope[j][k] * bound[l] * bound[bv];
                    }
                }
            }
            Op::Select {
                a,
                b,
                then,
                otherwise,
            } => {
                let fa = p.fmt(*a).frac;
                let fb = p.fmt(*b).frac;
                // max(a, b) or min(a, b) is continuous: where rounding may flip the
                // comparison the two are within their errors of each other, which the
                // linear part already carries
                let minmax = (*then == *a && *otherwise == *b) || (*then == *b && *otherwise == *a);
                let inexact = !minmax && (bound[*a] > 0.0 || bound[*b] > 0.0 || fa != fb);
                let overlap = an.decl[*a].widen(bound[*a]).hi >= an.decl[*b].widen(bound[*b]).lo
                    && an.decl[*b].widen(bound[*b]).hi >= an.decl[*a].widen(bound[*a]).lo;
                if inexact && overlap {
                    jp += an.decl[*then].sub(an.decl[*otherwise]).mag()
                        + bound[*then]
                        + bound[*otherwise];
                }
            }
            _ => {}
        }
        let first = an.forms[v].eval(dl);
        bound[v] = first.mag() + r2;
        rem[v] = r2;
        jump[v] = jp;
    }
    (bound, rem, jump, delta)
}

fn write_info(p: &mut Program, an: &Analysis) {
    for v in 0..p.nodes.len() {
        let tables = an.first_order(p, v, |s| matches!(s, Src::Table(_))).mag();
        let r = an.decl[v];
        p.nodes[v].info = Some(Info {
            lo: r.lo,
            hi: r.hi,
            err: an.bound[v],
            err_tables: tables,
            jump: an.jump[v],
        });
    }
}

/// The assumptions the forms made: a clamp taken as inactive stays inactive with the
/// errors.
fn check_assumptions(p: &Program, an: &Analysis) -> Result<()> {
    for (v, n) in p.nodes.iter().enumerate() {
        if let Op::Clamp { x, lo, hi } = n.op {
            if forms::clamp_inactive(an.decl[x], lo, hi) {
                let e = an.bound[x];
                if an.decl[x].lo - e < lo || an.decl[x].hi + e > hi {
                    return Err(Diagnostic::internal(format!(
                        "clamp {}: assumed inactive, but the operand's error reaches the bounds",
                        p.value_name(v)
                    )));
                }
            }
        }
    }
    Ok(())
}

/// The bound of every output and of every next state.
pub fn bounds(p: &Program) -> Vec<Bound> {
    let mut b: Vec<Bound> = vec![];
    let mk = |name: String, v: V, extra: f64, budget: BudgetKind| -> Bound {
        let i = p.info(v);
        Bound {
            name,
            unit: p.nodes[v].unit,
            total: i.err + extra,
            tables: i.err_tables,
            arithmetic: (i.err + extra - i.err_tables).max(0.0),
            jump: i.jump,
            budget,
        }
    };
    for o in &p.outputs {
        if p.nodes[o.value].ty == Ty::Fixed {
            b.push(mk(o.name.clone(), o.value, 0.0, o.budget));
        }
    }
    for (k, s) in p.states.iter().enumerate() {
        let sf = p.state_fmt(k);
        let nf = p.fmt(s.next);
        let rnd = if sf.frac < nf.frac { sf.lsb() } else { 0.0 };
        b.push(mk(format!("{}'", s.name), s.next, rnd, s.budget));
    }
    b
}

/// Outputs and next states whose arithmetic bound exceeds their budget: (name, bound,
/// budget, unit).
pub fn over_budget(p: &Program) -> Vec<(String, f64, f64, &'static str)> {
    bounds(p)
        .into_iter()
        .filter_map(|b| {
            let lim = p.budget.of(b.budget)?;
            (b.arithmetic > lim).then_some((b.name, b.arithmetic, lim, b.unit))
        })
        .collect()
}

fn budget_key(p: &Program, name: &str) -> &'static str {
    let kind = p
        .outputs
        .iter()
        .find(|o| o.name == name)
        .map(|o| o.budget)
        .or_else(|| {
            p.states
                .iter()
                .find(|s| format!("{}'", s.name) == name)
                .map(|s| s.budget)
        })
        .unwrap_or(BudgetKind::None);
    match kind {
        BudgetKind::Voltage => "budget.voltage_v",
        BudgetKind::Torque => "budget.torque_nm",
        BudgetKind::Current => "budget.current_a",
        BudgetKind::ModelCurrent => "budget.model_current_a",
        BudgetKind::None => "budget",
    }
}

fn budget_error(p: &Program, over: &[(String, f64, f64, &'static str)]) -> Diagnostic {
    let (name, got, lim, unit) = &over[0];
    let key = budget_key(p, name);
    let mut msg = format!(
        "the {}-bit fixed point of target {} cannot meet the budget of {lim} {unit} for {name}: its bound is {got:.3e} {unit}, {:.1}x the budget",
        p.costs.word_bits,
        p.costs.target,
        got / lim
    );
    let worst: Vec<String> = over
        .iter()
        .skip(1)
        .map(|(n, g, l, u)| format!("{n} {g:.3e} {u} (budget {l})"))
        .collect();
    if !worst.is_empty() {
        msg.push_str(&format!("; also over: {}", worst.join(", ")));
    }
    // every budget key that would have to change, each with the value that meets it
    let mut keys: Vec<&'static str> = vec![];
    for o in over {
        let k = budget_key(p, &o.0);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let settings: Vec<String> = keys
        .iter()
        .map(|&k| {
            let need = over
                .iter()
                .filter(|o| budget_key(p, &o.0) == k)
                .map(|o| o.1)
                .fold(0.0f64, f64::max);
            format!("`{k} = {}`", round_up(need))
        })
        .collect();
    let them = if settings.len() > 1 {
        format!("{} together", settings.join(" and "))
    } else {
        settings.join("")
    };
    msg.push_str(&format!("; {them} would be met"));
    if p.costs.word_bits < 32 {
        msg.push_str(", or 32-bit words (`target.word_bits = 32` or a 32-bit profile)");
    } else if !p.costs.mul_64 {
        msg.push_str(", or a core with a 32x32 -> 64 multiply (`target.profile = \"cortex-m4\"`)");
    }
    Diagnostic::input(msg).field(key)
}

/// Debug aid: the largest contributions to a node's bound (`PMSMC_EXPLAIN=vd,vq`).
fn explain(p: &Program, an: &Analysis, name: &str) {
    let Some(v) = (0..p.nodes.len()).find(|&v| p.value_name(v) == name) else {
        return;
    };
    let mut terms: Vec<(f64, String)> = an.forms[v]
        .terms
        .iter()
        .map(|&(s, c)| {
            let d = an.delta_of(p, s);
            let what = match s {
                Src::Node(u) => {
                    format!("node {u} {} {}", p.nodes[u].op.mnemonic(), p.value_name(u))
                }
                Src::Table(t) => format!("table {}", p.tables[t].name),
            };
            (
                c.mul(d).mag(),
                format!(
                    "{what}: coef [{:.3e}, {:.3e}] delta [{:.3e}, {:.3e}]",
                    c.lo, c.hi, d.lo, d.hi
                ),
            )
        })
        .collect();
    terms.sort_by(|a, b| b.0.total_cmp(&a.0));
    eprintln!(
        "{name}: bound {:.3e}, rem {:.3e}, jump {:.3e}",
        an.bound[v], an.rem[v], an.jump[v]
    );
    for (m, t) in terms.iter().take(12) {
        eprintln!("   {m:.3e}  {t}");
    }
}

/// `x` rounded up to two significant digits, as written in a spec (a suggested budget).
fn round_up(x: f64) -> String {
    if x <= 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let e = x.log10().floor() as i32 - 1;
    let n = (x / 10f64.powi(e) * (1.0 - 1e-12)).ceil() as i64;
    if e >= 0 {
        format!("{}", n * 10i64.pow(e as u32))
    } else {
        format!("{:.*}", (-e) as usize, n as f64 * 10f64.powi(e))
    }
}
