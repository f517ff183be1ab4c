//! Verilog back end: a quantized [`Program`] as synthesizable Verilog-2005 (the subset Yosys
//! and Verilator both read), in two settings, with a Verilator testbench.
//!
//! Owns: the dataflow graph of the shared lowering ([`graph`], the helpers in
//! [`helpers`]), the two schedules ([`schedule`]), the Verilog text ([`print`]), the
//! Verilator testbench ([`bench`]) and the schedule report. Must not: re-derive formats or
//! constants (it reads [`crate::back::lir`] like every printing back end), or compute
//! expected values (the testbench replays [`crate::vectors`]).
//!
//! The modules of `<prefix>.v` (`docs/rtl.md` is the interface's reference):
//! - `<prefix>_area_core`: one step in `latency` clocks on at most `multipliers` shared
//!   signed multipliers of at most [`MUL_MAX_BITS`] bits a side (a wider product is split
//!   into partial products), every other operation in a clock of the schedule, the tables
//!   in block RAM; `start` is taken when `busy` is low, `done` pulses with the outputs and
//!   the next state; the state is an input port.
//! - `<prefix>_area`: the core with the state in registers, a synchronous reset to the
//!   spec's reset state, the state readable as output ports.
//! - `<prefix>_pipe`: the throughput setting, a pipeline taking a sample (inputs and state)
//!   every clock, `out_valid` `latency` clocks later; the caller holds the state.
//!
//! Every input, output and state port has the width of its API field (`I32` 32 bits, `I16`
//! 16, binary angles 32 unsigned), raw values in the formats of the C API.

mod bench;
pub mod graph;
mod helpers;
mod print;
pub mod schedule;

use std::fmt::Write;

use crate::back::namer::Namer;
use crate::back::writer::Base;
use crate::error::{Diagnostic, Result};
use crate::ir::Program;
use crate::vectors::{Kind, Vectors};
use graph::{Graph, Op};

/// The widest operand (signed bits) of a multiplier: 35 = 17 + 18, two signed 18-bit DSP
/// tiles (ECP5 MULT18X18D) or a 25x18 DSP48 pair a side.
pub const MUL_MAX_BITS: u32 = 35;
/// Shared multipliers of the area setting when the spec names none.
pub const DEFAULT_MULTIPLIERS: u32 = 4;

/// What the Verilog back end can be asked to do differently.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Options {
    /// Symbol and file prefix; `None` uses the program's own.
    pub prefix: Option<String>,
    /// Shared multipliers of the area setting; `None`: [`DEFAULT_MULTIPLIERS`].
    pub multipliers: Option<u32>,
}

/// The module names.
pub(crate) struct Modules {
    pub core: String,
    pub top: String,
    pub pipe: String,
    pub tb: String,
}

/// The graph with everything the printer names: ports, nodes, registers, ROMs.
pub(crate) struct Design {
    pub pf: String,
    pub modules: Modules,
    pub ins: Vec<String>,
    pub ins_r: Vec<String>,
    pub sts: Vec<String>,
    pub sts_r: Vec<String>,
    pub outs: Vec<String>,
    pub nxs: Vec<String>,
    /// The area top's state registers (output ports).
    pub states: Vec<String>,
    pub in_notes: Vec<String>,
    pub out_notes: Vec<String>,
    pub st_notes: Vec<String>,
    /// Per state: the raw reset value and its note.
    pub resets: Vec<(i64, String)>,
    /// Per node: its wire.
    pub nodes: Vec<String>,
    /// Per product, table read and held value: its register (area).
    pub q: Vec<String>,
    /// Per node: its pipeline registers by stage (`(stage, name)`).
    pub stages: Vec<Vec<(u32, String)>>,
    pub arrays: Vec<String>,
    /// Per array: the names of its copies in the area core (two reads each: a block RAM's
    /// ports).
    pub rom_copies: Vec<Vec<String>>,
    /// Per table read node: its copy of the array (area core).
    pub rom_copy: Vec<usize>,
    pub array_notes: Vec<String>,
    pub lir_arrays: Vec<crate::back::lir::Array>,
}

impl Design {
    pub fn stage_name(&self, k: usize, t: u32) -> String {
        self.stages[k]
            .iter()
            .find(|x| x.0 == t)
            .map(|x| x.1.clone())
            .unwrap_or_else(|| format!("missing_stage_{k}_{t}"))
    }
}

/// Everything of one program: the lowering's graph, the schedules, the names.
pub(crate) struct Rtl<'p> {
    pub p: &'p Program,
    pub g: Graph,
    pub area: schedule::Area,
    pub pipe: schedule::Pipe,
    pub d: Design,
}

/// The names the printer spells itself.
const FIXED: &[&str] = &[
    "clk",
    "rst",
    "start",
    "busy",
    "done",
    "cyc",
    "valid",
    "in_valid",
    "out_valid",
    "core",
    "dut",
    "x",
    "i",
];

impl<'p> Rtl<'p> {
    pub fn new(p: &'p Program, opts: &Options) -> Result<Rtl<'p>> {
        let lir = crate::back::lir::lower(p)?;
        let multipliers = opts.multipliers.unwrap_or(DEFAULT_MULTIPLIERS).max(1);
        let g = graph::build(p, &lir)?;
        let g = graph::split_products(&g, MUL_MAX_BITS);
        let area = schedule::area(&g, multipliers as usize);
        let pipe = schedule::pipe(&g);
        let mut namer = Namer::verilog();
        for f in FIXED {
            namer.reserve(f);
        }
        for u in 0..area.units.len() {
            for s in ["a", "b", "p"] {
                namer.reserve(&format!("mul{u}_{s}"));
            }
        }
        let b = Base::new(
            p,
            lir,
            opts.prefix.as_deref(),
            namer,
            (&[], &[&["area_core", "area", "pipe", "tb"]]),
            "Verilog back end",
        )?;
        let pf = b.pf.clone();
        let mut nm = b.namer.clone();
        for w in [32u32, 64, 34, 16, 8] {
            nm.reserve(&format!("pmsmc_log2_{w}"));
        }
        let modules = Modules {
            core: format!("{pf}_area_core"),
            top: format!("{pf}_area"),
            pipe: format!("{pf}_pipe"),
            tb: format!("{pf}_tb"),
        };
        let [fi, fo, fs] = b.ports();
        let ins: Vec<String> = fi
            .iter()
            .map(|f| nm.call(&format!("in_{}", f.name)))
            .collect();
        let sts: Vec<String> = fs
            .iter()
            .map(|f| nm.call(&format!("st_{}", f.name)))
            .collect();
        let outs: Vec<String> = fo
            .iter()
            .map(|f| nm.call(&format!("out_{}", f.name)))
            .collect();
        let nxs: Vec<String> = fs
            .iter()
            .map(|f| nm.call(&format!("nx_{}", f.name)))
            .collect();
        let states: Vec<String> = fs
            .iter()
            .map(|f| nm.call(&format!("state_{}", f.name)))
            .collect();
        let in_notes = fi.iter().map(|f| f.comment(p, f.doc)).collect();
        let out_notes = fo.iter().map(|f| f.comment(p, f.doc)).collect();
        let st_notes = fs.iter().map(|f| f.comment(p, f.doc)).collect();
        let resets = b.resets().into_iter().map(|r| (r.raw, r.note)).collect();
        let arrays: Vec<String> = b
            .lir
            .arrays
            .iter()
            .map(|a| nm.call(&format!("tab_{}", a.name)))
            .collect();
        let array_notes = b
            .lir
            .arrays
            .iter()
            .map(|a| match a.table {
                Some(t) => format!(
                    "{} ({} x {} bits): {}",
                    p.tables[t].name,
                    a.values.len(),
                    a.elem.bits(),
                    crate::back::table_comment(p, &p.tables[t], a.part).replace('\n', " ")
                ),
                None => format!(
                    "{} ({} x {} bits): the contract's fixed table",
                    a.name,
                    a.values.len(),
                    a.elem.bits()
                ),
            })
            .collect();
        let nodes: Vec<String> = g
            .nodes
            .iter()
            .enumerate()
            .map(|(k, n)| match &n.label {
                Some(l) => nm.call(l),
                None => nm.call(&format!("t{k}")),
            })
            .collect();
        let ins_r = ins.iter().map(|x| nm.call(&format!("{x}_r"))).collect();
        let sts_r = sts.iter().map(|x| nm.call(&format!("{x}_r"))).collect();
        let q = g
            .nodes
            .iter()
            .enumerate()
            .map(|(k, n)| match n.op {
                Op::Mul { .. } | Op::Rom { .. } => nm.call(&format!("{}_q", nodes[k])),
                _ if area.held[k] => nm.call(&format!("{}_h", nodes[k])),
                _ => String::new(),
            })
            .collect();
        let stages = stage_names(&g, &pipe, &nodes, &mut nm);
        let mut reads = vec![0usize; arrays.len()];
        let mut rom_copy = vec![0usize; g.nodes.len()];
        for (k, n) in g.nodes.iter().enumerate() {
            if let Op::Rom { arr, .. } = n.op {
                rom_copy[k] = reads[arr] / 2;
                reads[arr] += 1;
            }
        }
        let rom_copies = arrays
            .iter()
            .zip(&reads)
            .map(|(a, &r)| {
                (0..r.div_ceil(2).max(1))
                    .map(|j| {
                        if j == 0 {
                            a.clone()
                        } else {
                            nm.call(&format!("{a}_copy{j}"))
                        }
                    })
                    .collect()
            })
            .collect();
        let d = Design {
            pf,
            modules,
            ins,
            ins_r,
            sts,
            sts_r,
            outs,
            nxs,
            states,
            in_notes,
            out_notes,
            st_notes,
            resets,
            nodes,
            q,
            stages,
            arrays,
            rom_copies,
            rom_copy,
            array_notes,
            lir_arrays: b.lir.arrays.clone(),
        };
        Ok(Rtl {
            p,
            g,
            area,
            pipe,
            d,
        })
    }

    /// The schedule report (`<prefix>_schedule.txt`).
    pub fn report(&self) -> String {
        let mut o = String::new();
        let g = &self.g;
        let prods = g.products();
        let _ = writeln!(
            o,
            "RTL schedules of {} ({} nodes, {} products after splitting those wider than {b} x {b} bits)\n",
            self.p.prefix,
            g.nodes.len(),
            prods.len(),
            b = MUL_MAX_BITS
        );
        let a = &self.area;
        let _ = writeln!(
            o,
            "area ({}): {} shared multiplier(s), {} clocks of products, latency {} clocks from the accepted start to done (a new start every {} clocks)",
            self.d.modules.top,
            a.units.len(),
            a.cycles,
            a.latency,
            a.latency + 1
        );
        for (u, unit) in a.units.iter().enumerate() {
            let _ = writeln!(
                o,
                "  multiplier {u}: {} x {} bits signed, {} products",
                unit.wa,
                unit.wb,
                unit.slots.len()
            );
        }
        let _ = writeln!(o, "  clock: the product each multiplier starts");
        let mut by: Vec<Vec<String>> = vec![vec!["-".into(); a.units.len()]; a.cycles as usize];
        for (u, unit) in a.units.iter().enumerate() {
            for &(c, p) in &unit.slots {
                if let Op::Mul { wa, wb, .. } = g.nodes[p].op {
                    by[c as usize][u] = format!("{} ({}x{})", self.d.nodes[p], wa, wb);
                }
            }
        }
        for (c, row) in by.iter().enumerate() {
            let _ = writeln!(o, "  {c:4}: {}", row.join(" | "));
        }
        let pp = &self.pipe;
        let _ = writeln!(
            o,
            "\nthroughput ({}): a sample per clock, {} stages, latency {} clocks; {} multipliers (one per product), stages cut at {} ns of the delay model",
            self.d.modules.pipe,
            pp.last + 1,
            pp.latency,
            prods.len(),
            schedule::STAGE_NS
        );
        o
    }
}

/// The pipeline registers' names.
fn stage_names(
    g: &Graph,
    pipe: &schedule::Pipe,
    nodes: &[String],
    nm: &mut Namer,
) -> Vec<Vec<(u32, String)>> {
    let n = g.nodes.len();
    let mut last_use = vec![None::<u32>; n];
    for k in 0..n {
        for a in g.nodes[k].op.deps() {
            let st = pipe.stage[k];
            last_use[a] = Some(last_use[a].map_or(st, |x: u32| x.max(st)));
        }
    }
    for &r in g.outputs.iter().chain(&g.next_state) {
        last_use[r] = Some(last_use[r].map_or(pipe.last, |x| x.max(pipe.last)));
    }
    (0..n)
        .map(|k| match last_use[k] {
            Some(lu) if !matches!(g.nodes[k].op, Op::Const(_)) => ((pipe.stage[k] + 1)..=lu)
                .map(|t| (t, nm.call(&format!("{}_s{t}", nodes[k]))))
                .collect(),
            _ => vec![],
        })
        .collect()
}

/// The emitted files of `p`: `<prefix>.v` (the three modules), `<prefix>_fpga.v` (the
/// place-and-route shells), `<prefix>_tb.v` and `tb_<prefix>.cpp` (the Verilator
/// testbench), `<prefix>_schedule.txt`.
pub fn write(p: &Program, opts: &Options) -> Result<Vec<(String, String)>> {
    let r = Rtl::new(p, opts)?;
    let pf = r.d.pf.clone();
    let mut v = banner(&r, &format!("{pf}.v"));
    v.push_str("`default_nettype none\n\n");
    v.push_str(&print::core_area(&r.g, &r.d, &r.area));
    v.push('\n');
    v.push_str(&print::top_area(&r.g, &r.d, &r.area));
    v.push('\n');
    v.push_str(&print::pipe(&r.g, &r.d, &r.pipe));
    v.push_str("\n`default_nettype wire\n");
    let mut tbv = banner(&r, &format!("{pf}_tb.v"));
    tbv.push_str(&bench::wrapper(&r));
    let cpp = bench::testbench(&r);
    let mut shells = banner(&r, &format!("{pf}_fpga.v"));
    shells.push_str(&bench::shells(&r));
    Ok(vec![
        (format!("{pf}.v"), v),
        (format!("{pf}_fpga.v"), shells),
        (format!("{pf}_tb.v"), tbv),
        (format!("tb_{pf}.cpp"), cpp),
        (format!("{pf}_schedule.txt"), r.report()),
    ])
}

fn banner(r: &Rtl, file: &str) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "// {file}: {}, Verilog-2005 (Yosys, Verilator).",
        r.p.name
    );
    let _ = writeln!(
        o,
        "// Generated by pmsmc {}. Do not edit: change the spec and regenerate.",
        env!("CARGO_PKG_VERSION")
    );
    for l in &r.p.provenance {
        let _ = writeln!(o, "// {l}");
    }
    let _ = writeln!(
        o,
        "// The numeric contract's fixed point (docs/numeric-contract.md), bit-exact against the interpreter; interface: docs/rtl.md.\n// area: {} multiplier(s), latency {} clocks; throughput: a sample per clock, latency {} clocks.\n",
        r.area.units.len(),
        r.area.latency,
        r.pipe.latency
    );
    o
}

/// The latencies and multipliers of both settings (for `pmsmc check`).
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub multipliers: Vec<(u32, u32)>,
    pub area_latency: u32,
    pub pipe_latency: u32,
    pub products: usize,
}

/// The schedules' summary of `p`.
pub fn summary(p: &Program, opts: &Options) -> Result<Summary> {
    let r = Rtl::new(p, opts)?;
    Ok(Summary {
        multipliers: r.area.units.iter().map(|u| (u.wa, u.wb)).collect(),
        area_latency: r.area.latency,
        pipe_latency: r.pipe.latency,
        products: r.g.products().len(),
    })
}

/// The whole folder: [`write`] and the two vector files the testbench replays.
pub fn folder(
    p: &Program,
    opts: &Options,
    vectors: &Vectors,
    trace: &Vectors,
) -> Result<Vec<(String, String)>> {
    if vectors.kind != Kind::Random || trace.kind != Kind::Trace {
        return Err(Diagnostic::internal(
            "Verilog back end: the vectors are of the wrong kind",
        ));
    }
    let mut files = write(p, opts)?;
    files.push((
        crate::vectors::harness::names(p, Kind::Random).data,
        vectors.to_text(p),
    ));
    files.push((
        crate::vectors::harness::names(p, Kind::Trace).data,
        trace.to_text(p),
    ));
    Ok(files)
}

/// The graph of `p` (for tests: [`graph::Graph::eval`] against the interpreter).
pub fn graph_of(p: &Program) -> Result<(Graph, Vec<Vec<i64>>)> {
    let lir = crate::back::lir::lower(p)?;
    let g = graph::build(p, &lir)?;
    let g = graph::split_products(&g, MUL_MAX_BITS);
    Ok((g, lir.arrays.iter().map(|a| a.values.clone()).collect()))
}
