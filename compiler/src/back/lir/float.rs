//! The single-precision float flavour of the lowering: the same nodes as the fixed point,
//! computed in `F32` in engineering units (A, V, rad, rad/s; angles as float rad). One
//! function per op that needs more than an expression (the lookups in [`super::lookup`]).
//!
//! Owns: the float spelling of every op — locations as float positions (the cell's nodes by
//! truncation), sine and cosine from a 64-sector table and a Taylor step ([`Helper::SinCos`],
//! no libm), the disk limit's `1/|v|` by [`Pure::Rsqrt`] (no division, no square root). Must
//! not: depend on the formats `quantize` chose (only the tables' stored values).

use std::f64::consts::TAU;

use super::SECTOR_ARRAY;
use super::{cast, lit32, sum, upper_node, weights, Array, Cx, Flavour, Helper, Pure, E, T};
use crate::error::Result;
use crate::ir::*;

/// The float flavour.
pub(super) struct Float;

/// An `F32` literal of `x` (rounded to nearest).
fn fl(x: f64) -> E {
    E::Float(x as f32)
}

fn bits(x: f64) -> i64 {
    (x as f32).to_bits() as i64
}

impl Flavour for Float {
    fn describe(&self, p: &Program, v: V) -> String {
        crate::back::describe_plain(p, v)
    }

    fn part(&self, fmt: Format, raw: &[i64]) -> (T, Vec<i64>) {
        (T::F32, raw.iter().map(|&r| bits(fmt.to_f64(r))).collect())
    }

    fn node(&self, cx: &mut Cx, v: V) -> Result<()> {
        let p = cx.p;
        let name = cx.name(v);
        let one = |cx: &mut Cx, e: E| vec![cx.let_(name.clone(), T::F32, e)];
        let bin = |cx: &Cx, a: V, b: V| (cx.v(a).b(), cx.v(b).b());
        cx.vals[v] = match &p.nodes[v].op {
            Op::Input(k) => one(cx, E::Input(*k)),
            Op::State(k) => one(cx, E::State(*k)),
            Op::Const(c) => one(cx, fl(*c)),
            Op::Add(a, b) => {
                let (x, y) = bin(cx, *a, *b);
                one(cx, E::Add(x, y))
            }
            Op::Sub(a, b) => {
                let (x, y) = bin(cx, *a, *b);
                one(cx, E::Sub(x, y))
            }
            Op::Mul(a, b) => {
                let (x, y) = bin(cx, *a, *b);
                one(cx, E::Mul(x, y))
            }
            Op::Neg(a) => one(cx, E::Neg(cx.v(*a).b())),
            // a rescale changes no float value: the node is its operand
            Op::Rescale(a) => vec![cx.vals[*a][0]],
            Op::Clamp { x, lo, hi } => one(cx, clamp(cx.v(*x), fl(*lo), fl(*hi))),
            Op::Select {
                a,
                b,
                then,
                otherwise,
            } => {
                let e = E::Select(
                    cx.v(*a).b(),
                    cx.v(*b).b(),
                    cx.v(*then).b(),
                    cx.v(*otherwise).b(),
                );
                one(cx, e)
            }
            Op::Locate { axis, x, .. } => locate(cx, &name, *axis, *x),
            Op::Advance { theta, turns } => {
                let d = E::Mul(fl(TAU).b(), cx.v(*turns).b());
                one(cx, E::Add(cx.v(*theta).b(), d.b()))
            }
            Op::Turns(x) => one(cx, E::Mul(fl(TAU).b(), cx.v(*x).b())),
            Op::Status(cs) => {
                let e = status(cx, cs)?;
                one(cx, e)
            }
            Op::Phase {
                theta, k, exact, ..
            } => {
                let e = E::Add(
                    E::Mul(fl(*k as f64).b(), cx.v(*theta).b()).b(),
                    fl(*exact).b(),
                );
                one(cx, e)
            }
            Op::Trig(ph) => cx.call(Helper::SinCos, vec![cx.v(*ph)], &name, &["c", "s"], T::F32),
            Op::Weights(locs) => {
                let w: Vec<E> = locs.iter().map(|&l| E::Local(cx.vals[l][2])).collect();
                weights(cx, &name, &w, fl(1.0), T::F32, |x, wk| {
                    E::Mul(x.b(), wk.b())
                })
            }
            Op::Interp {
                table, at, basis, ..
            } => {
                let e = super::lookup::float(cx, &name, *table, *at, basis);
                one(cx, e)
            }
            Op::DiskLimit { x, y, r, .. } => disk_limit(cx, &name, *x, *y, *r),
            // a part is its pair's local (no rescale in float)
            Op::Part(a, k) => vec![cx.vals[*a][*k as usize]],
        };
        Ok(())
    }

    fn output(&self, cx: &Cx, o: &Output) -> E {
        cx.v(o.value)
    }

    fn next_state(&self, cx: &Cx, k: usize) -> E {
        cx.v(cx.p.states[k].next)
    }

    fn helper_arrays(&self, helper: Helper) -> Vec<Array> {
        match helper {
            Helper::SinCos => vec![Array {
                name: SECTOR_ARRAY.to_string(),
                elem: T::F32,
                values: (0..64)
                    .flat_map(|i| {
                        let a = TAU * i as f64 / 64.0;
                        [bits(a.cos()), bits(a.sin())]
                    })
                    .collect(),
                table: None,
                part: "",
            }],
            _ => vec![],
        }
    }
}

fn clamp(x: E, lo: E, hi: E) -> E {
    E::Apply(Pure::Clamp, vec![x, lo, hi])
}

/// The status word as a float: bit `k` (`2^k`) when the operand of clamp `k` is outside the
/// clamp's bounds.
fn status(cx: &Cx, clamps: &[V]) -> Result<E> {
    let p = cx.p;
    let mut word: Option<E> = None;
    for (k, (x, lo, hi)) in super::status_clamps(p, clamps)?.into_iter().enumerate() {
        let bit = fl((1u64 << k) as f64);
        let below = E::Select(fl(lo).b(), cx.v(x).b(), bit.clone().b(), fl(0.0).b());
        word = sum(word, E::Select(cx.v(x).b(), fl(hi).b(), bit.b(), below.b()));
    }
    Ok(word.unwrap_or(fl(0.0)))
}

/// A location on an axis: the position `p` in cells (clamped to the axis on a linear one,
/// wrapped on an angle axis), the lower node `i = min(trunc(p), last cell)`, the upper node
/// and the upper node's weight `w = p - i`.
fn locate(cx: &mut Cx, name: &str, axis: AxisId, x: V) -> Vec<usize> {
    let ax = &cx.p.axes[axis];
    let len = ax.len;
    let (pos, last) = match ax.kind {
        AxisKind::Linear { start, step } => {
            let t = E::Mul(E::Sub(cx.v(x).b(), fl(start).b()).b(), fl(1.0 / step).b());
            (clamp(t, fl(0.0), fl((len - 1) as f64)), len.max(2) - 2)
        }
        AxisKind::Angle { offset, period } => {
            let k = period as f64 * len as f64 / TAU;
            let t = E::Mul(E::Sub(cx.v(x).b(), fl(offset).b()).b(), fl(k).b());
            let args = vec![t, fl(len as f64), fl(1.0 / len as f64)];
            (E::Apply(Pure::Wrap, args), len - 1)
        }
    };
    let pos = cx.let_(format!("{name}_p"), T::F32, pos);
    let trunc = cast(T::I32, E::Local(pos));
    let i = cx.let_(
        format!("{name}_i"),
        T::I32,
        E::Apply(Pure::Min, vec![trunc, lit32(last as i64)]),
    );
    let j = upper_node(cx, name, ax, i);
    let w = cx.let_(
        format!("{name}_w"),
        T::F32,
        E::Sub(E::Local(pos).b(), cast(T::F32, E::Local(i)).b()),
    );
    vec![i, j, w]
}

/// The disk limit: `s = |v|^2 > r^2 ? r / |v| : 1` and `(x s, y s, s)`.
fn disk_limit(cx: &mut Cx, name: &str, x: V, y: V, r: f64) -> Vec<usize> {
    let sq = |n: V| E::Mul(cx.v(n).b(), cx.v(n).b());
    let m2 = cx.let_(format!("{name}_m2"), T::F32, E::Add(sq(x).b(), sq(y).b()));
    let m2 = E::Local(m2);
    let limited = E::Mul(fl(r).b(), E::Apply(Pure::Rsqrt, vec![m2.clone()]).b());
    let s = cx.let_(
        format!("{name}_s"),
        T::F32,
        E::Select(m2.b(), fl(r * r).b(), limited.b(), fl(1.0).b()),
    );
    let a = cx.let_(
        format!("{name}_x"),
        T::F32,
        E::Mul(cx.v(x).b(), E::Local(s).b()),
    );
    let b = cx.let_(
        format!("{name}_y"),
        T::F32,
        E::Mul(cx.v(y).b(), E::Local(s).b()),
    );
    vec![a, b, s]
}
