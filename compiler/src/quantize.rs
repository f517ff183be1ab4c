//! Range analysis, error bounds and format selection: the pass that makes a built program
//! final (the role Naga's `valid/` plays).
//!
//! Owns: propagating, in topological order, each node's ideal value range from the declared
//! input and state ranges (interval arithmetic), and a bound on the distance between the
//! fixed-point value and the ideal (exact-arithmetic) value; choosing every format so that
//! nothing overflows; choosing the derived constants (locate parameters, table storage);
//! checking the operand types and the limits the back ends rely on (64-bit intermediates).
//! Must not: change the program's structure or semantics.
//!
//! The rules are in `docs/numeric-contract.md` ("error bounds"). A format is the tightest
//! that holds the node's range widened by its error bound, so no arithmetic result
//! saturates; the interpreter counts saturations to check it.

use crate::error::{Diagnostic, Result};
use crate::ir::*;

/// A refusal caused by the magnitudes in the spec (a range, gain or constant that fixed point
/// with 64-bit intermediates cannot hold): bad input, which `pmsmc::compile` reports
/// against the spec. Structural problems of a program stay `Diagnostic::internal`.
fn magnitude(message: impl Into<String>) -> Diagnostic {
    Diagnostic::input(message)
}

/// Relative error bound of `Op::Rsqrt` (seed + two Newton steps in Q30, floor shifts).
/// Checked densely by the `rsqrt_bound` test.
pub const RSQRT_REL_ERR: f64 = 1.0 / (1u64 << 26) as f64;

/// Largest fraction count a format may have (keeps 64-bit intermediates in range).
fn max_frac(word: u32) -> i32 {
    word as i32 + 16
}

struct Ctx {
    word: u32,
}

impl Ctx {
    /// Format for ideal range [lo, hi] with input error `e_in`; the op rounds when the chosen
    /// format has fewer than `exact_frac` fraction bits. Returns the format and the error.
    fn choose(&self, lo: f64, hi: f64, e_in: f64, exact_frac: i32) -> Result<(Format, f64)> {
        let cap = exact_frac.min(max_frac(self.word));
        let fit = |e: f64| -> Result<Format> {
            let f = Format::fitting(self.word, lo - e, hi + e)
                .ok_or_else(|| magnitude("unbounded value range"))?;
            Ok(Format::new(self.word, f.frac.min(cap)))
        };
        let f0 = fit(e_in)?;
        let rnd = |f: Format| {
            if f.frac < exact_frac {
                0.5 * f.lsb()
            } else {
                0.0
            }
        };
        let mut f = f0;
        let mut err = e_in + rnd(f);
        for _ in 0..4 {
            let f2 = fit(err)?;
            if f2.frac >= f.frac {
                break;
            }
            f = f2;
            err = e_in + rnd(f);
        }
        Ok((f, err))
    }
}

/// Quantize `p` in place. Fails (internal error) when the program is ill-typed or a range is
/// unbounded; user-facing range problems are caught by the spec checks before.
pub fn quantize(p: &mut Program) -> Result<()> {
    let cx = Ctx { word: p.word_bits };
    let fb = p.weight_bits;
    let tb = p.table_bits;
    // Tables first: storage formats and raw values.
    for t in &mut p.tables {
        let TableRepr::Grid { values, fmt, raw } = &mut t.repr;
        let (lo, hi) = min_max(values);
        let f = Format::fitting(tb, lo, hi)
            .ok_or_else(|| magnitude(format!("table {} has no finite range", t.name)))?;
        let f = Format::new(tb, f.frac.min(max_frac(tb)));
        *raw = values.iter().map(|&v| f.quantize(v)).collect();
        *fmt = Some(f);
    }
    let ty = |p: &Program, v: V| p.nodes[v].ty;
    let _ = Ty::Pair;
    for v in 0..p.nodes.len() {
        let op = p.nodes[v].op.clone();
        for o in op.operands() {
            if o >= v {
                return Err(Diagnostic::internal(format!(
                    "node {v} uses node {o}, which is not earlier"
                )));
            }
        }
        let want = |p: &Program, o: V, t: Ty| -> Result<()> {
            if ty(p, o) != t {
                return Err(Diagnostic::internal(format!(
                    "node {} ({}) expects {t:?} operand, node {o} is {:?}",
                    v,
                    p.value_name(v),
                    ty(p, o)
                )));
            }
            Ok(())
        };
        let info = |p: &Program, o: V| p.nodes[o].info.expect("earlier node analysed");
        let fmt_of = |p: &Program, o: V| p.nodes[o].fmt.expect("earlier node quantized");
        let (fmt, inf, params): (Option<Format>, Info, Option<LocateParams>) = match &op {
            Op::Input(k) => {
                let port = &p.inputs[*k];
                match port.ty {
                    Ty::Fixed => {
                        let f = Format::fitting(cx.word, port.lo, port.hi)
                            .ok_or_else(|| magnitude("input range"))?;
                        let f = Format::new(cx.word, f.frac.min(max_frac(cx.word)));
                        (
                            Some(f),
                            Info {
                                lo: f.min_value(),
                                hi: f.max_value(),
                                err: 0.0,
                            },
                            None,
                        )
                    }
                    _ => (
                        None,
                        Info {
                            lo: 0.0,
                            hi: std::f64::consts::TAU,
                            err: 0.0,
                        },
                        None,
                    ),
                }
            }
            Op::State(k) => {
                let s = &p.states[*k];
                let f =
                    Format::fitting(cx.word, s.lo, s.hi).ok_or_else(|| magnitude("state range"))?;
                let f = Format::new(cx.word, f.frac.min(max_frac(cx.word)));
                (
                    Some(f),
                    Info {
                        lo: s.lo,
                        hi: s.hi,
                        err: 0.0,
                    },
                    None,
                )
            }
            Op::Const(c) => {
                let (l, h) = p.nodes[v].range_hint.unwrap_or((*c, *c));
                let f = Format::fitting(cx.word, l, h).expect("finite constant");
                let f = Format::new(cx.word, f.frac.min(max_frac(cx.word)));
                let e = (f.to_f64(f.quantize(*c)) - c).abs();
                (
                    Some(f),
                    Info {
                        lo: *c,
                        hi: *c,
                        err: e,
                    },
                    None,
                )
            }
            Op::Add(a, b) | Op::Sub(a, b) => {
                want(p, *a, Ty::Fixed)?;
                want(p, *b, Ty::Fixed)?;
                let (ia, ib) = (info(p, *a), info(p, *b));
                let (lo, hi) = if matches!(op, Op::Add(..)) {
                    (ia.lo + ib.lo, ia.hi + ib.hi)
                } else {
                    (ia.lo - ib.hi, ia.hi - ib.lo)
                };
                let (fa, fbb) = (fmt_of(p, *a).frac, fmt_of(p, *b).frac);
                let fal = align_frac(fa, fbb);
                let (f, e) = cx.choose(lo, hi, ia.err + ib.err + align_err(fa, fbb), fal)?;
                (Some(f), Info { lo, hi, err: e }, None)
            }
            Op::Neg(a) => {
                want(p, *a, Ty::Fixed)?;
                let ia = info(p, *a);
                let (f, e) = cx.choose(-ia.hi, -ia.lo, ia.err, fmt_of(p, *a).frac)?;
                (
                    Some(f),
                    Info {
                        lo: -ia.hi,
                        hi: -ia.lo,
                        err: e,
                    },
                    None,
                )
            }
            Op::Mul(a, b) => {
                want(p, *a, Ty::Fixed)?;
                want(p, *b, Ty::Fixed)?;
                let (ia, ib) = (info(p, *a), info(p, *b));
                let prods = [ia.lo * ib.lo, ia.lo * ib.hi, ia.hi * ib.lo, ia.hi * ib.hi];
                let lo = prods.iter().cloned().fold(f64::INFINITY, f64::min);
                let hi = prods.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                // A square is never negative.
                let (lo, hi) = if a == b {
                    let m = ia.lo.abs().max(ia.hi.abs());
                    let l = if ia.lo <= 0.0 && ia.hi >= 0.0 {
                        0.0
                    } else {
                        ia.lo.abs().min(ia.hi.abs()).powi(2)
                    };
                    (l, m * m)
                } else {
                    (lo, hi)
                };
                let ma = ia.lo.abs().max(ia.hi.abs());
                let mb = ib.lo.abs().max(ib.hi.abs());
                let e_in = ma * ib.err + mb * ia.err + ia.err * ib.err;
                let (f, e) = cx.choose(lo, hi, e_in, fmt_of(p, *a).frac + fmt_of(p, *b).frac)?;
                (Some(f), Info { lo, hi, err: e }, None)
            }
            Op::Clamp { x, lo, hi } => {
                want(p, *x, Ty::Fixed)?;
                let ix = info(p, *x);
                let l = ix.lo.max(*lo).min(*hi);
                let h = ix.hi.min(*hi).max(*lo);
                let fx = fmt_of(p, *x).frac;
                // The fixed value lies within err of [l, h] and always within [lo, hi].
                let guess = ix.err + (-(fx as f64)).exp2();
                let f = Format::fitting(cx.word, lo.max(l - 2.0 * guess), hi.min(h + 2.0 * guess))
                    .ok_or_else(|| magnitude("clamp bounds"))?;
                let f = Format::new(cx.word, f.frac.min(fx).min(max_frac(cx.word)));
                let rnd = if f.frac < fx { 0.5 * f.lsb() } else { 0.0 };
                // Clamping is non-expansive; the inward-rounded bounds add at most one LSB.
                let err = ix.err + rnd + f.lsb();
                if h + err > f.max_value() && hi.is_infinite()
                    || l - err < f.min_value() && lo.is_infinite()
                {
                    return Err(magnitude(format!(
                        "clamp {}: range does not fit",
                        p.value_name(v)
                    )));
                }
                (Some(f), Info { lo: l, hi: h, err }, None)
            }
            Op::Select {
                a,
                b,
                then,
                otherwise,
            } => {
                for o in [a, b, then, otherwise] {
                    want(p, *o, Ty::Fixed)?;
                }
                let (ia, ib, it, io) = (
                    info(p, *a),
                    info(p, *b),
                    info(p, *then),
                    info(p, *otherwise),
                );
                let lo = it.lo.min(io.lo);
                let hi = it.hi.max(io.hi);
                // A comparison of inexact values may go the other way than in exact
                // arithmetic: then the result is the other branch.
                let (fa, fbb) = (fmt_of(p, *a).frac, fmt_of(p, *b).frac);
                let flip = if ia.err + ib.err + align_err(fa, fbb) > 0.0 {
                    (it.hi - io.lo).max(io.hi - it.lo).max(0.0)
                } else {
                    0.0
                };
                let e_in = it.err.max(io.err) + flip;
                let exact = fmt_of(p, *then).frac.max(fmt_of(p, *otherwise).frac);
                let (f, e) = cx.choose(lo, hi, e_in, exact)?;
                (Some(f), Info { lo, hi, err: e }, None)
            }
            Op::Rsqrt(x) => {
                want(p, *x, Ty::Fixed)?;
                let ix = info(p, *x);
                // The fixed value is at least the lower bound of a clamp it comes from.
                let fixed_lo = match p.nodes[*x].op {
                    Op::Clamp { lo, .. } if lo > 0.0 => {
                        let f = fmt_of(p, *x);
                        f.to_f64(clamp_bounds(lo, f64::INFINITY, f).0)
                    }
                    _ => ix.lo - ix.err,
                };
                if fixed_lo <= 0.0 {
                    return Err(magnitude(format!(
                        "rsqrt operand {} may be <= 0",
                        p.value_name(*x)
                    )));
                }
                let (lo, hi) = (1.0 / ix.hi.sqrt(), 1.0 / ix.lo.sqrt());
                let xl = fixed_lo.min(ix.lo);
                let e_in = hi * RSQRT_REL_ERR + 0.5 * xl.powf(-1.5) * ix.err;
                let (f, e) = cx.choose(lo, hi, e_in, max_frac(cx.word))?;
                (
                    Some(f),
                    Info {
                        lo,
                        hi,
                        err: e + 0.5 * f.lsb(),
                    },
                    None,
                )
            }
            Op::Locate { axis, x, .. } => {
                let ax = &p.axes[*axis];
                let len = ax.len;
                match ax.kind.clone() {
                    AxisKind::Linear { start, step } => {
                        want(p, *x, Ty::Fixed)?;
                        let fx = fmt_of(p, *x);
                        let ix = info(p, *x);
                        let scale = (fx.frac as f64).exp2();
                        let x0 = (start * scale).round() as i64;
                        let t_max = ((len - 1) as f64 * step * scale).round() as i64;
                        let base = (fb as f64).exp2() / (step * scale);
                        // As many bits in k as fit: at most 2^30, and t * k < 2^61.
                        let kmax = 2f64.powi(30).min(2f64.powi(61) / (t_max.max(1) as f64));
                        let mut shift = 0u32;
                        while shift < 62 && base * ((shift + 1) as f64).exp2() <= kmax {
                            shift += 1;
                        }
                        let k = (base * (shift as f64).exp2()).ceil() as i64;
                        if (t_max as f64) * (k as f64) >= 2f64.powi(62) || t_max <= 0 {
                            return Err(magnitude(format!(
                                "axis {}: locate constants out of range for {}",
                                ax.name,
                                fx.q()
                            )));
                        }
                        let dk = k as f64 / (base * (shift as f64).exp2()) - 1.0;
                        let err = ix.err / step
                            + (x0 as f64 / scale - start).abs() / step
                            + (t_max as f64 / scale - (len - 1) as f64 * step).abs() / step
                            + (len - 1) as f64 * dk
                            + (-(fb as f64)).exp2();
                        let params = LocateParams::Linear {
                            x0,
                            t_max,
                            k,
                            shift,
                        };
                        (
                            None,
                            Info {
                                lo: 0.0,
                                hi: (len - 1) as f64,
                                err,
                            },
                            Some(params),
                        )
                    }
                    AxisKind::Angle { offset } => {
                        want(p, *x, Ty::Angle)?;
                        let off = binary_angle(offset);
                        let step = std::f64::consts::TAU / len as f64;
                        let d = (angle_rad(off) - offset.rem_euclid(std::f64::consts::TAU)).abs();
                        let err = (-(fb as f64)).exp2() + d.min(std::f64::consts::TAU - d) / step;
                        let params = LocateParams::Angle { offset: off };
                        (
                            None,
                            Info {
                                lo: 0.0,
                                hi: len as f64,
                                err,
                            },
                            Some(params),
                        )
                    }
                }
            }
            Op::Interp { table, locs } => {
                let t = &p.tables[*table];
                if locs.len() != t.axes.len() {
                    return Err(Diagnostic::internal(format!(
                        "interp of {} with {} locations for {} axes",
                        t.name,
                        locs.len(),
                        t.axes.len()
                    )));
                }
                for (&l, &a) in locs.iter().zip(&t.axes) {
                    want(p, l, Ty::Loc)?;
                    if !matches!(p.nodes[l].op, Op::Locate { axis, .. } if axis == a) {
                        return Err(Diagnostic::internal(format!(
                            "interp of {}: location {l} is not on axis {a}",
                            t.name
                        )));
                    }
                }
                let TableRepr::Grid { values, fmt, raw } = &t.repr;
                let ft = fmt.expect("table quantized");
                let (lo, hi) = min_max(values);
                let qerr = values
                    .iter()
                    .zip(raw)
                    .map(|(&v, &r)| (ft.to_f64(r) - v).abs())
                    .fold(0.0, f64::max);
                let (qlo, qhi) = (
                    ft.to_f64(*raw.iter().min().unwrap_or(&0)),
                    ft.to_f64(*raw.iter().max().unwrap_or(&0)),
                );
                // Interpolated raw values stay inside the hull of the stored ones.
                let f =
                    Format::fitting(cx.word, qlo, qhi).ok_or_else(|| magnitude("table range"))?;
                let f = Format::new(cx.word, f.frac.min(ft.frac + 24).max(ft.frac));
                let dims: Vec<usize> = t.axes.iter().map(|&a| p.axes[a].len).collect();
                let mut e = qerr + t.axes.len() as f64 * 0.5 * f.lsb();
                for (k, &l) in locs.iter().enumerate() {
                    let periodic = matches!(p.axes[t.axes[k]].kind, AxisKind::Angle { .. });
                    e += max_step(values, &dims, k, periodic) * info(p, l).err;
                }
                (Some(f), Info { lo, hi, err: e }, None)
            }
            Op::DiskLimit { .. } | Op::Part(..) => (
                None,
                Info {
                    lo: 0.0,
                    hi: 0.0,
                    err: 0.0,
                },
                None,
            ),
        };
        let (fmt, inf, disk) = match &op {
            Op::DiskLimit { x, y, r, .. } => {
                want(p, *x, Ty::Fixed)?;
                want(p, *y, Ty::Fixed)?;
                let (d, f, i) = disk_params(
                    &cx,
                    (fmt_of(p, *x), info(p, *x)),
                    (fmt_of(p, *y), info(p, *y)),
                    *r,
                )?;
                (Some(f), i, Some(d))
            }
            Op::Part(a, k) => {
                if ty(p, *a) != Ty::Pair || *k > 2 {
                    return Err(Diagnostic::internal(format!(
                        "node {v}: part of a non-pair"
                    )));
                }
                let Op::DiskLimit { x, y, .. } = p.nodes[*a].op else {
                    return Err(Diagnostic::internal(format!(
                        "node {v}: part of an unknown pair"
                    )));
                };
                let pi = info(p, *a);
                if *k == 2 {
                    // s = min(1, r/|v|): |ds/dv| <= 1/r, plus the algorithm's relative error.
                    let (ix, iy) = (info(p, x), info(p, y));
                    let Op::DiskLimit { r, .. } = p.nodes[*a].op else {
                        unreachable!()
                    };
                    let f = Format::new(cx.word, cx.word as i32 - 2);
                    let rnd = if f.frac < 30 { 0.5 * f.lsb() } else { 0.0 };
                    let e =
                        (ix.err * ix.err + iy.err * iy.err).sqrt() / r + 4.0 * RSQRT_REL_ERR + rnd;
                    (
                        Some(f),
                        Info {
                            lo: 0.0,
                            hi: 1.0,
                            err: e,
                        },
                        None,
                    )
                } else {
                    let src = info(p, if *k == 0 { x } else { y });
                    let i = Info {
                        lo: src.lo.max(pi.lo).min(pi.hi),
                        hi: src.hi.min(pi.hi).max(pi.lo),
                        err: pi.err,
                    };
                    (Some(fmt_of(p, *a)), i, None)
                }
            }
            _ => (fmt, inf, None),
        };
        let node = &mut p.nodes[v];
        node.fmt = fmt;
        node.info = Some(inf);
        if let Op::Locate { params: slot, .. } = &mut node.op {
            *slot = params;
        }
        if let Op::DiskLimit { params: slot, .. } = &mut node.op {
            *slot = disk;
        }
    }
    for s in &p.states {
        let i = p.nodes[s.next].info.expect("analysed");
        let tol = 1e-9 * (s.hi - s.lo);
        if i.lo < s.lo - tol || i.hi > s.hi + tol {
            return Err(Diagnostic::internal(format!(
                "state {}: next value range [{}, {}] leaves the declared [{}, {}]",
                s.name, i.lo, i.hi, s.lo, s.hi
            )));
        }
    }
    Ok(())
}

/// Constants, format and bound of a `DiskLimit` of radius `r`.
fn disk_params(
    cx: &Ctx,
    x: (Format, Info),
    y: (Format, Info),
    r: f64,
) -> Result<(DiskParams, Format, Info)> {
    let w = cx.word;
    let f = x.0.frac.min(y.0.frac);
    let r2 = (r * r * (2.0 * f as f64).exp2()).floor();
    let fw = Format::fitting(32, 0.0, (1.0 + 1e-6) / r)
        .ok_or_else(|| magnitude("disk radius"))?
        .frac;
    let fr = Format::fitting(32, 0.0, r)
        .ok_or_else(|| magnitude("disk radius"))?
        .frac;
    let r_raw = (r * (fr as f64).exp2()).round() as i64;
    let mx = x.1.lo.abs().max(x.1.hi.abs());
    let my = y.1.lo.abs().max(y.1.hi.abs());
    let vmax = (mx * mx + my * my).sqrt();
    // Non-expansive projection + the algorithm's relative error + roundings.
    let rel = RSQRT_REL_ERR
        + (r_raw as f64 * (-(fr as f64)).exp2() - r).abs() / r
        + 2.0 * (-30f64).exp2();
    let e_in = (x.1.err * x.1.err + y.1.err * y.1.err).sqrt()
        + r * rel
        + vmax * (-30f64).exp2()
        + (-(f as f64)).exp2();
    let fo = Format::fitting(w, -(r + 2.0 * e_in), r + 2.0 * e_in)
        .ok_or_else(|| magnitude("disk range"))?;
    let fo = Format::new(w, fo.frac.min(30 + f).min(max_frac(w)));
    let err = e_in + 0.5 * fo.lsb();
    if r2 >= 2f64.powi(63) || fr + fw - 30 < 1 || r2 < 1.0 {
        return Err(magnitude(format!(
            "disk limit of radius {r}: constants out of range"
        )));
    }
    let d = DiskParams {
        f,
        r2: r2 as u64,
        fw,
        r_raw,
        fr,
    };
    Ok((d, fo, Info { lo: -r, hi: r, err }))
}

/// Rounding error of bringing two operands to `align_frac` (half an LSB of the aligned
/// scale when the finer operand has to be rounded).
fn align_err(fa: i32, fb: i32) -> f64 {
    let f = align_frac(fa, fb);
    if fa.max(fb) > f {
        0.5 * (-(f as f64)).exp2()
    } else {
        0.0
    }
}

fn min_max(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
            (l.min(x), h.max(x))
        })
}

/// Largest difference between neighbours along axis `k` of a row-major grid (including the
/// wrap-around pair of a periodic axis): the Lipschitz constant per index unit.
fn max_step(values: &[f64], dims: &[usize], k: usize, periodic: bool) -> f64 {
    let n = dims[k];
    if n < 2 {
        return 0.0;
    }
    let stride: usize = dims[k + 1..].iter().product();
    let mut m: f64 = 0.0;
    for (idx, &a) in values.iter().enumerate() {
        let pos = (idx / stride) % n;
        let nb = if pos + 1 < n {
            idx + stride
        } else if periodic {
            idx - pos * stride
        } else {
            continue;
        };
        m = m.max((values[nb] - a).abs());
    }
    m
}

/// The error bound of every output and of every next state, engineering units.
pub fn bounds(p: &Program) -> Vec<(String, &'static str, f64)> {
    let mut b: Vec<(String, &'static str, f64)> = p
        .outputs
        .iter()
        .map(|o| (o.name.clone(), p.nodes[o.value].unit, p.info(o.value).err))
        .collect();
    for (k, s) in p.states.iter().enumerate() {
        let sf = p.state_fmt(k);
        let nf = p.fmt(s.next);
        let rnd = if sf.frac < nf.frac {
            0.5 * sf.lsb()
        } else {
            0.0
        };
        b.push((format!("{}'", s.name), s.unit, p.info(s.next).err + rnd));
    }
    b
}
