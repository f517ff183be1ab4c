//! The derived constants of the ops that have them (locate, interpolation, disk limit), for
//! the formats chosen, and every node's own error interval.

use super::tables::{Facts, Iv};
use crate::error::{Diagnostic, Result};
use crate::ir::*;

/// Relative error bound of the disk limit's reciprocal square root (seed, one Newton step,
/// floors), measured exhaustively over every mantissa by `rsqrt16_bound` below.
pub const RSQRT16_REL: f64 = 1.0e-4;

/// The parameters of a linear locate for an input with fraction bits `fx`, and the
/// location's own error bound in cells. `narrow_k`: the multiplier must fit 15 bits (a core
/// without a 32x32 -> 64 multiply computes the product from 16-bit halves).
pub fn locate_linear(
    start: f64,
    step: f64,
    len: usize,
    fx: i32,
    narrow_k: bool,
    wb: u32,
) -> Result<(LocateParams, f64)> {
    let one = 1i64 << wb;
    let scale = (fx as f64).exp2();
    let x0 = (start * scale).round();
    // positions (2^-wb cells) per raw unit of the input
    let q = (one as f64) / (step * scale);
    let kbits: i32 = if narrow_k { 15 } else { 30 };
    // the offset t from x0 is shifted by s1 so that it fits 31 bits over the axis
    let span = (len - 1) as f64 * step * scale;
    let mut s1 = 0u32;
    while span / (s1 as f64).exp2() >= 2f64.powi(30) {
        s1 += 1;
    }
    // positions per unit of u = t >> s1, and k = qu 2^s2 in [2^(kbits-1), 2^kbits)
    let qu = q * (s1 as f64).exp2();
    let e = qu.log2().floor() as i32;
    let s2 = (kbits - 1) - e;
    if s2 < 0 {
        return Err(Diagnostic::input(format!(
            "an axis step of {step} is below the input's resolution {} (the input format has too few fraction bits for this table)",
            1.0 / scale
        )));
    }
    let s2 = s2 as u32;
    let total = s1 as i32 + s2 as i32;
    let k = (qu * (s2 as f64).exp2()).round() as i64;
    if k <= 0 || k >= 1i64 << kbits || !x0.is_finite() || x0.abs() >= 9.0e18 {
        return Err(Diagnostic::input(format!(
            "locate constants out of range for an axis from {start} with step {step}"
        )));
    }
    let x0 = x0 as i64;
    let end = (len as i64 - 1) * one; // positions: at most end - 1
                                      // largest u = floor(t / 2^s1) with u k < end 2^s2
    let lim = (end as i128) << s2;
    let u_max = (lim - 1) / k as i128;
    let t_max = ((u_max + 1) << s1) - 1;
    if t_max <= 0 || t_max >= 1i128 << 62 || u_max >= 1i128 << 31 {
        return Err(Diagnostic::input(format!(
            "locate constants out of range for an axis from {start} with step {step}"
        )));
    }
    let dk = (k as f64 / (q * (total as f64).exp2()) - 1.0).abs();
    let cell = 1.0 / one as f64;
    let err = (x0 as f64 / scale - start).abs() / step
        + (len - 1) as f64 * dk
        + (s1 as f64).exp2() * q * cell
        + 2.0 * cell;
    Ok((
        LocateParams::Linear {
            x0,
            t_max: t_max as i64,
            s1,
            k,
            s2,
        },
        err,
    ))
}

/// The parameters of an angle locate on `len` positions with node 0 at `offset` rad, and
/// the location's own error in cells.
pub fn locate_angle(offset: f64, period: u32, len: usize, wb: u32) -> (LocateParams, f64) {
    let off = binary_angle(offset);
    let pre = (usize::BITS - (len - 1).leading_zeros()).min(32 - wb);
    let step = std::f64::consts::TAU / (len as f64 * period as f64);
    let d = (angle_rad(off) - offset.rem_euclid(std::f64::consts::TAU)).abs();
    let d = d.min(std::f64::consts::TAU - d);
    let cell = 1.0 / (1i64 << wb) as f64;
    let err = d / step + (pre as f64).exp2() * len as f64 / 4294967296.0 + cell;
    (
        LocateParams::Angle {
            offset: off,
            period,
            pre,
        },
        err,
    )
}

/// The interpolation parameters of a table for a target with weights of `wb` bits and
/// basis values of `fb` fraction bits. Fourier corner sums are shifted (`pre`) to fit 32
/// bits; the weighted sum is 64-bit where it does not fit 32 (cheap where the target
/// multiplies 32x32 -> 64).
pub fn interp(t: &Table, f: &Facts, mul_64: bool, wb: u32, fb: i32) -> InterpParams {
    let lim = i32::MAX as i128;
    match &t.repr {
        TableRepr::Grid { fmt, .. } => {
            let vbits = fmt.width as i64 - 1;
            InterpParams {
                pre: 0,
                wide_corner: false,
                wide: ((fmt.max_raw() + 1) as i128) << wb > lim,
                post: (vbits + wb as i64 - 31).clamp(0, wb as i64) as u32,
            }
        }
        TableRepr::Fourier { .. } => {
            let a = f.corner_bound(t, fb).max(1);
            let wide_corner = a > lim;
            let mut pre = 0u32;
            // fit 32 bits; where the weighted sum must fit 32 too, fit 31 - wb
            let fit = |pre: u32| -> bool {
                let c = (a >> pre) + 1;
                c <= lim && (mul_64 || c << wb <= lim)
            };
            while !fit(pre) {
                pre += 1;
            }
            let c = (a >> pre) + 1;
            let cbits = 128 - c.leading_zeros() as i64;
            InterpParams {
                pre,
                wide_corner,
                wide: c << wb > lim,
                post: (cbits + wb as i64 - 31).clamp(0, wb as i64) as u32,
            }
        }
    }
}

/// Fraction bits of a corner value of an `Interp` (a table value, or a Fourier corner sum
/// after its shift).
pub fn corner_frac(t: &Table, pre: u32, fb: i32) -> i32 {
    match &t.repr {
        TableRepr::Grid { fmt, .. } => fmt.frac,
        TableRepr::Fourier { harm_fmt, .. } => harm_fmt.frac + fb - pre as i32,
    }
}

/// Fraction bits of an `Interp`'s weighted sum after its shift, before its final rescale.
pub fn interp_frac(t: &Table, prm: InterpParams, fb: i32, wb: u32) -> i32 {
    corner_frac(t, prm.pre, fb) + wb as i32 - prm.post as i32
}

/// The disk limit's constants for operands with fractions `fx`, `fy`, result fraction
/// `fo` and radius `r`.
pub fn disk(fx: i32, fy: i32, fo: i32, r: f64, mode: DiskMode) -> Result<DiskParams> {
    let f = fx.min(fy);
    let bad = |m: String| Diagnostic::input(format!("disk limit of radius {r}: {m}"));
    match mode {
        DiskMode::Narrow => {
            // r_raw in [2^14, 2^15)
            let fr = 14 - r.log2().floor() as i32;
            let r_raw = (r * (fr as f64).exp2()).floor() as i64;
            if !(1 << 14..1 << 15).contains(&r_raw) {
                return Err(bad(format!("radius constant {r_raw} not 15 bits")));
            }
            // the variable shifts stay within 30 bits for every exponent (h in -1..=15)
            for h in -1..=15 {
                let k = fr + h - fo;
                if k.abs() > 30 {
                    return Err(bad(format!("output shift {k} out of range")));
                }
            }
            if (fo - fx).abs() > 30 || (fo - fy).abs() > 30 {
                return Err(bad("operand rescale out of range".into()));
            }
            Ok(DiskParams {
                mode,
                f,
                r_raw,
                fr,
                r2: 0,
                fw: 0,
            })
        }
        DiskMode::Wide => {
            let r2 = (r * r * (2.0 * f as f64).exp2()).floor();
            let fw = Format::fitting(32, 0.0, (1.0 + 1e-6) / r)
                .ok_or_else(|| bad("radius".into()))?
                .frac;
            let fr = Format::fitting(32, 0.0, r)
                .ok_or_else(|| bad("radius".into()))?
                .frac;
            let r_raw = (r * (fr as f64).exp2()).round() as i64;
            if r2 >= 2f64.powi(63) || fr + fw - 30 < 1 || r2 < 1.0 || 30 + f - fo < 0 {
                return Err(bad("constants out of range".into()));
            }
            Ok(DiskParams {
                mode,
                f,
                r_raw,
                fr,
                r2: r2 as u64,
                fw,
            })
        }
    }
}

/// One LSB of `f` as a value.
fn lsb(f: Format) -> f64 {
    f.lsb()
}

/// The own error interval of node `v` (value units; cells for `Loc`; rad for phases), for
/// the formats and parameters already in `p`.
pub fn own_error(p: &Program, v: V, facts: &[Facts], loc_err: &[f64]) -> Iv {
    let n = &p.nodes[v];
    let fo = n.fmt;
    let down = |from: i32| -> f64 {
        match fo {
            Some(f) if f.frac < from => lsb(f),
            _ => 0.0,
        }
    };
    let fr = |o: V| p.nodes[o].fmt.map(|f| f.frac).unwrap_or(0);
    match &n.op {
        Op::Input(_) | Op::State(_) | Op::Weights(_) | Op::DiskLimit { .. } | Op::Trig(_) => {
            Iv::ZERO
        }
        Op::Const(c) => {
            let f = fo.expect("formats chosen");
            Iv::point(f.to_f64(f.quantize(*c)) - c)
        }
        Op::Add(a, b) => Iv::new(-(down(fr(*a)) + down(fr(*b))), 0.0),
        Op::Sub(a, b) => Iv::new(-down(fr(*a)), down(fr(*b))),
        Op::Neg(a) => Iv::new(0.0, down(fr(*a))),
        Op::Mul(a, b) => Iv::new(-down(fr(*a) + fr(*b)), 0.0),
        Op::Rescale(a) => Iv::new(-down(fr(*a)), 0.0),
        Op::Clamp { x, lo, hi } => {
            // bounds are quantized inwards, by up to an LSB unless the format holds them
            let fx = p.nodes[*x].fmt.expect("formats chosen");
            let exact = |b: f64| fx.to_f64(fx.quantize(b)) == b;
            let q = if exact(*lo) && exact(*hi) {
                0.0
            } else {
                lsb(fx)
            };
            Iv::new(-q - down(fx.frac), q)
        }
        Op::Select {
            then, otherwise, ..
        } => Iv::new(-down(fr(*then)).max(down(fr(*otherwise))), 0.0),
        Op::Locate { .. } => Iv::sym(loc_err[v]),
        // floored to 2^-32 turn where the turns have more fraction bits
        Op::Advance { turns, .. } => {
            if fr(*turns) > 32 {
                Iv::new(-std::f64::consts::TAU * (-32f64).exp2(), 0.0)
            } else {
                Iv::ZERO
            }
        }
        Op::Turns(x) => {
            if fr(*x) > 32 {
                Iv::new(-std::f64::consts::TAU * (-32f64).exp2(), 0.0)
            } else {
                Iv::ZERO
            }
        }
        Op::Status(_) => Iv::ZERO,
        Op::Phase { offset, exact, .. } => {
            let d = (angle_rad(*offset) - exact.rem_euclid(std::f64::consts::TAU)).abs();
            Iv::sym(d.min(std::f64::consts::TAU - d))
        }
        Op::Interp {
            table, params, at, ..
        } => {
            let t = &p.tables[*table];
            let f = &facts[*table];
            let pr = params.expect("parameters chosen");
            let fv = interp_frac(t, pr, p.basis_frac, p.weight_bits);
            let fc = corner_frac(t, pr.pre, p.basis_frac);
            // each floor in the weights moves at most one unit of weight between two corners
            // that differ along one axis: along axis k (k >= 1) there are 2^k such floors
            let nloc = p.weight_locs(*at).len();
            let unit = 1.0 / (1i64 << p.weight_bits) as f64;
            let w: f64 = (1..nloc)
                .map(|k| (1u64 << k) as f64 * f.slope[k].mag() * unit)
                .sum();
            let mut lo = -w - (-(fv as f64)).exp2() - down(fv);
            if let TableRepr::Fourier { .. } = t.repr {
                if pr.pre > 0 {
                    lo -= (-(fc as f64)).exp2();
                }
            }
            if pr.post == 0 {
                lo += (-(fv as f64)).exp2();
            }
            Iv::new(lo, w)
        }
        Op::Part(a, k) => {
            let Op::DiskLimit { x, y, r, .. } = p.nodes[*a].op else {
                // a trig: the mode's error, then the rescale to the node's format
                return Iv::sym(trig_err(p.trig)).add(Iv::new(-down(p.trig.frac()), 0.0));
            };
            let f = p.nodes[*a].fmt.expect("formats chosen");
            let fxy = p.nodes[x]
                .fmt
                .expect("formats")
                .frac
                .min(p.nodes[y].fmt.expect("formats").frac);
            let op_lsb = (-(fxy as f64)).exp2();
            // relative error of the scale: the reciprocal square root, the truncations of
            // the operands and of the scale's mantissa, the radius constant
            let rel = match p.disk {
                DiskMode::Narrow => RSQRT16_REL + 4.0 * (-14f64).exp2(),
                DiskMode::Wide => RSQRT64_REL + 4.0 * (-30f64).exp2(),
            };
            let sf = (-(p.disk.scale_frac() as f64)).exp2();
            if *k == 2 {
                Iv::sym(rel + sf)
            } else {
                Iv::sym(r * rel + 2.0 * lsb(f) + 2.0 * op_lsb)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reciprocal square root's relative error, over every normalized mantissa (the
    /// result depends on the mantissa and the parity of the exponent only).
    #[test]
    fn rsqrt16_bound() {
        let mut worst: f64 = 0.0;
        for e in [14u32, 15] {
            for m in (1u32 << 14)..(1u32 << 16) {
                let sq = (m as i128) << (e - 14);
                if sq >= 1 << 31 {
                    continue;
                }
                let (y, h) = rsqrt16(sq);
                let got = y as f64 * (-(15.0 + h as f64)).exp2();
                let want = 1.0 / (sq as f64).sqrt();
                worst = worst.max((got / want - 1.0).abs());
            }
        }
        assert!(
            worst < RSQRT16_REL,
            "measured {worst:e} exceeds the bound {RSQRT16_REL:e}"
        );
        assert!(
            worst > RSQRT16_REL / 20.0,
            "the bound {RSQRT16_REL:e} is far from the measured {worst:e}"
        );
    }

    #[test]
    fn linear_locate_maps_the_nodes_into_their_cells() {
        for narrow in [false, true] {
            let (lp, err) = locate_linear(-200.0, 40.0, 6, 23, narrow, 15).expect("fits");
            const ONE: i64 = 1 << 15;
            let LocateParams::Linear {
                x0,
                t_max,
                s1,
                k,
                s2,
            } = lp
            else {
                panic!()
            };
            let pos = |x: f64| -> i128 {
                let raw = (x * 8388608.0).round() as i128;
                let t = raw.clamp(x0 as i128, x0 as i128 + t_max as i128) - x0 as i128;
                ((t >> s1) * k as i128) >> s2
            };
            assert!(err < 1e-3, "{err}");
            assert_eq!(pos(-200.0), 0);
            assert_eq!(pos(-300.0), 0);
            assert!(pos(0.0) < 5 * ONE as i128 && pos(0.0) >= 5 * ONE as i128 - 3);
            assert!(pos(10.0) < 5 * ONE as i128);
            let mid = pos(-100.0) as f64 / ONE as f64;
            assert!((mid - 2.5).abs() < 1e-3, "{mid}");
        }
    }
}
