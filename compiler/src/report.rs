//! The `pmsmc check` summary: grid, ranges, formats, table bytes, error bounds.
//!
//! Owns: formatting what the compiler knows about a compiled spec for a person. Must not:
//! compute anything the IR or the analysis does not already hold.

use crate::ir::*;
use crate::Compiled;
use std::fmt::Write;

/// The `pmsmc check --report FILE.json` document: the tables (representation, bytes, errors
/// against the model, absolute and in % of the quantity's largest |value|), their total, and
/// every output's and next state's format, proven range and error bound with its budget.
/// The same figures as [`check_summary`], machine-readable.
#[cfg(feature = "json")]
pub fn check_json(c: &Compiled) -> serde_json::Value {
    use serde_json::json;
    let p = &c.program;
    let pct = |x: f64, m: f64| {
        if m > 0.0 {
            json!(100.0 * x / m)
        } else {
            serde_json::Value::Null
        }
    };
    let w = worst_tables(p, c.spec.budget.tables_percent);
    let tables: Vec<serde_json::Value> = p
        .tables
        .iter()
        .map(|t| {
            let e = &t.error;
            let opt = |x: Option<f64>| x.map_or(serde_json::Value::Null, |v| json!(v));
            let opt_pct = |x: Option<f64>| x.map_or(serde_json::Value::Null, |v| pct(v, e.max_abs));
            json!({
                "name": t.name,
                "unit": t.unit,
                "bytes": t.bytes(),
                "representation": t.choice,
                "max_abs": e.max_abs,
                "node_max": e.node_max,
                "node_rms": e.node_rms,
                "bound": e.bound,
                "held_out_theta": opt(e.held_out_theta),
                "held_out_current": opt(e.held_out_current),
                "node_max_pct": pct(e.node_max, e.max_abs),
                "node_rms_pct": pct(e.node_rms, e.max_abs),
                "bound_pct": pct(e.bound, e.max_abs),
                "held_out_theta_pct": opt_pct(e.held_out_theta),
                "held_out_current_pct": opt_pct(e.held_out_current),
                "midpoint_max": opt(e.midpoint_max),
                "between_max": opt(e.between_max),
                "midpoint_max_pct": opt_pct(e.midpoint_max),
                "between_max_pct": opt_pct(e.between_max),
            })
        })
        .collect();
    let bounds = crate::quantize::bounds(p);
    let fmt_of = |v: crate::ir::V| {
        let f = p.fmt(v);
        json!({ "bits": f.width, "frac": f.frac })
    };
    let budget = |k: BudgetKind| p.budget.of(k).map_or(serde_json::Value::Null, |b| json!(b));
    let mut results = vec![];
    for (k, out) in p.outputs.iter().enumerate() {
        let i = p.info(out.value);
        let b = &bounds[k];
        results.push(json!({
            "name": out.name, "kind": "output", "unit": b.unit, "format": fmt_of(out.value),
            "lo": i.lo, "hi": i.hi, "bound": b.arithmetic, "jump": b.jump, "budget": budget(b.budget),
        }));
    }
    for (k, st) in p.states.iter().enumerate() {
        let b = &bounds[p.outputs.len() + k];
        results.push(json!({
            "name": st.name, "kind": "next state", "unit": b.unit, "format": fmt_of(st.node),
            "lo": st.lo, "hi": st.hi, "bound": b.arithmetic, "jump": b.jump, "budget": budget(b.budget),
        }));
    }
    json!({
        "pmsmc": env!("CARGO_PKG_VERSION"),
        "controller": c.spec.name,
        "prefix": p.prefix,
        "target": c.spec.target.name,
        "tables": tables,
        "table_bytes": p.table_bytes(),
        "fixed_table_bytes": fixed_table_bytes(p),
        "table_error": {
            "budget_percent": w.budget_pct,
            "node_max_pct": w.node.0,
            "node_max_table": w.node.1,
            "between_max_pct": w.between.map(|b| b.0),
            "between_max_table": w.between.map(|b| b.1),
            "midpoint_max_pct": w.midpoint.map(|b| b.0),
            "between_over_budget": w.over.iter().map(|(n, v)| json!({ "table": n, "between_max_pct": v })).collect::<Vec<_>>(),
        },
        "results": results,
    })
}

/// The worst table errors in % of each quantity's largest |value|: at the FEA nodes and
/// samples (what `budget.tables_percent` is checked on), between the nodes and at the cell
/// midpoints (against the C1 spline in current), each with its table; the tables whose
/// error between the nodes exceeds the budget.
struct WorstTables<'a> {
    budget_pct: f64,
    node: (f64, &'a str),
    between: Option<(f64, &'a str)>,
    midpoint: Option<(f64, &'a str)>,
    over: Vec<(&'a str, f64)>,
}

fn worst_tables(p: &Program, budget_pct: f64) -> WorstTables<'_> {
    let pct = |x: f64, m: f64| if m > 0.0 { 100.0 * x / m } else { 0.0 };
    let worst = |f: &dyn Fn(&TableError) -> Option<f64>| {
        p.tables
            .iter()
            .filter_map(|t| f(&t.error).map(|x| (pct(x, t.error.max_abs), t.name.as_str())))
            .max_by(|a, b| a.0.total_cmp(&b.0))
    };
    WorstTables {
        budget_pct,
        node: worst(&|e| Some(e.node_max)).unwrap_or((0.0, "")),
        between: worst(&|e| e.between_max),
        midpoint: worst(&|e| e.midpoint_max),
        over: p
            .tables
            .iter()
            .filter_map(|t| {
                let v = pct(t.error.between_max?, t.error.max_abs);
                (v > budget_pct).then_some((t.name.as_str(), v))
            })
            .collect(),
    }
}

/// Counts of the arithmetic a step performs (for the summary).
pub fn op_counts(p: &Program) -> Vec<(&'static str, usize)> {
    let mut names: Vec<&'static str> = vec![];
    let mut counts: Vec<usize> = vec![];
    for n in &p.nodes {
        let m = n.op.mnemonic();
        if matches!(m, "input" | "state") {
            continue;
        }
        match names.iter().position(|x| *x == m) {
            Some(i) => counts[i] += 1,
            None => {
                names.push(m);
                counts.push(1);
            }
        }
    }
    names.into_iter().zip(counts).collect()
}

fn fmt_field(p: &Program, v: V) -> String {
    match p.nodes[v].ty {
        Ty::Angle => "u32 binary angle".to_string(),
        Ty::Loc => "loc".to_string(),
        Ty::Pair => "pair".to_string(),
        Ty::Weights => "weights".to_string(),
        Ty::Fixed => {
            let f = p.fmt(v);
            format!("{:<8} LSB {:.3e}", f.q(), f.lsb())
        }
    }
}

/// The full summary text.
pub fn check_summary(c: &Compiled) -> String {
    let p = &c.program;
    let m = &c.model;
    let s = &c.spec;
    let mut o = String::new();
    let _ = writeln!(o, "pmsmc {}: {}", env!("CARGO_PKG_VERSION"), s.name);
    let _ = writeln!(o, "spec     {}", s.path.display());
    let _ = writeln!(
        o,
        "tables   {} ({} rows, fnv64 {:016x})",
        m.source.file.display(),
        m.source.rows,
        m.source.fnv64
    );
    for n in &c.notes {
        let _ = writeln!(o, "  {n}");
    }
    summary_grid(&mut o, m);
    summary_model(&mut o, m);
    summary_target(&mut o, c);
    summary_ports(&mut o, p);
    summary_results(&mut o, p);
    summary_tables(&mut o, p, s.budget.tables_percent);
    summary_step(&mut o, p);
    if let Some(h) = &s.hls {
        o.push_str(&hls_summary(p, h));
        o.push_str(&rtl_summary(p, h));
    }
    o
}

/// The grid of the tables: its axes and nodes.
fn summary_grid(o: &mut String, m: &crate::model::BehaviorModel) {
    let _ = writeln!(o, "\ngrid");
    let _ = writeln!(
        o,
        "  id     {} .. {} A, step {} A, {} nodes",
        m.id.start,
        m.id.end(),
        m.id.step,
        m.id.len
    );
    let _ = writeln!(
        o,
        "  iq     {} .. {} A, step {} A, {} nodes",
        m.iq.start,
        m.iq.end(),
        m.iq.step,
        m.iq.len
    );
    if m.theta.len > 1 {
        let _ = writeln!(
            o,
            "  theta  {} positions per electrical revolution, step {:.3} deg, first at {:.3} deg",
            m.theta.len,
            m.theta.step().to_degrees(),
            m.theta.offset.to_degrees()
        );
    } else {
        let _ = writeln!(o, "  theta  none: a 2-D map without position dependence");
    }
}

/// The behaviour model: the fit of the series in theta, how the inductances were derived,
/// the reciprocity of the map.
fn summary_model(o: &mut String, m: &crate::model::BehaviorModel) {
    let f = &m.fit;
    let ks = |v: &[usize]| {
        v.iter()
            .map(|k| k.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(
        o,
        "\nmodel    series in theta with harmonics {{{}}} (flux) and {{{}}} (torque), fitted within {:.2} % of each quantity's max |value|",
        ks(&f.psi_harmonics),
        ks(&f.torque_harmonics),
        f.fit_tolerance_percent
    );
    for (name, r, at) in &f.residual {
        let _ = writeln!(
            o,
            "         {name}: largest difference from the FEA samples {:.4} % of max (at id = {} A, iq = {} A, theta = {:.1} deg)",
            100.0 * r,
            m.id.node(at[0]),
            m.iq.node(at[1]),
            m.theta.node(at[2]).to_degrees()
        );
    }
    let linc = match &m.fit.linc {
        crate::model::LincMethod::Spline => "cubic-spline derivatives in current".to_string(),
        crate::model::LincMethod::Local { spline_failed_at } => format!(
            "local differences in current (the cubic spline's derivatives are not positive definite at {spline_failed_at})"
        ),
    };
    let _ = writeln!(
        o,
        "         incremental inductances: {linc}; back-EMF: the spectral derivative in theta"
    );
    let _ = writeln!(
        o,
        "         reciprocity: largest |L_dq - L_qd| {:.3e} H, |Gamma_dq - Gamma_qd| {:.3e} 1/H (a lossless field has them equal; both are stored)",
        m.asymmetry_l.0, m.asymmetry_g.0
    );
}

/// The target's arithmetic and the machine's constants.
fn summary_target(o: &mut String, c: &Compiled) {
    let (p, m, s) = (&c.program, &c.model, &c.spec);
    let _ = writeln!(
        o,
        "\ntarget   {} ({}-bit words, {} 32x32->64 multiply): weights of {} bits, sine and cosine by {:?} (basis values with {} fraction bits), disk limit {:?}{}",
        s.target.name,
        p.costs.word_bits,
        if p.costs.mul_64 { "with" } else { "without" },
        p.weight_bits,
        p.trig,
        p.basis_frac,
        p.disk,
        if p.mul_hi {
            format!(
                "; 32x32 products keep the high word where that costs at most {} bits",
                crate::ir::MUL_HI_LOSS
            )
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        o,
        "machine  p = {}, R = {} ohm, Ts = {} us, Vdc = {} V (Vmax = {:.1} V); commands rate-limited to {:.3} A per sample",
        s.pole_pairs,
        s.resistance,
        s.ts * 1e6,
        s.vdc,
        s.vmax(),
        crate::controller::current_step(s, m)
    );
}

/// The inputs and the state with their ranges and formats.
fn summary_ports(o: &mut String, p: &Program) {
    let _ = writeln!(o, "\ninputs (clamped to the declared range)");
    for port in &p.inputs {
        let _ = writeln!(
            o,
            "  {:<12} {:<6} [{:>9.2}, {:>9.2}]  {}",
            port.name,
            port.unit,
            port.lo,
            port.hi,
            fmt_field(p, port.node)
        );
    }
    let _ = writeln!(o, "\nstate");
    for st in &p.states {
        let _ = writeln!(
            o,
            "  {:<12} {:<6} [{:>9.2}, {:>9.2}]  {}",
            st.name,
            st.unit,
            st.lo,
            st.hi,
            fmt_field(p, st.node)
        );
    }
}

/// The outputs and the next state: format, range, proven error bound and budget.
fn summary_results(o: &mut String, p: &Program) {
    let bounds = crate::quantize::bounds(p);
    let _ = writeln!(
        o,
        "\noutputs and next state: format, proven range, bound on the fixed-point error against the f64 reference on the stored tables (one step, worst case), budget"
    );
    let budget_text = |k: BudgetKind| match p.budget.of(k) {
        Some(b) => format!("(budget {b:.3e})"),
        None => String::new(),
    };
    for (k, out) in p.outputs.iter().enumerate() {
        let i = p.info(out.value);
        let b = &bounds[k];
        let _ = writeln!(
            o,
            "  {:<14} {:<6} [{:>9.2}, {:>9.2}]  {}  |err| <= {:.3e} {} {}",
            out.name,
            b.unit,
            i.lo,
            i.hi,
            fmt_field(p, out.value),
            b.arithmetic,
            b.unit,
            budget_text(b.budget)
        );
    }
    for (k, st) in p.states.iter().enumerate() {
        let b = &bounds[p.outputs.len() + k];
        let jump = if b.jump > 0.0 {
            format!(
                "; may also jump by <= {:.3e} {} where the anti-windup switch decides differently",
                b.jump, b.unit
            )
        } else {
            String::new()
        };
        let _ = writeln!(
            o,
            "  {:<14} {:<6} {:>23}  {}  |err| <= {:.3e} {} {}{}",
            b.name,
            b.unit,
            "",
            fmt_field(p, st.node),
            b.arithmetic,
            b.unit,
            budget_text(b.budget),
            jump
        );
    }
}

/// The tables: bytes, errors against the model at and between the samples, held out.
fn summary_tables(o: &mut String, p: &Program, budget_pct: f64) {
    let _ = writeln!(
        o,
        "\ntables (error against the model: at the current nodes and the FEA samples; between the current nodes against the C1 spline, 4 x 4 points per cell, on grids of up to 2000 current nodes; bound: anywhere against the bilinear model; held out: refitted without every other angle sample / current node)"
    );
    for t in &p.tables {
        let e = &t.error;
        let pc = |x: f64| {
            if e.max_abs > 0.0 {
                format!("{:.3}%", 100.0 * x / e.max_abs)
            } else {
                "-".into()
            }
        };
        let ho = |x: Option<f64>| x.map(pc).unwrap_or_else(|| "n/a".into());
        let _ = writeln!(
            o,
            "  {:<24} {:<5} {:>6} bytes  node {:>8} rms {:>8} between {:>8} bound {:>8}  held out {:>8} / {:>8}  {}",
            t.name,
            t.unit,
            t.bytes(),
            pc(e.node_max),
            pc(e.node_rms),
            ho(e.between_max),
            pc(e.bound),
            ho(e.held_out_theta),
            ho(e.held_out_current),
            t.choice
        );
    }
    let fixed = fixed_table_bytes(p);
    let _ = writeln!(
        o,
        "  total            {} bytes in {} tables, and {} bytes of fixed tables (sine/cosine, reciprocal square root)",
        p.table_bytes(),
        p.tables.len(),
        fixed
    );
    let w = worst_tables(p, budget_pct);
    let at = |x: Option<(f64, &str)>| {
        x.map_or("not measured".to_string(), |(v, n)| {
            format!("{v:.3} % ({n})")
        })
    };
    let _ = writeln!(
        o,
        "  worst            at the nodes {}; between the nodes {}, at the cell midpoints {}; budget.tables_percent = {} % holds at the nodes",
        at(Some(w.node)),
        at(w.between),
        at(w.midpoint),
        w.budget_pct
    );
    if !w.over.is_empty() {
        let list: Vec<String> = w
            .over
            .iter()
            .map(|(n, v)| format!("{n} {v:.3} %"))
            .collect();
        let _ = writeln!(
            o,
            "  between the nodes {} of {} tables exceed budget.tables_percent = {} %: {}",
            w.over.len(),
            p.tables.len(),
            w.budget_pct,
            list.join(", ")
        );
    }
}

/// The step: its nodes and operations.
fn summary_step(o: &mut String, p: &Program) {
    let ops: Vec<String> = op_counts(p)
        .iter()
        .map(|(n, c)| format!("{c} {n}"))
        .collect();
    let _ = writeln!(o, "\nstep     {} nodes: {}", p.nodes.len(), ops.join(", "));
    let _ = writeln!(
        o,
        "         no division; no result leaves its format for any raw input and state (proved by raw-interval propagation)"
    );
}

/// The `[hls]` lines of the summary: the estimates of both settings (`back::hls::estimate`).
pub fn hls_summary(p: &Program, h: &crate::spec::Hls) -> String {
    let mut o = String::new();
    match crate::back::hls::estimate(p, h) {
        Ok(e) => {
            let _ = writeln!(
                o,
                "\nhls      estimates from the IR, not from a synthesis tool ({}, {} MHz; the spec selects {}; `--target hls` writes the details):",
                h.part,
                h.clock_mhz,
                match h.setting {
                    crate::spec::HlsSetting::Throughput => "throughput",
                    crate::spec::HlsSetting::Area => "area",
                }
            );
            let _ = writeln!(o, "         {}", e.line(&e.throughput));
            let _ = writeln!(o, "         {}", e.line(&e.area));
            let _ = writeln!(o, "         {}", e.area_goal());
        }
        Err(err) => {
            let _ = writeln!(o, "\nhls      no estimate: {err}");
        }
    }
    o
}

/// Bytes of the contract's fixed tables the program uses (the trig and reciprocal square
/// root seeds), as the back ends emit them.
pub fn fixed_table_bytes(p: &Program) -> usize {
    match crate::back::lir::lower(p) {
        Ok(l) => l
            .arrays
            .iter()
            .filter(|a| a.table.is_none())
            .map(|a| a.values.len() * a.elem.bits() as usize / 8)
            .sum(),
        Err(_) => 0,
    }
}

/// One line per node: name, op, format, proven range and error bound (`pmsmc check
/// --nodes`). Works on a partly quantized program too (unknown fields print as `?`).
pub fn dump_nodes(p: &Program) -> String {
    let mut o = String::new();
    for (v, n) in p.nodes.iter().enumerate() {
        let operands: Vec<String> = n.op.operands().iter().map(|&x| p.value_name(x)).collect();
        let f = n.fmt.map(|f| f.q()).unwrap_or_else(|| "-".into());
        let i = n
            .info
            .map(|i| format!("[{:.4e}, {:.4e}] err {:.3e}", i.lo, i.hi, i.err))
            .unwrap_or_else(|| "?".into());
        let _ = writeln!(
            o,
            "{v:>4} {:<18} {:<7} {:<40} {:<9} {:<6} {i}",
            p.value_name(v),
            n.op.mnemonic(),
            operands.join(", "),
            f,
            n.unit
        );
    }
    o
}

/// The `rtl` lines of the summary: the Verilog back end's schedules of both settings
/// (`back::verilog::schedule`), the latency at the `[hls]` clock.
pub fn rtl_summary(p: &Program, h: &crate::spec::Hls) -> String {
    let mut o = String::new();
    let opts = crate::back::verilog::Options {
        prefix: None,
        multipliers: h.multipliers_max,
    };
    match crate::back::verilog::summary(p, &opts) {
        Ok(s) => {
            let sizes: Vec<String> = s
                .multipliers
                .iter()
                .map(|(a, b)| format!("{a}x{b}"))
                .collect();
            let _ = writeln!(
                o,
                "\nrtl      the Verilog schedules (`--target verilog`; `scripts/fpga.sh` synthesizes them):\n         area: {} shared multipliers ({} bits signed), {} products, latency {} clocks = {:.2} us at {} MHz\n         throughput: a sample per clock, one multiplier per product ({}), latency {} clocks\n         why the hls area estimate differs: it models the HLS tool scheduling the C++ (multipliers sized for the fewest 27x18 DSP48E2 slices, a product with an operand under 10 bits in fabric, operations chained at the [hls] clock); the RTL schedules the same lowering itself on multipliers of up to {m} x {m} bits (4 18x18 tiles each), every operation in a clock of at most {ns} ns of its delay model",
                s.multipliers.len(),
                sizes.join(", "),
                s.products,
                s.area_latency,
                s.area_latency as f64 / h.clock_mhz,
                h.clock_mhz,
                s.products,
                s.pipe_latency,
                m = crate::back::verilog::MUL_MAX_BITS,
                ns = crate::back::verilog::schedule::AREA_NS
            );
        }
        Err(err) => {
            let _ = writeln!(o, "\nrtl      no schedule: {err}");
        }
    }
    o
}

/// One setting's figures of a synthesis report (`scripts/fpga.sh`'s `fpga.txt`): the value
/// of `key` on the line `<setting>.<tool>: key=value ...`.
fn synth_value(text: &str, setting: &str, tool: &str, key: &str) -> Option<f64> {
    let head = format!("{setting}.{tool}:");
    let line = text.lines().find(|l| l.starts_with(&head))?;
    line[head.len()..].split_whitespace().find_map(|kv| {
        let (k, v) = kv.split_once('=')?;
        if k == key {
            v.parse().ok()
        } else {
            None
        }
    })
}

/// The HLS estimate beside the synthesized figures of the same setting (`text`: the
/// `fpga.txt` of `scripts/fpga.sh`, named `name`), with how far apart they are. Fails on a
/// report without any figure of the program.
pub fn synthesis_comparison(
    p: &Program,
    h: &crate::spec::Hls,
    name: &str,
    text: &str,
) -> Result<String, String> {
    let e = crate::back::hls::estimate(p, h).map_err(|e| e.to_string())?;
    let opts = crate::back::verilog::Options {
        prefix: None,
        multipliers: h.multipliers_max,
    };
    let s = crate::back::verilog::summary(p, &opts).map_err(|e| e.to_string())?;
    if !text.contains(&format!("prefix {}", p.prefix)) {
        return Err(format!(
            "{name} is not a synthesis report of prefix {} (scripts/fpga.sh writes one per spec)",
            p.prefix
        ));
    }
    let pct = |got: f64, est: f64| {
        if est == 0.0 {
            "n/a".to_string()
        } else {
            format!("{:+.0} %", 100.0 * (est - got) / got.max(1.0))
        }
    };
    let mut o = String::new();
    let _ = writeln!(
        o,
        "\nsynthesis {name} (scripts/fpga.sh: Yosys and nextpnr-ecp5 on the Verilog of the same IR):"
    );
    if let Some(v) = text.lines().find(|l| l.starts_with("verilator:")) {
        let _ = writeln!(o, "         {v}");
    }
    let mut any = false;
    for (setting, est, rtl_lat) in [
        ("area", &e.area, s.area_latency),
        ("throughput", &e.throughput, s.pipe_latency),
    ] {
        let dsp2 = synth_value(text, setting, "xcup", "dsp");
        let dsp1 = synth_value(text, setting, "xc7", "dsp");
        let lut = synth_value(text, setting, "xc7", "lut");
        let fmax = synth_value(text, setting, "ecp5", "fmax_mhz");
        let mult = synth_value(text, setting, "ecp5", "mult18");
        let lat = synth_value(text, setting, "ecp5", "latency");
        if dsp2.is_none() && dsp1.is_none() && fmax.is_none() {
            continue;
        }
        any = true;
        let mut parts = vec![];
        if let Some(d) = dsp2 {
            parts.push(format!(
                "DSP48E2 {d} synthesized (xcup) vs {} estimated: the estimate is {} off",
                est.dsp,
                pct(d, est.dsp as f64)
            ));
        }
        match (dsp1, dsp2) {
            (Some(d), Some(_)) => parts.push(format!("DSP48E1 {d} (xc7)")),
            (Some(d), None) => parts.push(format!(
                "DSP48E1 {d} synthesized (xc7; no UltraScale+ run) vs {} DSP48E2 estimated: the estimate is {} off",
                est.dsp,
                pct(d, est.dsp as f64)
            )),
            _ => {}
        }
        if let Some(l) = lut {
            parts.push(format!("LUT {l} (xc7)"));
        }
        if let Some(m) = mult {
            parts.push(format!("MULT18X18D {m} (ecp5)"));
        }
        let lat = lat.unwrap_or(rtl_lat as f64);
        parts.push(format!(
            "latency {lat} clocks (the RTL's schedule) vs {} estimated: {}",
            est.latency,
            pct(lat, est.latency as f64)
        ));
        if let Some(f) = fmax.filter(|f| *f > 0.0) {
            parts.push(format!(
                "routed Fmax {f} MHz (ecp5): {:.2} us a step",
                lat / f
            ));
        }
        let _ = writeln!(o, "         {setting}: {}", parts.join("; "));
    }
    if !any {
        return Err(format!("{name} holds no synthesized figures"));
    }
    Ok(o)
}
