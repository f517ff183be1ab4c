//! The two schedules of the RTL: area (every node in a clock, every product on one of a
//! few shared multipliers) and throughput (a pipeline: a stage per product and per chain of
//! combinational operations that fills a clock).
//!
//! Owns: the clock of every node and the multiplier of every product (area), the stage of
//! every node (throughput), the latencies, and the timing model the clocks and stages are
//! cut by. Must not: print anything, or change the graph.
//!
//! Area: a combinational node is computed in the first clock its operands are readable in,
//! or in the next (reading them from registers) when its chain would pass [`AREA_NS`] of the
//! delay model; a value read in a later clock than its own is held in a register. A
//! product's operands are loaded into a shared multiplier's input registers at the end of
//! the first clock they are readable in (at most `units` a clock, those with the longest
//! path after them first) and the product is registered at the end of the next clock; a
//! table read is a synchronous read (block RAM) at the end of the clock its address is in.
//! The outputs are registered at the end of the first clock every result is readable in:
//! latency that clock plus one.
//!
//! Throughput: a node is placed in the first stage where its operands are; a combinational
//! node whose chain would exceed [`STAGE_NS`] of the model's delays starts the next stage; a
//! product takes a stage of its own between registers. Latency: the stages plus the output
//! registers.

use super::graph::{Graph, Op, N};

/// The combinational budget of one pipeline stage, ns of the delay model below (a 100 MHz
/// clock on an ECP5 leaves about half the period to logic; the rest is routing).
pub const STAGE_NS: f64 = 5.0;

/// The combinational budget of one clock of the area setting, ns of the delay model (the
/// same model as the pipeline's; the rest of the period is routing).
pub const AREA_NS: f64 = 5.0;
/// The operand multiplexer in front of a shared multiplier's input registers, ns.
pub const MUX_NS: f64 = 1.5;
/// A table read's address setup before the clock edge, ns.
pub const ROM_SETUP_NS: f64 = 0.5;
/// A table read's element after the clock edge (block RAM clock to output), ns.
pub const ROM_OUT_NS: f64 = 2.0;

/// A shared multiplier: its operand widths (signed) and the products it computes, by
/// clock.
#[derive(Clone, Debug, PartialEq)]
pub struct Unit {
    pub wa: u32,
    pub wb: u32,
    /// `(clock, product node)`, by clock: the clock at whose end the operands are loaded
    /// into the multiplier's input registers (the product is registered a clock later).
    pub slots: Vec<(u32, N)>,
}

/// The area schedule.
#[derive(Clone, Debug, PartialEq)]
pub struct Area {
    pub units: Vec<Unit>,
    /// Per node: `(clock, unit, swapped)` of a product (`clock`: its operands' load;
    /// `swapped`: its operands enter the unit in the other order).
    pub slot: Vec<Option<(u32, usize, bool)>>,
    /// Per node: the clock it is computed in: a combinational node's value is a wire in that
    /// clock; a product's register and a table read's register are loaded at its end; an
    /// input, a state or a constant: 0.
    pub clock: Vec<u32>,
    /// Per combinational node: read in a later clock than its own, so held in a register
    /// loaded at the end of its clock.
    pub held: Vec<bool>,
    /// Clocks in which products start (their operands are loaded).
    pub cycles: u32,
    /// The clock at whose end the outputs and the next state are registered.
    pub last: u32,
    /// Clocks from the accepted start to `done`: `last + 1`.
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

/// What a node is to the area schedule.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// Inputs, states (registered at the start) and constants.
    Fixed,
    Comb,
    Mul,
    Rom,
}

fn kind(op: &Op) -> Kind {
    match op {
        Op::Input(_) | Op::State(_) | Op::Const(_) => Kind::Fixed,
        Op::Mul { .. } => Kind::Mul,
        Op::Rom { .. } => Kind::Rom,
        _ => Kind::Comb,
    }
}

/// The area timing of the nodes placed so far: each node's clock and, for a combinational
/// node, its arrival within that clock.
struct Timing {
    kind: Vec<Kind>,
    clock: Vec<Option<u32>>,
    arr: Vec<f64>,
}

impl Timing {
    /// The first clock node `d`'s value is readable in.
    fn from(&self, d: N) -> u32 {
        let c = self.clock[d].unwrap_or(0);
        match self.kind[d] {
            Kind::Fixed | Kind::Comb => c,
            Kind::Mul | Kind::Rom => c + 1,
        }
    }
    /// When node `d`'s value is there in clock `x` (at least [`Timing::from`]), ns.
    fn at(&self, d: N, x: u32) -> f64 {
        match self.kind[d] {
            Kind::Fixed | Kind::Mul => 0.0,
            Kind::Rom => ROM_OUT_NS,
            Kind::Comb if self.clock[d] == Some(x) => self.arr[d],
            Kind::Comb => 0.0,
        }
    }
    /// The first clock in which all of `deps` are readable and `extra` ns after the latest
    /// of them fits the budget, and that latest arrival.
    fn earliest(&self, deps: &[N], extra: f64) -> (u32, f64) {
        let s = deps.iter().map(|&d| self.from(d)).max().unwrap_or(0);
        let t = |x: u32| deps.iter().map(|&d| self.at(d, x)).fold(0.0, f64::max);
        let t0 = t(s);
        if t0 > 0.0 && t0 + extra > AREA_NS {
            (s + 1, t(s + 1))
        } else {
            (s, t0)
        }
    }
}

/// Per node, the longest path (in clocks of the model) from it to an output: the
/// products' priority.
fn heights(g: &Graph) -> Vec<f64> {
    let n = g.nodes.len();
    let mut h = vec![0f64; n];
    for k in (0..n).rev() {
        let cost = match kind(&g.nodes[k].op) {
            Kind::Mul => 2.0,
            Kind::Rom => 1.0,
            Kind::Comb => delay(g, k) / AREA_NS,
            Kind::Fixed => 0.0,
        };
        let hk = h[k] + cost;
        for d in g.nodes[k].op.deps() {
            h[d] = h[d].max(hk);
        }
    }
    h
}

/// Place every node but the products whose operands are placed (the graph is in
/// topological order, so one pass).
fn place_rest(g: &Graph, tm: &mut Timing) {
    for k in 0..g.nodes.len() {
        if tm.clock[k].is_some() || tm.kind[k] == Kind::Mul {
            continue;
        }
        let deps = g.nodes[k].op.deps();
        if deps.iter().any(|&d| tm.clock[d].is_none()) {
            continue;
        }
        match tm.kind[k] {
            Kind::Fixed => tm.clock[k] = Some(0),
            Kind::Rom => tm.clock[k] = Some(tm.earliest(&deps, ROM_SETUP_NS).0),
            _ => {
                let d = delay(g, k);
                let (s, t) = tm.earliest(&deps, d);
                tm.clock[k] = Some(s);
                tm.arr[k] = t + d;
            }
        }
    }
}

/// The area schedule of `g` on `units` multipliers: every node in a clock. A combinational
/// node goes in the clock its operands are readable in, or the next when its chain would
/// pass [`AREA_NS`]; a product's operands are loaded (through [`MUX_NS`]) into a free
/// multiplier's input registers at the end of the first clock they are readable in, at most
/// `units` a clock, those with the longest path after them first, and the product is
/// registered at the end of the next clock; a table read registers its element at the end
/// of the clock its address is in.
pub fn area(g: &Graph, units: usize) -> Area {
    let units = units.max(1);
    let n = g.nodes.len();
    let h = heights(g);
    let mut tm = Timing {
        kind: g.nodes.iter().map(|x| kind(&x.op)).collect(),
        clock: vec![None; n],
        arr: vec![0.0; n],
    };
    let mut slot = vec![None; n];
    let mut per_unit: Vec<Vec<(u32, N)>> = vec![vec![]; units];
    let mut left: Vec<N> = g.products();
    let mut c = 0u32;
    loop {
        place_rest(g, &mut tm);
        if left.is_empty() {
            break;
        }
        let mut ready: Vec<N> = left
            .iter()
            .copied()
            .filter(|&p| {
                let deps = g.nodes[p].op.deps();
                deps.iter().all(|&d| tm.clock[d].is_some()) && tm.earliest(&deps, MUX_NS).0 <= c
            })
            .collect();
        ready.sort_by(|&p, &q| h[q].total_cmp(&h[p]).then(p.cmp(&q)));
        ready.truncate(units);
        // the widest products on the first units
        ready.sort_by_key(|&p| (std::cmp::Reverse(size(g, p)), p));
        for (u, &p) in ready.iter().enumerate() {
            tm.clock[p] = Some(c + 1);
            let swapped = match g.nodes[p].op {
                Op::Mul { wa, wb, .. } => wb > wa,
                _ => false,
            };
            slot[p] = Some((c, u, swapped));
            per_unit[u].push((c, p));
        }
        left.retain(|p| tm.clock[*p].is_none());
        c += 1;
    }
    let cycles = per_unit
        .iter()
        .filter_map(|s| s.last().map(|x| x.0 + 1))
        .max()
        .unwrap_or(0);
    let clock: Vec<u32> = tm.clock.iter().map(|x| x.unwrap_or(0)).collect();
    let results: Vec<N> = g.outputs.iter().chain(&g.next_state).copied().collect();
    let last = tm.earliest(&results, 0.5).0;
    let mut held = vec![false; n];
    for k in 0..n {
        let at = match tm.kind[k] {
            Kind::Mul => slot[k].map_or(0, |x: (u32, usize, bool)| x.0),
            _ => clock[k],
        };
        for d in g.nodes[k].op.deps() {
            if tm.kind[d] == Kind::Comb && at > clock[d] {
                held[d] = true;
            }
        }
    }
    for &r in &results {
        if tm.kind[r] == Kind::Comb && last > clock[r] {
            held[r] = true;
        }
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
        clock,
        held,
        cycles,
        last,
        latency: last + 1,
    }
}

impl Area {
    /// Whether node `d` is read from its register (a product's, a table read's, a held
    /// value's) in clock `x`, rather than by its own name (a wire in its clock, an input's
    /// or state's register, a constant).
    pub fn reg(&self, g: &Graph, d: N, x: u32) -> bool {
        match kind(&g.nodes[d].op) {
            Kind::Fixed => false,
            Kind::Mul | Kind::Rom => true,
            Kind::Comb => self.clock[d] != x,
        }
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
