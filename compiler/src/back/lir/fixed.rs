//! The fixed-point flavour of the lowering: each op of the numeric contract as integer
//! expressions of the widths `quantize` proved enough. One function per op (the lookups in
//! [`super::lookup`]).
//!
//! Owns: the integer spelling of every op (rescales as shifts, products in 32 or 64 bits or
//! from 16-bit halves, locations, angles modulo `2^32`, the status word, the helpers' calls
//! with their constants). Must not: print anything, or choose formats.

use super::{cast, lit32, sum, upper_node, weights, Array, Cx, Flavour, Helper, E, T};
use super::{RSQRT64_ARRAY, RSQRT_ARRAY, TRIG16_ARRAY, TRIG32_ARRAY};
use crate::error::{Diagnostic, Result};
use crate::ir::*;

/// The fixed-point flavour.
pub(super) struct Fixed;

/// Check what the fixed-point lowering relies on: every fixed node has a format of at most
/// 32 bits, and the words are 16 or 32 bits (returned as the field type).
pub(super) fn check(p: &Program) -> Result<T> {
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
    Ok(word)
}

/// `rescale(x, from, to)` of an `I32` expression (the result proven to fit 32 bits). A
/// floor shift by 31 or more is the sign (`floor(x / 2^s)` is 0 or -1 for |x| < 2^31); an
/// exact up-shift by 31 or more can only be of zero (the result fits).
pub(super) fn rs(x: E, from: i32, to: i32) -> E {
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
pub(super) fn rs64(x: E, from: i32, to: i32) -> E {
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

/// `x mod 2^32` as a `U32` of a wider expression.
fn low32(x: E) -> E {
    cast(T::U32, E::And(x.b(), 0xffff_ffff))
}

impl Flavour for Fixed {
    fn describe(&self, p: &Program, v: V) -> String {
        crate::back::describe(p, v)
    }

    fn part(&self, fmt: Format, raw: &[i64]) -> (T, Vec<i64>) {
        let elem = match fmt.width {
            8 => T::I8,
            16 => T::I16,
            _ => T::I32,
        };
        (elem, raw.to_vec())
    }

    fn node(&self, cx: &mut Cx, v: V) -> Result<()> {
        let p = cx.p;
        let name = cx.name(v);
        let missing =
            |what: &str| Diagnostic::internal(format!("lowering: {what} without parameters"));
        cx.vals[v] = match &p.nodes[v].op {
            Op::Locate { axis, x, params } => {
                let prm = params.ok_or_else(|| missing("locate"))?;
                locate(cx, &name, *axis, *x, prm)
            }
            Op::Trig(ph) => {
                let h = match p.trig {
                    TrigMode::Lerp16 => Helper::Trig16,
                    TrigMode::Taylor32 => Helper::Trig32,
                };
                cx.call(h, vec![cx.v(*ph)], &name, &["cos", "sin"], T::I32)
            }
            Op::Weights(locs) => {
                let wb = p.weight_bits;
                let w: Vec<E> = locs.iter().map(|&l| E::Local(cx.vals[l][2])).collect();
                weights(cx, &name, &w, lit32(1i64 << wb), T::I32, |x, wk| {
                    if 2 * wb < 31 {
                        E::Shr(E::Mul(x.b(), wk.b()).b(), wb)
                    } else {
                        let prod = E::Mul(cast(T::I64, x).b(), cast(T::I64, wk).b());
                        cast(T::I32, E::Shr(prod.b(), wb))
                    }
                })
            }
            Op::Interp {
                table,
                at,
                basis,
                params,
            } => {
                let prm = params.ok_or_else(|| missing("interp"))?;
                let e = super::lookup::fixed(cx, v, &name, *table, *at, basis, prm);
                vec![cx.let_(name, T::I32, e)]
            }
            Op::DiskLimit { x, y, params, .. } => {
                let d = params.ok_or_else(|| missing("disk limit"))?;
                disk_limit(cx, v, &name, *x, *y, d)
            }
            Op::Status(cs) => {
                let e = status(cx, cs)?;
                vec![cx.let_(name, T::I32, e)]
            }
            op => {
                let (ty, e) = match angle(cx, op) {
                    Some(e) => (T::U32, e),
                    None => value(cx, v, &name, op),
                };
                vec![cx.let_(name, ty, e)]
            }
        };
        Ok(())
    }

    fn output(&self, cx: &Cx, o: &Output) -> E {
        let e = cx.v(o.value);
        let local = cx.lir.locals[cx.vals[o.value][0]].ty;
        match super::field_type(cx.p, o.value) {
            t if t == local => e,
            t => cast(t, e),
        }
    }

    fn next_state(&self, cx: &Cx, k: usize) -> E {
        let p = cx.p;
        let s = &p.states[k];
        let e = rs(cx.v(s.next), p.fmt(s.next).frac, p.state_fmt(k).frac);
        match super::field_type(p, s.node) {
            T::I32 => e,
            t => cast(t, e),
        }
    }

    fn helper_arrays(&self, helper: Helper) -> Vec<Array> {
        let (name, elem, values) = match helper {
            Helper::Trig16 => (TRIG16_ARRAY, T::I16, trig_table16()),
            Helper::Trig32 => (
                TRIG32_ARRAY,
                T::I32,
                trig_table32().iter().flat_map(|&(c, s)| [c, s]).collect(),
            ),
            Helper::Disk64 => (RSQRT64_ARRAY, T::I32, rsqrt64_seed().to_vec()),
            Helper::Disk => (RSQRT_ARRAY, T::U16, rsqrt_seed().to_vec()),
            Helper::SinCos => return vec![],
        };
        vec![Array {
            name: name.to_string(),
            elem,
            values,
            table: None,
            part: "",
        }]
    }
}

/// A port, a constant or an arithmetic op of node `v`: its type and its expression.
fn value(cx: &mut Cx, v: V, name: &str, op: &Op) -> (T, E) {
    let p = cx.p;
    let e = match op {
        Op::Input(k) => {
            let e = match super::field_type(p, v) {
                T::U32 | T::I32 => E::Input(*k),
                _ => cast(T::I32, E::Input(*k)),
            };
            let ty = if p.nodes[v].ty == Ty::Angle {
                T::U32
            } else {
                T::I32
            };
            return (ty, e);
        }
        Op::State(k) => match super::field_type(p, v) {
            T::I32 => E::State(*k),
            _ => cast(T::I32, E::State(*k)),
        },
        Op::Const(c) => lit32(p.fmt(v).quantize(*c)),
        Op::Mul(a, b) => mul(cx, v, name, *a, *b),
        op => arith(cx, v, op),
    };
    (T::I32, e)
}

/// An op of fixed-point operands other than the product, in `v`'s format: every operand
/// rescaled to the format the op computes in.
fn arith(cx: &Cx, v: V, op: &Op) -> E {
    let p = cx.p;
    let fo = cx.frac(v);
    let r = |n: V, f: i32| rs(cx.v(n), cx.frac(n), f);
    match op {
        Op::Add(a, b) => E::Add(r(*a, fo).b(), r(*b, fo).b()),
        Op::Sub(a, b) => E::Sub(r(*a, fo).b(), r(*b, fo).b()),
        Op::Neg(a) => E::Neg(r(*a, fo).b()),
        Op::Rescale(a) => r(*a, fo),
        Op::Clamp { x, lo, hi } => {
            let fx = p.fmt(*x);
            let (l, h) = clamp_bounds(*lo, *hi, fx);
            rs(E::Clamp(cx.v(*x).b(), l, h), fx.frac, fo)
        }
        Op::Select {
            a,
            b,
            then,
            otherwise,
        } => {
            let fc = cx.frac(*a).min(cx.frac(*b));
            E::Select(
                r(*a, fc).b(),
                r(*b, fc).b(),
                r(*then, fo).b(),
                r(*otherwise, fo).b(),
            )
        }
        Op::Part(a, k) => {
            let from = match p.nodes[*a].op {
                Op::Trig(_) => p.trig.frac(),
                Op::DiskLimit { .. } if *k == 2 => p.disk.scale_frac(),
                _ => cx.frac(*a),
            };
            rs(cx.part(*a, *k as usize), from, fo)
        }
        _ => unreachable!("node() lowers {} itself", op.mnemonic()),
    }
}

/// The ops of binary angles (`U32`, modulo `2^32`, computed in 64 bits without
/// wrap-around), or `None` for another op.
fn angle(cx: &Cx, op: &Op) -> Option<E> {
    Some(match op {
        // theta + rescale(turns, f, 32)
        Op::Advance { theta, turns } => {
            let d = turns_to_angle(cx, *turns);
            low32(E::Add(cast(T::I64, cx.v(*theta)).b(), d.b()))
        }
        // rescale(x, f, 32)
        Op::Turns(x) => low32(turns_to_angle(cx, *x)),
        // theta k + offset
        Op::Phase {
            theta, k, offset, ..
        } => {
            let e = E::Mul(
                cast(T::U64, cx.v(*theta)).b(),
                E::Lit(*k as i64, T::U64).b(),
            );
            low32(E::Add(e.b(), E::Lit(*offset as i64, T::U64).b()))
        }
        _ => return None,
    })
}

/// A product `a b` rescaled to `v`'s format: in 32 bits when the operands' widths allow,
/// in 64 bits where the target multiplies 32x32 -> 64 (or the halves would not be exact),
/// else a 32-bit by 16-bit product from 16-bit halves.
fn mul(cx: &mut Cx, v: V, name: &str, a: V, b: V) -> E {
    let (fa, fb, fo) = (cx.frac(a), cx.frac(b), cx.frac(v));
    let (wa, wbb) = (cx.width(a), cx.width(b));
    let s = fa + fb - fo;
    if wa + wbb <= 32 {
        rs(E::Mul(cx.v(a).b(), cx.v(b).b()), fa + fb, fo)
    } else if cx.p.costs.mul_64 || wa.min(wbb) > 16 || s < 16 {
        rs64(
            E::Mul(cast(T::I64, cx.v(a)).b(), cast(T::I64, cx.v(b)).b()),
            fa + fb,
            fo,
        )
    } else {
        // a 32-bit by 16-bit product from 16-bit halves, exactly:
        // floor(a b / 2^s) = floor((ah b + floor(al b / 2^16)) / 2^(s-16)),
        // a = ah 2^16 + al, 0 <= al < 2^16 (|ah b| <= 2^30, |al b| < 2^31)
        let (big, small) = if wa > wbb { (a, b) } else { (b, a) };
        let hi = cx.let_(format!("{name}_hi"), T::I32, E::Shr(cx.v(big).b(), 16));
        let lo = cx.let_(format!("{name}_lo"), T::I32, E::And(cx.v(big).b(), 0xffff));
        let sum = E::Add(
            E::Mul(E::Local(hi).b(), cx.v(small).b()).b(),
            E::Shr(E::Mul(E::Local(lo).b(), cx.v(small).b()).b(), 16).b(),
        );
        E::Shr(sum.b(), (s - 16) as u32)
    }
}

/// `rescale(x, f, 32)` of a fixed node in 64 bits: its value in turns as a binary angle
/// (before the reduction modulo `2^32`).
fn turns_to_angle(cx: &Cx, x: V) -> E {
    let f = cx.frac(x);
    let t = cast(T::I64, cx.v(x));
    if f > 32 {
        E::Shr(t.b(), (f - 32) as u32)
    } else {
        E::MulPow2(t.b(), (32 - f) as u32)
    }
}

/// The status word: bit `k` set when the operand of clamp `k` is outside the clamp's raw
/// bounds.
fn status(cx: &Cx, clamps: &[V]) -> Result<E> {
    let p = cx.p;
    let mut word: Option<E> = None;
    for (k, (x, lo, hi)) in super::status_clamps(p, clamps)?.into_iter().enumerate() {
        let (l, h) = clamp_bounds(lo, hi, p.fmt(x));
        let bit = lit32(1i64 << k);
        let e = E::Select(
            cx.v(x).b(),
            lit32(h).b(),
            bit.clone().b(),
            E::Select(lit32(l).b(), cx.v(x).b(), bit.b(), lit32(0).b()).b(),
        );
        word = sum(word, e);
    }
    Ok(word.unwrap_or(lit32(0)))
}

/// A location on an axis: the cell's lower node `i`, upper node `j` and the weight `w` of
/// the upper node (`weight_bits` fraction bits), from the position `i 2^wb + w`.
fn locate(cx: &mut Cx, name: &str, axis: AxisId, x: V, prm: LocateParams) -> Vec<usize> {
    let wb = cx.p.weight_bits;
    let pos = match prm {
        LocateParams::Linear {
            x0,
            t_max,
            s1,
            k,
            s2,
        } => locate_linear(cx, name, x, x0, t_max, s1, k, s2),
        LocateParams::Angle {
            offset,
            period,
            pre,
        } => {
            let len = cx.p.axes[axis].len as i64;
            let post = 32 - wb - pre;
            // ((theta - offset) period) mod 2^32, without unsigned wrap-around
            let d = E::Add(
                cast(T::U64, cx.v(x)).b(),
                E::Lit((1i64 << 32) - offset as i64, T::U64).b(),
            );
            let d = if period == 1 {
                d
            } else {
                E::Mul(d.b(), E::Lit(period as i64, T::U64).b())
            };
            let t = low32(d);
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
    let j = upper_node(cx, name, &cx.p.axes[axis], i);
    vec![i, j, w]
}

/// The position on a linear axis: `((clamp(x, x0, x0 + t_max) - x0) >> s1) k >> s2`, the
/// product in 32 bits when it fits, in 64 where the target has the multiply (or `k` is
/// wide), else from 16-bit halves.
#[allow(clippy::too_many_arguments)]
fn locate_linear(
    cx: &mut Cx,
    name: &str,
    x: V,
    x0: i64,
    t_max: i64,
    s1: u32,
    k: i64,
    s2: u32,
) -> usize {
    let x1 = x0 + t_max;
    let fits = x0 >= i32::MIN as i64 && x1 <= i32::MAX as i64 && t_max <= i32::MAX as i64;
    // t >> s1 fits 31 bits (quantize chose s1 so)
    let u = if fits {
        let t = E::Sub(E::Clamp(cx.v(x).b(), x0, x1).b(), lit32(x0).b());
        E::Shr(t.b(), s1)
    } else {
        let t = E::Sub(
            E::Clamp(cast(T::I64, cx.v(x)).b(), x0, x1).b(),
            E::Lit(x0, T::I64).b(),
        );
        cast(T::I32, E::Shr(t.b(), s1))
    };
    let u = cx.let_(format!("{name}_t"), T::I32, u);
    let umax = (t_max >> s1) as i128;
    let e = if umax * k as i128 <= i32::MAX as i128 {
        E::Shr(E::Mul(E::Local(u).b(), lit32(k).b()).b(), s2)
    } else if cx.p.costs.mul_64 || k >= 1 << 15 {
        let prod = E::Mul(cast(T::I64, E::Local(u)).b(), E::Lit(k, T::I64).b());
        cast(T::I32, E::Shr(prod.b(), s2))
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

/// The disk limit: the helper of its mode with the formats' shifts as constants; results
/// the limited `x`, `y` and the scale factor.
fn disk_limit(cx: &mut Cx, v: V, name: &str, x: V, y: V, d: DiskParams) -> Vec<usize> {
    let (fx, fy, fo) = (cx.frac(x), cx.frac(y), cx.frac(v));
    let mut args = vec![
        cx.v(x),
        cx.v(y),
        lit32((fx - d.f) as i64),
        lit32((fy - d.f) as i64),
        lit32((fo - fx) as i64),
        lit32((fo - fy) as i64),
    ];
    let helper = match d.mode {
        DiskMode::Wide => {
            args.extend([
                E::Lit(d.r2 as i64, T::I64),
                lit32(2 * d.f as i64),
                lit32(d.fw as i64),
                E::Lit(d.r_raw, T::I64),
                lit32((d.fr + d.fw - 30) as i64),
                lit32((30 + d.f - fo) as i64),
            ]);
            Helper::Disk64
        }
        DiskMode::Narrow => {
            args.extend([
                lit32(d.r_raw),
                lit32((d.fr - d.f) as i64),
                lit32((d.fr - fo) as i64),
            ]);
            Helper::Disk
        }
    };
    cx.call(helper, args, name, &["x", "y", "s"], T::I32)
}
