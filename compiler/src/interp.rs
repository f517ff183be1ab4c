//! The exact interpreter: the oracle every back end is checked against, bit for bit.
//!
//! Owns: the reference semantics of every op, written from the numeric contract
//! (`docs/numeric-contract.md`) in 128-bit integer arithmetic, deliberately without the
//! 32-bit forms and shift tricks the back ends use, so the two are independent
//! implementations. It also checks, on every step, that every result fits its format (the
//! overflow proof's promise) and counts the violations. Must not: choose formats or change
//! the program. It runs a quantized program only.

use crate::ir::*;

/// A runtime value.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Val {
    Raw(i64),
    /// A location: lower node, upper node, weight of the upper node.
    Loc {
        i: usize,
        j: usize,
        w: i64,
    },
    /// Corner weights (corner bit k selects the upper node on axis k) and the (lower, upper)
    /// nodes per axis.
    Weights {
        nodes: Vec<(usize, usize)>,
        w: Vec<i64>,
    },
    /// Limited vector and the scale factor (15 fraction bits).
    Pair(i64, i64, i64),
}

impl Val {
    fn raw(&self) -> i128 {
        match self {
            Val::Raw(r) => *r as i128,
            _ => unreachable!("quantize checked operand types"),
        }
    }
}

/// Interpreter for one quantized program.
pub struct Interpreter<'p> {
    p: &'p Program,
    vals: Vec<Val>,
    /// Per node, what the step would otherwise recompute from the program every time: the
    /// raw value of a `Const`, the raw bounds of a `Clamp` (0 for other nodes).
    consts: Vec<(i64, i64)>,
    /// Scratch for the basis values of a lookup.
    basis: Vec<i128>,
    /// Results that did not fit their format (the overflow proof says none does; the tests
    /// require zero).
    pub overflows: u64,
}

impl<'p> Interpreter<'p> {
    pub fn new(p: &'p Program) -> Self {
        let consts = p
            .nodes
            .iter()
            .map(|n| match n.op {
                Op::Const(c) => (n.fmt.map_or(0, |f| f.quantize(c)), 0),
                Op::Clamp { x, lo, hi } => {
                    p.nodes[x].fmt.map_or((0, 0), |f| clamp_bounds(lo, hi, f))
                }
                _ => (0, 0),
            })
            .collect();
        Interpreter {
            p,
            vals: vec![Val::Raw(0); p.nodes.len()],
            consts,
            basis: vec![],
            overflows: 0,
        }
    }

    /// The raw reset state.
    pub fn reset_state(&self) -> Vec<i64> {
        (0..self.p.states.len())
            .map(|k| self.p.state_fmt(k).quantize(self.p.states[k].init))
            .collect()
    }

    /// `x` as a value of format `f`, counting it if it does not fit.
    fn fit(&mut self, x: i128, f: Format) -> i64 {
        if !f.holds(x) {
            self.overflows += 1;
        }
        x as i64
    }

    /// Run one step: `inputs` in port order (angles as their u32 value), `state` in state
    /// order, updated in place. Returns the outputs in output order.
    pub fn step(&mut self, state: &mut [i64], inputs: &[i64]) -> Vec<i64> {
        let p = self.p;
        for v in 0..p.nodes.len() {
            self.eval_node(v, state, inputs);
        }
        let out = p
            .outputs
            .iter()
            .map(|o| self.vals[o.value].raw() as i64)
            .collect();
        for (k, s) in p.states.iter().enumerate() {
            let sf = p.state_fmt(k);
            let nv = rescale(self.vals[s.next].raw(), p.fmt(s.next).frac, sf.frac);
            state[k] = self.fit(nv, sf);
        }
        out
    }

    /// Evaluate node `v` from its operands' values.
    fn eval_node(&mut self, v: V, state: &[i64], inputs: &[i64]) {
        let p = self.p;
        {
            let node = &p.nodes[v];
            let fo = node.fmt;
            let f = |o: V| p.fmt(o).frac;
            let val = match &node.op {
                Op::Input(k) => {
                    if node.ty == Ty::Angle {
                        Val::Raw(inputs[*k] & 0xffff_ffff)
                    } else {
                        // raw inputs of the port's width: wider values are wrapped as a C
                        // caller's conversion would not be; the harnesses pass in-width values
                        Val::Raw(inputs[*k])
                    }
                }
                Op::State(k) => Val::Raw(state[*k]),
                Op::Const(_) => Val::Raw(self.consts[v].0),
                Op::Add(a, b) | Op::Sub(a, b) => {
                    let fo = p.fmt(v);
                    let x = rescale(self.vals[*a].raw(), f(*a), fo.frac);
                    let y = rescale(self.vals[*b].raw(), f(*b), fo.frac);
                    let s = if matches!(node.op, Op::Add(..)) {
                        x + y
                    } else {
                        x - y
                    };
                    Val::Raw(self.fit(s, fo))
                }
                Op::Neg(a) => {
                    let fo = p.fmt(v);
                    let x = rescale(self.vals[*a].raw(), f(*a), fo.frac);
                    Val::Raw(self.fit(-x, fo))
                }
                Op::Mul(a, b) => {
                    let fo = p.fmt(v);
                    let x = self.vals[*a].raw() * self.vals[*b].raw();
                    Val::Raw(self.fit(rescale(x, f(*a) + f(*b), fo.frac), fo))
                }
                Op::Rescale(a) => {
                    let fo = p.fmt(v);
                    Val::Raw(self.fit(rescale(self.vals[*a].raw(), f(*a), fo.frac), fo))
                }
                Op::Clamp { x, .. } => {
                    let fo = p.fmt(v);
                    let fx = p.fmt(*x);
                    let (l, h) = self.consts[v];
                    let c = self.vals[*x].raw().clamp(l as i128, h as i128);
                    Val::Raw(self.fit(rescale(c, fx.frac, fo.frac), fo))
                }
                Op::Select {
                    a,
                    b,
                    then,
                    otherwise,
                } => {
                    let fc = f(*a).min(f(*b));
                    let gt = rescale(self.vals[*a].raw(), f(*a), fc)
                        > rescale(self.vals[*b].raw(), f(*b), fc);
                    let c = if gt { *then } else { *otherwise };
                    let fo = p.fmt(v);
                    Val::Raw(self.fit(rescale(self.vals[c].raw(), f(c), fo.frac), fo))
                }
                Op::Locate { axis, x, params } => {
                    let len = p.axes[*axis].len;
                    locate_exact(
                        self.vals[*x].raw(),
                        len,
                        params.expect("quantized"),
                        p.weight_bits,
                    )
                }
                Op::Trig(ph) => {
                    let (c, s) = trig_exact(self.vals[*ph].raw() as u32, p.trig);
                    Val::Pair(c as i64, s as i64, 0)
                }
                Op::Advance { theta, turns } => {
                    let t = self.vals[*theta].raw();
                    let d = rescale(self.vals[*turns].raw(), p.fmt(*turns).frac, 32);
                    Val::Raw((t + d).rem_euclid(1i128 << 32) as i64)
                }
                Op::Turns(x) => {
                    let d = rescale(self.vals[*x].raw(), p.fmt(*x).frac, 32);
                    Val::Raw(d.rem_euclid(1i128 << 32) as i64)
                }
                Op::Status(cs) => {
                    let mut word = 0i128;
                    for (k, &c) in cs.iter().enumerate() {
                        let Op::Clamp { x, .. } = p.nodes[c].op else {
                            unreachable!("quantize checked status flags")
                        };
                        let (l, h) = self.consts[c];
                        let r = self.vals[x].raw();
                        if r < l as i128 || r > h as i128 {
                            word |= 1 << k;
                        }
                    }
                    Val::Raw(self.fit(word, p.fmt(v)))
                }
                Op::Phase {
                    theta, k, offset, ..
                } => {
                    let t = self.vals[*theta].raw();
                    Val::Raw(((t * *k as i128 + *offset as i128).rem_euclid(1i128 << 32)) as i64)
                }
                Op::Weights(locs) => {
                    // into the buffers of this node's previous value: no allocation per step
                    let (mut nodes, mut w) = match std::mem::replace(&mut self.vals[v], Val::Raw(0))
                    {
                        Val::Weights { nodes, w } => (nodes, w),
                        _ => (vec![], vec![]),
                    };
                    let vals = &self.vals;
                    let ls = locs.iter().map(|&l| match vals[l] {
                        Val::Loc { i, j, w } => (i, j, w),
                        _ => unreachable!("quantize checked operand types"),
                    });
                    weights_into(ls, p.weight_bits, &mut nodes, &mut w);
                    Val::Weights { nodes, w }
                }
                Op::Interp {
                    table,
                    at,
                    basis,
                    params,
                } => {
                    let fo = fo.expect("quantized");
                    let mut b = std::mem::take(&mut self.basis);
                    b.clear();
                    b.extend(basis.iter().map(|&x| self.vals[x].raw()));
                    let r = interp_exact(
                        p,
                        &p.tables[*table],
                        &self.vals[*at],
                        &b,
                        params.expect("quantized"),
                        fo.frac,
                    );
                    self.basis = b;
                    Val::Raw(self.fit(r, fo))
                }
                Op::DiskLimit { x, y, params, .. } => {
                    let fo = p.fmt(v);
                    let (a, b, s) = disk_limit_exact(
                        (self.vals[*x].raw(), f(*x)),
                        (self.vals[*y].raw(), f(*y)),
                        params.expect("quantized"),
                        fo.frac,
                    );
                    Val::Pair(self.fit(a, fo), self.fit(b, fo), s as i64)
                }
                Op::Part(a, k) => match (&p.nodes[*a].op, self.vals[*a].clone()) {
                    (Op::Trig(_), Val::Pair(c, s, _)) => {
                        let fo = p.fmt(v);
                        let x = if *k == 0 { c } else { s };
                        Val::Raw(self.fit(rescale(x as i128, p.trig.frac(), fo.frac), fo))
                    }
                    (_, Val::Pair(x, y, s)) => Val::Raw(match *k {
                        0 => x,
                        1 => y,
                        _ => {
                            let fo = p.fmt(v);
                            self.fit(rescale(s as i128, p.disk.scale_frac(), fo.frac), fo)
                        }
                    }),
                    _ => unreachable!("quantize checked operand types"),
                },
            };
            self.vals[v] = val;
        }
    }

    /// The raw value of node `v` from the last step (for probes and tests).
    pub fn value(&self, v: V) -> Val {
        self.vals[v].clone()
    }
}

/// `Op::Locate` by the contract, exactly, for weights of `wb` bits.
pub fn locate_exact(x: i128, len: usize, params: LocateParams, wb: u32) -> Val {
    let one = 1i128 << wb;
    match params {
        LocateParams::Linear {
            x0,
            t_max,
            s1,
            k,
            s2,
        } => {
            let t = x.clamp(x0 as i128, x0 as i128 + t_max as i128) - x0 as i128;
            let pos = floor_shr(floor_shr(t, s1) * k as i128, s2);
            let i = pos.div_euclid(one);
            let w = pos - i * one;
            Val::Loc {
                i: i as usize,
                j: i as usize + 1,
                w: w as i64,
            }
        }
        LocateParams::Angle {
            offset,
            period,
            pre,
        } => {
            let t = ((x - offset as i128).rem_euclid(1i128 << 32) * period as i128)
                .rem_euclid(1i128 << 32);
            let post = 32 - wb - pre;
            let pos = floor_shr(floor_shr(t, pre) * len as i128, post);
            let i = pos.div_euclid(one);
            let w = pos - i * one;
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

/// `Op::Weights` by the contract: axis by axis, each corner weight split between the lower
/// and the upper node of the next axis.
pub fn weights_exact(locs: &[(usize, usize, i64)], wb: u32) -> Val {
    let (mut nodes, mut w) = (vec![], vec![]);
    weights_into(locs.iter().copied(), wb, &mut nodes, &mut w);
    Val::Weights { nodes, w }
}

/// [`weights_exact`] into given buffers (cleared first): the corner weights in `w`, the
/// (lower, upper) nodes per axis in `nodes`. Every weight lies in `[0, 2^wb]`.
fn weights_into(
    locs: impl Iterator<Item = (usize, usize, i64)>,
    wb: u32,
    nodes: &mut Vec<(usize, usize)>,
    w: &mut Vec<i64>,
) {
    nodes.clear();
    w.clear();
    w.push(1i64 << wb);
    for (i, j, wk) in locs {
        nodes.push((i, j));
        let half = w.len();
        w.resize(2 * half, 0);
        // corner m splits into m (lower node) and m + half (upper): m + half is unread yet
        for m in 0..half {
            let x = w[m] as i128;
            let u = floor_shr(x * wk as i128, wb);
            w[m + half] = u as i64;
            w[m] = (x - u) as i64;
        }
    }
}

/// `Op::Interp` by the contract, exactly: the raw result with `fo` fraction bits.
pub fn interp_exact(
    p: &Program,
    t: &Table,
    at: &Val,
    basis: &[i128],
    prm: InterpParams,
    fo: i32,
) -> i128 {
    let Val::Weights { nodes, w } = at else {
        unreachable!("quantize checked operand types")
    };
    let n = t.axes.len();
    let index = |corner: usize| -> usize {
        let mut idx = 0usize;
        for (k, &a) in t.axes.iter().enumerate() {
            let (i, j) = nodes[k];
            let node = if corner >> k & 1 == 1 { j } else { i };
            idx = idx * p.axes[a].len + node;
        }
        idx
    };
    match &t.repr {
        TableRepr::Grid { fmt, raw } => {
            let acc: i128 = (0..1usize << n)
                .map(|c| w[c] as i128 * raw[index(c)] as i128)
                .sum();
            rescale(
                floor_shr(acc, prm.post),
                fmt.frac + p.weight_bits as i32 - prm.post as i32,
                fo,
            )
        }
        TableRepr::Fourier {
            mean_fmt,
            harm_fmt,
            raw,
            ..
        } => {
            let rec = t.repr.record();
            let fb = p.basis_frac;
            let shift = (harm_fmt.frac + fb - mean_fmt.frac) as u32;
            let acc: i128 = (0..1usize << n)
                .map(|c| {
                    let r = &raw[index(c) * rec..(index(c) + 1) * rec];
                    let mut a = (r[0] as i128) << shift;
                    for (h, &b) in r[1..].iter().zip(basis) {
                        a += *h as i128 * b;
                    }
                    w[c] as i128 * floor_shr(a, prm.pre)
                })
                .sum();
            let fv = harm_fmt.frac + fb - prm.pre as i32 + p.weight_bits as i32 - prm.post as i32;
            rescale(floor_shr(acc, prm.post), fv, fo)
        }
    }
}

/// `Op::DiskLimit` by the contract, exactly: operands `(raw, frac)`, result raws with `fo`
/// fraction bits, and the scale factor with the mode's scale fraction (one when not
/// limited).
pub fn disk_limit_exact(
    x: (i128, i32),
    y: (i128, i32),
    d: DiskParams,
    fo: i32,
) -> (i128, i128, i128) {
    let xf = rescale(x.0, x.1, d.f);
    let yf = rescale(y.0, y.1, d.f);
    let full = 1i128 << d.mode.scale_frac();
    let unlimited = (rescale(x.0, x.1, fo), rescale(y.0, y.1, fo), full);
    match d.mode {
        DiskMode::Wide => {
            let sq = xf * xf + yf * yf;
            if sq <= d.r2 as i128 {
                return unlimited;
            }
            let w = rsqrt64(sq, 2 * d.f, d.fw);
            let s = floor_shr(d.r_raw as i128 * w, (d.fr + d.fw - 30) as u32).min(full);
            let sh = 30 + d.f;
            (rescale(xf * s, sh, fo), rescale(yf * s, sh, fo), s)
        }
        DiskMode::Narrow => {
            let m = xf.abs() | yf.abs();
            let e: i32 = if m < 1 << 15 {
                0
            } else {
                (127 - m.leading_zeros() as i32) - 14
            };
            let xs = floor_shr(xf, e as u32);
            let ys = floor_shr(yf, e as u32);
            let sq = xs * xs + ys * ys;
            if sq == 0 {
                return unlimited;
            }
            let (g, h) = rsqrt16(sq);
            let z = d.r_raw as i128 * g;
            let sh = d.fr + h + e - d.f;
            let s = if sh <= 13 {
                full
            } else if sh >= 31 {
                0
            } else {
                floor_shr(z, sh as u32).min(full)
            };
            if s == full {
                return unlimited;
            }
            // the limited vector from the scale's 15 leading bits, whatever its magnitude
            let zm = z >> 15;
            let from = d.fr + h;
            (rescale(xs * zm, from, fo), rescale(ys * zm, from, fo), s)
        }
    }
}

/// Evaluate one `Interp` node alone, with the raw values of its locate inputs given (one per
/// table axis, in the input formats the program chose) and, for Fourier tables, the rotor
/// angle `theta` at which the lookup is made (the measured angle, or the advanced one the
/// step computes from it): the lookup the step would do. (It runs the nodes the lookup depends on with the interpreter.)
pub fn eval_interp(p: &Program, v: V, xs: &[i64], theta: u32) -> i64 {
    let Op::Interp { at, .. } = &p.nodes[v].op else {
        panic!("node {v} is not an interpolation");
    };
    // the nodes v depends on, with the located values and the angle forced
    let locs = p.weight_locs(*at).to_vec();
    let mut forced: Vec<(V, i64)> = vec![];
    for (k, &l) in locs.iter().enumerate() {
        let Op::Locate { x, .. } = p.nodes[l].op else {
            unreachable!("quantize checked locations")
        };
        forced.push((x, xs[k]));
    }
    let mut need = vec![false; v + 1];
    need[v] = true;
    for u in (0..=v).rev() {
        // a forced value and an advanced angle (the lookup's angle: `theta` itself here)
        // are leaves
        let leaf =
            forced.iter().any(|(x, _)| *x == u) || matches!(p.nodes[u].op, Op::Advance { .. });
        if need[u] && !leaf {
            for o in p.nodes[u].op.operands() {
                need[o] = true;
            }
        }
    }
    let mut it = Interpreter::new(p);
    for u in 0..=v {
        if !need[u] {
            continue;
        }
        if let Some(&(_, val)) = forced.iter().find(|(x, _)| *x == u) {
            it.vals[u] = Val::Raw(val);
            continue;
        }
        if p.nodes[u].ty == Ty::Angle && matches!(p.nodes[u].op, Op::Input(_) | Op::Advance { .. })
        {
            it.vals[u] = Val::Raw(theta as i64);
            continue;
        }
        it.eval_node(u, &[], &[]);
    }
    it.vals[v].raw() as i64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The contract's text, whose worked examples the code must compute.
    const CONTRACT: &str = include_str!("../../docs/numeric-contract.md");

    /// The integers of a comma-separated list (`"-6, 3, 1"`).
    fn ints(s: &str) -> Vec<i128> {
        s.split(',')
            .map(|x| {
                x.trim()
                    .parse()
                    .unwrap_or_else(|_| panic!("not an integer: {x:?}"))
            })
            .collect()
    }

    /// The examples `` `<name>(<args>) = <result>` `` of the contract (its other spans that
    /// name the function are formulas): (args, result).
    fn examples(name: &str) -> Vec<(&'static str, &'static str)> {
        let open = format!("`{name}(");
        CONTRACT
            .match_indices(&open)
            .filter_map(|(at, _)| {
                let rest = &CONTRACT[at + open.len()..];
                let end = rest.find('`').expect("a closing backquote");
                rest[..end].split_once(") = ")
            })
            .collect()
    }

    /// The floor of `rescale` (never round half up) and the split of the corner weights, as
    /// the contract's examples state them: a change to either the text or the code fails.
    #[test]
    fn contract_examples_hold() {
        let rs = examples("rescale");
        assert!(rs.len() >= 4, "the contract's rescale examples: {rs:?}");
        // one example must tell floor from round-half-up: an exact half, negative
        assert!(rs.iter().any(|(a, _)| ints(a)[..] == [-6, 3, 1]));
        for (args, result) in rs {
            let a = ints(args);
            let got = rescale(a[0], a[1] as i32, a[2] as i32);
            assert_eq!(got, ints(result)[0], "rescale({args})");
        }
        let ws = examples("weights");
        assert_eq!(ws.len(), 1, "the contract's weights example");
        let (args, result) = ws[0];
        let (wb, w) = args
            .strip_prefix("WB = ")
            .and_then(|r| r.split_once(", w = ["))
            .expect("`weights(WB = <bits>, w = [..])`");
        let locs: Vec<(usize, usize, i64)> = ints(w.trim_end_matches(']'))
            .iter()
            .map(|&x| (0, 1, x as i64))
            .collect();
        let Val::Weights { w, .. } = weights_exact(&locs, wb.parse().expect("WB")) else {
            unreachable!("weights_exact gives weights")
        };
        let want: Vec<i64> = ints(result.trim_matches(|c| c == '[' || c == ']'))
            .iter()
            .map(|&x| x as i64)
            .collect();
        assert_eq!(w, want, "weights({args})");
    }
}
