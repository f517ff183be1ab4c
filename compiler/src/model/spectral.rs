//! Trigonometric series in the rotor angle: the band-limited reconstruction of `N` uniform
//! samples over one electrical period.
//!
//! Owns: the real DFT of the samples at one current node, the series' evaluation and its
//! exact derivative, and harmonic bookkeeping. Must not: know about currents, tables or
//! fixed point.
//!
//! Layout of a coefficient vector for `N` samples at angles `phi_n = n 2pi/N` (measured from
//! the first sample): `c[0] = a_0` (the mean); for `k = 1 ..= (N-1)/2`, `c[2k-1] = a_k`,
//! `c[2k] = b_k`; for even `N`, `c[N-1] = a_{N/2}` (the Nyquist harmonic, whose sine part is
//! invisible in the samples). The series is
//! `x(phi) = a_0 + sum_k a_k cos(k phi) + b_k sin(k phi) + a_{N/2} cos(N/2 phi)`
//! and passes through every sample.

use std::f64::consts::TAU;

/// The coefficients of the series through the samples `x` (see the module doc).
pub fn dft(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    let mut c = vec![0.0; n];
    if n == 0 {
        return c;
    }
    let nf = n as f64;
    c[0] = x.iter().sum::<f64>() / nf;
    // exact reduction of k m mod n keeps the angles small and the sums accurate: the cosine
    // and sine of each residue, once
    let trig: Vec<(f64, f64)> = (0..n)
        .map(|r| {
            let ph = TAU * r as f64 / nf;
            (ph.cos(), ph.sin())
        })
        .collect();
    for k in 1..=(n - 1) / 2 {
        let (mut a, mut b) = (0.0, 0.0);
        for (m, &v) in x.iter().enumerate() {
            let (cos, sin) = trig[(k * m) % n];
            a += v * cos;
            b += v * sin;
        }
        c[2 * k - 1] = 2.0 * a / nf;
        c[2 * k] = 2.0 * b / nf;
    }
    if n.is_multiple_of(2) && n >= 2 {
        c[n - 1] = x
            .iter()
            .enumerate()
            .map(|(m, &v)| if m % 2 == 0 { v } else { -v })
            .sum::<f64>()
            / nf;
    }
    c
}

/// The harmonic orders present in a coefficient vector of `n` samples: `0 ..= n/2`.
pub fn orders(n: usize) -> impl Iterator<Item = usize> {
    0..=n / 2
}

/// The (cosine, sine) coefficients of harmonic `k` (sine 0 for the mean and the Nyquist).
pub fn pair(c: &[f64], k: usize) -> (f64, f64) {
    let n = c.len();
    if k == 0 {
        (c[0], 0.0)
    } else if 2 * k == n {
        (c[n - 1], 0.0)
    } else if 2 * k < n {
        (c[2 * k - 1], c[2 * k])
    } else {
        (0.0, 0.0)
    }
}

/// Amplitude of harmonic `k`.
pub fn amplitude(c: &[f64], k: usize) -> f64 {
    let (a, b) = pair(c, k);
    a.hypot(b)
}

/// The series at angle `phi` (rad from the first sample). The harmonics' sines and cosines
/// come from one `sin_cos` and a rotation per harmonic (accurate to a few ulp times the
/// order, far below any table's resolution).
pub fn eval(c: &[f64], phi: f64) -> f64 {
    let n = c.len();
    let mut s = c.first().copied().unwrap_or(0.0);
    if n < 2 {
        return s;
    }
    let (s1, c1) = phi.sin_cos();
    let (mut sk, mut ck) = (0.0f64, 1.0f64);
    for k in 1..=n / 2 {
        let t = ck * c1 - sk * s1;
        sk = sk * c1 + ck * s1;
        ck = t;
        let (a, b) = pair(c, k);
        s += a * ck + b * sk;
    }
    s
}

/// The cosines and sines of harmonics `1 ..= n/2` at angle `phi`, by the recurrence of
/// [`eval`]: what [`eval_at`] takes to evaluate many series of `n` samples at one angle
/// without the sine, cosine and rotations of each (the same numbers, bit for bit).
pub fn basis_at(n: usize, phi: f64) -> Vec<(f64, f64)> {
    if n < 2 {
        return vec![];
    }
    let (s1, c1) = phi.sin_cos();
    let (mut sk, mut ck) = (0.0f64, 1.0f64);
    (1..=n / 2)
        .map(|_| {
            let t = ck * c1 - sk * s1;
            sk = sk * c1 + ck * s1;
            ck = t;
            (ck, sk)
        })
        .collect()
}

/// [`basis_at`] at each of the `n` sample angles `m 2pi/n` (what [`samples_at`] takes).
pub fn sample_bases(n: usize) -> Vec<Vec<(f64, f64)>> {
    (0..n)
        .map(|m| basis_at(n, TAU * m as f64 / n as f64))
        .collect()
}

/// [`samples`] of `c` with the bases of [`sample_bases`] (the same numbers, bit for bit).
pub fn samples_at(c: &[f64], bases: &[Vec<(f64, f64)>]) -> Vec<f64> {
    let mut v = Vec::with_capacity(bases.len());
    eval_many(c, bases, &mut v);
    v
}

/// [`eval_at`] of `c` at every angle of `bases`, appended to `out`: the same numbers, bit
/// for bit, with the harmonics whose coefficients are both zero skipped (a quantity with
/// the machine's symmetry has most of them zero). Skipping is exact: a zero harmonic adds a
/// signed zero, which changes a sum only when the sum is -0.0, and the sum can be -0.0 only
/// if the mean is (exact cancellation rounds to +0.0); that case takes every harmonic.
pub fn eval_many(c: &[f64], bases: &[Vec<(f64, f64)>], out: &mut Vec<f64>) {
    let n = c.len();
    let mean = c.first().copied().unwrap_or(0.0);
    if n < 2 || (mean == 0.0 && mean.is_sign_negative()) {
        out.extend(bases.iter().map(|b| eval_at(c, b)));
        return;
    }
    let terms: Vec<(usize, f64, f64)> = (1..=n / 2)
        .filter_map(|k| {
            let (a, b) = pair(c, k);
            (a != 0.0 || b != 0.0).then_some((k - 1, a, b))
        })
        .collect();
    out.extend(bases.iter().map(|basis| {
        debug_assert_eq!(basis.len(), n / 2);
        let mut s = mean;
        for &(j, a, b) in &terms {
            let (ck, sk) = basis[j];
            s += a * ck + b * sk;
        }
        s
    }));
}

/// [`eval`] of `c` at the angle of `basis` ([`basis_at`] for `c.len()` samples): the same
/// value, bit for bit.
pub fn eval_at(c: &[f64], basis: &[(f64, f64)]) -> f64 {
    let n = c.len();
    let mut s = c.first().copied().unwrap_or(0.0);
    if n < 2 {
        return s;
    }
    debug_assert_eq!(basis.len(), n / 2);
    for (k, &(ck, sk)) in (1..=n / 2).zip(basis) {
        let (a, b) = pair(c, k);
        s += a * ck + b * sk;
    }
    s
}

/// Zero every harmonic that is not a multiple of `g` (the machine's symmetry: a quantity
/// derived from the fluxes sample by sample, such as the inverse inductance, has only the
/// multiples of the fluxes' base harmonic; the others are aliases of its higher harmonics on
/// a number of samples that is not a multiple of the symmetry).
pub fn keep_multiples(c: &mut [f64], g: usize) {
    let n = c.len();
    if g <= 1 {
        return;
    }
    for k in orders(n).skip(1) {
        if k % g == 0 {
            continue;
        }
        if 2 * k == n {
            c[n - 1] = 0.0;
        } else {
            c[2 * k - 1] = 0.0;
            c[2 * k] = 0.0;
        }
    }
}

/// The series evaluated at its own `n` sample angles.
pub fn samples(c: &[f64]) -> Vec<f64> {
    let n = c.len();
    (0..n).map(|m| eval(c, TAU * m as f64 / n as f64)).collect()
}

/// The coefficients of `d/dphi` of the series: harmonic `k` becomes `(k b_k, -k a_k)`. The
/// Nyquist harmonic has no resolvable derivative (its sine part is invisible in the
/// samples) and contributes zero, the usual convention of spectral differentiation.
pub fn derivative(c: &[f64]) -> Vec<f64> {
    let n = c.len();
    let mut d = vec![0.0; n];
    for k in 1..=(n.saturating_sub(1)) / 2 {
        let (a, b) = pair(c, k);
        d[2 * k - 1] = k as f64 * b;
        d[2 * k] = -(k as f64) * a;
    }
    d
}

/// The series with only the harmonics in `keep` (the others set to zero).
pub fn truncate(c: &[f64], keep: &[usize]) -> Vec<f64> {
    let n = c.len();
    let mut t = vec![0.0; n];
    for &k in keep {
        if k == 0 {
            t[0] = c[0];
        } else if 2 * k == n {
            t[n - 1] = c[n - 1];
        } else if 2 * k < n {
            t[2 * k - 1] = c[2 * k - 1];
            t[2 * k] = c[2 * k];
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 1/(2 + cos 6p) has every multiple of 6; on 65 samples its 36th, 42nd, ... harmonics
    /// alias to 29, 23, ...: keep_multiples removes exactly those, and what remains is close
    /// to the true function between the samples, where the aliased series is not.
    #[test]
    fn keep_multiples_removes_the_aliases_of_a_symmetric_quantity() {
        let n = 65;
        let f = |p: f64| 1.0 / (2.0 + (6.0 * p).cos());
        let mut c = dft(&(0..n)
            .map(|m| f(TAU * m as f64 / n as f64))
            .collect::<Vec<_>>());
        assert!(amplitude(&c, 29) > 1e-4, "the alias of the 36th is there");
        let aliased = c.clone();
        keep_multiples(&mut c, 6);
        for k in orders(n) {
            if k % 6 != 0 {
                assert_eq!(amplitude(&c, k), 0.0, "order {k}");
            } else {
                assert_eq!(amplitude(&c, k), amplitude(&aliased, k), "order {k}");
            }
        }
        let worst = |c: &[f64]| {
            (0..997)
                .map(|j| j as f64 * TAU / 997.0)
                .map(|p| (eval(c, p) - f(p)).abs())
                .fold(0.0, f64::max)
        };
        assert!(
            worst(&c) < worst(&aliased),
            "{} vs {}",
            worst(&c),
            worst(&aliased)
        );
    }

    #[test]
    fn series_passes_through_the_samples_and_is_band_limited() {
        for n in [1usize, 2, 5, 12, 36, 37] {
            let x: Vec<f64> = (0..n)
                .map(|m| (m as f64 * 0.7).sin() + 0.3 * (m as f64).cos() + 2.0)
                .collect();
            let c = dft(&x);
            let back = samples(&c);
            for (a, b) in x.iter().zip(&back) {
                assert!((a - b).abs() < 1e-12, "n {n}");
            }
        }
        // A pure harmonic below Nyquist is reproduced between the samples too.
        let n = 36;
        let f = |p: f64| 0.4 * (6.0 * p).cos() - 0.2 * (12.0 * p + 0.3).sin();
        let c = dft(&(0..n)
            .map(|m| f(TAU * m as f64 / n as f64))
            .collect::<Vec<_>>());
        for j in 0..100 {
            let p = j as f64 * 0.0731;
            assert!((eval(&c, p) - f(p)).abs() < 1e-12);
        }
        assert!((amplitude(&c, 6) - 0.4).abs() < 1e-12);
        assert!((amplitude(&c, 12) - 0.2).abs() < 1e-12);
    }

    /// The cached basis gives what `eval` gives, bit for bit (odd and even sample counts),
    /// and so does the evaluation that skips zero harmonics, signed zeros included.
    #[test]
    fn eval_at_and_eval_many_are_eval_bit_for_bit() {
        for n in [1usize, 2, 7, 36, 65, 128] {
            let dense: Vec<f64> = (0..n)
                .map(|j| ((j * 7 + 3) as f64).sin() / (1 + j) as f64)
                .collect();
            // every third harmonic zero (either sign), a -0.0 mean and an all-zero series
            let mut sparse = dense.clone();
            for (j, v) in sparse.iter_mut().enumerate().skip(1) {
                if j.div_ceil(2) % 3 != 0 {
                    *v = if j % 4 == 0 { -0.0 } else { 0.0 };
                }
            }
            let mut neg_mean = sparse.clone();
            neg_mean[0] = -0.0;
            let zeros = vec![-0.0; n];
            let angles: Vec<f64> = (0..40).map(|j| j as f64 * 0.377 - 3.0).collect();
            let bases: Vec<_> = angles.iter().map(|&p| basis_at(n, p)).collect();
            for c in [&dense, &sparse, &neg_mean, &zeros] {
                let mut many = vec![];
                eval_many(c, &bases, &mut many);
                for (k, &p) in angles.iter().enumerate() {
                    let want = eval(c, p).to_bits();
                    assert_eq!(eval_at(c, &bases[k]).to_bits(), want, "n {n}");
                    assert_eq!(many[k].to_bits(), want, "n {n} at {p}");
                }
            }
        }
    }

    #[test]
    fn derivative_is_exact_for_resolved_harmonics() {
        let n = 36;
        let f = |p: f64| 1.0 + 0.4 * (6.0 * p).cos() + 0.1 * (17.0 * p).sin();
        let df = |p: f64| -2.4 * (6.0 * p).sin() + 1.7 * (17.0 * p).cos();
        let c = dft(&(0..n)
            .map(|m| f(TAU * m as f64 / n as f64))
            .collect::<Vec<_>>());
        let d = derivative(&c);
        for j in 0..50 {
            let p = j as f64 * 0.113;
            assert!((eval(&d, p) - df(p)).abs() < 1e-10);
        }
        let t = truncate(&c, &[0, 6]);
        assert!((eval(&t, 0.3) - (1.0 + 0.4 * (1.8f64).cos())).abs() < 1e-12);
    }
}
