//! Fixed-point formats and the exact integer helpers the contract is written in.

/// A signed two's-complement fixed-point format: `value = raw * 2^-frac`, `raw` in
/// `[-(2^(width-1)), 2^(width-1) - 1]`. `frac` may be negative or exceed `width`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Format {
    pub width: u32,
    pub frac: i32,
}

impl Format {
    pub fn new(width: u32, frac: i32) -> Format {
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
    /// Round to nearest (ties away from zero), saturate.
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
        while frac > -200 && m > Format::new(width, frac).max_value() {
            frac -= 1;
        }
        while m <= Format::new(width, frac + 1).max_value() && frac < 200 {
            frac += 1;
        }
        Some(Format::new(width, frac))
    }
    /// `Q<int>.<frac>` notation, e.g. `Q9.22` for 32 bits with 22 fraction bits.
    pub fn q(&self) -> String {
        format!("Q{}.{}", self.width as i32 - 1 - self.frac, self.frac)
    }
}

/// `floor(x / 2^s)` for `s >= 0`.
pub fn floor_shr(x: i128, s: u32) -> i128 {
    x >> s
}

/// `floor(x / 2^s + 1/2)` for `s > 0` (round half up); `x` for `s == 0`.
pub fn round_shr(x: i128, s: u32) -> i128 {
    if s == 0 {
        x
    } else {
        (x + (1i128 << (s - 1))) >> s
    }
}

/// Change the scale of a raw value from `from` fraction bits to `to`: exact when `to >= from`,
/// round half up otherwise. No saturation.
pub fn rescale(x: i128, from: i32, to: i32) -> i128 {
    if to >= from {
        x << (to - from) as u32
    } else {
        round_shr(x, (from - to) as u32)
    }
}

/// Saturate to a format's raw range.
pub fn saturate(x: i128, f: Format) -> i64 {
    x.clamp(f.min_raw() as i128, f.max_raw() as i128) as i64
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

/// The scale two operands are brought to before they are added, subtracted or compared:
/// the finer of the two, but at most 30 bits finer than the coarser one (the finer operand
/// is then rounded), so the aligned values stay below 2^62.
pub fn align_frac(fa: i32, fb: i32) -> i32 {
    fa.max(fb).min(fa.min(fb) + 30)
}

/// Fraction bits of the rsqrt mantissa and seed (contract, "rsqrt").
pub const RSQRT_FRAC: u32 = 30;
/// The seed table of `Op::Rsqrt`: `S[k] = round(2^30 / sqrt(1 + k/8))`, `k = 0..=24`,
/// i.e. 1/sqrt(m) at m = 1, 1.125, ..., 4.
pub fn rsqrt_seed() -> [i64; 25] {
    let mut s = [0i64; 25];
    for (k, v) in s.iter_mut().enumerate() {
        *v = ((1u64 << RSQRT_FRAC) as f64 / (1.0 + k as f64 / 8.0).sqrt()).round() as i64;
    }
    s
}

/// Binary angle (u32, 2^32 per revolution) of an electrical angle in rad, round to nearest.
pub fn binary_angle(theta: f64) -> u32 {
    let t = theta.rem_euclid(std::f64::consts::TAU) / std::f64::consts::TAU;
    ((t * 4294967296.0).round() as u64 & 0xffff_ffff) as u32
}

/// Electrical angle in rad of a binary angle.
pub fn angle_rad(raw: u32) -> f64 {
    raw as f64 * (std::f64::consts::TAU / 4294967296.0)
}
