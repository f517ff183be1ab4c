//! First-order error forms: every node's error as a sum over elementary error sources, each
//! with an interval of sensitivity.
//!
//! The error of node `v` (its fixed-point value minus its ideal value) is written
//!
//! ```text
//! e_v  in  sum_s [c_lo, c_hi]_{v,s} * delta_s  +  [-rem_v, rem_v]  (+ jump_v)
//! ```
//!
//! where `delta_s` is the error introduced at source `s` (a node's own rounding, a table's
//! representation error, a constant's quantization) and lies in a known interval, the
//! sensitivity `[c_lo, c_hi]` bounds the partial derivative of `v` with respect to that
//! source over the declared domain, `rem_v` bounds the second-order terms (products of two
//! errors) and `jump_v` the effect of a comparison that may go the other way.
//!
//! The sensitivities depend only on the value ranges, not on the formats, so the effect of a
//! format choice on every output is a dot product. Signed sensitivities let a source that
//! reaches an output along two paths cancel where it does.

use super::tables::{Facts, Iv};
use crate::ir::*;

/// An error source.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Src {
    /// The own error of node `v` (rounding, algorithm error).
    Node(V),
    /// The representation error of table `t` against the model.
    Table(TableId),
}

/// A sparse linear form over sources with interval coefficients.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Form {
    pub terms: Vec<(Src, Iv)>,
}

impl Form {
    pub fn unit(s: Src) -> Form {
        Form {
            terms: vec![(s, Iv::ONE)],
        }
    }
    /// `sum_i J_i * f_i`.
    pub fn combine(parts: &[(Iv, &Form)]) -> Form {
        let mut terms: Vec<(Src, Iv)> = vec![];
        for (j, f) in parts {
            if j.lo == 0.0 && j.hi == 0.0 {
                continue;
            }
            for &(s, c) in &f.terms {
                terms.push((s, j.mul(c)));
            }
        }
        terms.sort_by_key(|a| a.0);
        let mut out: Vec<(Src, Iv)> = vec![];
        for (s, c) in terms {
            match out.last_mut() {
                Some((ls, lc)) if *ls == s => *lc = lc.add(c),
                _ => out.push((s, c)),
            }
        }
        Form { terms: out }
    }
    pub fn plus(mut self, s: Src, c: Iv) -> Form {
        match self.terms.iter_mut().find(|(x, _)| *x == s) {
            Some((_, lc)) => *lc = lc.add(c),
            None => {
                self.terms.push((s, c));
                self.terms.sort_by_key(|a| a.0);
            }
        }
        self
    }
    /// The coefficient interval of source `s`.
    pub fn coef(&self, s: Src) -> Iv {
        self.terms
            .iter()
            .find(|(x, _)| *x == s)
            .map(|t| t.1)
            .unwrap_or(Iv::ZERO)
    }
    /// The error interval for the source intervals `delta` (a function of the source).
    pub fn eval(&self, delta: impl Fn(Src) -> Iv) -> Iv {
        self.terms
            .iter()
            .fold(Iv::ZERO, |acc, &(s, c)| acc.add(c.mul(delta(s))))
    }
}

/// What the forms need per node: the partial derivatives with respect to the operands
/// (interval), in operand order as `linearize` lists them.
pub struct Lin {
    pub parts: Vec<(V, Iv)>,
    /// Whether the node has an own error source.
    pub own: bool,
}

/// The partial derivatives of node `v` with respect to its operands, over the declared
/// domain (`r`: ranges; `facts`: the tables).
pub fn linearize(p: &Program, v: V, r: &[Iv], facts: &[Facts]) -> Lin {
    let n = &p.nodes[v];
    let own = |parts| Lin { parts, own: true };
    match &n.op {
        Op::Input(_) | Op::State(_) => Lin {
            parts: vec![],
            own: false,
        },
        Op::Const(_) => own(vec![]),
        Op::Add(a, b) => own(vec![(*a, Iv::ONE), (*b, Iv::ONE)]),
        Op::Sub(a, b) => own(vec![(*a, Iv::ONE), (*b, Iv::point(-1.0))]),
        Op::Neg(a) => own(vec![(*a, Iv::point(-1.0))]),
        Op::Mul(a, b) => {
            if a == b {
                own(vec![(*a, r[*a].scale(2.0))])
            } else {
                own(vec![(*a, r[*b]), (*b, r[*a])])
            }
        }
        Op::Rescale(a) => own(vec![(*a, Iv::ONE)]),
        Op::Clamp { x, lo, hi } => {
            let j = if clamp_inactive(r[*x], *lo, *hi) {
                Iv::ONE
            } else {
                Iv::new(0.0, 1.0)
            };
            own(vec![(*x, j)])
        }
        Op::Select {
            then, otherwise, ..
        } => own(vec![
            (*then, Iv::new(0.0, 1.0)),
            (*otherwise, Iv::new(0.0, 1.0)),
        ]),
        Op::Locate { axis, x, .. } => {
            let ax = &p.axes[*axis];
            let j = match ax.kind {
                AxisKind::Linear { start, step } => {
                    let end = start + step * (ax.len - 1) as f64;
                    let inside = clamp_inactive(r[*x], start, end);
                    let k = 1.0 / step;
                    if inside {
                        Iv::point(k)
                    } else {
                        Iv::new(0.0, k)
                    }
                }
                // a phase error in rad moves the location by period len / 2pi cells per rad
                AxisKind::Angle { period, .. } => {
                    Iv::point(ax.len as f64 * period as f64 / std::f64::consts::TAU)
                }
            };
            own(vec![(*x, j)])
        }
        // angles' errors are in rad: a phase of harmonic k moves k times its angle
        Op::Phase { theta, k, .. } => own(vec![(*theta, Iv::point(*k as f64))]),
        Op::Advance { theta, turns } => own(vec![
            (*theta, Iv::ONE),
            (*turns, Iv::point(std::f64::consts::TAU)),
        ]),
        Op::Turns(x) => own(vec![(*x, Iv::point(std::f64::consts::TAU))]),
        // the flags of clamps of exact values (inputs): no error; of inexact ones a flag may
        // differ where the value is within its error of a bound (a jump, not an error form)
        Op::Status(_) => Lin {
            parts: vec![],
            own: false,
        },
        Op::Weights(_) => Lin {
            parts: vec![],
            own: false,
        },
        Op::Interp {
            table, at, basis, ..
        } => {
            let f = &facts[*table];
            let locs = p.weight_locs(*at).to_vec();
            let mut parts: Vec<(V, Iv)> = vec![];
            match &p.tables[*table].repr {
                TableRepr::Grid { .. } => {
                    for (k, &l) in locs.iter().enumerate() {
                        parts.push((l, f.slope[k]));
                    }
                }
                TableRepr::Fourier { .. } => {
                    for (k, &l) in locs.iter().enumerate() {
                        parts.push((l, f.slope[k]));
                    }
                    for (j, &b) in basis.iter().enumerate() {
                        parts.push((b, f.coef[j]));
                    }
                }
            }
            own(parts)
        }
        Op::DiskLimit { .. } | Op::Trig(_) => Lin {
            parts: vec![],
            own: false,
        },
        Op::Part(a, k) => {
            let Op::DiskLimit { x, y, r: rad, .. } = p.nodes[*a].op else {
                // a trig: |d cos/d phase|, |d sin/d phase| <= 1 per rad
                let Op::Trig(ph) = p.nodes[*a].op else {
                    unreachable!("checked")
                };
                return own(vec![(ph, Iv::sym(1.0))]);
            };
            let limited = r[x].mag().hypot(r[y].mag()) > rad;
            match k {
                // d(s v_x)/dx in [0, 1], d(s v_x)/dy in [-1/2, 1/2] where limited; identity
                // elsewhere
                0 => {
                    if limited {
                        own(vec![(x, Iv::new(0.0, 1.0)), (y, Iv::new(-0.5, 0.5))])
                    } else {
                        own(vec![(x, Iv::ONE)])
                    }
                }
                1 => {
                    if limited {
                        own(vec![(x, Iv::new(-0.5, 0.5)), (y, Iv::new(0.0, 1.0))])
                    } else {
                        own(vec![(y, Iv::ONE)])
                    }
                }
                // s = min(1, r/|v|): |grad s| <= 1/r where limited
                _ => {
                    if limited {
                        own(vec![(x, Iv::sym(1.0 / rad)), (y, Iv::sym(1.0 / rad))])
                    } else {
                        own(vec![])
                    }
                }
            }
        }
    }
}

/// True when the clamp to `[lo, hi]` cannot act on values in `x` (with a margin of a
/// millionth of the range, which the final check confirms covers the errors).
pub fn clamp_inactive(x: Iv, lo: f64, hi: f64) -> bool {
    let m = 1e-6 * (hi - lo).abs().max(x.mag()).max(1e-300);
    x.lo >= lo + m && x.hi <= hi - m
}

/// The forms of every node.
pub fn forms(p: &Program, r: &[Iv], facts: &[Facts]) -> Vec<Form> {
    let mut out: Vec<Form> = Vec::with_capacity(p.nodes.len());
    for v in 0..p.nodes.len() {
        let lin = linearize(p, v, r, facts);
        let parts: Vec<(Iv, &Form)> = lin.parts.iter().map(|(o, j)| (*j, &out[*o])).collect();
        let mut f = Form::combine(&parts);
        if lin.own {
            f = f.plus(Src::Node(v), Iv::ONE);
        }
        out.push(f);
    }
    out
}
