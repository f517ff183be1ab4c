//! Estimated cost of one lookup, for choosing between representations.
//!
//! These are rough instruction counts of the emitted C on a 32-bit core (loads, multiplies,
//! adds), calibrated against the instruction counts `scripts/bench.sh` measures; they rank
//! candidates, they are not reported as measurements.

use crate::ir::Harmonic;

/// The estimated cost of one lookup of a table.
#[derive(Clone, Debug, PartialEq)]
pub struct Lookup {
    /// Instructions per lookup, not counting the corner weights (shared by every table at
    /// the same point) or the harmonics' sine and cosine (shared by every Fourier table).
    pub instructions: f64,
    /// The harmonic orders whose sine and cosine the lookup needs.
    pub basis: Vec<u32>,
}

/// A grid over `dims` axes (currents, and the angle if it is an axis).
pub fn grid(dims: usize, bits: u32, mul_64: bool) -> Lookup {
    let corners = (1usize << dims) as f64;
    // per corner: a load and a multiply-accumulate (two more on a core without immediate
    // offsets for signed loads and without multiply-accumulate)
    let per = if mul_64 { 2.0 } else { 4.0 };
    let wide = if bits > 16 { 2.0 * corners } else { 0.0 };
    Lookup {
        instructions: corners * per + 3.0 + wide + if dims > 2 { 4.0 } else { 0.0 },
        basis: vec![],
    }
}

/// A Fourier table over `dims` current axes with `harmonics`.
pub fn fourier(dims: usize, harmonics: &[Harmonic], _bits: u32, mul_64: bool) -> Lookup {
    let corners = (1usize << dims) as f64;
    let coefs: f64 = 1.0
        + harmonics
            .iter()
            .map(|h| if h.cos_only { 1.0 } else { 2.0 })
            .sum::<f64>();
    let per_corner = if mul_64 {
        1.5 * coefs + 1.0
    } else {
        4.0 * coefs
    };
    let blend = if mul_64 { 2.0 * corners } else { 4.0 * corners };
    Lookup {
        instructions: corners * per_corner + blend + 2.0,
        basis: harmonics.iter().map(|h| h.k).collect(),
    }
}
