//! The two schedules of the RTL: area (every product on one of a few shared multipliers, in
//! the clock a list schedule gives it) and throughput (a pipeline: a stage per product and
//! per chain of combinational operations that fills a clock).
//!
//! Owns: the clock of every product and its multiplier (area), the stage of every node
//! (throughput), the latencies, and the timing model the stages are cut by. Must not: print
//! anything, or change the graph.
//!
//! Area: a product may start in clock `c` when every product it depends on (through any
//! chain of combinational nodes) finished before `c`; at most `units` start per clock, the
//! ready products with the longest chain of products after them first. Each product is
//! registered; everything else is combinational from the registered inputs, state and
//! products. The outputs are registered one clock after the last product: latency `C + 1`
//! clocks for `C` clocks of products.
//!
//! Throughput: a node is placed in the first stage where its operands are; a combinational
//! node whose chain would exceed [`STAGE_NS`] of the model's delays starts the next stage; a
//! product takes a stage of its own between registers. Latency: the stages plus the output
//! registers.

use super::graph::{Graph, Op, N};

/// The combinational budget of one pipeline stage, ns of the delay model below (a 100 MHz
/// clock on an ECP5 leaves about half the period to logic; the rest is routing).
pub const STAGE_NS: f64 = 5.0;

/// A shared multiplier: its operand widths (signed) and the products it computes, by
/// clock.
#[derive(Clone, Debug, PartialEq)]
pub struct Unit {
    pub wa: u32,
    pub wb: u32,
    /// `(clock, product node)`, by clock.
    pub slots: Vec<(u32, N)>,
}

/// The area schedule.
#[derive(Clone, Debug, PartialEq)]
pub struct Area {
    pub units: Vec<Unit>,
    /// Per node: `(clock, unit, swapped)` of a product (`swapped`: its operands enter the
    /// unit in the other order).
    pub slot: Vec<Option<(u32, usize, bool)>>,
    /// Clocks of products.
    pub cycles: u32,
    /// Clocks from the accepted start to `done`.
    pub latency: u32,
}

/// The throughput schedule.
#[derive(Clone, Debug, PartialEq)]
pub struct Pipe {
    /// Per node: its stage.
    pub stage: Vec<u32>,
    /// The stage in which the outputs are registered.
    pub last: u32,
    /// Clocks from the input's sampling edge to `out_valid`.
    pub latency: u32,
}

/// Per node, the products it depends on directly (through combinational nodes only).
fn product_deps(g: &Graph) -> Vec<Vec<N>> {
    let mut d: Vec<Vec<N>> = vec![vec![]; g.nodes.len()];
    for k in 0..g.nodes.len() {
        let mut v = vec![];
        for a in g.nodes[k].op.deps() {
            if matches!(g.nodes[a].op, Op::Mul { .. }) {
                v.push(a);
            } else {
                v.extend(d[a].iter().copied());
            }
        }
        v.sort_unstable();
        v.dedup();
        d[k] = v;
    }
    d
}

/// The area schedule of `g` on `units` multipliers.
pub fn area(g: &Graph, units: usize) -> Area {
    let units = units.max(1);
    let n = g.nodes.len();
    let pd = product_deps(g);
    let prods = g.products();
    // height: the longest chain of products from each product to the end
    let mut height = vec![0u32; n];
    for &p in prods.iter().rev() {
        let h = height[p] + 1;
        height[p] = h;
        for &q in &pd[p] {
            height[q] = height[q].max(h);
        }
    }
    let mut clock: Vec<Option<u32>> = vec![None; n];
    let mut left: Vec<N> = prods.clone();
    let mut slot = vec![None; n];
    let mut per_unit: Vec<Vec<(u32, N)>> = vec![vec![]; units];
    let mut c = 0u32;
    while !left.is_empty() {
        let mut ready: Vec<N> = left
            .iter()
            .copied()
            .filter(|&p| pd[p].iter().all(|&q| clock[q].is_some_and(|x| x < c)))
            .collect();
        ready.sort_by_key(|&p| (std::cmp::Reverse(height[p]), p));
        ready.truncate(units);
        // the widest products on the first units
        ready.sort_by_key(|&p| (std::cmp::Reverse(size(g, p)), p));
        for (u, &p) in ready.iter().enumerate() {
            clock[p] = Some(c);
            let swapped = match g.nodes[p].op {
                Op::Mul { wa, wb, .. } => wb > wa,
                _ => false,
            };
            slot[p] = Some((c, u, swapped));
            per_unit[u].push((c, p));
        }
        left.retain(|p| clock[*p].is_none());
        c += 1;
    }
    let units = per_unit
        .into_iter()
        .map(|slots| {
            let (mut wa, mut wb) = (1, 1);
            for &(_, p) in &slots {
                if let Op::Mul { wa: a, wb: b, .. } = g.nodes[p].op {
                    wa = wa.max(a.max(b));
                    wb = wb.max(a.min(b));
                }
            }
            Unit { wa, wb, slots }
        })
        .filter(|u| !u.slots.is_empty())
        .collect();
    Area {
        units,
        slot,
        cycles: c,
        latency: c + 1,
    }
}

fn size(g: &Graph, p: N) -> u32 {
    match g.nodes[p].op {
        Op::Mul { wa, wb, .. } => wa.max(wb) * 64 + wa.min(wb),
        _ => 0,
    }
}

/// The delay model of a combinational node, ns (ECP5-like fabric: carry chains, 4-input
/// LUTs).
pub fn delay(g: &Graph, k: N) -> f64 {
    let n = &g.nodes[k];
    let w = n.w as f64;
    let wop = |a: N| g.nodes[a].w as f64;
    match n.op {
        Op::Input(_) | Op::State(_) | Op::Const(_) => 0.0,
        Op::Resize(_) | Op::Shl(..) | Op::Shr(..) | Op::And(..) => 0.0,
        Op::Add(..) | Op::Sub(..) | Op::Neg(_) => 0.8 + 0.02 * w,
        Op::Or(..) => 0.5,
        Op::Clamp(a, ..) => 2.0 * (0.8 + 0.02 * wop(a)) + 0.5,
        Op::Select { a, b, .. } => 0.8 + 0.02 * wop(a).max(wop(b)) + 0.5,
        Op::Rom { .. } => 2.0,
        Op::ShrV(a, _) | Op::ShlV(a, _) => 0.5 * (wop(a).log2().ceil()),
        Op::Log2(a) => 0.6 * (wop(a).log2().ceil()),
        Op::Mul { .. } => STAGE_NS,
    }
}

/// The pipeline of `g`.
pub fn pipe(g: &Graph) -> Pipe {
    let n = g.nodes.len();
    let mut stage = vec![0u32; n];
    let mut arr = vec![0f64; n];
    let is_mul = |k: N| matches!(g.nodes[k].op, Op::Mul { .. });
    // where a value is usable: (stage, time within it)
    let avail = |k: N, stage: &[u32], arr: &[f64]| {
        if is_mul(k) {
            (stage[k] + 1, 0.0)
        } else {
            (stage[k], arr[k])
        }
    };
    for k in 0..n {
        let deps = g.nodes[k].op.deps();
        if is_mul(k) {
            let s = deps
                .iter()
                .map(|&d| {
                    let (s, t) = avail(d, &stage, &arr);
                    if t > 0.0 {
                        s + 1
                    } else {
                        s
                    }
                })
                .max()
                .unwrap_or(0);
            stage[k] = s;
            arr[k] = STAGE_NS;
            continue;
        }
        let s = deps
            .iter()
            .map(|&d| avail(d, &stage, &arr).0)
            .max()
            .unwrap_or(0);
        let t_in = deps
            .iter()
            .map(|&d| avail(d, &stage, &arr))
            .filter(|x| x.0 == s)
            .map(|x| x.1)
            .fold(0.0, f64::max);
        let d = delay(g, k);
        if t_in > 0.0 && t_in + d > STAGE_NS {
            stage[k] = s + 1;
            arr[k] = d;
        } else {
            stage[k] = s;
            arr[k] = t_in + d;
        }
    }
    let last = g
        .outputs
        .iter()
        .chain(&g.next_state)
        .map(|&o| avail(o, &stage, &arr).0)
        .max()
        .unwrap_or(0);
    Pipe {
        stage,
        last,
        latency: last + 1,
    }
}
