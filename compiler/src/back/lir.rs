//! The statement lowering shared by the C and Rust back ends (and any other that prints
//! integer code): a quantized program as a list of typed assignments.
//!
//! Owns: the choice, for every op, of the integer widths the back ends compute it in — 32-bit
//! wherever `quantize` proved the intermediates fit, 64-bit products where the target
//! multiplies 32x32 -> 64, products from 16-bit halves where it does not — and the layout of
//! the tables as arrays. Every expression is fully typed and every conversion explicit, so a
//! printer needs no knowledge of integer promotion, and the C and the Rust it prints compute
//! the same bits. Must not: print anything (back ends do), or choose formats.
//!
//! The helpers (`Trig16`, `Trig32`, `Disk`) are the contract's algorithms with data-dependent
//! control flow; each back end writes them by hand (C in `templates/c`, Rust in the
//! runtime), and the tests run both against the interpreter.

use crate::error::{Diagnostic, Result};
use crate::ir::*;

/// An integer type.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum T {
    I8,
    I16,
    I32,
    I64,
    U16,
    U32,
    U64,
}

impl T {
    pub fn bits(self) -> u32 {
        match self {
            T::I8 => 8,
            T::I16 | T::U16 => 16,
            T::I32 | T::U32 => 32,
            T::I64 | T::U64 => 64,
        }
    }
    pub fn signed(self) -> bool {
        matches!(self, T::I8 | T::I16 | T::I32 | T::I64)
    }
}

/// An expression; operands of a binary op have the same type, which is the result's.
#[derive(Clone, Debug, PartialEq)]
pub enum E {
    /// A local (statement result), by index into [`Lir::locals`].
    Local(usize),
    /// Input port `k`, in its field type.
    Input(usize),
    /// State variable `k`, in its field type.
    State(usize),
    Lit(i64, T),
    Cast(T, Box<E>),
    Add(Box<E>, Box<E>),
    Sub(Box<E>, Box<E>),
    Mul(Box<E>, Box<E>),
    Neg(Box<E>),
    /// Arithmetic (floor) right shift of a signed value, or logical of an unsigned one.
    Shr(Box<E>, u32),
    /// Exact multiplication by `2^s` (the result is proven to fit).
    MulPow2(Box<E>, u32),
    /// Bitwise and with a non-negative mask of the operand's type.
    And(Box<E>, i64),
    /// `min(max(x, lo), hi)` in the operand's type.
    Clamp(Box<E>, i64, i64),
    /// `a > b ? then : otherwise` (`a`, `b` of one type; `then`, `otherwise` of another).
    Select(Box<E>, Box<E>, Box<E>, Box<E>),
    /// Element of table `t` at an `I32` index (of the table's element type).
    Table(usize, Box<E>),
    /// The result (`I32`) of function `k` of [`Lir::funcs`], which reads the step's frame.
    Call(usize),
}

impl E {
    pub fn b(self) -> Box<E> {
        Box::new(self)
    }
}

/// The hand-written helpers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Helper {
    /// `(cos, sin)` of a `U32` phase, 15 fraction bits (contract, "trig", `Lerp16`).
    Trig16,
    /// `(cos, sin)`, 30 fraction bits (`Taylor32`).
    Trig32,
    /// The 16-bit disk limit: args `x, y` (`I32`) and the constants `sx, sy, ox, oy, r_raw,
    /// ks, kr` (contract, "disklimit"); results the limited `x`, `y` and the scale factor.
    Disk,
    /// The 64-bit disk limit: args `x, y` and the constants `sx, sy, ox, oy, r2 (I64), 2f,
    /// fw, r_raw (I64), rs, sh` (`rs = fr + fw - 30`, `sh = 30 + f - fo`).
    Disk64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Local {
    pub name: String,
    pub ty: T,
    /// Written by the step and read by a function: it lives in the step's frame (a struct
    /// the functions get a pointer to) rather than in a register.
    pub frame: bool,
}

/// A part of the step lowered as a function of its own (a table lookup): its statements
/// and its `I32` result. It reads the frame locals the step wrote; its other locals are its
/// own. Kept out of line, a lookup's many loads and products stay within one small
/// function's registers instead of crowding the whole step's.
#[derive(Clone, Debug, PartialEq)]
pub struct Func {
    pub name: String,
    pub doc: String,
    pub body: Vec<Stmt>,
    pub result: E,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Stmt {
    /// A comment line (or several, separated by newlines).
    Comment(String),
    Let {
        dst: usize,
        e: E,
    },
    Call {
        dst: Vec<usize>,
        helper: Helper,
        args: Vec<E>,
    },
}

/// A table as an array.
#[derive(Clone, Debug, PartialEq)]
pub struct Array {
    pub name: String,
    pub elem: T,
    pub values: Vec<i64>,
    /// The IR table it stores (or part of), if any.
    pub table: Option<TableId>,
    /// Which part: "" (a grid), "mean" or "harmonics" (Fourier).
    pub part: &'static str,
}

/// The lowered step.
#[derive(Clone, Debug, PartialEq)]
pub struct Lir {
    pub locals: Vec<Local>,
    pub body: Vec<Stmt>,
    /// Per output, the expression of its field (in the field's type).
    pub outputs: Vec<E>,
    /// Per state, the expression of its next value (in the field's type).
    pub next_state: Vec<E>,
    pub arrays: Vec<Array>,
    /// The helpers used, sorted.
    pub helpers: Vec<Helper>,
    /// Out-of-line parts of the step (called by `E::Call`).
    pub funcs: Vec<Func>,
    /// The field type of a fixed-point input, output or state (`I32`, or `I16` on 16-bit
    /// targets); angles are `U32`.
    pub word: T,
}

/// The type of the API field holding node `v` (an input, output or state): `U32` for an
/// angle and for a status word, `I16` for a value at most 16 bits wide, else `I32`.
pub fn field_type(p: &Program, v: V) -> T {
    if matches!(p.nodes[v].op, Op::Status(_)) {
        return T::U32;
    }
    match p.nodes[v].ty {
        Ty::Angle => T::U32,
        _ => match p.nodes[v].fmt {
            Some(f) if f.width <= 16 => T::I16,
            _ => T::I32,
        },
    }
}

/// Names of the helper arrays (shared by the printers).
pub const TRIG16_ARRAY: &str = "trig16";
pub const TRIG32_ARRAY: &str = "trig32";
pub const RSQRT_ARRAY: &str = "rsqrt_seed";
pub const RSQRT64_ARRAY: &str = "rsqrt64_seed";

struct Cx<'p> {
    p: &'p Program,
    lir: Lir,
    /// Per IR node: its local(s) (Loc: i, j, w; Weights: w..; pairs: the parts).
    vals: Vec<Vec<usize>>,
    /// Per IR table: its array(s).
    arrays: Vec<Vec<usize>>,
}

fn lit32(v: i64) -> E {
    E::Lit(v, T::I32)
}
fn cast(t: T, e: E) -> E {
    E::Cast(t, e.b())
}

/// `rescale(x, from, to)` of an `I32` expression (the result proven to fit 32 bits). A
/// floor shift by 31 or more is the sign (`floor(x / 2^s)` is 0 or -1 for |x| < 2^31); an
/// exact up-shift by 31 or more can only be of zero (the result fits).
fn rs(x: E, from: i32, to: i32) -> E {
    if to == from {
        x
    } else if to > from {
        if to - from >= 31 {
            lit32(0)
        } else {
            E::MulPow2(x.b(), (to - from) as u32)
        }
    } else {
        E::Shr(x.b(), ((from - to) as u32).min(31))
    }
}

/// `rescale` of a 64-bit expression to an `I32` result (shifts of 63 or more likewise).
fn rs64(x: E, from: i32, to: i32) -> E {
    if to >= from {
        if to - from >= 63 {
            lit32(0)
        } else {
            cast(T::I32, E::MulPow2(x.b(), (to - from) as u32))
        }
    } else {
        cast(T::I32, E::Shr(x.b(), ((from - to) as u32).min(63)))
    }
}

impl<'p> Cx<'p> {
    fn local(&mut self, name: String, ty: T) -> usize {
        self.lir.locals.push(Local {
            name,
            ty,
            frame: false,
        });
        self.lir.locals.len() - 1
    }
    fn let_(&mut self, name: String, ty: T, e: E) -> usize {
        let d = self.local(name, ty);
        self.lir.body.push(Stmt::Let { dst: d, e });
        d
    }
    fn v(&self, n: V) -> E {
        E::Local(self.vals[n][0])
    }
    fn part(&self, n: V, k: usize) -> E {
        E::Local(self.vals[n][k])
    }
    fn frac(&self, n: V) -> i32 {
        self.p.fmt(n).frac
    }
    fn width(&self, n: V) -> u32 {
        self.p.fmt(n).width
    }
    fn name(&self, v: V) -> String {
        super::local_name(self.p, v)
    }
}

/// Lower `p` (quantized) to statements. Fails on a program the lowering cannot express
/// (an internal error).
pub fn lower(p: &Program) -> Result<Lir> {
    let bad = |m: String| Diagnostic::internal(format!("lowering: {m}"));
    let word = match p.costs.word_bits {
        16 => T::I16,
        32 => T::I32,
        w => return Err(bad(format!("no integer type for {w}-bit words"))),
    };
    for (v, n) in p.nodes.iter().enumerate() {
        if matches!(n.ty, Ty::Fixed) && n.fmt.is_none() {
            return Err(bad(format!(
                "node {v} has no format (program not quantized)"
            )));
        }
        if let Some(f) = n.fmt {
            if f.width > 32 {
                return Err(bad(format!("node {v} is {} bits wide", f.width)));
            }
        }
    }
    let mut cx = Cx {
        p,
        lir: Lir {
            locals: vec![],
            body: vec![],
            outputs: vec![],
            next_state: vec![],
            arrays: vec![],
            helpers: vec![],
            funcs: vec![],
            word,
        },
        vals: vec![vec![]; p.nodes.len()],
        arrays: vec![],
    };
    // Tables as arrays.
    for (k, t) in p.tables.iter().enumerate() {
        let base = super::sanitize(&t.name);
        let elem = |f: Format| match f.width {
            8 => T::I8,
            16 => T::I16,
            _ => T::I32,
        };
        let ids = match &t.repr {
            TableRepr::Grid { fmt, raw } => {
                cx.lir.arrays.push(Array {
                    name: base.clone(),
                    elem: elem(*fmt),
                    values: raw.clone(),
                    table: Some(k),
                    part: "",
                });
                vec![cx.lir.arrays.len() - 1]
            }
            TableRepr::Fourier {
                mean_fmt,
                harm_fmt,
                raw,
                ..
            } => {
                let rec = t.repr.record();
                let means: Vec<i64> = raw.iter().step_by(rec).copied().collect();
                let harm: Vec<i64> = raw
                    .chunks(rec)
                    .flat_map(|r| r[1..].iter().copied())
                    .collect();
                cx.lir.arrays.push(Array {
                    name: format!("{base}_mean"),
                    elem: elem(*mean_fmt),
                    values: means,
                    table: Some(k),
                    part: "mean",
                });
                cx.lir.arrays.push(Array {
                    name: format!("{base}_harm"),
                    elem: elem(*harm_fmt),
                    values: harm,
                    table: Some(k),
                    part: "harmonics",
                });
                vec![cx.lir.arrays.len() - 2, cx.lir.arrays.len() - 1]
            }
        };
        cx.arrays.push(ids);
    }
    let mut helpers: Vec<Helper> = vec![];
    for v in 0..p.nodes.len() {
        lower_node(&mut cx, v, &mut helpers)?;
    }
    for o in &p.outputs {
        let e = cx.v(o.value);
        let local = cx.lir.locals[cx.vals[o.value][0]].ty;
        let e = match field_type(p, o.value) {
            t if t == local => e,
            t => cast(t, e),
        };
        cx.lir.outputs.push(e);
    }
    for (k, s) in p.states.iter().enumerate() {
        let e = rs(cx.v(s.next), p.fmt(s.next).frac, p.state_fmt(k).frac);
        cx.lir.next_state.push(match field_type(p, s.node) {
            T::I32 => e,
            t => cast(t, e),
        });
    }
    helpers.sort();
    helpers.dedup();
    if helpers.contains(&Helper::Trig16) {
        cx.lir.arrays.push(Array {
            name: TRIG16_ARRAY.to_string(),
            elem: T::I16,
            values: trig_table16(),
            table: None,
            part: "",
        });
    }
    if helpers.contains(&Helper::Trig32) {
        cx.lir.arrays.push(Array {
            name: TRIG32_ARRAY.to_string(),
            elem: T::I32,
            values: trig_table32().iter().flat_map(|&(c, s)| [c, s]).collect(),
            table: None,
            part: "",
        });
    }
    if helpers.contains(&Helper::Disk64) {
        cx.lir.arrays.push(Array {
            name: RSQRT64_ARRAY.to_string(),
            elem: T::I32,
            values: rsqrt64_seed().to_vec(),
            table: None,
            part: "",
        });
    }
    if helpers.contains(&Helper::Disk) {
        cx.lir.arrays.push(Array {
            name: RSQRT_ARRAY.to_string(),
            elem: T::U16,
            values: rsqrt_seed().to_vec(),
            table: None,
            part: "",
        });
    }
    cx.lir.helpers = helpers;
    mark_frame(&mut cx.lir);
    Ok(cx.lir)
}

/// Every local of an expression.
pub fn locals_of(e: &E, out: &mut Vec<usize>) {
    match e {
        E::Local(k) => out.push(*k),
        E::Input(_) | E::State(_) | E::Lit(..) | E::Call(_) => {}
        E::Cast(_, a)
        | E::Neg(a)
        | E::Shr(a, _)
        | E::MulPow2(a, _)
        | E::And(a, _)
        | E::Clamp(a, _, _) => locals_of(a, out),
        E::Add(a, b) | E::Sub(a, b) | E::Mul(a, b) => {
            locals_of(a, out);
            locals_of(b, out)
        }
        E::Select(a, b, c, d) => {
            for x in [a, b, c, d] {
                locals_of(x, out)
            }
        }
        E::Table(_, i) => locals_of(i, out),
    }
}

/// The locals read by `stmts` (and `result`).
pub fn reads(stmts: &[Stmt], result: Option<&E>) -> Vec<usize> {
    let mut v = vec![];
    for s in stmts {
        match s {
            Stmt::Let { e, .. } => locals_of(e, &mut v),
            Stmt::Call { args, .. } => args.iter().for_each(|a| locals_of(a, &mut v)),
            Stmt::Comment(_) => {}
        }
    }
    if let Some(r) = result {
        locals_of(r, &mut v);
    }
    v
}

/// Mark the locals the functions read but do not define as frame locals.
fn mark_frame(l: &mut Lir) {
    for f in &l.funcs {
        let own: Vec<usize> = f
            .body
            .iter()
            .filter_map(|s| match s {
                Stmt::Let { dst, .. } => Some(*dst),
                _ => None,
            })
            .collect();
        for k in reads(&f.body, Some(&f.result)) {
            if !own.contains(&k) {
                l.locals[k].frame = true;
            }
        }
    }
}

fn lower_node(cx: &mut Cx, v: V, helpers: &mut Vec<Helper>) -> Result<()> {
    let p = cx.p;
    let n = &p.nodes[v];
    let name = cx.name(v);
    let what = super::describe(p, v);
    cx.lir.body.push(Stmt::Comment(what));
    let mul_64 = p.costs.mul_64;
    let wb = p.weight_bits;
    match &n.op {
        Op::Input(k) => {
            let e = match field_type(p, v) {
                T::U32 | T::I32 => E::Input(*k),
                _ => cast(T::I32, E::Input(*k)),
            };
            let ty = if n.ty == Ty::Angle { T::U32 } else { T::I32 };
            let d = cx.let_(name, ty, e);
            cx.vals[v] = vec![d];
        }
        Op::State(k) => {
            let e = if field_type(p, v) == T::I32 {
                E::State(*k)
            } else {
                cast(T::I32, E::State(*k))
            };
            let d = cx.let_(name, T::I32, e);
            cx.vals[v] = vec![d];
        }
        Op::Const(c) => {
            let d = cx.let_(name, T::I32, lit32(p.fmt(v).quantize(*c)));
            cx.vals[v] = vec![d];
        }
        Op::Add(a, b) | Op::Sub(a, b) => {
            let fo = cx.frac(v);
            let x = rs(cx.v(*a), cx.frac(*a), fo);
            let y = rs(cx.v(*b), cx.frac(*b), fo);
            let e = if matches!(n.op, Op::Add(..)) {
                E::Add(x.b(), y.b())
            } else {
                E::Sub(x.b(), y.b())
            };
            let d = cx.let_(name, T::I32, e);
            cx.vals[v] = vec![d];
        }
        Op::Neg(a) => {
            let e = E::Neg(rs(cx.v(*a), cx.frac(*a), cx.frac(v)).b());
            let d = cx.let_(name, T::I32, e);
            cx.vals[v] = vec![d];
        }
        Op::Mul(a, b) => {
            let (fa, fb, fo) = (cx.frac(*a), cx.frac(*b), cx.frac(v));
            let (wa, wbb) = (cx.width(*a), cx.width(*b));
            let s = fa + fb - fo;
            let e = if wa + wbb <= 32 {
                rs(E::Mul(cx.v(*a).b(), cx.v(*b).b()), fa + fb, fo)
            } else if mul_64 || wa.min(wbb) > 16 || s < 16 {
                rs64(
                    E::Mul(cast(T::I64, cx.v(*a)).b(), cast(T::I64, cx.v(*b)).b()),
                    fa + fb,
                    fo,
                )
            } else {
                // a 32-bit by 16-bit product from 16-bit halves, exactly:
                // floor(a b / 2^s) = floor((ah b + floor(al b / 2^16)) / 2^(s-16)),
                // a = ah 2^16 + al, 0 <= al < 2^16 (|ah b| <= 2^30, |al b| < 2^31)
                let (big, small) = if wa > wbb { (*a, *b) } else { (*b, *a) };
                let hi = cx.let_(format!("{name}_hi"), T::I32, E::Shr(cx.v(big).b(), 16));
                let lo = cx.let_(format!("{name}_lo"), T::I32, E::And(cx.v(big).b(), 0xffff));
                let sum = E::Add(
                    E::Mul(E::Local(hi).b(), cx.v(small).b()).b(),
                    E::Shr(E::Mul(E::Local(lo).b(), cx.v(small).b()).b(), 16).b(),
                );
                E::Shr(sum.b(), (s - 16) as u32)
            };
            let d = cx.let_(name, T::I32, e);
            cx.vals[v] = vec![d];
        }
        Op::Rescale(a) => {
            let d = cx.let_(name, T::I32, rs(cx.v(*a), cx.frac(*a), cx.frac(v)));
            cx.vals[v] = vec![d];
        }
        Op::Clamp { x, lo, hi } => {
            let fx = p.fmt(*x);
            let (l, h) = clamp_bounds(*lo, *hi, fx);
            let e = rs(E::Clamp(cx.v(*x).b(), l, h), fx.frac, cx.frac(v));
            let d = cx.let_(name, T::I32, e);
            cx.vals[v] = vec![d];
        }
        Op::Select {
            a,
            b,
            then,
            otherwise,
        } => {
            let fc = cx.frac(*a).min(cx.frac(*b));
            let fo = cx.frac(v);
            let e = E::Select(
                rs(cx.v(*a), cx.frac(*a), fc).b(),
                rs(cx.v(*b), cx.frac(*b), fc).b(),
                rs(cx.v(*then), cx.frac(*then), fo).b(),
                rs(cx.v(*otherwise), cx.frac(*otherwise), fo).b(),
            );
            let d = cx.let_(name, T::I32, e);
            cx.vals[v] = vec![d];
        }
        Op::Locate { axis, x, params } => {
            let len = p.axes[*axis].len as i64;
            let prm = params
                .ok_or_else(|| Diagnostic::internal("lowering: locate without parameters"))?;
            let pos = match prm {
                LocateParams::Linear {
                    x0,
                    t_max,
                    s1,
                    k,
                    s2,
                } => {
                    let x1 = x0 + t_max;
                    let fits =
                        x0 >= i32::MIN as i64 && x1 <= i32::MAX as i64 && t_max <= i32::MAX as i64;
                    // t >> s1 fits 31 bits (quantize chose s1 so)
                    let t = if fits {
                        E::Sub(E::Clamp(cx.v(*x).b(), x0, x1).b(), lit32(x0).b())
                    } else {
                        cast(
                            T::I32,
                            E::Shr(
                                E::Sub(
                                    E::Clamp(cast(T::I64, cx.v(*x)).b(), x0, x1).b(),
                                    E::Lit(x0, T::I64).b(),
                                )
                                .b(),
                                s1,
                            ),
                        )
                    };
                    let u = if fits { E::Shr(t.b(), s1) } else { t };
                    let u = cx.let_(format!("{name}_t"), T::I32, u);
                    let umax = (t_max >> s1) as i128;
                    let e = if umax * k as i128 <= i32::MAX as i128 {
                        E::Shr(E::Mul(E::Local(u).b(), lit32(k).b()).b(), s2)
                    } else if mul_64 || k >= 1 << 15 {
                        cast(
                            T::I32,
                            E::Shr(
                                E::Mul(cast(T::I64, E::Local(u)).b(), E::Lit(k, T::I64).b()).b(),
                                s2,
                            ),
                        )
                    } else {
                        // u >= 0 (31 bits) times k < 2^15 from 16-bit halves, all terms >= 0
                        let hi = cx.let_(format!("{name}_uh"), T::I32, E::Shr(E::Local(u).b(), 16));
                        let lo = cx.let_(
                            format!("{name}_ul"),
                            T::I32,
                            E::And(E::Local(u).b(), 0xffff),
                        );
                        let ph = E::Mul(E::Local(hi).b(), lit32(k).b());
                        let pl = E::Mul(E::Local(lo).b(), lit32(k).b());
                        if s2 >= 16 {
                            E::Shr(E::Add(ph.b(), E::Shr(pl.b(), 16).b()).b(), s2 - 16)
                        } else {
                            E::Add(E::MulPow2(ph.b(), 16 - s2).b(), E::Shr(pl.b(), s2).b())
                        }
                    };
                    cx.let_(format!("{name}_pos"), T::I32, e)
                }
                LocateParams::Angle {
                    offset,
                    period,
                    pre,
                } => {
                    let post = 32 - wb - pre;
                    // ((theta - offset) period) mod 2^32, without unsigned wrap-around
                    let d = E::Add(
                        cast(T::U64, cx.v(*x)).b(),
                        E::Lit((1i64 << 32) - offset as i64, T::U64).b(),
                    );
                    let d = if period == 1 {
                        d
                    } else {
                        E::Mul(d.b(), E::Lit(period as i64, T::U64).b())
                    };
                    let t = cast(T::U32, E::And(d.b(), 0xffff_ffff));
                    let e = cast(
                        T::I32,
                        E::Shr(
                            E::Mul(E::Shr(t.b(), pre).b(), E::Lit(len, T::U32).b()).b(),
                            post,
                        ),
                    );
                    cx.let_(format!("{name}_pos"), T::I32, e)
                }
            };
            let i = cx.let_(format!("{name}_i"), T::I32, E::Shr(E::Local(pos).b(), wb));
            let w = cx.let_(
                format!("{name}_w"),
                T::I32,
                E::And(E::Local(pos).b(), (1i64 << wb) - 1),
            );
            let j = match p.axes[*axis].kind {
                AxisKind::Linear { .. } => cx.let_(
                    format!("{name}_j"),
                    T::I32,
                    E::Add(E::Local(i).b(), lit32(1).b()),
                ),
                AxisKind::Angle { .. } => cx.let_(
                    format!("{name}_j"),
                    T::I32,
                    E::Select(
                        E::Local(i).b(),
                        lit32(len - 2).b(),
                        lit32(0).b(),
                        E::Add(E::Local(i).b(), lit32(1).b()).b(),
                    ),
                ),
            };
            cx.vals[v] = vec![i, j, w];
        }
        Op::Advance { theta, turns } => {
            // (theta + rescale(turns, f, 32)) mod 2^32, in 64 bits (no unsigned wrap-around)
            let f = cx.frac(*turns);
            let t = cast(T::I64, cx.v(*turns));
            let d = if f > 32 {
                E::Shr(t.b(), (f - 32) as u32)
            } else {
                E::MulPow2(t.b(), (32 - f) as u32)
            };
            let e = cast(
                T::U32,
                E::And(
                    E::Add(cast(T::I64, cx.v(*theta)).b(), d.b()).b(),
                    0xffff_ffff,
                ),
            );
            let d = cx.let_(name, T::U32, e);
            cx.vals[v] = vec![d];
        }
        Op::Turns(x) => {
            // rescale(x, f, 32) mod 2^32, in 64 bits (no unsigned wrap-around)
            let f = cx.frac(*x);
            let t = cast(T::I64, cx.v(*x));
            let d = if f > 32 {
                E::Shr(t.b(), (f - 32) as u32)
            } else {
                E::MulPow2(t.b(), (32 - f) as u32)
            };
            let d = cx.let_(name, T::U32, cast(T::U32, E::And(d.b(), 0xffff_ffff)));
            cx.vals[v] = vec![d];
        }
        Op::Status(cs) => {
            // bit k: the operand of clamp k outside the clamp's raw bounds
            let mut word: Option<E> = None;
            for (k, &c) in cs.iter().enumerate() {
                let Op::Clamp { x, lo, hi } = p.nodes[c].op else {
                    return Err(Diagnostic::internal(
                        "lowering: a status flag that is not a clamp",
                    ));
                };
                let (l, h) = clamp_bounds(lo, hi, p.fmt(x));
                let bit = lit32(1i64 << k);
                let e = E::Select(
                    cx.v(x).b(),
                    lit32(h).b(),
                    bit.clone().b(),
                    E::Select(lit32(l).b(), cx.v(x).b(), bit.b(), lit32(0).b()).b(),
                );
                word = Some(match word {
                    None => e,
                    Some(w) => E::Add(w.b(), e.b()),
                });
            }
            let d = cx.let_(name, T::I32, word.unwrap_or(lit32(0)));
            cx.vals[v] = vec![d];
        }
        Op::Phase {
            theta, k, offset, ..
        } => {
            let e = cast(
                T::U32,
                E::And(
                    E::Add(
                        E::Mul(
                            cast(T::U64, cx.v(*theta)).b(),
                            E::Lit(*k as i64, T::U64).b(),
                        )
                        .b(),
                        E::Lit(*offset as i64, T::U64).b(),
                    )
                    .b(),
                    0xffff_ffff,
                ),
            );
            let d = cx.let_(name, T::U32, e);
            cx.vals[v] = vec![d];
        }
        Op::Trig(ph) => {
            let h = match p.trig {
                TrigMode::Lerp16 => Helper::Trig16,
                TrigMode::Taylor32 => Helper::Trig32,
            };
            helpers.push(h);
            let c = cx.local(format!("{name}_cos"), T::I32);
            let s = cx.local(format!("{name}_sin"), T::I32);
            cx.lir.body.push(Stmt::Call {
                dst: vec![c, s],
                helper: h,
                args: vec![cx.v(*ph)],
            });
            cx.vals[v] = vec![c, s];
        }
        Op::Weights(locs) => {
            let one = 1i64 << wb;
            let w0 = E::Local(cx.vals[locs[0]][2]);
            let a = cx.let_(
                format!("{name}_w0"),
                T::I32,
                E::Sub(lit32(one).b(), w0.clone().b()),
            );
            let b = cx.let_(format!("{name}_w1"), T::I32, w0);
            let mut ws = vec![a, b];
            for (k, &l) in locs.iter().enumerate().skip(1) {
                let wk = E::Local(cx.vals[l][2]);
                let half = ws.len();
                let mut next = vec![0usize; 2 * half];
                for (m, &wm) in ws.clone().iter().enumerate() {
                    let prod = if 2 * wb < 31 {
                        E::Shr(E::Mul(E::Local(wm).b(), wk.clone().b()).b(), wb)
                    } else {
                        cast(
                            T::I32,
                            E::Shr(
                                E::Mul(
                                    cast(T::I64, E::Local(wm)).b(),
                                    cast(T::I64, wk.clone()).b(),
                                )
                                .b(),
                                wb,
                            ),
                        )
                    };
                    let u = cx.let_(format!("{name}_u{k}_{m}"), T::I32, prod);
                    let lo = cx.let_(
                        format!("{name}_w{k}_{m}"),
                        T::I32,
                        E::Sub(E::Local(wm).b(), E::Local(u).b()),
                    );
                    next[m] = lo;
                    next[m + half] = u;
                }
                ws = next;
            }
            cx.vals[v] = ws;
        }
        Op::Interp {
            table,
            at,
            basis,
            params,
        } => {
            let prm = params
                .ok_or_else(|| Diagnostic::internal("lowering: interp without parameters"))?;
            let t = &p.tables[*table];
            let outer = std::mem::take(&mut cx.lir.body);
            let locs = p.weight_locs(*at).to_vec();
            let dims: Vec<i64> = t.axes.iter().map(|&a| p.axes[a].len as i64).collect();
            let nax = dims.len();
            let mut stride = vec![1i64; nax];
            for k in (0..nax.saturating_sub(1)).rev() {
                stride[k] = stride[k + 1] * dims[k + 1];
            }
            // The node of corner 0 (every axis at its lower node) and, per corner, its
            // offset: a constant stride along a linear axis (j = i + 1 there), and j - i
            // (1, or 1 - len where the angle wraps) times the stride along an angle axis.
            let lo_node = {
                let mut e: Option<E> = None;
                for k in 0..nax {
                    let node = E::Local(cx.vals[locs[k]][0]);
                    let term = if stride[k] == 1 {
                        node
                    } else {
                        E::Mul(node.b(), lit32(stride[k]).b())
                    };
                    e = Some(match e {
                        None => term,
                        Some(x) => E::Add(x.b(), term.b()),
                    });
                }
                e.unwrap_or(lit32(0))
            };
            let base = cx.let_(format!("{name}_n"), T::I32, lo_node);
            let wraps: Vec<Option<usize>> = (0..nax)
                .map(|k| match p.axes[t.axes[k]].kind {
                    AxisKind::Linear { .. } => None,
                    AxisKind::Angle { .. } => {
                        let (i, j) = (cx.vals[locs[k]][0], cx.vals[locs[k]][1]);
                        Some(cx.let_(
                            format!("{name}_d{k}"),
                            T::I32,
                            E::Sub(E::Local(j).b(), E::Local(i).b()),
                        ))
                    }
                })
                .collect();
            // the element index of corner c, item h of records of `rec` items
            let index = |c: usize, rec: i64, h: i64, base: usize| -> E {
                let mut off = h;
                let mut e = E::Local(base);
                for k in 0..nax {
                    if c >> k & 1 == 1 {
                        match wraps[k] {
                            None => off += stride[k] * rec,
                            Some(d) => {
                                let m = stride[k] * rec;
                                let term = if m == 1 {
                                    E::Local(d)
                                } else {
                                    E::Mul(E::Local(d).b(), lit32(m).b())
                                };
                                e = E::Add(e.b(), term.b());
                            }
                        }
                    }
                }
                if off == 0 {
                    e
                } else {
                    E::Add(e.b(), lit32(off).b())
                }
            };
            let weights = cx.vals[*at].clone();
            let acc_t = if prm.wide { T::I64 } else { T::I32 };
            let fo = cx.frac(v);
            let (corner_vals, fc): (Vec<E>, i32) = match &t.repr {
                TableRepr::Grid { fmt, .. } => {
                    let arr = cx.arrays[*table][0];
                    (
                        (0..1usize << nax)
                            .map(|c| cast(acc_t, E::Table(arr, index(c, 1, 0, base).b())))
                            .collect(),
                        fmt.frac,
                    )
                }
                TableRepr::Fourier {
                    mean_fmt,
                    harm_fmt,
                    raw,
                    ..
                } => {
                    let (am, ah) = (cx.arrays[*table][0], cx.arrays[*table][1]);
                    let rec = t.repr.record() as i64;
                    let fb = p.basis_frac;
                    let shift = (harm_fmt.frac + fb - mean_fmt.frac) as u32;
                    let ct = if prm.wide_corner { T::I64 } else { T::I32 };
                    // The mean enters after the shift when that is exact (its scale is at
                    // least the shift's): floor((m 2^s + h) / 2^pre) = m 2^(s - pre) +
                    // floor(h / 2^pre), with each part proven to fit 32 bits from the
                    // table's values.
                    let lim = 1i128 << 31;
                    let bb = basis_bound(fb);
                    let r = rec as usize;
                    let max_mean = raw
                        .iter()
                        .step_by(r)
                        .map(|v| v.unsigned_abs() as i128)
                        .max()
                        .unwrap_or(0);
                    let max_harm = raw
                        .chunks(r)
                        .map(|x| {
                            x[1..]
                                .iter()
                                .map(|v| v.unsigned_abs() as i128)
                                .sum::<i128>()
                                * bb
                        })
                        .max()
                        .unwrap_or(0);
                    let split = shift >= prm.pre
                        && (max_mean << (shift - prm.pre)) < lim
                        && (max_harm >> prm.pre) < lim;
                    let ht = if max_harm < lim { T::I32 } else { T::I64 };
                    let hbase = if rec - 1 == 1 {
                        base
                    } else {
                        cx.let_(
                            format!("{name}_h"),
                            T::I32,
                            E::Mul(E::Local(base).b(), lit32(rec - 1).b()),
                        )
                    };
                    let mut out = vec![];
                    for c in 0..1usize << nax {
                        let mean = E::Table(am, index(c, 1, 0, base).b());
                        let ty = if split { ht } else { ct };
                        let mut sum: Option<E> = if split {
                            None
                        } else {
                            Some(E::MulPow2(cast(ct, mean.clone()).b(), shift))
                        };
                        for (j, &bv) in basis.iter().enumerate() {
                            let term = E::Mul(
                                cast(ty, E::Table(ah, index(c, rec - 1, j as i64, hbase).b())).b(),
                                cast(ty, cx.v(bv)).b(),
                            );
                            sum = Some(match sum {
                                None => term,
                                Some(x) => E::Add(x.b(), term.b()),
                            });
                        }
                        let sum = sum.unwrap_or(E::Lit(0, ty));
                        let shifted = if ty == T::I64 {
                            cast(T::I32, E::Shr(sum.b(), prm.pre))
                        } else {
                            E::Shr(sum.b(), prm.pre)
                        };
                        let a = if split {
                            E::Add(
                                E::MulPow2(cast(T::I32, mean).b(), shift - prm.pre).b(),
                                shifted.b(),
                            )
                        } else {
                            shifted
                        };
                        let d = cx.let_(format!("{name}_c{c}"), T::I32, a);
                        out.push(cast(acc_t, E::Local(d)));
                    }
                    (out, harm_fmt.frac + fb - prm.pre as i32)
                }
            };
            let mut acc: Option<E> = None;
            for (c, cv) in corner_vals.into_iter().enumerate() {
                let term = E::Mul(cast(acc_t, E::Local(weights[c])).b(), cv.b());
                acc = Some(match acc {
                    None => term,
                    Some(x) => E::Add(x.b(), term.b()),
                });
            }
            let acc = acc.expect("a table has at least one corner");
            let vv = if acc_t == T::I64 {
                cast(T::I32, E::Shr(acc.b(), prm.post))
            } else {
                E::Shr(acc.b(), prm.post)
            };
            let fv = fc + wb as i32 - prm.post as i32;
            let body = std::mem::replace(&mut cx.lir.body, outer);
            cx.lir.funcs.push(Func {
                name: format!("lookup_{}", super::sanitize(&name)),
                doc: super::describe(p, v),
                body,
                result: rs(vv, fv, fo),
            });
            let d = cx.let_(name, T::I32, E::Call(cx.lir.funcs.len() - 1));
            cx.vals[v] = vec![d];
        }
        Op::DiskLimit { x, y, params, .. } => {
            let d = params
                .ok_or_else(|| Diagnostic::internal("lowering: disk limit without parameters"))?;
            let (fx, fy, fo) = (cx.frac(*x), cx.frac(*y), cx.frac(v));
            let helper = match d.mode {
                DiskMode::Narrow => Helper::Disk,
                DiskMode::Wide => Helper::Disk64,
            };
            helpers.push(helper);
            let args = if d.mode == DiskMode::Wide {
                vec![
                    cx.v(*x),
                    cx.v(*y),
                    lit32((fx - d.f) as i64),
                    lit32((fy - d.f) as i64),
                    lit32((fo - fx) as i64),
                    lit32((fo - fy) as i64),
                    E::Lit(d.r2 as i64, T::I64),
                    lit32(2 * d.f as i64),
                    lit32(d.fw as i64),
                    E::Lit(d.r_raw, T::I64),
                    lit32((d.fr + d.fw - 30) as i64),
                    lit32((30 + d.f - fo) as i64),
                ]
            } else {
                vec![
                    cx.v(*x),
                    cx.v(*y),
                    lit32((fx - d.f) as i64),
                    lit32((fy - d.f) as i64),
                    lit32((fo - fx) as i64),
                    lit32((fo - fy) as i64),
                    lit32(d.r_raw),
                    lit32((d.fr - d.f) as i64),
                    lit32((d.fr - fo) as i64),
                ]
            };
            let a = cx.local(format!("{name}_x"), T::I32);
            let b = cx.local(format!("{name}_y"), T::I32);
            let s = cx.local(format!("{name}_s"), T::I32);
            cx.lir.body.push(Stmt::Call {
                dst: vec![a, b, s],
                helper,
                args,
            });
            cx.vals[v] = vec![a, b, s];
        }
        Op::Part(a, k) => {
            let src = cx.part(*a, *k as usize);
            let from = match p.nodes[*a].op {
                Op::Trig(_) => p.trig.frac(),
                Op::DiskLimit { .. } if *k == 2 => p.disk.scale_frac(),
                _ => cx.frac(*a),
            };
            let d = cx.let_(name, T::I32, rs(src, from, cx.frac(v)));
            cx.vals[v] = vec![d];
        }
    }
    Ok(())
}
