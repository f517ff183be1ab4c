//! Fixed-point formats and the exact integer helpers the contract is written in.

/// A signed two's-complement fixed-point format: `value = raw * 2^-frac`, `raw` in
/// `[-(2^(width-1)), 2^(width-1) - 1]`. `frac` may be negative or exceed `width`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Format {
    pub width: u32,
    pub frac: i32,
}

impl Format {
    pub const fn new(width: u32, frac: i32) -> Format {
        Format { width, frac }
    }
    pub fn max_raw(&self) -> i64 {
        (1i64 << (self.width - 1)) - 1
    }
    pub fn min_raw(&self) -> i64 {
        -(1i64 << (self.width - 1))
    }
    /// Weight of one LSB.
    pub fn lsb(&self) -> f64 {
        (-(self.frac as f64)).exp2()
    }
    pub fn max_value(&self) -> f64 {
        self.max_raw() as f64 * self.lsb()
    }
    pub fn min_value(&self) -> f64 {
        self.min_raw() as f64 * self.lsb()
    }
    pub fn to_f64(&self, raw: i64) -> f64 {
        raw as f64 * self.lsb()
    }
    /// Round to nearest (ties away from zero), saturate: how constants and table values
    /// are quantized at compile time.
    pub fn quantize(&self, x: f64) -> i64 {
        let r = (x * (self.frac as f64).exp2()).round();
        if r >= self.max_raw() as f64 {
            self.max_raw()
        } else if r <= self.min_raw() as f64 {
            self.min_raw()
        } else {
            r as i64
        }
    }
    /// Largest `frac` for which `[lo, hi]` fits in `width` bits; `None` when unbounded.
    pub fn fitting(width: u32, lo: f64, hi: f64) -> Option<Format> {
        let m = lo.abs().max(hi.abs());
        if !m.is_finite() {
            return None;
        }
        if m == 0.0 {
            return Some(Format::new(width, 0));
        }
        // need m <= (2^(w-1) - 1) * 2^-frac
        let mut frac = (width as i32 - 1) - m.log2().ceil() as i32;
        while frac > -400 && m > Format::new(width, frac).max_value() {
            frac -= 1;
        }
        while m <= Format::new(width, frac + 1).max_value() && frac < 400 {
            frac += 1;
        }
        Some(Format::new(width, frac))
    }
    /// `Q<int>.<frac>` notation, e.g. `Q9.22` for 32 bits with 22 fraction bits.
    pub fn q(&self) -> String {
        format!("Q{}.{}", self.width as i32 - 1 - self.frac, self.frac)
    }
    /// Whether `raw` is representable.
    pub fn holds(&self, raw: i128) -> bool {
        raw >= self.min_raw() as i128 && raw <= self.max_raw() as i128
    }
}

/// `floor(x / 2^s)` for `s >= 0`.
pub fn floor_shr(x: i128, s: u32) -> i128 {
    if s >= 127 {
        if x < 0 {
            -1
        } else {
            0
        }
    } else {
        x >> s
    }
}

/// Change the scale of a raw value from `from` fraction bits to `to`: exact when `to >= from`,
/// floor otherwise (the contract's only run-time rounding).
pub fn rescale(x: i128, from: i32, to: i32) -> i128 {
    if to >= from {
        x << (to - from) as u32
    } else {
        floor_shr(x, (from - to) as u32)
    }
}

/// Raw clamp bounds of `Op::Clamp { lo, hi }` in format `f`: rounded inwards, so the clamped
/// value never leaves `[lo, hi]`, and limited to the format's range. When no raw value lies
/// inside `[lo, hi]` (an interval narrower than one LSB), both bounds are the raw value
/// nearest to its middle, so `lo <= hi` always holds.
pub fn clamp_bounds(lo: f64, hi: f64, f: Format) -> (i64, i64) {
    let scale = (f.frac as f64).exp2();
    let l = (lo * scale).ceil().max(f.min_raw() as f64) as i64;
    let h = (hi * scale).floor().min(f.max_raw() as f64) as i64;
    if l > h {
        let m = f.quantize(0.5 * (lo + hi));
        return (m, m);
    }
    (l, h)
}

/// The largest raw magnitude a basis value may have in the overflow proofs: the mode's one
/// plus a 1/512 margin (a cosine or sine exceeds 1 only by the mode's error).
pub fn basis_bound(fb: i32) -> i128 {
    let one = 1i128 << fb;
    one + (one >> 9)
}

/// Trig, `Lerp16`: `C16[i] = round(32767 cos(2 pi i / 256))`, `i = 0..=256`.
pub fn trig_table16() -> Vec<i64> {
    (0..=256)
        .map(|i| (32767.0 * (std::f64::consts::TAU * i as f64 / 256.0).cos()).round() as i64)
        .collect()
}

/// Trig, `Taylor32` (a fourth-order step in the cosine, third in the sine, over at most
/// pi/64): `(round(2^30 cos(2 pi i / 64)), round(2^30 sin(2 pi i / 64)))`,
/// `i = 0..64`.
pub fn trig_table32() -> Vec<(i64, i64)> {
    (0..64)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 64.0;
            (
                (a.cos() * 1073741824.0).round() as i64,
                (a.sin() * 1073741824.0).round() as i64,
            )
        })
        .collect()
}

/// `round(pi 2^29)`: binary-angle units to Q31 radians, times 2^-29.
pub const TRIG_KPI: i64 = 1686629713;
/// `round(2^32 / 6)`.
pub const TRIG_K6: i64 = 715827883;
/// `round(2^32 / 24)`.
pub const TRIG_K24: i64 = 178956971;

/// [`trig_table16`], computed once (the interpreter looks it up every step).
fn cached_table16() -> &'static [i64] {
    static T: std::sync::OnceLock<Vec<i64>> = std::sync::OnceLock::new();
    T.get_or_init(trig_table16)
}

/// [`trig_table32`], computed once.
fn cached_table32() -> &'static [(i64, i64)] {
    static T: std::sync::OnceLock<Vec<(i64, i64)>> = std::sync::OnceLock::new();
    T.get_or_init(trig_table32)
}

/// The contract's sine and cosine of the binary angle `phi`: `(cos, sin)` raw with the
/// mode's fraction bits.
pub fn trig_exact(phi: u32, mode: super::TrigMode) -> (i128, i128) {
    match mode {
        super::TrigMode::Lerp16 => {
            let t = cached_table16();
            let one = |ph: u32| -> i128 {
                let idx = (ph >> 24) as usize;
                let w = ((ph >> 9) & 0x7fff) as i128;
                let (a, b) = (t[idx] as i128, t[idx + 1] as i128);
                a + floor_shr((b - a) * w, 15)
            };
            (one(phi), one(phi.wrapping_sub(1 << 30)))
        }
        super::TrigMode::Taylor32 => {
            let t = cached_table32();
            let idx = (phi.wrapping_add(1 << 25) >> 26) as usize;
            let l = phi.wrapping_sub((idx as u32) << 26) as i32 as i128;
            let big_l = floor_shr(l * TRIG_KPI as i128, 29);
            let sq = floor_shr(big_l * big_l, 31);
            // 1 - cos x = x^2/2 - x^4/24
            let a = floor_shr(sq, 1) - floor_shr(floor_shr(sq * sq, 31) * TRIG_K24 as i128, 32);
            let b = big_l - floor_shr(floor_shr(big_l * sq, 31) * TRIG_K6 as i128, 32);
            let (c0, s0) = (t[idx].0 as i128, t[idx].1 as i128);
            let c = c0 - floor_shr(c0 * a, 31) - floor_shr(s0 * b, 31);
            let s = s0 - floor_shr(s0 * a, 31) + floor_shr(c0 * b, 31);
            (c, s)
        }
    }
}

/// Relative error bound of the trig modes (measured by the tests in this module).
pub fn trig_err(mode: super::TrigMode) -> f64 {
    match mode {
        super::TrigMode::Lerp16 => 1.6e-4,
        super::TrigMode::Taylor32 => 1.2e-8,
    }
}

/// Fraction bits of the reciprocal-square-root mantissa and seed (contract, "disklimit").
pub const RSQRT_FRAC: u32 = 15;
/// Entries of the reciprocal-square-root seed table: `S[i] = round(2^15 / sqrt(1 + i/32))`,
/// `i = 0..=96`, i.e. 1/sqrt(M) at M = 1, 1 + 1/32, ..., 4.
pub const RSQRT_SEED_LEN: usize = 97;
pub fn rsqrt_seed() -> [i64; RSQRT_SEED_LEN] {
    let mut s = [0i64; RSQRT_SEED_LEN];
    for (k, v) in s.iter_mut().enumerate() {
        *v = ((1u64 << RSQRT_FRAC) as f64 / (1.0 + k as f64 / 32.0).sqrt()).round() as i64;
    }
    s
}

/// `1/sqrt(sq)` for `0 < sq < 2^31` by the contract's seed and one Newton step: returns
/// `(y, h)` with `1/sqrt(sq) ~ y * 2^-(15 + h)`, `y` in `[2^14, 2^15]`.
pub fn rsqrt16(sq: i128) -> (i128, i32) {
    debug_assert!(sq > 0 && sq < (1i128 << 31));
    let e = 127 - sq.leading_zeros() as i32; // floor(log2 sq)
    let s = if (e - 14).rem_euclid(2) == 0 {
        e - 14
    } else {
        e - 15
    };
    let m = if s >= 0 { sq >> s } else { sq << (-s) };
    debug_assert!(((1i128 << 14)..(1i128 << 16)).contains(&m));
    let seed = rsqrt_seed();
    let d = m - (1i128 << 14);
    let idx = (d >> 9) as usize;
    let r = d & 511;
    let (s0, s1) = (seed[idx] as i128, seed[idx + 1] as i128);
    let y0 = s0 + floor_shr((s1 - s0) * r, 9);
    let t = (y0 * y0) >> 15;
    let u = (m * t) >> 14;
    let y = (y0 * (3 * (1i128 << 15) - u)) >> 16;
    (y, 7 + s / 2)
}

/// The seed table of the 64-bit reciprocal square root: `S[k] = round(2^30 / sqrt(1 + k/8))`,
/// `k = 0..=24`, i.e. 1/sqrt(m) at m = 1, 1.125, ..., 4.
pub fn rsqrt64_seed() -> [i64; 25] {
    let mut s = [0i64; 25];
    for (k, v) in s.iter_mut().enumerate() {
        *v = ((1u64 << 30) as f64 / (1.0 + k as f64 / 8.0).sqrt()).round() as i64;
    }
    s
}

/// `1/sqrt(x)` for `0 < x < 2^63` raw with `fx` fraction bits, as a raw value with `fo`
/// fraction bits (floor): normalize to a mantissa in `[2^30, 2^32)` with an even exponent,
/// seed by linear interpolation, two Newton steps in Q30 (contract, "disklimit", wide).
pub fn rsqrt64(x: i128, fx: i32, fo: i32) -> i128 {
    debug_assert!(x > 0);
    let e = 127 - x.leading_zeros() as i32;
    let s = if (e - 30 - fx).rem_euclid(2) == 0 {
        e - 30
    } else {
        e - 31
    };
    let m = if s >= 0 { x >> s } else { x << (-s) };
    let q = s + 30 - fx;
    let seed = rsqrt64_seed();
    let d = m - (1i128 << 30);
    let k = (d >> 27) as usize;
    let r = d & ((1i128 << 27) - 1);
    let (s0, s1) = (seed[k] as i128, seed[k + 1] as i128);
    let mut y = s0 + floor_shr((s1 - s0) * r, 27);
    for _ in 0..2 {
        let t = (y * y) >> 30;
        let u = (m * t) >> 30;
        y = (y * (3 * (1i128 << 30) - u)) >> 31;
    }
    rescale(y, 30 + q / 2, fo)
}

/// Relative error bound of [`rsqrt64`] (measured densely by a test in this module).
pub const RSQRT64_REL: f64 = 1.0 / (1u64 << 26) as f64;

/// Binary angle (u32, 2^32 per revolution) of an electrical angle in rad, round to nearest.
pub fn binary_angle(theta: f64) -> u32 {
    let t = theta.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU;
    ((t * 4294967296.0).round() as u64 & 0xffff_ffff) as u32
}

/// Electrical angle in rad of a binary angle.
pub fn angle_rad(raw: u32) -> f64 {
    raw as f64 * (std::f64::consts::TAU / 4294967296.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trig_modes_meet_their_bounds() {
        for mode in [
            super::super::TrigMode::Lerp16,
            super::super::TrigMode::Taylor32,
        ] {
            let sc = (mode.frac() as f64).exp2();
            let mut worst: f64 = 0.0;
            let mut ph: u64 = 0;
            while ph < 1 << 32 {
                let p = ph as u32;
                let (c, s) = trig_exact(p, mode);
                let a = angle_rad(p);
                worst = worst
                    .max((c as f64 / sc - a.cos()).abs())
                    .max((s as f64 / sc - a.sin()).abs());
                ph += 104729; // a prime stride through every sector and offset
            }
            let bound = trig_err(mode);
            assert!(worst < bound, "{mode:?}: {worst:e} over {bound:e}");
            assert!(
                worst > bound / 10.0,
                "{mode:?}: bound {bound:e} loose for {worst:e}"
            );
        }
    }

    #[test]
    fn rsqrt64_meets_its_bound() {
        let mut worst: f64 = 0.0;
        let mut x: i128 = 1;
        while x < 1i128 << 62 {
            for dx in [0i128, 1, 5, 13] {
                let v = x + dx * (x >> 4).max(1);
                let got = rsqrt64(v, 0, 60) as f64 * (-60f64).exp2();
                let want = 1.0 / (v as f64).sqrt();
                worst = worst.max((got / want - 1.0).abs());
            }
            x = x * 17 / 16 + 1;
        }
        assert!(worst < RSQRT64_REL, "{worst:e}");
    }

    #[test]
    fn rsqrt16_is_accurate_over_its_whole_domain() {
        let mut worst: f64 = 0.0;
        let mut x: i128 = 1;
        while x < (1i128 << 31) {
            for dx in [0i128, 1, 3, 7] {
                let v = x + dx * (x >> 3);
                if v <= 0 || v >= 1 << 31 {
                    continue;
                }
                let (y, h) = rsqrt16(v);
                assert!(((1 << 14)..=(1 << 15)).contains(&y), "{v}: {y}");
                let got = y as f64 * (-(15.0 + h as f64)).exp2();
                let want = 1.0 / (v as f64).sqrt();
                worst = worst.max((got / want - 1.0).abs());
            }
            x = x * 9 / 8 + 1;
        }
        assert!(worst < 1.5e-4, "relative error {worst}");
    }
}
