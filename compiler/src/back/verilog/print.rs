//! The Verilog-2005 text of the graph: the expressions of its nodes, the ROMs, and the three
//! modules (the area core, the area top with the state in registers, the pipeline).
//!
//! Owns: the spelling of every [`Op`] as a continuous assignment of explicit width (every
//! operand extended or cut to the width the op is defined at, so no Verilog sizing or
//! signedness rule decides a bit), the modules' ports and handshakes. Must not: decide a
//! width, a clock or a stage (the graph and the schedules do).

use std::fmt::Write;

use super::graph::{Cmp, Graph, Op, N};
use super::schedule::{Area, Pipe};
use super::Design;

/// Tables of more bits than this are asked for in block RAM (`rom_style`) in the area core;
/// Yosys keeps smaller ones, and by its own cost model some larger ones, in LUTs.
pub const BLOCK_MIN_BITS: u64 = 1024;

/// A literal of `w` bits holding `v` modulo `2^w`.
pub fn lit(v: i128, w: u32) -> String {
    let m = if w >= 128 {
        v as u128
    } else {
        (v as u128) & ((1u128 << w) - 1)
    };
    format!("{w}'h{m:x}")
}

/// `x` (a name of `wx` bits, `signed`) extended or cut to `w` bits.
pub fn ext(x: &str, wx: u32, signed: bool, w: u32) -> String {
    if wx == w {
        x.to_string()
    } else if wx > w {
        if w == 1 {
            format!("{x}[0]")
        } else {
            format!("{x}[{}:0]", w - 1)
        }
    } else if signed {
        if wx == 1 {
            format!("{{{{{}{{{x}[0]}}}}, {x}}}", w - wx)
        } else {
            format!("{{{{{}{{{x}[{}]}}}}, {x}}}", w - wx, wx - 1)
        }
    } else {
        format!("{{{}'b0, {x}}}", w - wx)
    }
}

/// The right-hand side of node `k`, its operands named by `r`.
pub fn rhs(g: &Graph, d: &Design, k: N, r: &dyn Fn(N) -> String) -> String {
    let n = &g.nodes[k];
    let w = n.w;
    let e = |a: N, to: u32| ext(&r(a), g.nodes[a].w, g.nodes[a].signed, to);
    let sgn = |a: N, to: u32| format!("$signed({})", e(a, to));
    match n.op {
        Op::Input(_) | Op::State(_) => r(k),
        Op::Const(v) => lit(v, w),
        Op::Add(a, b) => format!("{} + {}", e(a, w), e(b, w)),
        Op::Sub(a, b) => format!("{} - {}", e(a, w), e(b, w)),
        Op::Neg(a) => format!("-{}", e(a, w)),
        Op::Mul { a, b, wa, wb } => format!("{} * {}", sgn(a, wa), sgn(b, wb)),
        Op::Shr(a, _) | Op::ShrV(a, _) if g.nodes[a].signed => {
            let wx = g.nodes[a].w.max(w);
            let amount = match n.op {
                Op::ShrV(_, b) => r(b),
                _ => s_of(&n.op).to_string(),
            };
            format!("{} >>> {amount}", sgn(a, wx))
        }
        Op::Shr(a, s) => format!("{} >> {s}", e(a, g.nodes[a].w.max(w))),
        Op::ShrV(a, b) => format!("{} >> {}", e(a, g.nodes[a].w.max(w)), r(b)),
        Op::Shl(a, s) => format!("{} << {s}", e(a, w)),
        Op::ShlV(a, b) => format!("{} << {}", e(a, w), r(b)),
        Op::And(a, m) => format!("{} & {}", e(a, w), lit(m, w)),
        Op::Or(a, b) => format!("{} | {}", e(a, w), e(b, w)),
        Op::Clamp(a, lo, hi) => {
            let wc = g.nodes[a]
                .w
                .max(super::graph::const_bits(lo))
                .max(super::graph::const_bits(hi))
                + 1;
            let x = sgn(a, wc);
            format!(
                "({x} < $signed({})) ? {} : (({x} > $signed({})) ? {} : {})",
                lit(lo, wc),
                lit(lo, w),
                lit(hi, wc),
                lit(hi, w),
                e(a, w)
            )
        }
        Op::Select { cmp, a, b, t, o } => {
            let wc = g.nodes[a].w.max(g.nodes[b].w) + 1;
            let op = match cmp {
                Cmp::Gt => ">",
                Cmp::Le => "<=",
                Cmp::Eq => "==",
                Cmp::Ne => "!=",
                Cmp::Lt => "<",
                Cmp::Ge => ">=",
            };
            format!(
                "({} {op} {}) ? {} : {}",
                sgn(a, wc),
                sgn(b, wc),
                e(t, w),
                e(o, w)
            )
        }
        Op::Rom { arr, .. } => format!("{}[{}]", d.arrays[arr], rom_index(g, d, k, r)),
        Op::Resize(a) => e(a, w),
        Op::Log2(a) => format!("{}({})", log2_name(g.nodes[a].w), r(a)),
    }
}

/// The address of table read `k`: its index in the bits the table's length needs (a value
/// beyond it only in a branch a select drops).
fn rom_index(g: &Graph, d: &Design, k: N, r: &dyn Fn(N) -> String) -> String {
    let Op::Rom { arr, idx } = g.nodes[k].op else {
        return r(k);
    };
    let len = d.lir_arrays[arr].values.len().max(2) as u64;
    let ib = 64 - (len - 1).leading_zeros();
    let (wi, si) = (g.nodes[idx].w, g.nodes[idx].signed);
    ext(&r(idx), wi, si && wi < ib, ib)
}

fn s_of(op: &Op) -> u32 {
    match op {
        Op::Shr(_, s) => *s,
        _ => 0,
    }
}

fn log2_name(w: u32) -> String {
    format!("pmsmc_log2_{w}")
}

/// `[w-1:0]` (empty for one bit).
pub fn range(w: u32) -> String {
    if w == 1 {
        String::new()
    } else {
        format!("[{}:0] ", w - 1)
    }
}

/// The functions and ROMs a module of `g` declares (`copies`: per array, the names of its
/// copies, each declared; `None`: one per array under its own name).
fn preamble(o: &mut String, g: &Graph, d: &Design, copies: Option<&[Vec<String>]>) {
    let mut log2: Vec<u32> = g
        .nodes
        .iter()
        .filter_map(|n| match n.op {
            Op::Log2(a) => Some(g.nodes[a].w),
            _ => None,
        })
        .collect();
    log2.sort_unstable();
    log2.dedup();
    for w in log2 {
        let f = log2_name(w);
        let _ = writeln!(
            o,
            "    // floor(log2 x) of x > 0 (a priority encoder; 0 for x = 0)\n    function [7:0] {f};\n        input [{}:0] x;\n        integer i;\n        begin\n            {f} = 8'd0;\n            for (i = 0; i < {w}; i = i + 1)\n                if (x[i]) {f} = i[7:0];\n        end\n    endfunction\n",
            w - 1
        );
    }
    let mut used = vec![false; d.arrays.len()];
    for n in &g.nodes {
        if let Op::Rom { arr, .. } = n.op {
            used[arr] = true;
        }
    }
    for (k, a) in d.lir_arrays.iter().enumerate() {
        if !used[k] {
            continue;
        }
        let w = a.elem.bits();
        let names = match copies {
            Some(c) => c[k].clone(),
            None => vec![d.arrays[k].clone()],
        };
        for (j, name) in names.iter().enumerate() {
            if j == 0 {
                let _ = writeln!(o, "    // {}", d.array_notes[k]);
            } else {
                let _ = writeln!(
                    o,
                    "    // the same values (a copy for two more reads: a block RAM serves two)"
                );
            }
            // read synchronously (the area core): block RAM, unless it is a few LUTs
            let attr = if copies.is_some() && a.values.len() as u64 * w as u64 > BLOCK_MIN_BITS {
                "(* rom_style = \"block\" *) "
            } else {
                ""
            };
            let _ = writeln!(
                o,
                "    {attr}reg {}{name} [0:{}];\n    initial begin",
                range(w),
                a.values.len() - 1
            );
            for (i, v) in a.values.iter().enumerate() {
                let _ = writeln!(o, "        {name}[{i}] = {}; // {v}", lit(*v as i128, w));
            }
            let _ = writeln!(o, "    end\n");
        }
    }
}

fn port(o: &mut Vec<String>, dir: &str, w: u32, name: &str, note: &str) {
    o.push(format!("    {dir} {}{name}, // {note}", range(w)));
}

/// The port list text (the last comma removed).
fn ports_text(mut lines: Vec<String>) -> String {
    if let Some(last) = lines.last_mut() {
        if let Some(i) = last.find(", //") {
            last.replace_range(i..i + 1, "");
        }
    }
    lines.join("\n")
}

/// The area core: `start` / `busy` / `done`, the state as input ports, the outputs and the
/// next state registered at `done`.
pub fn core_area(g: &Graph, d: &Design, s: &Area) -> String {
    let mut o = String::new();
    core_ports(&mut o, g, d, s);
    preamble(&mut o, g, d, Some(&d.rom_copies));
    let cw = super::graph::const_bits(s.last as i128 + 1);
    let _ = writeln!(
        o,
        "    // the clock of the step: 0..{} (outputs and next state at the end of {})\n    reg {}cyc;",
        s.last,
        s.last,
        range(cw)
    );
    for (k, &(w, _)) in g.inputs.iter().enumerate() {
        let _ = writeln!(o, "    reg {}{};", range(w), d.ins_r[k]);
    }
    for (k, &(w, _)) in g.states.iter().enumerate() {
        let _ = writeln!(o, "    reg {}{};", range(w), d.sts_r[k]);
    }
    let r = |k: N, x: u32| area_name(g, d, s, k, x);
    core_units(&mut o, g, d, s, cw, &r);
    core_nodes(&mut o, g, d, s, cw, &r);
    core_sequence(&mut o, g, d, s, cw, &r);
    o
}

/// Node `k`'s name as read in clock `x`.
fn area_name(g: &Graph, d: &Design, s: &Area, k: N, x: u32) -> String {
    match g.nodes[k].op {
        Op::Input(i) => d.ins_r[i].clone(),
        Op::State(i) => d.sts_r[i].clone(),
        _ if s.reg(g, k, x) => d.q[k].clone(),
        _ => d.nodes[k].clone(),
    }
}

fn core_ports(o: &mut String, g: &Graph, d: &Design, s: &Area) {
    let m = &d.modules.core;
    let _ = writeln!(o, "module {m} (");
    let mut ps = vec![
        "    input wire clk,".to_string(),
        "    input wire rst, // synchronous, active high: idle, outputs 0".to_string(),
        "    input wire start, // taken when busy is low: the inputs and the state are sampled"
            .to_string(),
    ];
    for (k, &(w, _)) in g.inputs.iter().enumerate() {
        port(&mut ps, "input wire", w, &d.ins[k], &d.in_notes[k]);
    }
    for (k, &(w, _)) in g.states.iter().enumerate() {
        port(&mut ps, "input wire", w, &d.sts[k], &d.st_notes[k]);
    }
    ps.push("    output reg busy, // high from the accepted start until done".into());
    ps.push(format!(
        "    output reg done, // one clock, {} clocks after the accepted start: outputs and next state valid (held until the next done)",
        s.latency
    ));
    for (k, &o_) in g.outputs.iter().enumerate() {
        port(
            &mut ps,
            "output reg",
            g.nodes[o_].w,
            &d.outs[k],
            &d.out_notes[k],
        );
    }
    for (k, &n) in g.next_state.iter().enumerate() {
        port(
            &mut ps,
            "output reg",
            g.nodes[n].w,
            &d.nxs[k],
            &d.st_notes[k],
        );
    }
    let _ = writeln!(o, "{}\n);", ports_text(ps));
}

/// The shared multipliers: input registers loaded through a multiplexer by clock, the
/// product of the registers.
fn core_units(
    o: &mut String,
    g: &Graph,
    d: &Design,
    s: &Area,
    cw: u32,
    r: &dyn Fn(N, u32) -> String,
) {
    for (u, unit) in s.units.iter().enumerate() {
        let _ = writeln!(
            o,
            "\n    // multiplier {u}: {} x {} bits signed, {} products; operands loaded at the end of their clock, the product registered at the end of the next",
            unit.wa,
            unit.wb,
            unit.slots.len()
        );
        let _ = writeln!(
            o,
            "    reg {}mul{u}_a;\n    reg {}mul{u}_b;\n    wire {}mul{u}_p = $signed(mul{u}_a) * $signed(mul{u}_b);",
            range(unit.wa),
            range(unit.wb),
            range(unit.wa + unit.wb)
        );
        let _ = writeln!(
            o,
            "    always @(posedge clk) begin\n        if (busy) begin\n            case (cyc)"
        );
        for &(c, p) in &unit.slots {
            let Op::Mul { a, b, wa, wb } = g.nodes[p].op else {
                continue;
            };
            let (a, b, wa, wb) = if s.slot[p].is_some_and(|x| x.2) {
                (b, a, wb, wa)
            } else {
                (a, b, wa, wb)
            };
            let ea = operand(&r(a, c), g.nodes[a].w, g.nodes[a].signed, wa, unit.wa);
            let eb = operand(&r(b, c), g.nodes[b].w, g.nodes[b].signed, wb, unit.wb);
            let _ = writeln!(
                o,
                "                {}: begin mul{u}_a <= {ea}; mul{u}_b <= {eb}; end // {}",
                lit(c as i128, cw),
                d.nodes[p]
            );
        }
        let _ = writeln!(
            o,
            "                default: begin end\n            endcase\n        end\n    end"
        );
    }
}

/// The nodes: a wire per combinational node, a register per product, table read and held
/// value, each loaded in its clock.
fn core_nodes(
    o: &mut String,
    g: &Graph,
    d: &Design,
    s: &Area,
    cw: u32,
    r: &dyn Fn(N, u32) -> String,
) {
    let _ = writeln!(o);
    let mut loads: Vec<Vec<String>> = vec![vec![]; s.last as usize + 1];
    for (k, n) in g.nodes.iter().enumerate() {
        let c = s.clock[k];
        match n.op {
            Op::Input(_) | Op::State(_) => {}
            Op::Mul { .. } => {
                let Some((_, u, _)) = s.slot[k] else { continue };
                // the unit's product holds the value (at least the product's `wa + wb` bits)
                let uw = s.units[u].wa + s.units[u].wb;
                let _ = writeln!(o, "    reg {}{}; // clock {c}", range(n.w), d.q[k]);
                loads[c as usize].push(format!(
                    "{} <= {};",
                    d.q[k],
                    ext(&format!("mul{u}_p"), uw, true, n.w)
                ));
            }
            Op::Rom { arr, .. } => {
                // a synchronous read in its own process (block RAM), of its copy of the array
                let read = format!(
                    "{}[{}]",
                    d.rom_copies[arr][d.rom_copy[k]],
                    rom_index(g, d, k, &|a| r(a, c))
                );
                let _ = writeln!(
                    o,
                    "    reg {}{}; // clock {c}\n    always @(posedge clk) begin\n        if (busy && cyc == {}) {} <= {};\n    end",
                    range(n.w),
                    d.q[k],
                    lit(c as i128, cw),
                    d.q[k],
                    read
                );
            }
            _ => {
                let _ = writeln!(
                    o,
                    "    wire {}{} = {}; // clock {c}",
                    range(n.w),
                    d.nodes[k],
                    rhs(g, d, k, &|a| r(a, c))
                );
                if s.held[k] {
                    let _ = writeln!(o, "    reg {}{};", range(n.w), d.q[k]);
                    loads[c as usize].push(format!("{} <= {};", d.q[k], d.nodes[k]));
                }
            }
        }
    }
    let _ = writeln!(
        o,
        "\n    always @(posedge clk) begin\n        if (busy) begin\n            case (cyc)"
    );
    for (c, list) in loads.iter().enumerate() {
        if list.is_empty() {
            continue;
        }
        let _ = writeln!(o, "                {}: begin", lit(c as i128, cw));
        for l in list {
            let _ = writeln!(o, "                    {l}");
        }
        let _ = writeln!(o, "                end");
    }
    let _ = writeln!(
        o,
        "                default: begin end\n            endcase\n        end\n    end"
    );
}

/// The handshake: the inputs and the state sampled at the start, the clock counter, the
/// outputs and the next state registered in the last clock.
fn core_sequence(
    o: &mut String,
    g: &Graph,
    d: &Design,
    s: &Area,
    cw: u32,
    r: &dyn Fn(N, u32) -> String,
) {
    let _ = writeln!(
        o,
        "\n    always @(posedge clk) begin\n        if (rst) begin\n            busy <= 1'b0;\n            done <= 1'b0;\n            cyc <= {};",
        lit(0, cw)
    );
    for (k, &o_) in g.outputs.iter().enumerate() {
        let _ = writeln!(o, "            {} <= {};", d.outs[k], lit(0, g.nodes[o_].w));
    }
    for (k, &n) in g.next_state.iter().enumerate() {
        let _ = writeln!(o, "            {} <= {};", d.nxs[k], lit(0, g.nodes[n].w));
    }
    let _ = writeln!(
        o,
        "        end else if (!busy) begin\n            done <= 1'b0;\n            if (start) begin\n                busy <= 1'b1;\n                cyc <= {};",
        lit(0, cw)
    );
    for k in 0..g.inputs.len() {
        let _ = writeln!(o, "                {} <= {};", d.ins_r[k], d.ins[k]);
    }
    for k in 0..g.states.len() {
        let _ = writeln!(o, "                {} <= {};", d.sts_r[k], d.sts[k]);
    }
    let _ = writeln!(
        o,
        "            end\n        end else begin\n            cyc <= cyc + {};\n            if (cyc == {}) begin\n                busy <= 1'b0;\n                done <= 1'b1;",
        lit(1, cw),
        lit(s.last as i128, cw)
    );
    for (k, &n) in g.outputs.iter().enumerate() {
        let _ = writeln!(o, "                {} <= {};", d.outs[k], r(n, s.last));
    }
    for (k, &n) in g.next_state.iter().enumerate() {
        let _ = writeln!(o, "                {} <= {};", d.nxs[k], r(n, s.last));
    }
    let _ = writeln!(o, "            end\n        end\n    end\nendmodule");
}

/// A product's operand `x` (`wx` bits, `sx`) narrowed to its `wm` signed bits and
/// sign-extended to a multiplier port of `wu` bits.
fn operand(x: &str, wx: u32, sx: bool, wm: u32, wu: u32) -> String {
    if wx < wm {
        // extending by its own signedness already gives the `wm`-bit value's extension
        ext(x, wx, sx, wu)
    } else if wm == wu {
        ext(x, wx, true, wu)
    } else {
        let top = if wm == 1 {
            format!("{x}[0]")
        } else {
            format!("{x}[{}]", wm - 1)
        };
        let body = ext(x, wx, true, wm);
        format!("{{{{{}{{{top}}}}}, {body}}}", wu - wm)
    }
}

/// The area top: the core with the state in registers, reset to the spec's reset state.
pub fn top_area(g: &Graph, d: &Design, s: &Area) -> String {
    let mut o = String::new();
    let m = &d.modules.top;
    let _ = writeln!(o, "module {m} (");
    let mut ps = vec![
        "    input wire clk,".to_string(),
        "    input wire rst, // synchronous, active high: the state to its reset values, idle"
            .to_string(),
        "    input wire start, // taken when busy is low".to_string(),
    ];
    for (k, &(w, _)) in g.inputs.iter().enumerate() {
        port(&mut ps, "input wire", w, &d.ins[k], &d.in_notes[k]);
    }
    ps.push("    output wire busy,".into());
    ps.push(format!(
        "    output wire done, // one clock, {} clocks after the accepted start; the state is updated with it",
        s.latency
    ));
    for (k, &o_) in g.outputs.iter().enumerate() {
        port(
            &mut ps,
            "output wire",
            g.nodes[o_].w,
            &d.outs[k],
            &d.out_notes[k],
        );
    }
    for (k, &(w, _)) in g.states.iter().enumerate() {
        port(&mut ps, "output reg", w, &d.states[k], &d.st_notes[k]);
    }
    let _ = writeln!(o, "{}\n);", ports_text(ps));
    for (k, &n) in g.next_state.iter().enumerate() {
        let _ = writeln!(o, "    wire {}{};", range(g.nodes[n].w), d.nxs[k]);
    }
    let _ = writeln!(
        o,
        "    {} core (\n        .clk(clk),\n        .rst(rst),\n        .start(start),",
        d.modules.core
    );
    let mut conns = vec![];
    for k in 0..g.inputs.len() {
        conns.push(format!("        .{0}({0})", d.ins[k]));
    }
    for k in 0..g.states.len() {
        // the next state while done is high: a start taken then steps from it
        conns.push(format!(
            "        .{}(done ? {} : {})",
            d.sts[k], d.nxs[k], d.states[k]
        ));
    }
    conns.push("        .busy(busy)".into());
    conns.push("        .done(done)".into());
    for k in 0..g.outputs.len() {
        conns.push(format!("        .{0}({0})", d.outs[k]));
    }
    for k in 0..g.next_state.len() {
        conns.push(format!("        .{0}({0})", d.nxs[k]));
    }
    let _ = writeln!(o, "{}\n    );", conns.join(",\n"));
    let _ = writeln!(o, "    always @(posedge clk) begin\n        if (rst) begin");
    for (k, &(w, _)) in g.states.iter().enumerate() {
        let _ = writeln!(
            o,
            "            {} <= {}; // {}",
            d.states[k],
            lit(d.resets[k].0 as i128, w),
            d.resets[k].1
        );
    }
    let _ = writeln!(o, "        end else if (done) begin");
    for k in 0..g.states.len() {
        let _ = writeln!(o, "            {} <= {};", d.states[k], d.nxs[k]);
    }
    let _ = writeln!(o, "        end\n    end\nendmodule");
    o
}

/// The pipeline: a sample per clock, the state as ports (the caller holds it).
pub fn pipe(g: &Graph, d: &Design, s: &Pipe) -> String {
    let mut o = String::new();
    let m = &d.modules.pipe;
    let _ = writeln!(o, "module {m} (");
    let mut ps = vec![
        "    input wire clk,".to_string(),
        "    input wire rst, // synchronous, active high: clears the valid bits".to_string(),
        "    input wire in_valid, // the inputs and the state of this clock are a sample"
            .to_string(),
    ];
    for (k, &(w, _)) in g.inputs.iter().enumerate() {
        port(&mut ps, "input wire", w, &d.ins[k], &d.in_notes[k]);
    }
    for (k, &(w, _)) in g.states.iter().enumerate() {
        port(&mut ps, "input wire", w, &d.sts[k], &d.st_notes[k]);
    }
    ps.push(format!(
        "    output reg out_valid, // the sample given {} clocks before",
        s.latency
    ));
    for (k, &o_) in g.outputs.iter().enumerate() {
        port(
            &mut ps,
            "output reg",
            g.nodes[o_].w,
            &d.outs[k],
            &d.out_notes[k],
        );
    }
    for (k, &n) in g.next_state.iter().enumerate() {
        port(
            &mut ps,
            "output reg",
            g.nodes[n].w,
            &d.nxs[k],
            &d.st_notes[k],
        );
    }
    let _ = writeln!(o, "{}\n);", ports_text(ps));
    preamble(&mut o, g, d, None);
    let n = g.nodes.len();
    let is_mul = |k: N| matches!(g.nodes[k].op, Op::Mul { .. });
    let is_const = |k: N| matches!(g.nodes[k].op, Op::Const(_));
    // the last stage each node is read in
    let mut last_use = vec![None::<u32>; n];
    for k in 0..n {
        for a in g.nodes[k].op.deps() {
            let st = s.stage[k];
            last_use[a] = Some(last_use[a].map_or(st, |x: u32| x.max(st)));
        }
    }
    for &r in g.outputs.iter().chain(&g.next_state) {
        last_use[r] = Some(last_use[r].map_or(s.last, |x| x.max(s.last)));
    }
    let names = &d.nodes;
    let base = |k: N| match g.nodes[k].op {
        Op::Input(i) => d.ins_r[i].clone(),
        Op::State(i) => d.sts_r[i].clone(),
        _ => names[k].clone(),
    };
    let at = |k: N, t: u32| {
        if is_const(k) || (t == s.stage[k] && !is_mul(k)) {
            base(k)
        } else {
            d.stage_name(k, t)
        }
    };
    for (k, &(w, _)) in g.inputs.iter().enumerate() {
        let _ = writeln!(o, "    reg {}{};", range(w), d.ins_r[k]);
    }
    for (k, &(w, _)) in g.states.iter().enumerate() {
        let _ = writeln!(o, "    reg {}{};", range(w), d.sts_r[k]);
    }
    let _ = writeln!(o, "    reg [{}:0] valid;", s.last);
    let mut regs = vec![];
    for k in 0..n {
        let Some(lu) = last_use[k] else { continue };
        if is_const(k) {
            continue;
        }
        for t in (s.stage[k] + 1)..=lu {
            let _ = writeln!(o, "    reg {}{};", range(g.nodes[k].w), d.stage_name(k, t));
            let from = if t == s.stage[k] + 1 {
                base(k)
            } else {
                d.stage_name(k, t - 1)
            };
            regs.push(format!("        {} <= {from};", d.stage_name(k, t)));
        }
    }
    for (k, node) in g.nodes.iter().enumerate() {
        if matches!(node.op, Op::Input(_) | Op::State(_)) {
            continue;
        }
        let st = s.stage[k];
        let _ = writeln!(
            o,
            "    wire {}{} = {}; // stage {st}",
            range(node.w),
            names[k],
            rhs(g, d, k, &|a| at(a, st))
        );
    }
    let _ = writeln!(o, "\n    always @(posedge clk) begin");
    for k in 0..g.inputs.len() {
        let _ = writeln!(o, "        {} <= {};", d.ins_r[k], d.ins[k]);
    }
    for k in 0..g.states.len() {
        let _ = writeln!(o, "        {} <= {};", d.sts_r[k], d.sts[k]);
    }
    for r in regs {
        let _ = writeln!(o, "{r}");
    }
    for (k, &r) in g.outputs.iter().enumerate() {
        let _ = writeln!(o, "        {} <= {};", d.outs[k], at(r, s.last));
    }
    for (k, &r) in g.next_state.iter().enumerate() {
        let _ = writeln!(o, "        {} <= {};", d.nxs[k], at(r, s.last));
    }
    let shift = if s.last == 0 {
        "in_valid".to_string()
    } else {
        format!("{{valid[{}:0], in_valid}}", s.last - 1)
    };
    let _ = writeln!(
        o,
        "        if (rst) begin\n            valid <= {};\n            out_valid <= 1'b0;\n        end else begin\n            valid <= {shift};\n            out_valid <= valid[{}];\n        end\n    end\nendmodule",
        lit(0, s.last + 1),
        s.last
    );
    o
}
