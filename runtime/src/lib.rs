//! Fixed-point primitives for the Rust controllers that pmsmc generates.
//!
//! Owns: the run-time half of the numeric contract (`docs/numeric-contract.md`): shifts
//! with defined rounding, rescaling between formats, saturation, locating a value on a
//! table axis, multilinear interpolation, and the reciprocal square root. Everything is
//! written on `i64`/`u64` with shifts and masks. It is a second, independent
//! implementation of the contract: the compiler's interpreter (the oracle) uses 128-bit
//! arithmetic and plain division, and the tests check the two agree bit for bit.
//!
//! Must not: allocate, use floating point, depend on anything, or panic for the inputs
//! the contract allows (the formats `quantize` chose, locations from the same axis). The
//! generated code passes every format and constant as a literal, so after inlining each
//! call folds into a few shifts, adds and multiplies.
//!
//! Raw values travel as `i64`; the generated code stores them in its word type (`i32`,
//! or `i16` for 16-bit targets) and widens before calling in here.

#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

/// `floor(x / 2^s)` for `s >= 0`: an arithmetic shift, which floors for negative `x` too.
///
/// Defined for every `s`: shifts of 63 or more give `0` or `-1` (the sign).
#[inline]
pub const fn floor_shr(x: i64, s: u32) -> i64 {
    x >> if s > 63 { 63 } else { s }
}

/// `floor(x / 2^s + 1/2)` for `s > 0`, i.e. round to nearest with ties towards +infinity
/// ("round half up"); `x` itself for `s == 0`.
///
/// Written as `floor(x / 2^s)` plus the bit below the cut (the "half" bit), so `x + 2^(s-1)`
/// is never formed: no overflow for any `x`, and any `s` (large shifts give 0).
#[inline]
pub const fn round_shr(x: i64, s: u32) -> i64 {
    if s == 0 {
        x
    } else {
        floor_shr(x, s) + (floor_shr(x, s - 1) & 1)
    }
}

/// `x * 2^s`: an exact up-scaling, written as a multiplication (never a left shift of a
/// negative value). The contract guarantees `s <= 62` and that the product fits; debug
/// builds check it.
#[inline]
pub const fn mul_pow2(x: i64, s: u32) -> i64 {
    debug_assert!(s < 63);
    x * (1i64 << s)
}

/// Change the scale of raw `x` from `from` fraction bits to `to`: exact when `to >= from`,
/// round half up ([`round_shr`]) otherwise. No saturation.
#[inline]
pub const fn rescale(x: i64, from: i32, to: i32) -> i64 {
    if to >= from {
        mul_pow2(x, (to - from) as u32)
    } else {
        round_shr(x, (from - to) as u32)
    }
}

/// Clamp `x` to the signed range of `width` bits, `[-2^(width-1), 2^(width-1) - 1]`,
/// `1 <= width <= 64`.
#[inline]
pub const fn saturate(x: i64, width: u32) -> i64 {
    if width >= 64 {
        return x;
    }
    let max = (1i64 << (width - 1)) - 1;
    let min = -max - 1;
    if x > max {
        max
    } else if x < min {
        min
    } else {
        x
    }
}

/// Saturate to `i32` (a 32-bit word).
#[inline]
pub const fn sat32(x: i64) -> i32 {
    saturate(x, 32) as i32
}

/// Saturate to `i16` (a 16-bit word).
#[inline]
pub const fn sat16(x: i64) -> i16 {
    saturate(x, 16) as i16
}

/// Clamp `x` to `[lo, hi]` (`Op::Clamp`; the bounds are already raw in the result format).
/// Unlike `Ord::clamp` it never panics: for `lo > hi` the result is `hi` or `lo`.
#[inline]
pub const fn clamp(x: i64, lo: i64, hi: i64) -> i64 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

/// A location on a table axis: the lower node `i`, the upper node `j` and the weight `w`
/// of the upper node, in `[0, 2^wb]` (`wb`: the program's weight bits).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Loc {
    /// Lower node.
    pub i: usize,
    /// Upper node (`i + 1`, or `0` after the last node of a periodic axis).
    pub j: usize,
    /// Weight of node `j`, `0..=2^wb`.
    pub w: u32,
}

/// Locate raw `x` on a linear axis of `len` nodes (`Op::Locate`, linear). `x0`, `t_max`,
/// `k`, `shift` are the constants `quantize` chose for the input format:
///
/// ```text
/// t   = clamp(x - x0, 0, t_max)
/// pos = min((t * k) >> shift, (len-1) * 2^wb)
/// i   = min(pos >> wb, len - 2);  j = i + 1;  w = pos - i * 2^wb
/// ```
///
/// An axis of one node gives `(0, 0, 0)`. `quantize` guarantees `t_max * k < 2^62`.
#[inline]
pub const fn locate_linear(
    x: i64,
    x0: i64,
    t_max: i64,
    k: i64,
    shift: u32,
    len: usize,
    wb: u32,
) -> Loc {
    if len < 2 {
        return Loc { i: 0, j: 0, w: 0 };
    }
    let t = clamp(x - x0, 0, t_max);
    let end = ((len - 1) as i64) << wb;
    let pos = floor_shr(t * k, shift);
    let pos = if pos > end { end } else { pos };
    let i = pos >> wb;
    let i = if i > (len - 2) as i64 {
        (len - 2) as i64
    } else {
        i
    };
    Loc {
        i: i as usize,
        j: i as usize + 1,
        w: (pos - (i << wb)) as u32,
    }
}

/// Locate binary angle `theta` (`2^32` per revolution) on a periodic axis of `len`
/// positions per revolution whose node 0 is at `offset` (`Op::Locate`, angle):
///
/// ```text
/// t   = theta - offset  (mod 2^32)
/// pos = (t * len) >> (32 - wb)
/// i   = pos >> wb;  w = pos & (2^wb - 1);  j = (i + 1) mod len
/// ```
///
/// An axis of one position gives `(0, 0, 0)`. Needs `len <= 2^32`, `wb <= 32`.
#[inline]
pub const fn locate_angle(theta: u32, offset: u32, len: usize, wb: u32) -> Loc {
    if len < 2 {
        return Loc { i: 0, j: 0, w: 0 };
    }
    let t = theta.wrapping_sub(offset) as u64;
    let pos = (t * len as u64) >> (32 - wb);
    let i = (pos >> wb) as usize;
    let w = (pos & ((1u64 << wb) - 1)) as u32;
    let j = if i + 1 == len { 0 } else { i + 1 };
    Loc { i, j, w }
}

/// A table value type: the raw storage of a table (`table_bits` 8, 16 or 32).
pub trait Sample: Copy {
    /// The raw value, widened.
    fn raw(self) -> i64;
}

impl Sample for i8 {
    #[inline]
    fn raw(self) -> i64 {
        self as i64
    }
}

impl Sample for i16 {
    #[inline]
    fn raw(self) -> i64 {
        self as i64
    }
}

impl Sample for i32 {
    #[inline]
    fn raw(self) -> i64 {
        self as i64
    }
}

/// `a + round_shr((b - a) * w, wb)`: the contract's linear interpolation step.
#[inline]
pub const fn lerp(a: i64, b: i64, w: u32, wb: u32) -> i64 {
    a + round_shr((b - a) * w as i64, wb)
}

/// Interpolate a table over one axis (`Op::Interp`). `t` holds raw values with `ft`
/// fraction bits; the corners are rescaled exactly to `fo` (`fo >= ft`) and the result has
/// `fo` fraction bits (not saturated: it lies in the hull of the stored values).
#[inline]
pub fn interp1<T: Sample>(
    t: &[T],
    dims: [usize; 1],
    ft: i32,
    fo: i32,
    wb: u32,
    l: [Loc; 1],
) -> i64 {
    debug_assert!(t.len() == dims[0]);
    let c = |a: usize| rescale(t[a].raw(), ft, fo);
    lerp(c(l[0].i), c(l[0].j), l[0].w, wb)
}

/// Interpolate a table over two axes, row-major (axis 1 fastest), reducing axis 0 first.
/// See [`interp1`] for the formats.
#[inline]
pub fn interp2<T: Sample>(
    t: &[T],
    dims: [usize; 2],
    ft: i32,
    fo: i32,
    wb: u32,
    l: [Loc; 2],
) -> i64 {
    debug_assert!(t.len() == dims[0] * dims[1]);
    let c = |a: usize, b: usize| rescale(t[a * dims[1] + b].raw(), ft, fo);
    let [l0, l1] = l;
    let lo = lerp(c(l0.i, l1.i), c(l0.j, l1.i), l0.w, wb);
    let hi = lerp(c(l0.i, l1.j), c(l0.j, l1.j), l0.w, wb);
    lerp(lo, hi, l1.w, wb)
}

/// Interpolate a table over three axes, row-major (axis 2 fastest), reducing axis 0
/// first, then axis 1, then axis 2. See [`interp1`] for the formats.
#[inline]
pub fn interp3<T: Sample>(
    t: &[T],
    dims: [usize; 3],
    ft: i32,
    fo: i32,
    wb: u32,
    l: [Loc; 3],
) -> i64 {
    debug_assert!(t.len() == dims[0] * dims[1] * dims[2]);
    let c =
        |a: usize, b: usize, d: usize| rescale(t[(a * dims[1] + b) * dims[2] + d].raw(), ft, fo);
    let [l0, l1, l2] = l;
    // Axis 0: the four pairs that differ in node of axis 0 only.
    let a00 = lerp(c(l0.i, l1.i, l2.i), c(l0.j, l1.i, l2.i), l0.w, wb);
    let a10 = lerp(c(l0.i, l1.j, l2.i), c(l0.j, l1.j, l2.i), l0.w, wb);
    let a01 = lerp(c(l0.i, l1.i, l2.j), c(l0.j, l1.i, l2.j), l0.w, wb);
    let a11 = lerp(c(l0.i, l1.j, l2.j), c(l0.j, l1.j, l2.j), l0.w, wb);
    // Axis 1, then axis 2.
    let b0 = lerp(a00, a10, l1.w, wb);
    let b1 = lerp(a01, a11, l1.w, wb);
    lerp(b0, b1, l2.w, wb)
}

/// Interpolate a table over any number of axes (`dims.len() == locs.len()`), with the
/// same reduction order as [`interp3`]. Recursive (depth = number of axes), so the
/// generated code uses it only for tables of more than three axes.
#[inline]
pub fn interp_n<T: Sample>(
    t: &[T],
    dims: &[usize],
    ft: i32,
    fo: i32,
    wb: u32,
    locs: &[Loc],
) -> i64 {
    debug_assert!(dims.len() == locs.len());
    // The value over axes 0..k with the nodes of axes k.. fixed (their offset is `base`):
    // lerp along axis k-1 of the two values over axes 0..k-1. `stride` = stride of axis k-1.
    #[allow(clippy::too_many_arguments)]
    fn rec<T: Sample>(
        t: &[T],
        dims: &[usize],
        locs: &[Loc],
        k: usize,
        base: usize,
        ft: i32,
        fo: i32,
        wb: u32,
    ) -> i64 {
        if k == 0 {
            return rescale(t[base].raw(), ft, fo);
        }
        let mut stride = 1usize;
        let mut a = k;
        while a < dims.len() {
            stride *= dims[a];
            a += 1;
        }
        let l = locs[k - 1];
        let lo = rec(t, dims, locs, k - 1, base + l.i * stride, ft, fo, wb);
        let hi = rec(t, dims, locs, k - 1, base + l.j * stride, ft, fo, wb);
        lerp(lo, hi, l.w, wb)
    }
    rec(t, dims, locs, dims.len(), 0, ft, fo, wb)
}

/// Fraction bits of the rsqrt mantissa and seed.
pub const RSQRT_FRAC: u32 = 30;

/// The seed table of the reciprocal square root: `S[k] = round(2^30 / sqrt(1 + k/8))`,
/// `k = 0..=24` (1/sqrt(m) at m = 1, 1.125, ..., 4). Equal to the compiler's
/// `ir::rsqrt_seed()`, which a test checks.
pub const RSQRT_SEED: [i64; 25] = [
    1073741824, 1012333500, 960383883, 915690104, 876706528, 842312387, 811672525, 784150157,
    759250125, 736580814, 715827883, 696735698, 679093957, 662727842, 647490682, 633258380,
    619925131, 607400100, 595604800, 584471019, 573939147, 563956835, 554477894, 545461392,
    536870912,
];

/// `1 / sqrt(x)` (`Op::Rsqrt`): `x` raw with `fx` fraction bits, the result raw with `fo`
/// fraction bits, not saturated. See [`rsqrt_u64`]; for `x <= 0` the result is `i64::MAX`,
/// which saturates to the format's maximum, as in the contract.
#[inline]
pub const fn rsqrt(x: i64, fx: i32, fo: i32) -> i64 {
    if x <= 0 {
        i64::MAX
    } else {
        rsqrt_u64(x as u64, fx, fo)
    }
}

/// `1 / sqrt(x)` of an unsigned `x` with `fx` fraction bits, the result raw with `fo`
/// fraction bits, not saturated: normalize to a mantissa `m` in `[2^30, 2^32)` (Q30, so
/// `M = m / 2^30` in `[1, 4)`) with an even exponent, interpolate the seed, two Newton
/// steps in Q30, rescale.
///
/// For `x == 0`, and where the result would not fit in `i64`, it returns `i64::MAX` (which
/// saturates to the format's maximum).
#[inline]
pub const fn rsqrt_u64(x: u64, fx: i32, fo: i32) -> i64 {
    if x == 0 {
        return i64::MAX;
    }
    let e = 63 - x.leading_zeros() as i32; // floor(log2 x)
    let s = if (e - 30 - fx) & 1 == 0 {
        e - 30
    } else {
        e - 31
    };
    // e - 31 <= s <= e - 30, so m < 2^32 either way.
    let m = (if s >= 0 { x >> s } else { x << (-s) as u32 }) as i64;
    let q = s + 30 - fx;
    let d = m - (1i64 << 30);
    let k = (d >> 27) as usize;
    let r = d & ((1i64 << 27) - 1);
    let (s0, s1) = (RSQRT_SEED[k], RSQRT_SEED[k + 1]);
    let mut y = s0 + floor_shr((s1 - s0) * r, 27);
    let mut n = 0;
    while n < 2 {
        let t = (y * y) >> 30;
        let u = (m * t) >> 30;
        y = (y * (3 * (1i64 << 30) - u)) >> 31;
        n += 1;
    }
    // y has 30 + q/2 fraction bits.
    let from = 30 + q / 2;
    if fo > from {
        let sh = (fo - from) as u32;
        if sh >= 63 || y > (i64::MAX >> sh) {
            return i64::MAX;
        }
        y << sh
    } else {
        round_shr(y, (from - fo) as u32)
    }
}

/// The constants of a disk limit (`Op::DiskLimit`), chosen by `quantize`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Disk {
    /// Common fraction bits both operands are rounded to before squaring.
    pub f: i32,
    /// The vector is limited when `X^2 + Y^2 > r2` (raw, `2f` fraction bits).
    pub r2: u64,
    /// Fraction bits of `w = rsqrt(X^2 + Y^2)`.
    pub fw: i32,
    /// The radius, raw with `fr` fraction bits.
    pub r_raw: i64,
    /// Fraction bits of `r_raw`.
    pub fr: i32,
}

/// Limit the vector `(x, y)` (raw with `fx`, `fy` fraction bits) to the disk of radius
/// `r`, keeping its direction (`Op::DiskLimit`). Both results have `fo` fraction bits and
/// are not saturated; the third is the scale factor applied, in Q30 (`2^30` when the vector
/// is inside the disk):
///
/// ```text
/// X = rescale(x, fx, f);  Y = rescale(y, fy, f);  sq = X*X + Y*Y   (u64)
/// sq <= r2:  (rescale(x, fx, fo), rescale(y, fy, fo))
/// else:      w = rsqrt(sq) (fraction 2f -> fw)
///            s = min(round_shr(r_raw * w, fr + fw - 30), 2^30)
///            (round_shr(X * s, 30 + f - fo), round_shr(Y * s, 30 + f - fo))
/// ```
#[inline]
pub const fn disk_limit(x: i64, fx: i32, y: i64, fy: i32, fo: i32, d: &Disk) -> (i64, i64, i64) {
    let xf = rescale(x, fx, d.f);
    let yf = rescale(y, fy, d.f);
    let (ax, ay) = (xf.unsigned_abs(), yf.unsigned_abs());
    let sq = ax * ax + ay * ay;
    if sq <= d.r2 {
        return (rescale(x, fx, fo), rescale(y, fy, fo), 1i64 << 30);
    }
    let w = rsqrt_u64(sq, 2 * d.f, d.fw);
    let s = round_shr(d.r_raw * w, (d.fr + d.fw - 30) as u32);
    let s = if s > 1i64 << 30 { 1i64 << 30 } else { s };
    let sh = (30 + d.f - fo) as u32;
    (round_shr(xf * s, sh), round_shr(yf * s, sh), s)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact `floor(x / 2^s)` by division.
    fn floor_div(x: i128, s: u32) -> i128 {
        x.div_euclid(1i128 << s)
    }

    #[test]
    fn floor_shr_is_floor_division() {
        for x in [
            -1025i64,
            -1024,
            -1023,
            -3,
            -2,
            -1,
            0,
            1,
            2,
            3,
            1023,
            1024,
            1025,
            i64::MIN,
            i64::MAX,
        ] {
            for s in 0..70u32 {
                assert_eq!(
                    floor_shr(x, s) as i128,
                    floor_div(x as i128, s),
                    "x={x} s={s}"
                );
            }
        }
    }

    #[test]
    fn round_shr_rounds_half_up() {
        assert_eq!(round_shr(3, 1), 2); // 1.5 -> 2
        assert_eq!(round_shr(-3, 1), -1); // -1.5 -> -1
        assert_eq!(round_shr(5, 2), 1); // 1.25 -> 1
        assert_eq!(round_shr(6, 2), 2); // 1.5 -> 2
        assert_eq!(round_shr(-6, 2), -1); // -1.5 -> -1
        assert_eq!(round_shr(-7, 2), -2); // -1.75 -> -2
        assert_eq!(round_shr(7, 0), 7);
        for x in -300i64..300 {
            for s in 1..12u32 {
                let want = floor_div(x as i128 + (1i128 << (s - 1)), s);
                assert_eq!(round_shr(x, s) as i128, want, "x={x} s={s}");
            }
        }
        // No overflow near the ends of the range, and large shifts.
        assert_eq!(round_shr(i64::MAX, 1), 1i64 << 62);
        assert_eq!(round_shr(i64::MIN, 1), -(1i64 << 62));
        assert_eq!(round_shr(i64::MAX, 64), 0);
        assert_eq!(round_shr(i64::MIN, 64), 0);
        assert_eq!(round_shr(i64::MIN, 63), -1); // -1 exactly
    }

    #[test]
    fn rescale_and_saturate() {
        assert_eq!(rescale(-3, 2, 5), -24);
        assert_eq!(rescale(-24, 5, 2), -3);
        assert_eq!(rescale(-25, 5, 2), -3); // -3.125 -> -3
        assert_eq!(rescale(-28, 5, 2), -3); // -3.5 -> -3 (half up)
        assert_eq!(rescale(-29, 5, 2), -4);
        assert_eq!(rescale(7, 4, 4), 7);
        assert_eq!(sat32(1 << 40), i32::MAX);
        assert_eq!(sat32(-(1 << 40)), i32::MIN);
        assert_eq!(sat32(-5), -5);
        assert_eq!(sat16(40000), i16::MAX);
        assert_eq!(sat16(-40000), i16::MIN);
        assert_eq!(saturate(200, 8), 127);
        assert_eq!(saturate(i64::MIN, 64), i64::MIN);
        assert_eq!(clamp(5, 0, 3), 3);
        assert_eq!(clamp(-5, 0, 3), 0);
        assert_eq!(clamp(2, 0, 3), 2);
        assert_eq!(clamp(2, 4, 3), 4); // inverted bounds do not panic
    }

    #[test]
    fn locate_linear_nodes_and_ends() {
        // Axis 0, 1, 2, 3 (step 1) in a Q.4 format: x0 = 0, t_max = 3 * 16 = 48,
        // 2^20 / 16 = 2^16 exactly: k = 2^16, shift = 0.
        let wb = 20;
        let loc = |x: i64| locate_linear(x, 0, 48, 1 << 16, 0, 4, wb);
        assert_eq!(loc(-5), Loc { i: 0, j: 1, w: 0 });
        assert_eq!(loc(0), Loc { i: 0, j: 1, w: 0 });
        assert_eq!(
            loc(8),
            Loc {
                i: 0,
                j: 1,
                w: 1 << 19
            }
        );
        assert_eq!(loc(16), Loc { i: 1, j: 2, w: 0 });
        assert_eq!(
            loc(47),
            Loc {
                i: 2,
                j: 3,
                w: 15 << 16
            }
        );
        assert_eq!(
            loc(48),
            Loc {
                i: 2,
                j: 3,
                w: 1 << 20
            }
        );
        assert_eq!(
            loc(1000),
            Loc {
                i: 2,
                j: 3,
                w: 1 << 20
            }
        );
        assert_eq!(
            locate_linear(123, 0, 48, 1 << 16, 0, 1, wb),
            Loc { i: 0, j: 0, w: 0 }
        );
    }

    #[test]
    fn locate_angle_wraps() {
        let wb = 20;
        // 4 positions per revolution, node 0 at a quarter turn.
        let off = 1u32 << 30;
        assert_eq!(locate_angle(off, off, 4, wb), Loc { i: 0, j: 1, w: 0 });
        assert_eq!(
            locate_angle(off + (1 << 29), off, 4, wb),
            Loc {
                i: 0,
                j: 1,
                w: 1 << 19
            }
        );
        assert_eq!(locate_angle(0, off, 4, wb), Loc { i: 3, j: 0, w: 0 });
        assert_eq!(
            locate_angle(off - 1, off, 4, wb),
            Loc {
                i: 3,
                j: 0,
                w: (1 << 20) - 1
            }
        );
        assert_eq!(locate_angle(u32::MAX, 0, 1, wb), Loc { i: 0, j: 0, w: 0 });
    }

    /// The contract's interpolation with an explicit corner array, for comparison.
    fn interp_corners(t: &[i16], dims: &[usize], ft: i32, fo: i32, wb: u32, l: &[Loc]) -> i64 {
        let n = dims.len();
        let mut c: [i64; 8] = [0; 8];
        for (mask, slot) in c.iter_mut().enumerate().take(1 << n) {
            let mut idx = 0;
            for k in 0..n {
                let node = if mask >> k & 1 == 1 { l[k].j } else { l[k].i };
                idx = idx * dims[k] + node;
            }
            *slot = rescale(t[idx] as i64, ft, fo);
        }
        let mut len = 1 << n;
        for loc in l.iter().take(n) {
            len /= 2;
            for m in 0..len {
                c[m] = c[2 * m] + round_shr((c[2 * m + 1] - c[2 * m]) * loc.w as i64, wb);
            }
        }
        c[0]
    }

    #[test]
    fn interp_matches_corner_reduction() {
        let dims = [3usize, 4, 5];
        let t: [i16; 60] = core::array::from_fn(|k| ((k as i32 * 7919) % 2001 - 1000) as i16);
        let wb = 20;
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        for _ in 0..2000 {
            let mut l = [Loc::default(); 3];
            for (k, loc) in l.iter_mut().enumerate() {
                let i = (next() % dims[k] as u64) as usize;
                let j = if k == 2 {
                    (i + 1) % dims[k]
                } else {
                    (i + 1).min(dims[k] - 1)
                };
                *loc = Loc {
                    i,
                    j,
                    w: (next() % ((1 << wb) + 1)) as u32,
                };
            }
            let (ft, fo) = (3, 7);
            let want = interp_corners(&t, &dims, ft, fo, wb, &l);
            assert_eq!(interp3(&t, dims, ft, fo, wb, l), want);
            assert_eq!(interp_n(&t, &dims, ft, fo, wb, &l), want);
            // Two and one axes: the leading part of the same table.
            let t2 = &t[..12];
            let want2 = interp_corners(t2, &dims[..2], ft, fo, wb, &l[..2]);
            assert_eq!(interp2(t2, [3, 4], ft, fo, wb, [l[0], l[1]]), want2);
            assert_eq!(interp_n(t2, &dims[..2], ft, fo, wb, &l[..2]), want2);
            let t1 = &t[..3];
            let want1 = interp_corners(t1, &dims[..1], ft, fo, wb, &l[..1]);
            assert_eq!(interp1(t1, [3], ft, fo, wb, [l[0]]), want1);
        }
        // i8 and i32 storage.
        let t8: [i8; 2] = [-128, 127];
        let t32: [i32; 2] = [i32::MIN, i32::MAX];
        let half = Loc {
            i: 0,
            j: 1,
            w: 1 << 19,
        };
        assert_eq!(interp1(&t8, [2], 0, 1, wb, [half]), -1); // -256 + 510 / 2
        assert_eq!(interp1(&t32, [2], 0, 0, wb, [half]), 0);
    }

    #[test]
    fn rsqrt_seed_and_accuracy() {
        for (k, &s) in RSQRT_SEED.iter().enumerate() {
            let want = ((1u64 << 30) as f64 / (1.0 + k as f64 / 8.0).sqrt()).round() as i64;
            assert_eq!(s, want, "seed {k}");
        }
        // x = 1.0 in Q.20 -> 1.0 in Q.30.
        assert_eq!(rsqrt(1 << 20, 20, 30), 1 << 30);
        // Relative error below 2^-26 over a wide sweep (Q30 result of x in Q.16).
        let mut x = 1i64;
        while x < (1i64 << 40) {
            let r = rsqrt(x, 16, 40);
            // ideal = 2^40 / sqrt(x / 2^16) = 2^48 / sqrt(x)
            let ideal = (1u128 << 48) as f64 / (x as f64).sqrt();
            let rel = ((r as f64) - ideal).abs() / ideal;
            assert!(
                rel < 1.0 / (1u64 << 26) as f64,
                "x={x} r={r} ideal={ideal} rel={rel}"
            );
            x = x + x / 7 + 1;
        }
        assert_eq!(rsqrt(0, 10, 10), i64::MAX);
        assert_eq!(rsqrt(-4, 10, 10), i64::MAX);
        assert_eq!(rsqrt(1, 60, 100), i64::MAX); // does not fit: saturates
        assert_eq!(rsqrt_u64(0, 10, 10), i64::MAX);
        // The top of the u64 range: 2^63 in Q.0 -> 2^-31.5 in Q.62 = 2^30.5.
        let r = rsqrt_u64(1 << 63, 0, 62);
        let ideal = 2f64.powf(30.5);
        assert!(((r as f64) - ideal).abs() / ideal < 1.0 / (1u64 << 26) as f64);
        let r = rsqrt_u64(u64::MAX, 0, 62);
        assert!(((r as f64) - 2f64.powf(30.0)).abs() / 2f64.powf(30.0) < 1.0 / (1u64 << 26) as f64);
    }

    #[test]
    fn disk_limit_inside_and_outside() {
        // Radius 1 with everything in Q.16: f = 16, r2 = 2^32, fw: 1/r in Q.30, r in Q.30.
        let d = Disk {
            f: 16,
            r2: 1 << 32,
            fw: 30,
            r_raw: 1 << 30,
            fr: 30,
        };
        let one = 1i64 << 16;
        // Inside: unchanged (rescaled to fo).
        assert_eq!(
            disk_limit(one / 2, 16, -one / 2, 16, 16, &d),
            (one / 2, -one / 2, 1 << 30)
        );
        assert_eq!(
            disk_limit(one / 2, 16, -one / 2, 16, 14, &d),
            (one / 8, -one / 8, 1 << 30)
        );
        // On the circle: unchanged.
        assert_eq!(disk_limit(one, 16, 0, 16, 16, &d), (one, 0, 1 << 30));
        // Outside: scaled back to radius 1, direction kept.
        let (a, b, _) = disk_limit(3 * one, 16, -4 * one, 16, 16, &d);
        assert!(
            (a - 3 * one / 5).abs() <= 1 && (b + 4 * one / 5).abs() <= 1,
            "{a} {b}"
        );
        // The largest operands do not overflow.
        let (a, b, _) = disk_limit(i32::MIN as i64, 16, i32::MIN as i64, 16, 16, &d);
        let h = (one as f64 / 2f64.sqrt()) as i64;
        assert!((a + h).abs() <= 1 && (b + h).abs() <= 1, "{a} {b}");
    }
}
