//! Resource and latency estimates of the HLS step, from the lowered program (not from a
//! synthesis tool), for the two settings: throughput (`PIPELINE II=1`, every product on its
//! own multiplier) and area (`ALLOCATION` of a few shared multipliers, not pipelined).
//!
//! Owns: the hardware model and where the writer puts each table (the storage choice is
//! made here so that the pragmas and the estimate agree). Must not: claim more than it
//! models. The model, stated in every report:
//! - a product of a `wa`-bit and a `wb`-bit operand (widths from [`super::ranges`]) takes
//!   DSP48E2 slices of 27x18 signed tiles: `min(n(wa,27) n(wb,18), n(wa,18) n(wb,27))`,
//!   `n(w,p) = 1 + ceil((w - p) / (p - 1))` for `w > p`, else 1; one with an operand under
//!   10 bits is built in fabric (no DSP);
//! - a table of more than 2048 bits is a ROM in BRAM18 (2 ports, 1 cycle), a smaller one a
//!   LUT-ROM (`width * ceil(len / 64)` LUTs per read port, combinational); in the throughput
//!   setting a table read more than twice per step is completely partitioned (a LUT-ROM per
//!   read) or, above 1024 entries, split cyclically into dual-port banks;
//! - the schedule chains combinational operations within a clock (add/compare of `w` bits
//!   `0.6 + 0.035 w` ns, a select or clamp 0.4 or 0.8 ns more, a LUT-ROM 1.5 ns, shifts by
//!   constants and casts free) and registers products (3 ns for one slice, 1.5 ns more per
//!   doubling) and BRAM reads (one cycle);
//! - in the area setting at most `multipliers_max` products start per clock, each on a
//!   multiplier at least as wide; the multipliers' sizes (some of the widest product's, the
//!   others of one smaller size) are those with the fewest DSP slices, then the shortest
//!   latency; a ROM serves two reads per clock.
//!
//! LUTs and flip-flops of the datapath are not estimated.

use std::fmt::Write;

use super::ranges::{bits, Iv, Ranges};
use crate::back::lir::{Array, Helper, Lir, Stmt, E, T};
use crate::ir::Program;
use crate::spec::{Hls, HlsSetting};

/// Tables of at most this many bits are LUT-ROMs.
pub const LUTROM_MAX_BITS: u64 = 2048;
/// Tables read more than twice per step with at most this many entries are completely
/// partitioned in the throughput setting.
pub const PARTITION_MAX_LEN: usize = 1024;
/// Products with an operand narrower than this are built in fabric.
pub const DSP_MIN_WIDTH: u32 = 10;

/// Where a table lives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StorageKind {
    /// A ROM with `ports` read ports (1 or 2), in BRAM or LUTs.
    Rom { ports: u32, bram: bool },
    /// One register/LUT-ROM per read: `ARRAY_PARTITION complete`.
    Complete,
    /// `ARRAY_PARTITION cyclic factor`: dual-port banks in BRAM.
    Cyclic { factor: u32 },
}

#[derive(Clone, Debug, PartialEq)]
pub struct Storage {
    pub name: String,
    pub kind: StorageKind,
    /// Reads per step.
    pub reads: u32,
    pub len: usize,
    pub width: u32,
    pub bram18: u32,
    pub luts: u32,
}

/// BRAM18 blocks for a `len` x `width` ROM (the best aspect ratio).
fn bram18(len: usize, width: u32) -> u32 {
    [
        (16384usize, 1u32),
        (8192, 2),
        (4096, 4),
        (2048, 9),
        (1024, 18),
        (512, 36),
    ]
    .iter()
    .map(|&(d, w)| width.div_ceil(w) * (len.div_ceil(d) as u32))
    .min()
    .unwrap_or(1)
}

/// The storage of an array read `reads` times per step.
pub fn storage(name: &str, a: &Array, reads: u32, setting: HlsSetting) -> Storage {
    let width = a.elem.bits();
    let len = a.values.len();
    let bits = len as u64 * width as u64;
    let lut_port = width * (len.div_ceil(64) as u32);
    let (kind, bram, luts) = if setting == HlsSetting::Throughput && reads > 2 {
        if len <= PARTITION_MAX_LEN {
            (StorageKind::Complete, 0, reads * lut_port)
        } else {
            let factor = reads.div_ceil(2);
            (
                StorageKind::Cyclic { factor },
                factor * bram18(len.div_ceil(factor as usize), width),
                0,
            )
        }
    } else {
        let ports = reads.clamp(1, 2);
        if bits > LUTROM_MAX_BITS {
            (
                StorageKind::Rom { ports, bram: true },
                bram18(len, width),
                0,
            )
        } else {
            (StorageKind::Rom { ports, bram: false }, 0, ports * lut_port)
        }
    };
    Storage {
        name: name.to_string(),
        kind,
        reads,
        len,
        width,
        bram18: bram,
        luts,
    }
}

/// The pragmas of a table (inside the function that declares it).
pub fn pragmas(s: &Storage) -> Vec<String> {
    match s.kind {
        StorageKind::Rom { ports, bram } => vec![format!(
            "#pragma HLS BIND_STORAGE variable={} type={} impl={}",
            s.name,
            if ports == 1 { "rom_1p" } else { "rom_2p" },
            if bram { "bram" } else { "lutram" }
        )],
        StorageKind::Complete => vec![format!(
            "#pragma HLS ARRAY_PARTITION variable={} type=complete dim=1",
            s.name
        )],
        StorageKind::Cyclic { factor } => vec![
            format!(
                "#pragma HLS ARRAY_PARTITION variable={} type=cyclic factor={factor} dim=1",
                s.name
            ),
            format!(
                "#pragma HLS BIND_STORAGE variable={} type=rom_2p impl=bram",
                s.name
            ),
        ],
    }
}

/// DSP48E2 slices of a `wa` x `wb` product.
pub fn dsp(wa: u32, wb: u32) -> u32 {
    if wa.min(wb) < DSP_MIN_WIDTH {
        return 0;
    }
    let n = |w: u32, p: u32| {
        if w <= p {
            1
        } else {
            1 + (w - p).div_ceil(p - 1)
        }
    };
    (n(wa, 27) * n(wb, 18)).min(n(wa, 18) * n(wb, 27))
}

/// One product of the step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Product {
    pub wa: u32,
    pub wb: u32,
    /// One operand is a constant of the program.
    pub constant: bool,
    /// In a helper (sine and cosine, disk limit) rather than in the step's own statements.
    pub helper: bool,
}

impl Product {
    pub fn dsp(&self) -> u32 {
        dsp(self.wa, self.wb)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    /// Combinational, `ns`.
    Comb(f64),
    /// A product (registered).
    Mul(usize),
    /// A read of array `k` (ROM timing by its storage).
    Read(usize),
}

#[derive(Clone, Debug)]
struct Node {
    kind: Kind,
    deps: Vec<usize>,
}

/// The dataflow graph of the step: nodes in topological order.
struct Graph {
    nodes: Vec<Node>,
    products: Vec<Product>,
}

fn add_ns(w: u32) -> f64 {
    0.6 + 0.035 * w as f64
}

fn mul_ns(d: u32) -> f64 {
    3.0 + 1.5 * (d.max(1) as f64).log2()
}

struct Builder<'r, 'a> {
    r: &'r Ranges<'a>,
    lir: &'a Lir,
    g: Graph,
    local: Vec<Option<usize>>,
    func: Vec<Option<usize>>,
    /// Helper array index by name.
    helper_arrays: Vec<(String, usize)>,
}

impl Builder<'_, '_> {
    fn node(&mut self, kind: Kind, deps: Vec<usize>) -> usize {
        self.g.nodes.push(Node { kind, deps });
        self.g.nodes.len() - 1
    }
    fn product(&mut self, p: Product, deps: Vec<usize>) -> usize {
        self.g.products.push(p);
        let k = self.g.products.len() - 1;
        self.node(Kind::Mul(k), deps)
    }
    fn width(&self, iv: Iv, t: T) -> u32 {
        bits(iv, t.signed()).min(t.bits())
    }
    fn deps(&mut self, es: &[&E]) -> Vec<usize> {
        es.iter().filter_map(|e| self.expr(e)).collect()
    }
    fn comb(&mut self, ns: f64, es: &[&E]) -> Option<usize> {
        let d = self.deps(es);
        Some(self.node(Kind::Comb(ns), d))
    }
    fn expr(&mut self, e: &E) -> Option<usize> {
        match e {
            E::Local(k) => self.local[*k],
            E::Input(_) | E::State(_) | E::Lit(..) => None,
            E::Cast(_, a) | E::Shr(a, _) | E::MulPow2(a, _) | E::And(a, _) => self.expr(a),
            E::Add(a, b) | E::Sub(a, b) => {
                let w = self.width(self.r.expr(e), self.r.ty(e));
                self.comb(add_ns(w), &[a, b])
            }
            E::Neg(a) => {
                let w = self.width(self.r.expr(e), self.r.ty(e));
                self.comb(add_ns(w), &[a])
            }
            E::Clamp(a, _, _) => {
                let w = self.width(self.r.expr(a), self.r.ty(a));
                self.comb(add_ns(w) + 0.8, &[a])
            }
            E::Select(a, b, t, o) => {
                let w = self.width(self.r.expr(a), self.r.ty(a));
                self.comb(add_ns(w) + 0.4, &[a, b, t, o])
            }
            E::Mul(a, b) => {
                let p = Product {
                    wa: self.r.width(a),
                    wb: self.r.width(b),
                    constant: is_lit(a) || is_lit(b),
                    helper: false,
                };
                let d = self.deps(&[a, b]);
                Some(self.product(p, d))
            }
            E::Table(arr, i) => {
                let d = self.deps(&[i]);
                Some(self.node(Kind::Read(*arr), d))
            }
            E::Call(k) => {
                if self.func[*k].is_none() {
                    let f = &self.lir.funcs[*k];
                    for s in &f.body {
                        self.stmt(s);
                    }
                    self.func[*k] = self.expr(&f.result);
                }
                self.func[*k]
            }
            E::Float(_) | E::Apply(..) => {
                unreachable!("the HLS estimate reads the fixed-point lowering")
            }
        }
    }
    fn stmt(&mut self, s: &Stmt) {
        match s {
            Stmt::Comment(_) => {}
            Stmt::Let { dst, e } => self.local[*dst] = self.expr(e),
            Stmt::Call { dst, helper, args } => {
                let d = self.deps(&args.iter().collect::<Vec<_>>());
                let out = self.helper(*helper, args, d);
                for &k in dst {
                    self.local[k] = Some(out);
                }
            }
        }
    }
    fn arr(&self, name: &str) -> usize {
        self.helper_arrays
            .iter()
            .find(|(n, _)| n == name)
            .map(|x| x.1)
            .unwrap_or(0)
    }
    /// A helper as its graph (the C++ of `templates/hls/source.cpp`, operation for operation
    /// on its critical path; the products off it hang on their inputs).
    fn helper(&mut self, h: Helper, args: &[E], deps: Vec<usize>) -> usize {
        let p = |wa, wb, constant| Product {
            wa,
            wb,
            constant,
            helper: true,
        };
        match h {
            Helper::Trig16 => {
                let t = self.arr(crate::back::lir::TRIG16_ARRAY);
                let mut outs = vec![];
                for _ in 0..2 {
                    let a = self.node(Kind::Read(t), deps.clone());
                    let b = self.node(Kind::Read(t), deps.clone());
                    let d = self.node(Kind::Comb(add_ns(16)), vec![a, b]);
                    let m = self.product(p(11, 16, false), vec![d]);
                    outs.push(self.node(Kind::Comb(add_ns(32)), vec![m, a]));
                }
                self.node(Kind::Comb(0.0), outs)
            }
            Helper::Trig32 => {
                let t = self.arr(crate::back::lir::TRIG32_ARRAY);
                let k = self.node(Kind::Comb(add_ns(33)), deps.clone());
                let l = self.node(Kind::Comb(add_ns(34)), vec![k]);
                let c0 = self.node(Kind::Read(t), vec![k]);
                let s0 = self.node(Kind::Read(t), vec![k]);
                let x = self.product(p(27, 32, true), vec![l]);
                let x2 = self.product(p(28, 28, false), vec![x]);
                let x4 = self.product(p(25, 25, false), vec![x2]);
                let x4c = self.product(p(16, 29, true), vec![x4]);
                let a = self.node(Kind::Comb(add_ns(25)), vec![x2, x4c]);
                let x3 = self.product(p(28, 25, false), vec![x, x2]);
                let x3c = self.product(p(20, 31, true), vec![x3]);
                let b = self.node(Kind::Comb(add_ns(29)), vec![x, x3c]);
                let ca = self.product(p(32, 25, false), vec![c0, a]);
                let sb = self.product(p(32, 29, false), vec![s0, b]);
                let sa = self.product(p(32, 25, false), vec![s0, a]);
                let cb = self.product(p(32, 29, false), vec![c0, b]);
                let c = self.node(Kind::Comb(2.0 * add_ns(32)), vec![c0, ca, sb]);
                let s = self.node(Kind::Comb(2.0 * add_ns(32)), vec![s0, sa, cb]);
                self.node(Kind::Comb(0.0), vec![c, s])
            }
            Helper::Disk64 => {
                let seed = self.arr(crate::back::lir::RSQRT64_ARRAY);
                let rbits = match args.get(9) {
                    Some(E::Lit(v, _)) => bits((*v as i128, *v as i128), true),
                    _ => 63,
                };
                let rs = match args.get(10) {
                    Some(E::Lit(v, _)) => *v as u32,
                    _ => 32,
                };
                let wbits = (rs + 33).saturating_sub(rbits).clamp(1, 64);
                let xx = self.product(p(32, 32, false), deps.clone());
                let yy = self.product(p(32, 32, false), deps.clone());
                let sq = self.node(Kind::Comb(add_ns(64)), vec![xx, yy]);
                let cmp = self.node(Kind::Comb(add_ns(64)), vec![sq]);
                // rsqrt64: priority encoder, normalizing shift, seed lerp, two Newton steps
                let e = self.node(Kind::Comb(1.5), vec![sq]);
                let m = self.node(Kind::Comb(2.0 + add_ns(34)), vec![e]);
                let s0 = self.node(Kind::Read(seed), vec![m]);
                let s1 = self.node(Kind::Read(seed), vec![m]);
                let ds = self.node(Kind::Comb(add_ns(32)), vec![s0, s1]);
                let lerp = self.product(p(28, 28, false), vec![ds, m]);
                let mut y = self.node(Kind::Comb(add_ns(64)), vec![lerp, s0]);
                for _ in 0..2 {
                    let t = self.product(p(33, 33, false), vec![y]);
                    let u = self.product(p(34, 33, false), vec![m, t]);
                    let v = self.node(Kind::Comb(add_ns(35)), vec![u]);
                    y = self.product(p(33, 35, false), vec![y, v]);
                }
                let w = self.node(Kind::Comb(2.0), vec![y]);
                let rw = self.product(p(rbits, wbits, true), vec![w]);
                let sc = self.node(Kind::Comb(add_ns(64) + 0.4), vec![rw]);
                let ox = self.product(p(32, 32, false), vec![sc]);
                let oy = self.product(p(32, 32, false), vec![sc]);
                self.node(Kind::Comb(0.4), vec![ox, oy, cmp])
            }
            Helper::Disk => {
                let seed = self.arr(crate::back::lir::RSQRT_ARRAY);
                let m = self.node(Kind::Comb(add_ns(32) + 0.4), deps.clone());
                let e = self.node(Kind::Comb(1.5 + 2.0), vec![m]);
                let xx = self.product(p(17, 17, false), vec![e]);
                let yy = self.product(p(17, 17, false), vec![e]);
                let sq = self.node(Kind::Comb(add_ns(32)), vec![xx, yy]);
                let e2 = self.node(Kind::Comb(1.5 + 2.0), vec![sq]);
                let s0 = self.node(Kind::Read(seed), vec![e2]);
                let s1 = self.node(Kind::Read(seed), vec![e2]);
                let ds = self.node(Kind::Comb(add_ns(17)), vec![s0, s1]);
                let lerp = self.product(p(17, 11, false), vec![ds]);
                let y0 = self.node(Kind::Comb(add_ns(32)), vec![lerp, s0]);
                let t = self.product(p(18, 18, false), vec![y0]);
                let u = self.product(p(18, 18, false), vec![t]);
                let v = self.node(Kind::Comb(add_ns(19)), vec![u]);
                let y = self.product(p(18, 19, false), vec![y0, v]);
                let z = self.product(p(32, 32, true), vec![y]);
                let sc = self.node(Kind::Comb(2.0 + add_ns(32) + 0.8), vec![z]);
                let ox = self.product(p(17, 18, false), vec![z, e]);
                let oy = self.product(p(17, 18, false), vec![z, e]);
                self.node(Kind::Comb(2.0 + 0.4), vec![ox, oy, sc])
            }
            Helper::SinCos => unreachable!("the HLS estimate reads the fixed-point lowering"),
        }
    }
}

fn is_lit(e: &E) -> bool {
    match e {
        E::Lit(..) => true,
        E::Cast(_, a) => is_lit(a),
        _ => false,
    }
}

/// The schedule of one setting.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    pub setting: HlsSetting,
    /// Throughput: the II; area: `None` (not pipelined) or the II asked for.
    pub ii: Option<u32>,
    /// Area: the number of shared multipliers, and their DSP slices each.
    pub units: Vec<u32>,
    /// Area: DSP slices and latency with every multiplier of the widest product's size.
    pub widest: Option<(u32, u32)>,
    pub dsp: u32,
    pub bram18: u32,
    pub rom_luts: u32,
    /// Clocks from the inputs to the last output.
    pub latency: u32,
    pub storage: Vec<Storage>,
}

impl Setting {
    /// The latency in microseconds at `mhz`.
    pub fn latency_us(&self, mhz: f64) -> f64 {
        self.latency as f64 / mhz
    }
}

/// The estimate of both settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Estimate {
    pub prefix: String,
    pub part: String,
    pub clock_mhz: f64,
    /// Which of the two the spec selects.
    pub selected: HlsSetting,
    pub products: Vec<Product>,
    /// The longest chain of operations (products, additions, comparisons, reads) through
    /// the step, and the products on it.
    pub path_ops: u32,
    pub path_products: u32,
    pub throughput: Setting,
    pub area: Setting,
}

/// Reads per step of every array of the lowering.
pub fn reads(lir: &Lir) -> Vec<u32> {
    let mut n = vec![0u32; lir.arrays.len()];
    fn walk(e: &E, n: &mut [u32]) {
        if let E::Table(a, _) = e {
            n[*a] += 1;
        }
        for c in e.children() {
            walk(c, n)
        }
    }
    let mut stmts: Vec<&Stmt> = lir.body.iter().collect();
    for f in &lir.funcs {
        stmts.extend(f.body.iter());
        walk(&f.result, &mut n);
    }
    for s in stmts {
        match s {
            Stmt::Let { e, .. } => walk(e, &mut n),
            Stmt::Call { helper, args, .. } => {
                args.iter().for_each(|a| walk(a, &mut n));
                let name = helper.array();
                let per = if *helper == Helper::Trig16 { 4 } else { 2 };
                if let Some(k) = lir
                    .arrays
                    .iter()
                    .position(|a| a.table.is_none() && a.name == name)
                {
                    n[k] += per;
                }
            }
            Stmt::Comment(_) => {}
        }
    }
    for e in lir.outputs.iter().chain(&lir.next_state) {
        walk(e, &mut n);
    }
    n
}

fn graph(p: &Program, lir: &Lir) -> Graph {
    let r = Ranges::new(p, lir);
    let mut b = Builder {
        r: &r,
        lir,
        g: Graph {
            nodes: vec![],
            products: vec![],
        },
        local: vec![None; lir.locals.len()],
        func: vec![None; lir.funcs.len()],
        helper_arrays: lir
            .arrays
            .iter()
            .enumerate()
            .filter(|(_, a)| a.table.is_none())
            .map(|(k, a)| (a.name.clone(), k))
            .collect(),
    };
    for s in &lir.body {
        b.stmt(s);
    }
    let ends: Vec<usize> = lir
        .outputs
        .iter()
        .chain(&lir.next_state)
        .filter_map(|e| b.expr(e))
        .collect();
    b.node(Kind::Comb(0.0), ends);
    b.g
}

/// The longest chain, in operations (wiring excluded) and products.
fn path(g: &Graph) -> (u32, u32) {
    let mut ops = vec![0u32; g.nodes.len()];
    let mut muls = vec![0u32; g.nodes.len()];
    for (k, n) in g.nodes.iter().enumerate() {
        let own = match n.kind {
            Kind::Comb(ns) => u32::from(ns > 0.0),
            _ => 1,
        };
        let best = n.deps.iter().copied().max_by_key(|&d| (ops[d], muls[d]));
        ops[k] = own + best.map_or(0, |d| ops[d]);
        muls[k] = u32::from(matches!(n.kind, Kind::Mul(_))) + best.map_or(0, |d| muls[d]);
    }
    let last = g.nodes.len() - 1;
    (ops[last], muls[last])
}

/// List-schedule the graph at clock period `t` ns: `units` multipliers (DSP sizes, widest
/// first; empty: one per product), reads limited per array per clock (`ports`, 0: none).
/// Returns the clocks to the last result.
fn schedule(g: &Graph, t: f64, units: &[u32], storage: &[Storage]) -> u32 {
    let n = g.nodes.len();
    // priority: the longest remaining path (in nodes)
    let mut rest = vec![0u32; n];
    for k in (0..n).rev() {
        for &d in &g.nodes[k].deps {
            rest[d] = rest[d].max(rest[k] + 1);
        }
    }
    let mut done = vec![f64::NAN; n];
    let mut unit_busy: Vec<Vec<bool>> = vec![vec![]; units.len()];
    let mut port_busy: Vec<Vec<u32>> = vec![vec![]; storage.len()];
    let mut waiting: Vec<usize> = g.nodes.iter().map(|x| x.deps.len()).collect();
    let mut users: Vec<Vec<usize>> = vec![vec![]; n];
    for (k, x) in g.nodes.iter().enumerate() {
        for &d in &x.deps {
            users[d].push(k);
        }
    }
    // the ready nodes, highest priority first (then the lowest index)
    let mut ready_set: std::collections::BinaryHeap<(u32, std::cmp::Reverse<usize>)> = (0..n)
        .filter(|&k| waiting[k] == 0)
        .map(|k| (rest[k], std::cmp::Reverse(k)))
        .collect();
    let eps = 1e-9;
    while let Some((_, std::cmp::Reverse(k))) = ready_set.pop() {
        let ready = g.nodes[k]
            .deps
            .iter()
            .map(|&d| done[d])
            .fold(0.0f64, f64::max);
        let first = (ready / t - eps).ceil().max(0.0) as usize;
        done[k] = match g.nodes[k].kind {
            Kind::Comb(ns) => {
                let c = (ready / t - eps).floor().max(0.0);
                if ns > 0.0 && ready + ns > (c + 1.0) * t + eps && ns < t {
                    (c + 1.0) * t + ns
                } else {
                    ready + ns
                }
            }
            Kind::Mul(pk) => {
                let need = g.products[pk].dsp();
                let lat = (mul_ns(need) / (t - 0.5).max(0.5)).ceil().max(1.0);
                let mut c = first;
                if !units.is_empty() {
                    'find: loop {
                        // the narrowest free unit that is wide enough
                        let mut pick: Option<usize> = None;
                        for (u, &size) in units.iter().enumerate() {
                            let free = !unit_busy[u].get(c).copied().unwrap_or(false);
                            let narrower = match pick {
                                None => true,
                                Some(q) => units[q] > size,
                            };
                            if size >= need && free && narrower {
                                pick = Some(u);
                            }
                        }
                        if let Some(u) = pick {
                            if unit_busy[u].len() <= c {
                                unit_busy[u].resize(c + 1, false);
                            }
                            unit_busy[u][c] = true;
                            break 'find;
                        }
                        c += 1;
                    }
                }
                (c as f64 + lat) * t + 0.5
            }
            Kind::Read(a) => {
                let st = &storage[a];
                let mut c = first;
                if let StorageKind::Rom { ports, .. } = st.kind {
                    if !units.is_empty() {
                        loop {
                            if port_busy[a].len() <= c {
                                port_busy[a].resize(c + 1, 0);
                            }
                            if port_busy[a][c] < ports {
                                port_busy[a][c] += 1;
                                break;
                            }
                            c += 1;
                        }
                    }
                }
                match st.kind {
                    StorageKind::Rom { bram: true, .. } | StorageKind::Cyclic { .. } => {
                        (c as f64 + 1.0) * t + 1.0
                    }
                    _ => {
                        let s = if units.is_empty() {
                            ready
                        } else {
                            ready.max(c as f64 * t)
                        };
                        let cc = (s / t - eps).floor().max(0.0);
                        if s + 1.5 > (cc + 1.0) * t + eps {
                            (cc + 1.0) * t + 1.5
                        } else {
                            s + 1.5
                        }
                    }
                }
            }
        };
        for &u in &users[k] {
            waiting[u] -= 1;
            if waiting[u] == 0 {
                ready_set.push((rest[u], std::cmp::Reverse(u)));
            }
        }
    }
    let end = done.iter().copied().fold(0.0f64, f64::max);
    (end / t - eps).ceil().max(1.0) as u32
}

fn storages(lir: &Lir, names: &[String], setting: HlsSetting) -> Vec<Storage> {
    let rd = reads(lir);
    lir.arrays
        .iter()
        .enumerate()
        .map(|(k, a)| storage(&names[k], a, rd[k], setting))
        .collect()
}

/// Estimate both settings of `hls` for the lowered program. `names`: the arrays' C++ names.
pub fn estimate(p: &Program, lir: &Lir, names: &[String], hls: &Hls) -> Estimate {
    let g = graph(p, lir);
    let t = 1e3 / hls.clock_mhz;
    let (path_ops, path_products) = path(&g);
    let dsp_total: u32 = g.products.iter().map(|x| x.dsp()).sum();
    let st_t = storages(lir, names, HlsSetting::Throughput);
    let st_a = storages(lir, names, HlsSetting::Area);
    let sum = |s: &[Storage]| {
        (
            s.iter().map(|x| x.bram18).sum(),
            s.iter().map(|x| x.luts).sum(),
        )
    };
    let (bt, lt) = sum(&st_t);
    let (ba, la) = sum(&st_a);
    let lat_t = schedule(&g, t, &[], &st_t);
    let n_units = match hls.setting {
        HlsSetting::Area => hls.multipliers_max.unwrap_or(4),
        HlsSetting::Throughput => 4,
    }
    .max(1) as usize;
    // The multipliers' sizes: k of the widest product's size and the others of one smaller
    // size (every product needs a multiplier at least as wide); the fewest DSP slices, then
    // the shortest latency. `widest`: all of the widest size, for comparison.
    let mut classes: Vec<u32> = g.products.iter().map(|x| x.dsp()).collect();
    classes.sort_unstable();
    classes.dedup();
    let top = classes.last().copied().unwrap_or(0);
    let mut configs: Vec<Vec<u32>> = vec![];
    for k in 1..=n_units {
        for &c in &classes {
            if c < top || k == n_units {
                let mut u = vec![top; k];
                u.resize(n_units, c);
                if !configs.contains(&u) {
                    configs.push(u);
                }
            }
        }
    }
    if configs.is_empty() {
        configs.push(vec![0; n_units]);
    }
    let runs: Vec<(u32, u32, Vec<u32>)> = configs
        .into_iter()
        .map(|u| (u.iter().sum::<u32>(), schedule(&g, t, &u, &st_a), u))
        .collect();
    let widest = runs
        .iter()
        .find(|r| r.2.iter().all(|&x| x == top))
        .map(|r| (r.0, r.1))
        .unwrap_or((0, 0));
    let (_, lat_a, units) = runs
        .into_iter()
        .min_by_key(|r| (r.0, r.1))
        .expect("one configuration at least");
    let area_ii = match hls.setting {
        HlsSetting::Area => hls.ii,
        HlsSetting::Throughput => None,
    };
    Estimate {
        prefix: p.prefix.clone(),
        part: hls.part.clone(),
        clock_mhz: hls.clock_mhz,
        selected: hls.setting,
        products: g.products.clone(),
        path_ops,
        path_products,
        throughput: Setting {
            setting: HlsSetting::Throughput,
            ii: Some(match hls.setting {
                HlsSetting::Throughput => hls.ii.unwrap_or(1),
                HlsSetting::Area => 1,
            }),
            units: vec![],
            widest: None,
            dsp: dsp_total,
            bram18: bt,
            rom_luts: lt,
            latency: lat_t,
            storage: st_t,
        },
        area: Setting {
            setting: HlsSetting::Area,
            ii: area_ii,
            widest: Some(widest),
            dsp: units.iter().sum(),
            units,
            bram18: ba,
            rom_luts: la,
            latency: lat_a,
            storage: st_a,
        },
    }
}

impl Estimate {
    /// The one-line summary of a setting (for `pmsmc check`).
    pub fn line(&self, s: &Setting) -> String {
        let us = s.latency_us(self.clock_mhz);
        match s.setting {
            HlsSetting::Throughput => format!(
                "throughput (PIPELINE II={}): {} DSP48E2, {} BRAM18, {} LUTs of ROM; latency {} clocks = {:.2} us at {} MHz, a new sample every {} clock(s)",
                s.ii.unwrap_or(1),
                s.dsp,
                s.bram18,
                s.rom_luts,
                s.latency,
                us,
                self.clock_mhz,
                s.ii.unwrap_or(1)
            ),
            HlsSetting::Area => {
                let sizes: Vec<String> = s.units.iter().map(|u| u.to_string()).collect();
                format!(
                    "area (ALLOCATION mul limit={}{}): {} DSP48E2 ({} multipliers of {} slices), {} BRAM18, {} LUTs of ROM; latency {} clocks = {:.2} us at {} MHz",
                    s.units.len(),
                    match s.ii {
                        Some(ii) => format!(", PIPELINE II={ii}"),
                        None => ", not pipelined".to_string(),
                    },
                    s.dsp,
                    s.units.len(),
                    sizes.join("+"),
                    s.bram18,
                    s.rom_luts,
                    s.latency,
                    us,
                    self.clock_mhz
                )
            }
        }
    }

    /// Whether the area setting meets the goal (at most 4 DSP slices, latency under
    /// 2 us), as a sentence.
    pub fn area_goal(&self) -> String {
        let a = &self.area;
        let us = a.latency_us(self.clock_mhz);
        let dsp_ok = a.dsp <= 4;
        let lat_ok = us < 2.0;
        format!(
            "area goal (<= 4 DSP48E2, latency < 2 us): {} ({} DSP48E2, {:.2} us)",
            match (dsp_ok, lat_ok) {
                (true, true) => "met".to_string(),
                (false, true) => "not met: too many DSP slices".to_string(),
                (true, false) => "not met: too slow".to_string(),
                (false, false) => "not met: too many DSP slices and too slow".to_string(),
            },
            a.dsp,
            us
        )
    }

    /// The full report (the `<prefix>_estimate.txt` of the HLS folder).
    pub fn report(&self) -> String {
        let mut o = String::new();
        let _ = writeln!(
            o,
            "HLS estimates of {} from the IR (not from a synthesis tool): part {}, clock {} MHz; the spec selects the {} setting.\n",
            self.prefix,
            self.part,
            self.clock_mhz,
            match self.selected {
                HlsSetting::Throughput => "throughput",
                HlsSetting::Area => "area",
            }
        );
        let _ = writeln!(o, "{}", self.line(&self.throughput));
        let _ = writeln!(o, "{}", self.line(&self.area));
        if let Some((d, l)) = self.area.widest {
            let _ = writeln!(
                o,
                "  (area with all {} multipliers of the widest product's size: {d} DSP48E2, latency {l} clocks = {:.2} us)",
                self.area.units.len(),
                l as f64 / self.clock_mhz
            );
        }
        let _ = writeln!(o, "{}\n", self.area_goal());
        let n = self.products.len();
        let nh = self.products.iter().filter(|p| p.helper).count();
        let nc = self.products.iter().filter(|p| p.constant).count();
        let fabric = self.products.iter().filter(|p| p.dsp() == 0).count();
        let _ = writeln!(
            o,
            "products: {n} per step ({} in the step's statements, {nh} in the helpers; {nc} by a constant; {fabric} in fabric)",
            n - nh
        );
        let mut by: Vec<((u32, u32), u32, u32)> = vec![];
        for p in &self.products {
            let key = (p.wa.max(p.wb), p.wa.min(p.wb));
            match by.iter_mut().find(|x| x.0 == key) {
                Some(x) => x.1 += 1,
                None => by.push((key, 1, p.dsp())),
            }
        }
        by.sort_by_key(|x| std::cmp::Reverse(x.0));
        for ((a, b), count, d) in &by {
            let _ = writeln!(o, "  {count:4} x {a:2}x{b:<2} bits  {d} DSP48E2 each");
        }
        let _ = writeln!(
            o,
            "critical path: {} operations, {} of them products (additions, comparisons, selects, reads and products; shifts by constants and casts are wiring)\n",
            self.path_ops, self.path_products
        );
        for s in [&self.throughput, &self.area] {
            let _ = writeln!(
                o,
                "tables, {} setting:",
                if s.setting == HlsSetting::Throughput {
                    "throughput"
                } else {
                    "area"
                }
            );
            for t in &s.storage {
                let place = match t.kind {
                    StorageKind::Rom { ports, bram: true } => {
                        format!("ROM in BRAM18 ({ports} port(s)): {} BRAM18", t.bram18)
                    }
                    StorageKind::Rom { ports, bram: false } => {
                        format!("LUT-ROM ({ports} port(s)): {} LUTs", t.luts)
                    }
                    StorageKind::Complete => format!(
                        "partitioned completely (a LUT-ROM per read): {} LUTs",
                        t.luts
                    ),
                    StorageKind::Cyclic { factor } => {
                        format!("{factor} dual-port banks in BRAM18: {} BRAM18", t.bram18)
                    }
                };
                let _ = writeln!(
                    o,
                    "  {:<40} {:5} x {:2} bits = {:6} bits, {:2} reads per step: {place}",
                    t.name,
                    t.len,
                    t.width,
                    t.len as u64 * t.width as u64,
                    t.reads
                );
            }
        }
        let _ = writeln!(o, "\nThe model (compiler/src/back/hls/estimate.rs):");
        for l in [
            "- a product of wa x wb bits (the widths its operands' values need) takes DSP48E2 slices of 27x18 signed tiles, min(n(wa,27) n(wb,18), n(wa,18) n(wb,27)) with n(w,p) = 1 + ceil((w-p)/(p-1)) for w > p; one with an operand under 10 bits is built in fabric;",
            "- a table of more than 2048 bits is a ROM in BRAM18 (2 ports, 1 clock), a smaller one a LUT-ROM (width x ceil(len/64) LUTs per read port); in the throughput setting a table read more than twice per step is partitioned completely (or, above 1024 entries, into dual-port banks);",
            "- operations are chained within a clock (add of w bits 0.6 + 0.035 w ns, selects and clamps 0.4 and 0.8 ns more, a LUT-ROM 1.5 ns); products are registered (3 ns for one slice, 1.5 ns more per doubling), BRAM reads take one clock;",
            "- area: at most `multipliers_max` products start per clock, each on a multiplier at least as wide; the multipliers are sized (some of the widest product's size, the others of one smaller size) for the fewest DSP slices, then the shortest latency; a ROM serves two reads per clock.",
            "LUTs and flip-flops of the datapath are not estimated; the synthesis report (csynth) is the measurement.",
        ] {
            let _ = writeln!(o, "{l}");
        }
        o
    }
}
