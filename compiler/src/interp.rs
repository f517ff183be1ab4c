//! The exact interpreter: the oracle every back end is checked against, bit for bit.
//!
//! Owns: the reference semantics of every op, written from the numeric contract
//! (`docs/numeric-contract.md`) in 128-bit integer arithmetic, deliberately without the
//! shift-and-mask tricks the back ends use, so the two are independent implementations.
//! Must not: choose formats or change the program. It runs a quantized program only.

use crate::ir::*;

/// A runtime value: a raw fixed-point or angle value, or a table location.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Val {
    Raw(i64),
    /// Limited vector and the Q30 scale factor.
    Pair(i64, i64, i64),
    Loc {
        i: usize,
        j: usize,
        w: i64,
    },
}

impl Val {
    fn raw(self) -> i128 {
        match self {
            Val::Raw(r) => r as i128,
            _ => unreachable!("quantize checked operand types"),
        }
    }
}

/// Interpreter for one quantized program.
pub struct Interpreter<'p> {
    p: &'p Program,
    vals: Vec<Val>,
    /// Number of arithmetic results that hit the saturation limits (not counting `Clamp`):
    /// with formats from range analysis this stays zero.
    pub saturations: u64,
}

impl<'p> Interpreter<'p> {
    pub fn new(p: &'p Program) -> Self {
        Interpreter {
            p,
            vals: vec![Val::Raw(0); p.nodes.len()],
            saturations: 0,
        }
    }

    /// The raw reset state.
    pub fn reset_state(&self) -> Vec<i64> {
        (0..self.p.states.len())
            .map(|k| self.p.state_fmt(k).quantize(self.p.states[k].init))
            .collect()
    }

    fn sat(&mut self, x: i128, f: Format) -> i64 {
        let r = saturate(x, f);
        if r as i128 != x {
            self.saturations += 1;
        }
        r
    }

    /// Run one step: `inputs` in port order (angles as their u32 value), `state` in state
    /// order, updated in place. Returns the outputs in output order.
    pub fn step(&mut self, state: &mut [i64], inputs: &[i64]) -> Vec<i64> {
        let p = self.p;
        let fb = p.weight_bits;
        for v in 0..p.nodes.len() {
            let node = &p.nodes[v];
            let val = match &node.op {
                Op::Input(k) => Val::Raw(inputs[*k]),
                Op::State(k) => Val::Raw(state[*k]),
                Op::Const(c) => Val::Raw(p.fmt(v).quantize(*c)),
                Op::Add(a, b) | Op::Sub(a, b) => {
                    let (fa, fbb, fo) = (p.fmt(*a).frac, p.fmt(*b).frac, p.fmt(v));
                    let f = align_frac(fa, fbb);
                    let x = rescale(self.vals[*a].raw(), fa, f);
                    let y = rescale(self.vals[*b].raw(), fbb, f);
                    let s = if matches!(node.op, Op::Add(..)) {
                        x + y
                    } else {
                        x - y
                    };
                    Val::Raw(self.sat(rescale(s, f, fo.frac), fo))
                }
                Op::Neg(a) => {
                    let fo = p.fmt(v);
                    let x = -self.vals[*a].raw();
                    Val::Raw(self.sat(rescale(x, p.fmt(*a).frac, fo.frac), fo))
                }
                Op::Mul(a, b) => {
                    let fo = p.fmt(v);
                    let x = self.vals[*a].raw() * self.vals[*b].raw();
                    let f = p.fmt(*a).frac + p.fmt(*b).frac;
                    Val::Raw(self.sat(rescale(x, f, fo.frac), fo))
                }
                Op::Clamp { x, lo, hi } => {
                    let fo = p.fmt(v);
                    let r = rescale(self.vals[*x].raw(), p.fmt(*x).frac, fo.frac);
                    let (l, h) = clamp_bounds(*lo, *hi, fo);
                    Val::Raw(r.clamp(l as i128, h as i128) as i64)
                }
                Op::Select {
                    a,
                    b,
                    then,
                    otherwise,
                } => {
                    let (fa, fbb) = (p.fmt(*a).frac, p.fmt(*b).frac);
                    let f = align_frac(fa, fbb);
                    let gt =
                        rescale(self.vals[*a].raw(), fa, f) > rescale(self.vals[*b].raw(), fbb, f);
                    let c = if gt { *then } else { *otherwise };
                    let fo = p.fmt(v);
                    Val::Raw(self.sat(rescale(self.vals[c].raw(), p.fmt(c).frac, fo.frac), fo))
                }
                Op::Rsqrt(x) => {
                    let fo = p.fmt(v);
                    let r = rsqrt_exact(self.vals[*x].raw(), p.fmt(*x).frac, fo.frac);
                    Val::Raw(self.sat(r, fo))
                }
                Op::Locate { axis, x, params } => {
                    let len = p.axes[*axis].len;
                    locate_exact(self.vals[*x].raw(), len, params.expect("quantized"), fb)
                }
                Op::Interp { table, locs } => {
                    let fo = p.fmt(v);
                    let t = &p.tables[*table];
                    let r = self.interp(t, locs, fo, fb);
                    Val::Raw(self.sat(r, fo))
                }
                Op::DiskLimit { x, y, params, .. } => {
                    let fo = p.fmt(v);
                    let (a, b, s) = disk_limit_exact(
                        (self.vals[*x].raw(), p.fmt(*x).frac),
                        (self.vals[*y].raw(), p.fmt(*y).frac),
                        params.expect("quantized"),
                        fo.frac,
                    );
                    Val::Pair(self.sat(a, fo), self.sat(b, fo), s as i64)
                }
                Op::Part(a, k) => match self.vals[*a] {
                    Val::Pair(x, y, s) => Val::Raw(match *k {
                        0 => x,
                        1 => y,
                        _ => {
                            let fo = p.fmt(v);
                            self.sat(rescale(s as i128, 30, fo.frac), fo)
                        }
                    }),
                    _ => unreachable!("quantize checked operand types"),
                },
            };
            self.vals[v] = val;
        }
        let out = p
            .outputs
            .iter()
            .map(|o| self.vals[o.value].raw() as i64)
            .collect();
        for (k, s) in p.states.iter().enumerate() {
            let sf = p.state_fmt(k);
            let nv = rescale(self.vals[s.next].raw(), p.fmt(s.next).frac, sf.frac);
            state[k] = self.sat(nv, sf);
        }
        out
    }

    /// The raw value of node `v` from the last step (for probes and tests).
    pub fn value(&self, v: V) -> Val {
        self.vals[v]
    }

    fn interp(&self, t: &Table, locs: &[V], fo: Format, fb: u32) -> i128 {
        let TableRepr::Grid { raw, fmt, .. } = &t.repr;
        let ft = fmt.expect("quantized").frac;
        let dims: Vec<usize> = t.axes.iter().map(|&a| self.p.axes[a].len).collect();
        let n = dims.len();
        let loc: Vec<(usize, usize, i64)> = locs
            .iter()
            .map(|&l| match self.vals[l] {
                Val::Loc { i, j, w } => (i, j, w),
                _ => unreachable!("quantize checked operand types"),
            })
            .collect();
        // Corner values, indexed by a bit mask: bit k set = upper node on axis k.
        let mut c: Vec<i128> = (0..1usize << n)
            .map(|mask| {
                let mut idx = 0usize;
                for k in 0..n {
                    let (i, j, _) = loc[k];
                    let node = if mask >> k & 1 == 1 { j } else { i };
                    idx = idx * dims[k] + node;
                }
                rescale(raw[idx] as i128, ft, fo.frac)
            })
            .collect();
        // Reduce axis 0 first, then axis 1, ...: pairs differ in the lowest remaining bit.
        for &(_, _, w) in &loc {
            let w = w as i128;
            let half = c.len() / 2;
            let next: Vec<i128> = (0..half)
                .map(|m| {
                    let (a, b) = (c[2 * m], c[2 * m + 1]);
                    a + round_shr((b - a) * w, fb)
                })
                .collect();
            c = next;
        }
        c[0]
    }
}

/// `Op::Locate` by the contract, exactly.
pub fn locate_exact(x: i128, len: usize, params: LocateParams, fb: u32) -> Val {
    if len == 1 {
        return Val::Loc { i: 0, j: 0, w: 0 };
    }
    let one = 1i128 << fb;
    match params {
        LocateParams::Linear {
            x0,
            t_max,
            k,
            shift,
        } => {
            let t = (x - x0 as i128).clamp(0, t_max as i128);
            let pos = ((t * k as i128) >> shift).min((len as i128 - 1) * one);
            let i = (pos / one).min(len as i128 - 2);
            let w = pos - i * one;
            Val::Loc {
                i: i as usize,
                j: i as usize + 1,
                w: w as i64,
            }
        }
        LocateParams::Angle { offset } => {
            let t = (x - offset as i128).rem_euclid(1i128 << 32);
            let pos = (t * len as i128) >> (32 - fb);
            let i = pos / one;
            let w = pos % one;
            let j = if i as usize + 1 == len {
                0
            } else {
                i as usize + 1
            };
            Val::Loc {
                i: i as usize,
                j,
                w: w as i64,
            }
        }
    }
}

/// `Op::DiskLimit` by the contract, exactly: operands `(raw, frac)`, result raws with `fo`
/// fraction bits (not saturated), and the scale factor in Q30 (`2^30` when not limited).
pub fn disk_limit_exact(
    x: (i128, i32),
    y: (i128, i32),
    d: DiskParams,
    fo: i32,
) -> (i128, i128, i128) {
    let xf = rescale(x.0, x.1, d.f);
    let yf = rescale(y.0, y.1, d.f);
    let sq = xf * xf + yf * yf;
    if sq <= d.r2 as i128 {
        return (rescale(x.0, x.1, fo), rescale(y.0, y.1, fo), 1i128 << 30);
    }
    let w = rsqrt_exact(sq, 2 * d.f, d.fw);
    let s = round_shr(d.r_raw as i128 * w, (d.fr + d.fw - 30) as u32).min(1i128 << 30);
    let sh = (30 + d.f - fo) as u32;
    (round_shr(xf * s, sh), round_shr(yf * s, sh), s)
}

/// `Op::Rsqrt` by the contract, exactly: `x` raw with `fx` fraction bits, result raw with
/// `fo` fraction bits (not saturated). For `x <= 0` the result is `i128::MAX` (saturates).
pub fn rsqrt_exact(x: i128, fx: i32, fo: i32) -> i128 {
    if x <= 0 {
        return i128::MAX;
    }
    let e = 127 - x.leading_zeros() as i32; // floor(log2 x)
    let s = if (e - 30 - fx).rem_euclid(2) == 0 {
        e - 30
    } else {
        e - 31
    };
    let m = if s >= 0 { x >> s } else { x << (-s) };
    let q = s + 30 - fx;
    debug_assert!(q % 2 == 0 && ((1i128 << 30)..(1i128 << 32)).contains(&m));
    let seed = rsqrt_seed();
    let d = m - (1i128 << 30);
    let idx = (d >> 27) as usize;
    let fr = d & ((1i128 << 27) - 1);
    let (s0, s1) = (seed[idx] as i128, seed[idx + 1] as i128);
    let mut y = s0 + ((s1 - s0) * fr).div_euclid(1i128 << 27);
    for _ in 0..2 {
        let t = (y * y) >> 30;
        let u = (m * t) >> 30;
        y = (y * (3 * (1i128 << 30) - u)) >> 31;
    }
    rescale(y, 30 + q / 2, fo)
}

/// Evaluate one `Interp` node alone, with the raw values of its locate inputs given (one per
/// table axis, in the input formats the program chose): the lookup the step would do.
pub fn eval_interp(p: &Program, v: V, xs: &[i64]) -> i64 {
    let Op::Interp { locs, .. } = &p.nodes[v].op else {
        panic!("node {v} is not an interpolation");
    };
    let mut it = Interpreter::new(p);
    for (k, &l) in locs.iter().enumerate() {
        let Op::Locate { axis, params, .. } = &p.nodes[l].op else {
            unreachable!("quantize checked locations")
        };
        it.vals[l] = locate_exact(
            xs[k] as i128,
            p.axes[*axis].len,
            params.expect("quantized"),
            p.weight_bits,
        );
    }
    let Op::Interp { table, locs } = &p.nodes[v].op else {
        unreachable!()
    };
    let fo = p.fmt(v);
    let r = it.interp(&p.tables[*table], locs, fo, p.weight_bits);
    saturate(r, fo)
}
