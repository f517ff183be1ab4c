//! The 64-bit reciprocal square root of the wide disk limit stays below
//! `format::RSQRT64_REL`, the bound the error analysis uses: a dense sweep of the normalized
//! mantissa over [2^30, 2^32) at both parities of the input scale, every seed-segment
//! boundary and its neighbours, and inputs of other magnitudes. The 16-bit form is swept
//! over its whole domain by `rsqrt16` checks in `quantize::params`.

use pmsmc::ir::format::{rsqrt64, RSQRT64_REL};

/// The algorithm's own error: the result format is chosen so fine that its final rounding
/// does not count (the analysis adds that half LSB separately).
fn rel_err(x: i128, fx: i32) -> f64 {
    let exact = 1.0 / (x as f64 * (-(fx as f64)).exp2()).sqrt();
    let fo = 60 - exact.log2().ceil() as i32;
    let y = rsqrt64(x, fx, fo) as f64 * (-(fo as f64)).exp2();
    (y - exact).abs() / exact
}

#[test]
fn rsqrt64_relative_error_is_within_the_analysis_bound() {
    let mut worst: f64 = 0.0;
    for fx in [30, 31] {
        let mut m: i128 = 1 << 30;
        while m < 1 << 32 {
            worst = worst.max(rel_err(m, fx));
            m += 977;
        }
        for k in 0..=24i128 {
            let b = (1i128 << 30) + k * (1 << 27);
            for d in -2..=2 {
                let x = b + d;
                if ((1i128 << 30)..(1i128 << 32)).contains(&x) {
                    worst = worst.max(rel_err(x, fx));
                }
            }
        }
    }
    for x in [1i128, 2, 3, 1 << 40, (1 << 62) + 12345, (1i128 << 63) - 1] {
        worst = worst.max(rel_err(x, 20));
    }
    println!(
        "worst relative error {worst:.3e} (2^{:.1}), bound {RSQRT64_REL:.3e}",
        worst.log2()
    );
    assert!(
        worst < RSQRT64_REL,
        "rsqrt64 relative error {worst:e} exceeds {RSQRT64_REL:e}"
    );
}
