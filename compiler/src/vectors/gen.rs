//! Raw test values: a small deterministic generator and the distributions every
//! differential test and every golden-vector file draws from.
//!
//! Owns: which raw inputs and states are worth trying — mostly uniform within the declared
//! ranges, often a range corner or a neighbour of a corner or of zero, and (where asked)
//! values outside the declared ranges up to the format's extremes, special binary angles
//! (the wrap, quarter turns, every node of every angle axis and its neighbours). Must not:
//! run the program (the callers pair these values with the interpreter's answers).
//!
//! The compiler's integration tests use these through `compiler/tests/common`, so the
//! vectors a test runs and those `pmsmc vectors` writes come from one generator.

use std::f64::consts::TAU;

use crate::ir::{binary_angle, AxisKind, Program, Ty};

/// splitmix64: a small deterministic generator (any seed will do).
#[derive(Clone, Debug)]
pub struct Rng(pub u64);

impl Rng {
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, n)`.
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    /// Uniform in `[lo, hi]`.
    pub fn range(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.next() % ((hi - lo) as u64 + 1)) as i64
    }
    pub fn pick(&mut self, v: &[i64]) -> i64 {
        v[self.below(v.len())]
    }
    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A raw value of a fixed-point node with declared range `[lo, hi]`: mostly uniform in the
/// range, often a corner of it or a value next to a corner or to zero (all in the range);
/// with `outside`, also just outside the range, the format's extremes, zero and ±1 where
/// the range excludes them, and uniform over the whole format.
pub fn raw_fixed(p: &Program, node: usize, lo: f64, hi: f64, outside: bool, r: &mut Rng) -> i64 {
    let f = p.fmt(node);
    let (l, h) = (f.quantize(lo), f.quantize(hi));
    let zero = f.quantize(0.0).clamp(l, h);
    match r.below(16) {
        0..=2 => r.pick(&[
            l,
            h,
            (l + 1).min(h),
            (h - 1).max(l),
            zero,
            (zero + 1).min(h),
            (zero - 1).max(l),
        ]),
        3 if outside => r.pick(&[
            f.min_raw(),
            f.max_raw(),
            (l - 1).max(f.min_raw()),
            (h + 1).min(f.max_raw()),
            0,
            1,
            -1,
        ]),
        4 | 5 if outside => r.range(f.min_raw(), f.max_raw()),
        _ => r.range(l, h),
    }
}

/// Binary angles worth hitting: the wrap and its neighbours, the quarter turns, a third of a
/// turn, and every node of every angle axis (offset included) and its neighbours.
pub fn special_angles(p: &Program) -> Vec<i64> {
    let turn = 1i64 << 32;
    let mut v = vec![
        0,
        1,
        turn - 1,
        turn / 4,
        turn / 2,
        3 * turn / 4,
        binary_angle(TAU / 3.0) as i64,
    ];
    for a in &p.axes {
        if let AxisKind::Angle { offset, period } = a.kind {
            let off = binary_angle(offset) as i64;
            let n = a.len as i64 * period as i64;
            for k in 0..n {
                let node = (off + k * turn / n) % turn;
                v.extend([node, (node + 1) % turn, (node + turn - 1) % turn]);
            }
        }
    }
    v
}

/// A raw binary angle: often one of `special`, else uniform over the turn.
pub fn raw_angle(r: &mut Rng, special: &[i64]) -> i64 {
    match r.below(6) {
        0 => r.pick(special),
        _ => (r.next() >> 32) as i64,
    }
}

/// Raw values for every input: angles by [`raw_angle`], fixed-point inputs by [`raw_fixed`]
/// with values outside the declared ranges.
pub fn raw_inputs(p: &Program, special: &[i64], r: &mut Rng) -> Vec<i64> {
    p.inputs
        .iter()
        .map(|port| match port.ty {
            Ty::Angle => raw_angle(r, special),
            _ => raw_fixed(p, port.node, port.lo, port.hi, true, r),
        })
        .collect()
}

/// A raw value for every state by [`raw_fixed`] (`outside` as there).
pub fn raw_state(p: &Program, outside: bool, r: &mut Rng) -> Vec<i64> {
    p.states
        .iter()
        .map(|s| raw_fixed(p, s.node, s.lo, s.hi, outside, r))
        .collect()
}
