//! Value intervals of the lowered step ([`Lir`]), for the hardware widths of its products.
//!
//! Owns: an interval per local and per expression, from the raw ranges of the API fields
//! (every value a port of its format's width can hold), the table contents and the helpers'
//! result ranges, through the exact semantics of each expression. Every Lir expression is
//! proven to fit its type (`quantize`), so an interval is also cut to its type's range.
//! Must not: choose formats (it reads the lowering's types, it does not change them). The HLS
//! writer prints each product with operands of the widths found here (bit-exact: a value
//! converted to a width that holds it is unchanged), and the estimate counts DSP slices from
//! them.

use crate::back::lir::{Helper, Lir, Stmt, E, T};
use crate::ir::{Program, Ty};

/// A closed interval of integers.
pub type Iv = (i128, i128);

/// The range of a type.
pub fn type_range(t: T) -> Iv {
    let b = t.bits();
    if t.signed() {
        (-(1i128 << (b - 1)), (1i128 << (b - 1)) - 1)
    } else {
        (0, (1i128 << b) - 1)
    }
}

/// The fewest bits of a two's-complement (`signed`) or plain binary value that hold `iv`.
pub fn bits(iv: Iv, signed: bool) -> u32 {
    let mut w = 1u32;
    loop {
        let (lo, hi) = if signed {
            (-(1i128 << (w - 1)), (1i128 << (w - 1)) - 1)
        } else {
            (0, (1i128 << w) - 1)
        };
        if lo <= iv.0 && iv.1 <= hi {
            return w;
        }
        w += 1;
    }
}

fn cut(iv: Iv, t: T) -> Iv {
    let (lo, hi) = type_range(t);
    let c = (iv.0.max(lo), iv.1.min(hi));
    if c.0 > c.1 {
        (lo, hi)
    } else {
        c
    }
}

fn floor_shr(x: i128, s: u32) -> i128 {
    x >> s.min(126)
}

/// The intervals of a lowered program.
pub struct Ranges<'a> {
    p: &'a Program,
    lir: &'a Lir,
    pub local: Vec<Iv>,
    /// Per out-of-line part: the interval of its result.
    pub func: Vec<Iv>,
}

/// The range of each helper result (the contract's bounds, with margin where it is
/// simplest): cosine and sine Q30 within `2^30 + 2^20`, Q15 within `2^15`; disk limit
/// components any 32-bit value, scale factors within `[0, 2^30]` or `[0, 2^15]`.
pub fn helper_ranges(h: Helper) -> Vec<Iv> {
    match h {
        Helper::Trig32 => vec![(-(1 << 30) - (1 << 20), (1 << 30) + (1 << 20)); 2],
        Helper::Trig16 => vec![(-(1 << 15), 1 << 15); 2],
        Helper::Disk => vec![type_range(T::I32), type_range(T::I32), (0, 1 << 15)],
        Helper::Disk64 => vec![type_range(T::I32), type_range(T::I32), (0, 1 << 30)],
        Helper::SinCos => unreachable!("the HLS back end reads the fixed-point lowering"),
    }
}

/// The raw range a port of `v`'s format holds: its width (angles: 32 bits unsigned).
pub fn field_range(p: &Program, v: usize) -> Iv {
    match p.nodes[v].ty {
        Ty::Angle => (0, u32::MAX as i128),
        _ => {
            let w = p.fmt(v).width;
            (-(1i128 << (w - 1)), (1i128 << (w - 1)) - 1)
        }
    }
}

impl<'a> Ranges<'a> {
    pub fn new(p: &'a Program, lir: &'a Lir) -> Ranges<'a> {
        let mut r = Ranges {
            p,
            lir,
            local: lir.locals.iter().map(|l| type_range(l.ty)).collect(),
            func: vec![type_range(T::I32); lir.funcs.len()],
        };
        // Functions read locals the step defines before the call, and the step reads the
        // functions' results: walk the step, analysing each function where it is called.
        let mut done = vec![false; lir.funcs.len()];
        for st in &lir.body {
            r.stmt(st, &mut done);
        }
        r
    }

    fn stmt(&mut self, st: &Stmt, done: &mut Vec<bool>) {
        match st {
            Stmt::Comment(_) => {}
            Stmt::Let { dst, e } => {
                let mut calls = vec![];
                calls_of(e, &mut calls);
                for k in calls {
                    if !done[k] {
                        done[k] = true;
                        let f = &self.lir.funcs[k];
                        for s in &f.body {
                            self.stmt(s, done);
                        }
                        self.func[k] = cut(self.expr(&f.result), T::I32);
                    }
                }
                let t = self.lir.locals[*dst].ty;
                self.local[*dst] = cut(self.expr(e), t);
            }
            Stmt::Call { dst, helper, .. } => {
                for (d, iv) in dst.iter().zip(helper_ranges(*helper)) {
                    self.local[*d] = iv;
                }
            }
        }
    }

    /// The type of an expression (as the printers compute it).
    pub fn ty(&self, e: &E) -> T {
        self.lir.ty(self.p, e)
    }

    /// The interval of `e` (cut to its type).
    pub fn expr(&self, e: &E) -> Iv {
        let t = self.ty(e);
        let iv = match e {
            E::Local(k) => self.local[*k],
            E::Input(k) => field_range(self.p, self.p.inputs[*k].node),
            E::State(k) => field_range(self.p, self.p.states[*k].node),
            E::Lit(v, _) => (*v as i128, *v as i128),
            E::Cast(_, a) => {
                let x = self.expr(a);
                let r = type_range(t);
                if x.0 >= r.0 && x.1 <= r.1 {
                    x
                } else {
                    r
                }
            }
            E::Add(a, b) => {
                let (x, y) = (self.expr(a), self.expr(b));
                (x.0 + y.0, x.1 + y.1)
            }
            E::Sub(a, b) => {
                let (x, y) = (self.expr(a), self.expr(b));
                (x.0 - y.1, x.1 - y.0)
            }
            E::Mul(a, b) => {
                let (x, y) = (self.expr(a), self.expr(b));
                let c = [x.0 * y.0, x.0 * y.1, x.1 * y.0, x.1 * y.1];
                (*c.iter().min().unwrap(), *c.iter().max().unwrap())
            }
            E::Neg(a) => {
                let x = self.expr(a);
                (-x.1, -x.0)
            }
            E::Shr(a, s) => {
                let x = self.expr(a);
                (floor_shr(x.0, *s), floor_shr(x.1, *s))
            }
            E::MulPow2(a, s) => {
                let x = self.expr(a);
                (x.0 << s, x.1 << s)
            }
            E::And(a, m) => {
                let x = self.expr(a);
                let m = *m as i128;
                if x.0 >= 0 {
                    (0, x.1.min(m))
                } else {
                    (0, m)
                }
            }
            E::Clamp(a, lo, hi) => {
                let x = self.expr(a);
                let (lo, hi) = (*lo as i128, *hi as i128);
                let c = |v: i128| v.max(lo).min(hi);
                (c(x.0).min(c(x.1)), c(x.0).max(c(x.1)))
            }
            E::Select(_, _, a, b) => {
                let (x, y) = (self.expr(a), self.expr(b));
                (x.0.min(y.0), x.1.max(y.1))
            }
            E::Table(a, _) => {
                let v = &self.lir.arrays[*a].values;
                (
                    v.iter().copied().min().unwrap_or(0) as i128,
                    v.iter().copied().max().unwrap_or(0) as i128,
                )
            }
            E::Call(k) => self.func[*k],
            E::Float(_) | E::Apply(..) => {
                unreachable!("the HLS back end reads the fixed-point lowering")
            }
        };
        cut(iv, t)
    }

    /// The width an operand of a product is printed and built with: the fewest bits that
    /// hold its interval, in its type's signedness.
    pub fn width(&self, e: &E) -> u32 {
        let t = self.ty(e);
        bits(self.expr(e), t.signed()).min(t.bits())
    }
}

/// The functions an expression calls.
pub fn calls_of(e: &E, out: &mut Vec<usize>) {
    if let E::Call(k) = e {
        out.push(*k);
    }
    for c in e.children() {
        calls_of(c, out)
    }
}
