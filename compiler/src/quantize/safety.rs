//! The overflow proof: raw-integer interval propagation through the program exactly as the
//! contract computes it, from every raw input and every raw state value the formats can
//! hold. A program passes when every node's raw value fits its format and every
//! intermediate the back ends compute in 32 bits fits 32 bits.

use super::tables::Facts;
use crate::ir::*;

/// A raw interval.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Raw {
    pub lo: i128,
    pub hi: i128,
}

impl Raw {
    fn new(a: i128, b: i128) -> Raw {
        Raw {
            lo: a.min(b),
            hi: a.max(b),
        }
    }
    fn of(f: Format) -> Raw {
        Raw {
            lo: f.min_raw() as i128,
            hi: f.max_raw() as i128,
        }
    }
    fn rescale(self, from: i32, to: i32) -> Raw {
        Raw::new(rescale(self.lo, from, to), rescale(self.hi, from, to))
    }
    fn fits(self, f: Format) -> bool {
        f.holds(self.lo) && f.holds(self.hi)
    }
    fn fits32(self) -> bool {
        self.lo >= i32::MIN as i128 && self.hi <= i32::MAX as i128
    }
    fn mul(self, o: Raw) -> Raw {
        let p = [
            self.lo * o.lo,
            self.lo * o.hi,
            self.hi * o.lo,
            self.hi * o.hi,
        ];
        Raw {
            lo: *p.iter().min().unwrap_or(&0),
            hi: *p.iter().max().unwrap_or(&0),
        }
    }
    fn hull(self, o: Raw) -> Raw {
        Raw {
            lo: self.lo.min(o.lo),
            hi: self.hi.max(o.hi),
        }
    }
}

/// A node that failed the proof, and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Failure {
    pub node: V,
    pub what: String,
}

/// Propagate raw intervals; the first failure, if any.
pub fn verify(p: &Program, facts: &[Facts]) -> Result<Vec<Raw>, Failure> {
    let mut r: Vec<Raw> = Vec::with_capacity(p.nodes.len());
    let fail = |v: V, what: &str| Failure {
        node: v,
        what: what.to_string(),
    };
    for (v, n) in p.nodes.iter().enumerate() {
        let fo = n.fmt;
        let frac = |o: V| p.nodes[o].fmt.map(|f| f.frac).unwrap_or(0);
        let out = |x: Raw| -> Result<Raw, Failure> {
            match fo {
                Some(f) if !x.fits(f) => Err(fail(v, "result exceeds its format")),
                _ => Ok(x),
            }
        };
        let iv = match &n.op {
            Op::Input(_) => match n.ty {
                Ty::Angle => Raw::new(0, u32::MAX as i128),
                _ => Raw::of(fo.expect("format")),
            },
            Op::State(_) => Raw::of(fo.expect("format")),
            Op::Const(c) => {
                let f = fo.expect("format");
                let q = f.quantize(*c) as i128;
                Raw::new(q, q)
            }
            Op::Add(a, b) | Op::Sub(a, b) => {
                let f = fo.expect("format").frac;
                let x = r[*a].rescale(frac(*a), f);
                let y = r[*b].rescale(frac(*b), f);
                if !x.fits32() || !y.fits32() {
                    return Err(fail(
                        v,
                        "an operand rescaled to the result's scale exceeds 32 bits",
                    ));
                }
                let s = if matches!(n.op, Op::Add(..)) {
                    Raw::new(x.lo + y.lo, x.hi + y.hi)
                } else {
                    Raw::new(x.lo - y.hi, x.hi - y.lo)
                };
                out(s)?
            }
            Op::Neg(a) => {
                let x = r[*a].rescale(frac(*a), fo.expect("format").frac);
                out(Raw::new(-x.hi, -x.lo))?
            }
            Op::Mul(a, b) => {
                let pr = r[*a].mul(r[*b]);
                out(pr.rescale(frac(*a) + frac(*b), fo.expect("format").frac))?
            }
            Op::Rescale(a) => out(r[*a].rescale(frac(*a), fo.expect("format").frac))?,
            Op::Clamp { x, lo, hi } => {
                let fx = p.nodes[*x].fmt.expect("format");
                let (l, h) = clamp_bounds(*lo, *hi, fx);
                let c = Raw::new(
                    r[*x].lo.clamp(l as i128, h as i128),
                    r[*x].hi.clamp(l as i128, h as i128),
                );
                out(c.rescale(fx.frac, fo.expect("format").frac))?
            }
            Op::Select {
                a,
                b,
                then,
                otherwise,
            } => {
                let fc = frac(*a).min(frac(*b));
                if !r[*a].rescale(frac(*a), fc).fits32() || !r[*b].rescale(frac(*b), fc).fits32() {
                    return Err(fail(v, "a compared operand exceeds 32 bits"));
                }
                let f = fo.expect("format").frac;
                out(r[*then]
                    .rescale(frac(*then), f)
                    .hull(r[*otherwise].rescale(frac(*otherwise), f)))?
            }
            Op::Locate { axis, .. } => Raw::new(0, p.axes[*axis].len as i128 - 1),
            Op::Phase { .. } | Op::Advance { .. } | Op::Turns(_) => Raw::new(0, u32::MAX as i128),
            Op::Status(cs) => out(Raw::new(0, (1i128 << cs.len()) - 1))?,
            Op::Weights(_) => Raw::new(0, 1i128 << p.weight_bits),
            Op::Trig(_) => Raw::new(0, 0),
            Op::Interp {
                table,
                params,
                basis,
                ..
            } => {
                let bmax = basis_bound(p.basis_frac);
                for &b in basis {
                    let x = r[b].rescale(frac(b), p.basis_frac);
                    if x.lo < -bmax || x.hi > bmax {
                        return Err(fail(v, "a basis value exceeds its bound"));
                    }
                }
                let t = &p.tables[*table];
                let pr = params.expect("parameters");
                let fv = super::params::interp_frac(t, pr, p.basis_frac, p.weight_bits);
                let corner = match &t.repr {
                    TableRepr::Grid { raw, .. } => Raw::new(
                        *raw.iter().min().unwrap_or(&0) as i128,
                        *raw.iter().max().unwrap_or(&0) as i128,
                    ),
                    TableRepr::Fourier { .. } => {
                        let a = facts[*table].corner_bound(t, p.basis_frac);
                        if !pr.wide_corner && a > i32::MAX as i128 {
                            return Err(fail(v, "a Fourier corner sum exceeds 32 bits"));
                        }
                        let c = Raw::new(-a, a).rescale(pr.pre as i32, 0);
                        if !c.fits32() {
                            return Err(fail(v, "a shifted Fourier corner sum exceeds 32 bits"));
                        }
                        c
                    }
                };
                let wb = p.weight_bits;
                let acc = Raw::new(corner.lo << wb, corner.hi << wb);
                if !pr.wide && !acc.fits32() {
                    return Err(fail(v, "the weighted corner sum exceeds 32 bits"));
                }
                let vv = Raw::new(acc.lo >> pr.post, acc.hi >> pr.post);
                if !vv.fits32() {
                    return Err(fail(v, "the shifted weighted sum exceeds 32 bits"));
                }
                out(vv.rescale(fv, fo.expect("format").frac))?
            }
            Op::DiskLimit {
                x,
                y,
                r: rad,
                params,
            } => {
                let d = params.expect("parameters");
                let mut sq: i128 = 0;
                for o in [*x, *y] {
                    let q = r[o].rescale(frac(o), d.f);
                    if !q.fits32() || q.lo == i32::MIN as i128 {
                        return Err(fail(
                            v,
                            "a disk-limit operand exceeds 31 bits at the common scale",
                        ));
                    }
                    sq += q.lo.abs().max(q.hi.abs()).pow(2);
                }
                if d.mode == DiskMode::Wide && sq >= 1i128 << 63 {
                    return Err(fail(v, "the disk limit's sum of squares exceeds 63 bits"));
                }
                // both branches give |component| <= r (1 + 1e-3) (contract, "disklimit")
                let f = fo.expect("format");
                let m = ((rad * 1.001) * (f.frac as f64).exp2()).ceil() as i128 + 2;
                let res = Raw::new(-m, m);
                if !res.fits(f) {
                    return Err(fail(v, "the limited vector exceeds its format"));
                }
                res
            }
            Op::Part(a, k) => match p.nodes[*a].op {
                Op::Trig(_) => {
                    let f = fo.expect("format");
                    let one = 1i128 << p.trig.frac();
                    // Lerp16: within the hull of the table, |C16| <= 32767; Taylor32: |cos|,
                    // |sin| <= 1 + the mode's error
                    let m = match p.trig {
                        TrigMode::Lerp16 => 32767,
                        TrigMode::Taylor32 => {
                            one + (one as f64 * trig_err(p.trig)).ceil() as i128 + 2
                        }
                    };
                    let x = Raw::new(-m, m).rescale(p.trig.frac(), f.frac);
                    out(x)?
                }
                _ => {
                    if *k == 2 {
                        Raw::new(0, 1i128 << p.disk.scale_frac())
                    } else {
                        r[*a]
                    }
                }
            },
        };
        r.push(iv);
    }
    for s in &p.states {
        let sf = p.fmt(s.node);
        let nx = r[s.next].rescale(p.fmt(s.next).frac, sf.frac);
        if !nx.fits(sf) {
            return Err(Failure {
                node: s.next,
                what: format!(
                    "the next value of state {} exceeds the state's format",
                    s.name
                ),
            });
        }
    }
    Ok(r)
}
