//! The typed boundary of the generated modules: what the caller uses to fill `Inputs` and
//! read `Outputs`, never what the step computes with.
//!
//! Owns: the wrappers for formats the `fixed` crate cannot name ([`RawI32`], [`RawI16`]:
//! fraction bits below 0 or above the width), saturating conversions from raw wider
//! integers ([`sat_i32`], [`sat_i16`]) and from engineering units in `f32` ([`from_f32`],
//! [`angle_from_rad`]). The float conversions are for the caller's side (a core with an
//! FPU, a host test, logging); the generated `step` never calls them, so a firmware that does
//! not call them links no float code. Must not: panic (a NaN converts to the format's
//! minimum, which the step then reports as out of range where that lies below the declared
//! range), wrap a value that does not fit (it saturates), or allocate.
//!
//! ```
//! use pmsmc_runtime::boundary::{from_f32, sat_i32, RawI32};
//! use pmsmc_runtime::fixed::types::I9F23;
//! // 285 A does not fit Q8.23 (+/- 256 A): it saturates, it does not wrap
//! let i: I9F23 = from_f32(285.0);
//! assert_eq!(i, I9F23::MAX);
//! assert_eq!(from_f32::<I9F23>(f32::NAN), I9F23::MIN);
//! assert_eq!(sat_i32(1 << 40), i32::MAX);
//! // a format fixed cannot name: 36 fraction bits in 32
//! let r = RawI32::<36>::from_bits(1 << 30);
//! assert_eq!(r.to_f64(), 1.0 / 64.0);
//! ```

use fixed::traits::Fixed;
use fixed::types::U0F32;

/// `x` saturated to `i32`.
#[inline]
pub const fn sat_i32(x: i64) -> i32 {
    if x > i32::MAX as i64 {
        i32::MAX
    } else if x < i32::MIN as i64 {
        i32::MIN
    } else {
        x as i32
    }
}

/// `x` saturated to `i16`.
#[inline]
pub const fn sat_i16(x: i64) -> i16 {
    if x > i16::MAX as i64 {
        i16::MAX
    } else if x < i16::MIN as i64 {
        i16::MIN
    } else {
        x as i16
    }
}

/// `x` (engineering units) as the fixed-point type `F`, rounded to nearest and saturated to
/// `F`'s range; NaN gives `F::MIN`.
#[inline]
pub fn from_f32<F: Fixed>(x: f32) -> F {
    if x.is_nan() {
        F::MIN
    } else {
        F::saturating_from_num(x)
    }
}

/// An angle in rad as a binary angle (`U0F32`: turns, 2^32 per revolution), wrapped to one
/// revolution (an angle is periodic: it wraps, it does not saturate). NaN and infinities give
/// 0. The resolution is that of `x`: about 2^-24 of `|x|`.
#[inline]
pub fn angle_from_rad(x: f32) -> U0F32 {
    if !x.is_finite() {
        return U0F32::ZERO;
    }
    let t = x as f64 * (1.0 / core::f64::consts::TAU);
    // |t| < 2^24 for an f32 below 1e8 rad; beyond, the saturating cast keeps it defined
    let f = t - (t as i64) as f64;
    let f = if f < 0.0 { f + 1.0 } else { f };
    U0F32::from_bits(((f * 4294967296.0) as u64 & 0xffff_ffff) as u32)
}

/// A binary angle in rad, in `[0, 2 pi)`.
#[inline]
pub fn angle_to_rad(a: U0F32) -> f32 {
    (a.to_bits() as f64 * (core::f64::consts::TAU / 4294967296.0)) as f32
}

macro_rules! raw_wrapper {
    ($name:ident, $bits:ty, $sat:ident, $width:literal) => {
        #[doc = concat!(
            "A ", $width, "-bit fixed-point value with `FRAC` fraction bits (`value = bits * 2^-FRAC`) for a \
             format the `fixed` crate cannot name (`FRAC < 0` or `FRAC > ", $width, "`): the raw integer with \
             its scale in the type. Layout: that of `", stringify!($bits), "`."
        )]
        #[repr(transparent)]
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub struct $name<const FRAC: i32>($bits);

        impl<const FRAC: i32> $name<FRAC> {
            /// The smallest value.
            pub const MIN: Self = $name(<$bits>::MIN);
            /// The largest value.
            pub const MAX: Self = $name(<$bits>::MAX);
            /// Fraction bits.
            pub const FRAC_BITS: i32 = FRAC;
            /// From the raw integer.
            #[inline]
            pub const fn from_bits(bits: $bits) -> Self {
                $name(bits)
            }
            /// The raw integer.
            #[inline]
            pub const fn to_bits(self) -> $bits {
                self.0
            }
            /// From a raw value of a wider integer, saturated.
            #[inline]
            pub const fn saturating_from_raw(x: i64) -> Self {
                $name($sat(x))
            }
            /// The value as `f64` (exact).
            #[inline]
            pub fn to_f64(self) -> f64 {
                self.0 as f64 * pow2(-FRAC)
            }
            /// The value as `f32`.
            #[inline]
            pub fn to_f32(self) -> f32 {
                self.to_f64() as f32
            }
            /// `x` rounded to nearest and saturated; NaN gives `MIN`.
            #[inline]
            pub fn saturating_from_f32(x: f32) -> Self {
                if x.is_nan() {
                    return Self::MIN;
                }
                let y = x as f64 * pow2(FRAC);
                if y >= <$bits>::MAX as f64 {
                    Self::MAX
                } else if y <= <$bits>::MIN as f64 {
                    Self::MIN
                } else {
                    // round half away from zero; in range, so the cast is exact
                    $name((if y >= 0.0 { y + 0.5 } else { y - 0.5 }) as $bits)
                }
            }
        }
    };
}

/// `2^k` as `f64` (`|k|` at most a few hundred).
#[inline]
fn pow2(k: i32) -> f64 {
    let mut r = 1.0f64;
    let (mut n, b) = if k >= 0 { (k, 2.0) } else { (-k, 0.5) };
    while n > 0 {
        r *= b;
        n -= 1;
    }
    r
}

raw_wrapper!(RawI32, i32, sat_i32, "32");
raw_wrapper!(RawI16, i16, sat_i16, "16");

#[cfg(test)]
mod tests {
    use super::*;
    use fixed::types::{I1F15, I9F23};

    #[test]
    fn saturates_never_wraps() {
        assert_eq!(from_f32::<I9F23>(285.0), I9F23::MAX);
        assert_eq!(from_f32::<I9F23>(-285.0), I9F23::MIN);
        assert_eq!(from_f32::<I9F23>(f32::INFINITY), I9F23::MAX);
        assert_eq!(from_f32::<I9F23>(f32::NEG_INFINITY), I9F23::MIN);
        assert_eq!(from_f32::<I9F23>(f32::NAN), I9F23::MIN);
        assert_eq!(from_f32::<I9F23>(1.5).to_bits(), 3 << 22);
        assert_eq!(from_f32::<I1F15>(0.75).to_bits(), 3 << 13);
        assert_eq!(sat_i32(i64::MIN), i32::MIN);
        assert_eq!(sat_i16(40000), i16::MAX);
        assert_eq!(sat_i16(-7), -7);
    }

    #[test]
    fn raw_wrappers() {
        type Q = RawI32<-5>;
        assert_eq!(Q::saturating_from_f32(64.0).to_bits(), 2);
        assert_eq!(Q::saturating_from_f32(1e30), Q::MAX);
        assert_eq!(Q::saturating_from_f32(f32::NAN), Q::MIN);
        assert_eq!(Q::from_bits(3).to_f64(), 96.0);
        type R = RawI16<20>;
        assert_eq!(R::saturating_from_f32(1.0 / 1024.0).to_bits(), 1024);
        assert_eq!(R::saturating_from_raw(1 << 20), R::MAX);
    }

    #[test]
    fn angles_wrap() {
        assert_eq!(angle_from_rad(0.0).to_bits(), 0);
        // f32 pi is 8.7e-8 rad above pi: 60 binary-angle units
        let near =
            |x: f32, want: u32| (angle_from_rad(x).to_bits().wrapping_sub(want) as i32).abs() < 100;
        assert!(near(core::f32::consts::PI, 1 << 31));
        assert!(near(-core::f32::consts::FRAC_PI_2, 3 << 30));
        assert_eq!(angle_from_rad(f32::NAN).to_bits(), 0);
        let a = angle_from_rad(7.0 * core::f32::consts::TAU + 1.0);
        assert!((angle_to_rad(a) - 1.0).abs() < 1e-4);
    }
}
