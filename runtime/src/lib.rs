//! Run-time helpers for the Rust controllers that pmsmc generates.
//!
//! Owns: the parts of the numeric contract (`docs/numeric-contract.md`) that the generated
//! code does not spell inline, because they have data-dependent control flow: the clamps,
//! the sine and cosine of a binary angle (`Lerp16`, `Taylor32`) and the disk limit with its
//! reciprocal square root (16-bit and 64-bit). Everything else — every add, product, shift,
//! locate and interpolation — the generated code spells out with literal constants. This is a
//! second, independent implementation of the contract: the compiler's interpreter (the
//! oracle) uses 128-bit arithmetic, and the tests check the two agree bit for bit.
//!
//! The typed boundary of the generated structs is the `fixed` crate's types (re-exported as
//! [`fixed`], so a generated module needs this one dependency) and the [`boundary`] helpers:
//! wrappers for formats `fixed` cannot name, saturating conversions from wider raw integers and,
//! for the caller's side only, from engineering units in `f32`.
//!
//! Must not: allocate, depend on anything but `fixed` (without its default features), use
//! floating point in anything the step calls (only the caller-side conversions in [`boundary`]
//! do), or panic for the arguments the generated code passes (the compiler proved every
//! intermediate fits its type; the tables are the generated module's own).

#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod boundary;
pub use fixed;

/// `x` clamped to `[lo, hi]`; never panics (for `lo > hi` the result is `hi`).
///
/// Spelled `min(max(x, lo), hi)`, the form the compiler turns into one `ssat` for a
/// power-of-two range and into compare-and-select otherwise at every optimization level (the
/// nested `if x < lo .. else if x > hi` form got `ssat` at opt-level "s" only: Cortex-M4,
/// PM270L8 trace, opt-level 3: 1885 -> 1797 instructions per step).
#[inline]
pub const fn clamp32(x: i32, lo: i32, hi: i32) -> i32 {
    let y = if x > lo { x } else { lo };
    if y < hi {
        y
    } else {
        hi
    }
}

/// `x` clamped to `[lo, hi]` (64-bit).
#[inline]
pub const fn clamp64(x: i64, lo: i64, hi: i64) -> i64 {
    let y = if x > lo { x } else { lo };
    if y < hi {
        y
    } else {
        hi
    }
}

#[inline]
fn cos16(ph: u32, tab: &[i16; 257]) -> i32 {
    let i = (ph >> 24) as usize;
    let w = ((ph >> 9) & 0x7fff) as i32;
    let a = tab[i] as i32;
    let b = tab[i + 1] as i32;
    a + (((b - a) * w) >> 15)
}

/// `(cos, sin)` of the binary angle `ph` (2^32 per turn) with 15 fraction bits: the 256-entry
/// cosine table `tab` interpolated linearly (contract, "trig", `Lerp16`).
#[inline]
pub fn trig16_pair(ph: u32, tab: &[i16; 257]) -> (i32, i32) {
    (cos16(ph, tab), cos16(ph.wrapping_sub(1 << 30), tab))
}

/// `(cos, sin)` of the binary angle `ph` with 30 fraction bits: the nearest of 64 sectors
/// (`tab` holds cos, sin of each in Q30, interleaved) and a Taylor step over the angle left,
/// fourth order in the cosine and third in the sine (contract, "trig", `Taylor32`).
///
/// Never inlined, as the C keeps it: a step calls it once per angle, and inlined its products
/// and temporaries would spill across the whole step's registers (Cortex-M4, PM270L8 trace,
/// opt-level 3: 1910 -> 1885 instructions per step).
#[inline(never)]
pub fn trig32_pair(ph: u32, tab: &[i32; 128]) -> (i32, i32) {
    let k = ((ph as u64 + (1 << 25)) >> 26) as u32; // 0..=64
    let l = (ph as i64 - ((k as i64) << 26)) as i32; // in [-2^25, 2^25)
    let i = (k & 63) as usize;
    let x = ((l as i64 * 1_686_629_713) >> 29) as i32; // Q31 rad
    let x2 = ((x as i64 * x as i64) >> 31) as i32;
    let x4 = ((x2 as i64 * x2 as i64) >> 31) as i32;
    let a = (x2 >> 1) - ((x4 as i64 * 178_956_971) >> 32) as i32; // x^2/2 - x^4/24
    let x3 = ((x as i64 * x2 as i64) >> 31) as i32;
    let b = x - ((x3 as i64 * 715_827_883) >> 32) as i32; // x - x^3/6
    let c0 = tab[2 * i] as i64;
    let s0 = tab[2 * i + 1] as i64;
    let c = c0 - ((c0 * a as i64) >> 31) - ((s0 * b as i64) >> 31);
    let s = s0 - ((s0 * a as i64) >> 31) + ((c0 * b as i64) >> 31);
    (c as i32, s as i32)
}

/// `x 2^k` for `k >= 0`, `floor(x / 2^-k)` for `k < 0` (`|k| <= 30`, the result fits).
#[inline]
fn scale(x: i32, k: i32) -> i32 {
    if k >= 0 {
        x * (1i32 << k)
    } else {
        x >> -k
    }
}

/// `floor(log2 x)` for `x > 0`.
#[inline]
fn log2_32(x: u32) -> i32 {
    31 - x.leading_zeros() as i32
}

/// `1/sqrt(sq) ~ y 2^-(15 + h)` for `0 < sq < 2^31`: a mantissa in `[2^14, 2^16)`, a seed by
/// linear interpolation of `seed`, one Newton step. Returns `(y, h)`.
#[inline]
fn rsqrt16(sq: u32, seed: &[u16; 97]) -> (i32, i32) {
    let e = log2_32(sq);
    let s = if e % 2 == 0 { e - 14 } else { e - 15 };
    let m = if s >= 0 {
        (sq >> s) as i32
    } else {
        (sq << -s) as i32
    };
    let d = m - 16384;
    let i = (d >> 9) as usize;
    let r = d & 511;
    let s0 = seed[i] as i32;
    let s1 = seed[i + 1] as i32;
    let y0 = s0 + (((s1 - s0) * r) >> 9);
    let t = (y0 * y0) >> 15;
    let u = (m * t) >> 14;
    let y = ((y0 as u32 * (98304 - u) as u32) >> 16) as i32;
    (y, 7 + s / 2)
}

/// The 16-bit disk limit (contract, "disklimit", narrow): `(x, y)` limited to the disk of
/// radius `r_raw 2^-fr`, direction kept; returns the limited vector and the scale factor in
/// Q15. `sx`, `sy` bring the operands to the common scale `f`; `ox = fo - fx`,
/// `oy = fo - fy`; `ks = fr - f`; `kr = fr - fo`.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn disk(
    x: i32,
    y: i32,
    sx: i32,
    sy: i32,
    ox: i32,
    oy: i32,
    r_raw: i32,
    ks: i32,
    kr: i32,
    seed: &[u16; 97],
) -> (i32, i32, i32) {
    let xf = x >> sx;
    let yf = y >> sy;
    let m = xf.unsigned_abs() | yf.unsigned_abs();
    let e = if m < 0x8000 { 0 } else { log2_32(m) - 14 };
    let xs = xf >> e;
    let ys = yf >> e;
    let sq = (xs * xs) as u32 + (ys * ys) as u32;
    let (mut z, mut sc, mut h) = (0i32, 32768i32, 0i32);
    if sq != 0 {
        let (g, hh) = rsqrt16(sq, seed);
        h = hh;
        z = r_raw * g;
        let sh = ks + h + e;
        sc = if sh <= 13 {
            32768
        } else if sh >= 31 {
            0
        } else {
            (z >> sh).min(32768)
        };
    }
    if sc == 32768 {
        return (scale(x, ox), scale(y, oy), 32768);
    }
    let zm = z >> 15;
    (scale(xs * zm, -(kr + h)), scale(ys * zm, -(kr + h)), sc)
}

/// `1/sqrt(x)` for raw `x > 0` with `fx` fraction bits, as a raw value with `fo` fraction
/// bits (floor): a mantissa in `[2^30, 2^32)`, a seed by linear interpolation of `seed`, two
/// Newton steps in Q30.
#[inline]
fn rsqrt64(x: u64, fx: i32, fo: i32, seed: &[i32; 25]) -> i64 {
    let e = 63 - x.leading_zeros() as i32;
    let s = if (e - 30 - fx) % 2 == 0 {
        e - 30
    } else {
        e - 31
    };
    let m = if s >= 0 {
        (x >> s) as i64
    } else {
        (x << -s) as i64
    };
    let q = s + 30 - fx;
    let d = m - (1 << 30);
    let k = (d >> 27) as usize;
    let r = d & ((1 << 27) - 1);
    let mut y = seed[k] as i64 + (((seed[k + 1] as i64 - seed[k] as i64) * r) >> 27);
    for _ in 0..2 {
        let t = (y * y) >> 30;
        let u = (m * t) >> 30;
        y = (y * (3 * (1i64 << 30) - u)) >> 31;
    }
    let sh = fo - (30 + q / 2);
    if sh >= 0 {
        y * (1i64 << sh)
    } else if -sh > 62 {
        0
    } else {
        y >> -sh
    }
}

/// The 64-bit disk limit (contract, "disklimit", wide): returns the limited vector and the
/// scale factor in Q30. `r2`: the squared radius with `fsq = 2f` fraction bits; `fw`: the
/// fraction of `1/|v|`; `rs = fr + fw - 30`; `sh = 30 + f - fo`.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn disk64(
    x: i32,
    y: i32,
    sx: i32,
    sy: i32,
    ox: i32,
    oy: i32,
    r2: i64,
    fsq: i32,
    fw: i32,
    r_raw: i64,
    rs: i32,
    sh: i32,
    seed: &[i32; 25],
) -> (i32, i32, i32) {
    let xf = (x >> sx) as i64;
    let yf = (y >> sy) as i64;
    let sq = (xf * xf) as u64 + (yf * yf) as u64;
    if sq <= r2 as u64 {
        return (scale(x, ox), scale(y, oy), 1 << 30);
    }
    let sc = ((r_raw * rsqrt64(sq, fsq, fw, seed)) >> rs).min(1 << 30);
    (
        ((xf * sc) >> sh) as i32,
        ((yf * sc) >> sh) as i32,
        sc as i32,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table16() -> [i16; 257] {
        let mut t = [0i16; 257];
        for (i, v) in t.iter_mut().enumerate() {
            *v = (32767.0 * (std::f64::consts::TAU * i as f64 / 256.0).cos()).round() as i16;
        }
        t
    }

    fn table32() -> [i32; 128] {
        let mut t = [0i32; 128];
        for i in 0..64 {
            let a = std::f64::consts::TAU * i as f64 / 64.0;
            t[2 * i] = (a.cos() * 1073741824.0).round() as i32;
            t[2 * i + 1] = (a.sin() * 1073741824.0).round() as i32;
        }
        t
    }

    #[test]
    fn trig_modes_are_accurate() {
        let (t16, t32) = (table16(), table32());
        let (mut w16, mut w32) = (0.0f64, 0.0f64);
        let mut ph: u64 = 0;
        while ph < 1 << 32 {
            let a = ph as f64 * std::f64::consts::TAU / 4294967296.0;
            let (c, s) = trig16_pair(ph as u32, &t16);
            w16 = w16
                .max((c as f64 / 32768.0 - a.cos()).abs())
                .max((s as f64 / 32768.0 - a.sin()).abs());
            let (c, s) = trig32_pair(ph as u32, &t32);
            w32 = w32
                .max((c as f64 / 1073741824.0 - a.cos()).abs())
                .max((s as f64 / 1073741824.0 - a.sin()).abs());
            ph += 65521;
        }
        assert!(w16 < 1.6e-4, "{w16}");
        assert!(w32 < 1.2e-8, "{w32}");
    }

    #[test]
    fn clamps() {
        assert_eq!(clamp32(5, 0, 3), 3);
        assert_eq!(clamp32(-5, 0, 3), 0);
        assert_eq!(clamp64(7, -1, 9), 7);
        assert_eq!(clamp32(1, 3, 2), 2);
        // against the definition (x if lo <= x <= hi, else the bound it passed), on the edges
        // of the integer range and of power-of-two ranges (the ones that become `ssat`)
        let edges: Vec<i64> = (0..=31)
            .flat_map(|k| [1i64 << k, (1i64 << k) - 1])
            .flat_map(|v| [v, -v, v + 1, -v - 1])
            .chain([i32::MIN as i64, i32::MAX as i64, 0])
            .filter(|v| (i32::MIN as i64..=i32::MAX as i64).contains(v))
            .collect();
        for &lo in &edges {
            for &hi in edges.iter().filter(|&&h| h >= lo) {
                for &x in &edges {
                    let want = if x < lo {
                        lo
                    } else if x > hi {
                        hi
                    } else {
                        x
                    };
                    assert_eq!(clamp32(x as i32, lo as i32, hi as i32) as i64, want);
                    assert_eq!(clamp64(x << 20, lo << 20, hi << 20), want << 20);
                }
            }
        }
    }
}
