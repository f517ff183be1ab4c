//! The lowered step as a flat dataflow graph of bit-vector operations: what the Verilog
//! printer and the schedules read.
//!
//! Owns: the translation of every statement form of the shared lowering ([`Lir`]) into
//! nodes of explicit width and signedness, the contract's helpers (sine and cosine, the disk
//! limits) written out as nodes of the same kinds (their data-dependent control flow as
//! selects, priority encoders and variable shifts; the widths are those the HLS C++ helpers
//! state, `templates/hls/source.cpp`), the operand widths of every product (from
//! [`crate::back::hls::ranges`]) and an evaluator of the graph ([`Graph::eval`]) the unit
//! tests run against the interpreter. Must not: choose formats, or schedule (see
//! [`super::schedule`]).
//!
//! The semantics of a node of width `w` and signedness `s`: its operands are extended (by
//! their own signedness) or cut to `w` bits and the result is taken modulo `2^w`, except
//! that a right shift shifts the whole operand before the cut, a comparison compares the
//! operands' exact values, and a product multiplies its operands narrowed to `wa` and `wb`
//! signed bits (the value needs no more: `ranges` proved it).

use crate::back::hls::ranges::{bits, Ranges};
use crate::back::lir::{Lir, Stmt, E, T};
use crate::error::{Diagnostic, Result};
use crate::ir::Program;

/// A node's index.
pub type N = usize;

/// A comparison of two nodes' exact values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cmp {
    Gt,
    Le,
    Eq,
    Ne,
    Lt,
    Ge,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Op {
    Input(usize),
    State(usize),
    Const(i128),
    Add(N, N),
    Sub(N, N),
    Neg(N),
    /// A product of operands narrowed to `wa` and `wb` signed bits.
    Mul {
        a: N,
        b: N,
        wa: u32,
        wb: u32,
    },
    /// Right shift by a constant: arithmetic of a signed operand, logical of an unsigned.
    Shr(N, u32),
    Shl(N, u32),
    /// Shifts by the (non-negative) value of a node.
    ShrV(N, N),
    ShlV(N, N),
    And(N, i128),
    Or(N, N),
    Clamp(N, i128, i128),
    /// `a cmp b ? t : o`.
    Select {
        cmp: Cmp,
        a: N,
        b: N,
        t: N,
        o: N,
    },
    /// Element `idx` of array `arr` of the lowering.
    Rom {
        arr: usize,
        idx: N,
    },
    /// The operand extended or cut to the node's width.
    Resize(N),
    /// `floor(log2 x)` of a positive operand.
    Log2(N),
}

impl Op {
    /// The operands.
    pub fn deps(&self) -> Vec<N> {
        match *self {
            Op::Input(_) | Op::State(_) | Op::Const(_) => vec![],
            Op::Neg(a)
            | Op::Shr(a, _)
            | Op::Shl(a, _)
            | Op::And(a, _)
            | Op::Clamp(a, _, _)
            | Op::Resize(a)
            | Op::Log2(a) => vec![a],
            Op::Rom { idx, .. } => vec![idx],
            Op::Add(a, b) | Op::Sub(a, b) | Op::Or(a, b) | Op::ShrV(a, b) | Op::ShlV(a, b) => {
                vec![a, b]
            }
            Op::Mul { a, b, .. } => vec![a, b],
            Op::Select { a, b, t, o, .. } => vec![a, b, t, o],
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    pub op: Op,
    pub w: u32,
    pub signed: bool,
    /// The lowering's label of the value, if it is a local's (the printer names its wire
    /// after it).
    pub label: Option<String>,
}

/// The graph: nodes in topological order, the outputs' and next states' nodes (in the API
/// fields' widths).
#[derive(Clone, Debug, PartialEq)]
pub struct Graph {
    pub nodes: Vec<Node>,
    pub outputs: Vec<N>,
    pub next_state: Vec<N>,
    /// Per input and per state: its field's width and signedness.
    pub inputs: Vec<(u32, bool)>,
    pub states: Vec<(u32, bool)>,
}

fn tw(t: T) -> (u32, bool) {
    (t.bits(), t.signed())
}

/// The wrapped value of `v` in `w` bits of signedness `s`.
pub fn wrap(v: i128, w: u32, s: bool) -> i128 {
    let m = v & ((1i128 << w) - 1);
    if s && (m >> (w - 1)) & 1 == 1 {
        m - (1i128 << w)
    } else {
        m
    }
}

struct Builder<'a> {
    p: &'a Program,
    lir: &'a Lir,
    r: Ranges<'a>,
    g: Graph,
    local: Vec<Option<N>>,
    func: Vec<Option<N>>,
    consts: Vec<((i128, u32, bool), N)>,
}

impl Builder<'_> {
    fn push(&mut self, op: Op, (w, signed): (u32, bool)) -> N {
        self.g.nodes.push(Node {
            op,
            w,
            signed,
            label: None,
        });
        self.g.nodes.len() - 1
    }
    fn k(&mut self, v: i128, (w, s): (u32, bool)) -> N {
        let v = wrap(v, w, s);
        if let Some(&(_, n)) = self.consts.iter().find(|c| c.0 == (v, w, s)) {
            return n;
        }
        let n = self.push(Op::Const(v), (w, s));
        self.consts.push(((v, w, s), n));
        n
    }
    fn ws(&self, n: N) -> (u32, bool) {
        (self.g.nodes[n].w, self.g.nodes[n].signed)
    }
    /// The signed width a product's operand `e` needs.
    fn mul_width(&self, e: &E) -> u32 {
        let t = self.r.ty(e);
        let w = self.r.width(e);
        if t.signed() {
            w
        } else {
            w + 1
        }
    }

    fn expr(&mut self, e: &E) -> Result<N> {
        let t = tw(self.lir.ty(self.p, e));
        Ok(match e {
            E::Local(k) => self.local[*k].ok_or_else(|| {
                Diagnostic::internal(format!("Verilog back end: local {k} read before it is set"))
            })?,
            E::Input(k) => self.push(Op::Input(*k), t),
            E::State(k) => self.push(Op::State(*k), t),
            E::Lit(v, _) => self.k(*v as i128, t),
            E::Cast(_, a) => {
                let a = self.expr(a)?;
                if self.ws(a) == t {
                    a
                } else {
                    self.push(Op::Resize(a), t)
                }
            }
            E::Add(a, b) => {
                let (a, b) = (self.expr(a)?, self.expr(b)?);
                self.push(Op::Add(a, b), t)
            }
            E::Sub(a, b) => {
                let (a, b) = (self.expr(a)?, self.expr(b)?);
                self.push(Op::Sub(a, b), t)
            }
            E::Neg(a) => {
                let a = self.expr(a)?;
                self.push(Op::Neg(a), t)
            }
            E::Mul(a, b) => {
                let (wa, wb) = (self.mul_width(a), self.mul_width(b));
                let (a, b) = (self.expr(a)?, self.expr(b)?);
                self.push(Op::Mul { a, b, wa, wb }, t)
            }
            E::Shr(a, s) => {
                let a = self.expr(a)?;
                self.push(Op::Shr(a, *s), t)
            }
            E::MulPow2(a, s) => {
                let a = self.expr(a)?;
                self.push(Op::Shl(a, *s), t)
            }
            E::And(a, m) => {
                let a = self.expr(a)?;
                self.push(Op::And(a, *m as i128), t)
            }
            E::Clamp(a, lo, hi) => {
                let a = self.expr(a)?;
                self.push(Op::Clamp(a, *lo as i128, *hi as i128), t)
            }
            E::Select(a, b, x, y) => {
                let (a, b) = (self.expr(a)?, self.expr(b)?);
                let (x, y) = (self.expr(x)?, self.expr(y)?);
                self.push(
                    Op::Select {
                        cmp: Cmp::Gt,
                        a,
                        b,
                        t: x,
                        o: y,
                    },
                    t,
                )
            }
            E::Table(arr, i) => {
                let idx = self.expr(i)?;
                self.push(Op::Rom { arr: *arr, idx }, t)
            }
            E::Call(k) => {
                if let Some(n) = self.func[*k] {
                    n
                } else {
                    let f = &self.lir.funcs[*k];
                    for s in &f.body {
                        self.stmt(s)?;
                    }
                    let n = self.expr(&f.result)?;
                    self.func[*k] = Some(n);
                    n
                }
            }
            E::Float(_) | E::Apply(..) => {
                return Err(Diagnostic::internal(
                    "Verilog back end: the float lowering has no Verilog form",
                ))
            }
        })
    }

    fn stmt(&mut self, s: &Stmt) -> Result<()> {
        match s {
            Stmt::Comment(_) => {}
            Stmt::Let { dst, e } => {
                let n = self.expr(e)?;
                if self.g.nodes[n].label.is_none() {
                    self.g.nodes[n].label = Some(self.lir.locals[*dst].name.clone());
                }
                self.local[*dst] = Some(n);
            }
            Stmt::Call { dst, helper, args } => {
                let a: Vec<N> = args.iter().map(|x| self.expr(x)).collect::<Result<_>>()?;
                let lits: Vec<i128> = args
                    .iter()
                    .map(|x| match x {
                        E::Lit(v, _) => *v as i128,
                        _ => 0,
                    })
                    .collect();
                let outs = super::helpers::expand(self, *helper, &a, &lits)?;
                for (&d, n) in dst.iter().zip(outs) {
                    if self.g.nodes[n].label.is_none() {
                        self.g.nodes[n].label = Some(self.lir.locals[d].name.clone());
                    }
                    self.local[d] = Some(n);
                }
            }
        }
        Ok(())
    }
}

/// What the helpers' expansion needs of the builder.
pub(super) trait Emit {
    fn op(&mut self, op: Op, w: u32, signed: bool) -> N;
    fn lit(&mut self, v: i128, w: u32, signed: bool) -> N;
    fn width(&self, n: N) -> (u32, bool);
    /// The array index of helper array `name`.
    fn array(&self, name: &str) -> Result<usize>;
    /// The element width and signedness of array `k`.
    fn elem(&self, k: usize) -> (u32, bool);
}

impl Emit for Builder<'_> {
    fn op(&mut self, op: Op, w: u32, signed: bool) -> N {
        self.push(op, (w, signed))
    }
    fn lit(&mut self, v: i128, w: u32, signed: bool) -> N {
        self.k(v, (w, signed))
    }
    fn width(&self, n: N) -> (u32, bool) {
        self.ws(n)
    }
    fn array(&self, name: &str) -> Result<usize> {
        self.lir
            .arrays
            .iter()
            .position(|a| a.table.is_none() && a.name == name)
            .ok_or_else(|| {
                Diagnostic::internal(format!("Verilog back end: no helper array {name}"))
            })
    }
    fn elem(&self, k: usize) -> (u32, bool) {
        tw(self.lir.arrays[k].elem)
    }
}

/// The graph of `lir` (the fixed-point lowering of `p`).
pub fn build(p: &Program, lir: &Lir) -> Result<Graph> {
    let field = |v| tw(lir.field_type(p, v));
    let mut b = Builder {
        p,
        lir,
        r: Ranges::new(p, lir),
        g: Graph {
            nodes: vec![],
            outputs: vec![],
            next_state: vec![],
            inputs: p.inputs.iter().map(|i| field(i.node)).collect(),
            states: p.states.iter().map(|s| field(s.node)).collect(),
        },
        local: vec![None; lir.locals.len()],
        func: vec![None; lir.funcs.len()],
        consts: vec![],
    };
    for s in &lir.body {
        b.stmt(s)?;
    }
    for (k, e) in lir.outputs.iter().enumerate() {
        let n = b.expr(e)?;
        let want = field(p.outputs[k].value);
        let n = if b.ws(n) == want {
            n
        } else {
            b.push(Op::Resize(n), want)
        };
        b.g.outputs.push(n);
    }
    for (k, e) in lir.next_state.iter().enumerate() {
        let n = b.expr(e)?;
        let want = field(p.states[k].node);
        let n = if b.ws(n) == want {
            n
        } else {
            b.push(Op::Resize(n), want)
        };
        b.g.next_state.push(n);
    }
    Ok(prune(b.g))
}

/// The graph without the nodes no output or next state reads (renumbered, order kept).
fn prune(g: Graph) -> Graph {
    let n = g.nodes.len();
    let mut live = vec![false; n];
    for &r in g.outputs.iter().chain(&g.next_state) {
        live[r] = true;
    }
    for k in (0..n).rev() {
        if live[k] {
            for d in g.nodes[k].op.deps() {
                live[d] = true;
            }
        }
    }
    let mut map = vec![usize::MAX; n];
    let mut nodes = vec![];
    for (k, node) in g.nodes.into_iter().enumerate() {
        if live[k] {
            map[k] = nodes.len();
            let mut node = node;
            remap(&mut node.op, &map);
            nodes.push(node);
        }
    }
    Graph {
        nodes,
        outputs: g.outputs.iter().map(|&k| map[k]).collect(),
        next_state: g.next_state.iter().map(|&k| map[k]).collect(),
        inputs: g.inputs,
        states: g.states,
    }
}

fn remap(op: &mut Op, m: &[usize]) {
    match op {
        Op::Input(_) | Op::State(_) | Op::Const(_) => {}
        Op::Neg(a)
        | Op::Shr(a, _)
        | Op::Shl(a, _)
        | Op::And(a, _)
        | Op::Clamp(a, _, _)
        | Op::Resize(a)
        | Op::Log2(a) => *a = m[*a],
        Op::Rom { idx, .. } => *idx = m[*idx],
        Op::Add(a, b) | Op::Sub(a, b) | Op::Or(a, b) | Op::ShrV(a, b) | Op::ShlV(a, b) => {
            *a = m[*a];
            *b = m[*b];
        }
        Op::Mul { a, b, .. } => {
            *a = m[*a];
            *b = m[*b];
        }
        Op::Select { a, b, t, o, .. } => {
            *a = m[*a];
            *b = m[*b];
            *t = m[*t];
            *o = m[*o];
        }
    }
}

impl Graph {
    /// The products.
    pub fn products(&self) -> Vec<N> {
        (0..self.nodes.len())
            .filter(|&k| matches!(self.nodes[k].op, Op::Mul { .. }))
            .collect()
    }

    /// Evaluate the graph on raw inputs and states (`arrays`: the lowering's arrays'
    /// values), every node's value as the hardware computes it.
    pub fn eval(&self, arrays: &[Vec<i64>], inputs: &[i64], states: &[i64]) -> Result<Vec<i128>> {
        let mut v = vec![0i128; self.nodes.len()];
        for (k, n) in self.nodes.iter().enumerate() {
            let (w, s) = (n.w, n.signed);
            let x = match n.op {
                Op::Input(i) => inputs[i] as i128,
                Op::State(i) => states[i] as i128,
                Op::Const(c) => c,
                Op::Add(a, b) => v[a] + v[b],
                Op::Sub(a, b) => v[a] - v[b],
                Op::Neg(a) => -v[a],
                // the operands narrowed to their declared widths, as the hardware does (a
                // value that does not fit, in a branch a select drops, changes)
                Op::Mul { a, b, wa, wb } => wrap(v[a], wa, true) * wrap(v[b], wb, true),
                Op::Shr(a, sh) => v[a] >> sh.min(126),
                Op::Shl(a, sh) => wrap(v[a], w, s) << sh.min(126),
                Op::ShrV(a, b) => v[a] >> (v[b].clamp(0, 126) as u32),
                Op::ShlV(a, b) => {
                    let sh = v[b].clamp(0, 127) as u32;
                    if sh >= w {
                        0
                    } else {
                        wrap(v[a], w, s) << sh
                    }
                }
                Op::And(a, m) => v[a] & m,
                Op::Or(a, b) => v[a] | v[b],
                Op::Clamp(a, lo, hi) => v[a].clamp(lo, hi),
                Op::Select { cmp, a, b, t, o } => {
                    let (x, y) = (v[a], v[b]);
                    let c = match cmp {
                        Cmp::Gt => x > y,
                        Cmp::Le => x <= y,
                        Cmp::Eq => x == y,
                        Cmp::Ne => x != y,
                        Cmp::Lt => x < y,
                        Cmp::Ge => x >= y,
                    };
                    if c {
                        v[t]
                    } else {
                        v[o]
                    }
                }
                // out of the table (only in a branch a select drops): 0
                Op::Rom { arr, idx } => usize::try_from(v[idx])
                    .ok()
                    .and_then(|i| arrays[arr].get(i))
                    .map_or(0, |&x| x as i128),
                Op::Resize(a) => v[a],
                Op::Log2(a) => {
                    if v[a] <= 0 {
                        0
                    } else {
                        127 - v[a].leading_zeros() as i128
                    }
                }
            };
            v[k] = wrap(x, w, s);
        }
        Ok(v)
    }
}

/// The signed width of a constant.
pub fn const_bits(v: i128) -> u32 {
    bits((v, v), true)
}

/// `g` with every product wider than `max` x `max` signed bits split into partial products
/// of at most that size (the low parts unsigned, `max - 1` bits, the top part signed),
/// summed with shifts: the same values.
pub fn split_products(g: &Graph, max: u32) -> Graph {
    let mut out: Vec<Node> = Vec::with_capacity(g.nodes.len());
    let mut map = vec![0usize; g.nodes.len()];
    fn push(out: &mut Vec<Node>, op: Op, w: u32, signed: bool) -> N {
        out.push(Node {
            op,
            w,
            signed,
            label: None,
        });
        out.len() - 1
    }
    fn mul(out: &mut Vec<Node>, a: N, b: N, wa: u32, wb: u32, max: u32) -> N {
        if wa > max && wa >= wb {
            return mul(out, b, a, wb, wa, max);
        }
        if wb <= max {
            return push(out, Op::Mul { a, b, wa, wb }, wa + wb, true);
        }
        let k = max - 1;
        let (bw, bs) = (out[b].w, out[b].signed);
        let lo = push(out, Op::And(b, (1i128 << k) - 1), k + 1, true);
        let hi = push(out, Op::Shr(b, k), bw, bs);
        let p_hi = mul(out, a, hi, wa, wb - k, max);
        let p_lo = mul(out, a, lo, wa, k + 1, max);
        let w = wa + wb;
        let p_hi = push(out, Op::Resize(p_hi), w, true);
        let p_hi = push(out, Op::Shl(p_hi, k), w, true);
        let p_lo = push(out, Op::Resize(p_lo), w, true);
        push(out, Op::Add(p_hi, p_lo), w, true)
    }
    for (k, n) in g.nodes.iter().enumerate() {
        let mut op = n.op.clone();
        remap(&mut op, &map);
        map[k] = match op {
            Op::Mul { a, b, wa, wb } if wa > max || wb > max => {
                let p = mul(&mut out, a, b, wa, wb, max);
                let r = push(&mut out, Op::Resize(p), n.w, n.signed);
                out[r].label = n.label.clone();
                r
            }
            op => {
                out.push(Node {
                    op,
                    w: n.w,
                    signed: n.signed,
                    label: n.label.clone(),
                });
                out.len() - 1
            }
        };
    }
    Graph {
        nodes: out,
        outputs: g.outputs.iter().map(|&k| map[k]).collect(),
        next_state: g.next_state.iter().map(|&k| map[k]).collect(),
        inputs: g.inputs.clone(),
        states: g.states.clone(),
    }
}
