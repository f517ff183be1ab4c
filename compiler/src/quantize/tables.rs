//! What the analysis needs to know about a stored table: its value range, its slopes along
//! every axis, its coefficient ranges (Fourier form) and its largest corner spread.

use crate::ir::*;

/// A closed interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iv {
    pub lo: f64,
    pub hi: f64,
}

// Interval operations are called by name (a.add(b)) in the range analysis, beside the
// builder's node constructors of the same names; the operator traits would hide which is which.
#[allow(clippy::should_implement_trait)]
impl Iv {
    pub const ZERO: Iv = Iv { lo: 0.0, hi: 0.0 };
    pub const ONE: Iv = Iv { lo: 1.0, hi: 1.0 };
    pub fn new(lo: f64, hi: f64) -> Iv {
        Iv {
            lo: lo.min(hi),
            hi: lo.max(hi),
        }
    }
    pub fn point(x: f64) -> Iv {
        Iv { lo: x, hi: x }
    }
    pub fn sym(m: f64) -> Iv {
        Iv { lo: -m, hi: m }
    }
    pub fn add(self, o: Iv) -> Iv {
        Iv {
            lo: self.lo + o.lo,
            hi: self.hi + o.hi,
        }
    }
    pub fn sub(self, o: Iv) -> Iv {
        Iv {
            lo: self.lo - o.hi,
            hi: self.hi - o.lo,
        }
    }
    pub fn neg(self) -> Iv {
        Iv {
            lo: -self.hi,
            hi: -self.lo,
        }
    }
    pub fn mul(self, o: Iv) -> Iv {
        let p = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        let p = p.map(|x| if x.is_nan() { 0.0 } else { x });
        Iv {
            lo: p.iter().cloned().fold(f64::INFINITY, f64::min),
            hi: p.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        }
    }
    pub fn scale(self, k: f64) -> Iv {
        Iv::new(self.lo * k, self.hi * k)
    }
    pub fn hull(self, o: Iv) -> Iv {
        Iv {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }
    pub fn mag(self) -> f64 {
        self.lo.abs().max(self.hi.abs())
    }
    pub fn widen(self, e: f64) -> Iv {
        Iv {
            lo: self.lo - e,
            hi: self.hi + e,
        }
    }
    pub fn clamp(self, lo: f64, hi: f64) -> Iv {
        Iv {
            lo: self.lo.max(lo).min(hi),
            hi: self.hi.min(hi).max(lo),
        }
    }
    pub fn contains(self, o: Iv) -> bool {
        o.lo >= self.lo && o.hi <= self.hi
    }
}

/// The analysis facts of one table.
#[derive(Clone, Debug)]
pub struct Facts {
    /// Range of the represented function (dequantized values).
    pub range: Iv,
    /// Per table axis, the range of the difference between neighbouring nodes (value per
    /// cell), signed; for Fourier tables over the current axes, of the whole series at any
    /// angle.
    pub slope: Vec<Iv>,
    /// Fourier: per basis value (in `Interp::basis` order), the range of its coefficient.
    pub coef: Vec<Iv>,
    /// Fourier: per basis value, the largest |difference| of its coefficient between
    /// neighbouring nodes, per axis.
    pub coef_slope: Vec<Vec<f64>>,
    /// The largest difference between two corners of one cell (value units).
    pub spread: f64,
    /// Fourier: per node, |mean| and the sum of |harmonic coefficients|, raw (for the
    /// overflow proof of the corner sums).
    pub raw_node_abs: Vec<(i128, i128)>,
}

impl Facts {
    /// Fourier: the largest |corner sum| `|mean| 2^(fh + fb - fm) + sum |h| bmax` over the
    /// nodes, for basis values with `fb` fraction bits, at most `basis_bound(fb)` raw.
    pub fn corner_bound(&self, t: &Table, fb: i32) -> i128 {
        let bmax = basis_bound(fb);
        let TableRepr::Fourier {
            mean_fmt, harm_fmt, ..
        } = &t.repr
        else {
            return 0;
        };
        let shift = (harm_fmt.frac + fb - mean_fmt.frac).max(0) as u32;
        self.raw_node_abs
            .iter()
            .map(|&(m, h)| (m << shift) + h * bmax)
            .max()
            .unwrap_or(0)
    }
}

fn dims_of(p: &Program, t: &Table) -> Vec<usize> {
    t.axes.iter().map(|&a| p.axes[a].len).collect()
}

fn strides(d: &[usize]) -> Vec<usize> {
    let mut s = vec![1; d.len()];
    for k in (0..d.len().saturating_sub(1)).rev() {
        s[k] = s[k + 1] * d[k + 1];
    }
    s
}

pub fn facts(p: &Program, t: &Table) -> Facts {
    let dims = dims_of(p, t);
    let st = strides(&dims);
    let periodic: Vec<bool> = t
        .axes
        .iter()
        .map(|&a| matches!(p.axes[a].kind, AxisKind::Angle { .. }))
        .collect();
    let total: usize = dims.iter().product::<usize>().max(1);
    // neighbour pairs along axis k: (index, neighbour index)
    let pairs = |k: usize| -> Vec<(usize, usize)> {
        let n = dims[k];
        let mut v = vec![];
        if n < 2 {
            return v;
        }
        for idx in 0..total {
            let pos = (idx / st[k]) % n;
            if pos + 1 < n {
                v.push((idx, idx + st[k]));
            } else if periodic[k] {
                v.push((idx, idx - pos * st[k]));
            }
        }
        v
    };
    match &t.repr {
        TableRepr::Grid { fmt, raw } => {
            let val: Vec<f64> = raw.iter().map(|&r| fmt.to_f64(r)).collect();
            let (lo, hi) = val
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                    (l.min(x), h.max(x))
                });
            let slope: Vec<Iv> = (0..dims.len())
                .map(|k| {
                    pairs(k)
                        .iter()
                        .map(|&(a, b)| val[b] - val[a])
                        .fold(None, |acc: Option<Iv>, d| {
                            Some(acc.map_or(Iv::point(d), |i| i.hull(Iv::point(d))))
                        })
                        .unwrap_or(Iv::ZERO)
                })
                .collect();
            let spread = cell_spread(&dims, &st, &periodic, |i| val[i]);
            Facts {
                range: Iv::new(lo, hi),
                slope,
                coef: vec![],
                coef_slope: vec![],
                spread,
                raw_node_abs: vec![],
            }
        }
        TableRepr::Fourier {
            mean_fmt,
            harm_fmt,
            raw,
            ..
        } => {
            let _ = (mean_fmt, harm_fmt);
            let rec = t.repr.record();
            let nodes = raw.len() / rec;
            let v = |n: usize, j: usize| -> f64 {
                let r = raw[n * rec + j];
                if j == 0 {
                    mean_fmt.to_f64(r)
                } else {
                    harm_fmt.to_f64(r)
                }
            };
            // value range per node: mean +- sum |a| + |b| (sound for any angle)
            let mut range: Option<Iv> = None;
            let mut spread_node = vec![0.0; nodes];
            let mut raw_node_abs: Vec<(i128, i128)> = vec![];
            for (n, sp) in spread_node.iter_mut().enumerate() {
                let m = v(n, 0);
                let s: f64 = (1..rec).map(|j| v(n, j).abs()).sum();
                *sp = s;
                let r = Iv::new(m - s, m + s);
                range = Some(range.map_or(r, |x| x.hull(r)));
                raw_node_abs.push((
                    (raw[n * rec] as i128).abs(),
                    (1..rec).map(|j| (raw[n * rec + j] as i128).abs()).sum(),
                ));
            }
            let coef: Vec<Iv> = (1..rec)
                .map(|j| {
                    (0..nodes)
                        .map(|n| v(n, j))
                        .fold(None, |acc: Option<Iv>, x| {
                            Some(acc.map_or(Iv::point(x), |i| i.hull(Iv::point(x))))
                        })
                        .unwrap_or(Iv::ZERO)
                })
                .collect();
            let coef_slope: Vec<Vec<f64>> = (1..rec)
                .map(|j| {
                    (0..dims.len())
                        .map(|k| {
                            pairs(k)
                                .iter()
                                .map(|&(a, b)| (v(b, j) - v(a, j)).abs())
                                .fold(0.0, f64::max)
                        })
                        .collect()
                })
                .collect();
            // series slope along axis k: mean slope + sum of |coefficient slopes|
            let slope: Vec<Iv> = (0..dims.len())
                .map(|k| {
                    let ms = pairs(k)
                        .iter()
                        .map(|&(a, b)| v(b, 0) - v(a, 0))
                        .fold(None, |acc: Option<Iv>, d| {
                            Some(acc.map_or(Iv::point(d), |i| i.hull(Iv::point(d))))
                        })
                        .unwrap_or(Iv::ZERO);
                    let hs: f64 = coef_slope.iter().map(|c| c[k]).sum();
                    ms.widen(hs)
                })
                .collect();
            // corner spread: mean differences plus the harmonic amplitudes of both corners
            let spread = cell_spread(&dims, &st, &periodic, |i| v(i, 0))
                + 2.0 * spread_node.iter().cloned().fold(0.0, f64::max);
            Facts {
                range: range.unwrap_or(Iv::ZERO),
                slope,
                coef,
                coef_slope,
                spread,
                raw_node_abs,
            }
        }
    }
}

/// The largest max - min of `val` over the corners of any cell.
fn cell_spread(dims: &[usize], st: &[usize], periodic: &[bool], val: impl Fn(usize) -> f64) -> f64 {
    let n = dims.len();
    let total: usize = dims.iter().product::<usize>().max(1);
    let mut worst: f64 = 0.0;
    for base in 0..total {
        let mut ok = true;
        let mut idx = vec![];
        for c in 0..1usize << n {
            let mut i = 0;
            for k in 0..n {
                let pos = (base / st[k]) % dims[k];
                let node = if c >> k & 1 == 1 {
                    if pos + 1 < dims[k] {
                        pos + 1
                    } else if periodic[k] {
                        0
                    } else {
                        ok = false;
                        pos
                    }
                } else {
                    pos
                };
                i += node * st[k];
            }
            idx.push(i);
        }
        if !ok {
            continue;
        }
        let (lo, hi) = idx
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &i| {
                (l.min(val(i)), h.max(val(i)))
            });
        worst = worst.max(hi - lo);
    }
    worst
}
