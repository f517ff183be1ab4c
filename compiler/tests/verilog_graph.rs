//! The Verilog back end's dataflow graph (the shared lowering with the helpers written out
//! as bit-vector nodes, products split to at most 35 x 35 bits) evaluated in Rust against
//! the interpreter's golden vectors, for every program of `compiler/tests/in` (every op,
//! both trig modes, both disk limits, 16- and 32-bit words) and the example. The RTL printed
//! from the same graph is run under Verilator in `cli/tests/verilog_backend.rs`.

use pmsmc::back::verilog::{graph_of, summary, Options};
use pmsmc::ir::Program;
use pmsmc_testkit::pmir::{names, program_as};

fn check(p: &Program, tag: &str, n: usize) {
    let (g, arrays) = graph_of(p).unwrap_or_else(|e| panic!("{tag}: {e}"));
    for &k in &g.products() {
        if let pmsmc::back::verilog::graph::Op::Mul { wa, wb, .. } = g.nodes[k].op {
            assert!(wa <= 35 && wb <= 35, "{tag}: a {wa} x {wb} product");
        }
    }
    let v = pmsmc::vectors::random(p, n, true, 0x5645_524c);
    let mut bad = 0;
    for (r, rec) in v.records.iter().enumerate() {
        let val = g
            .eval(&arrays, &rec.inputs, &rec.state)
            .unwrap_or_else(|e| panic!("{tag}: record {r}: {e}"));
        let got_o: Vec<i64> = g.outputs.iter().map(|&k| val[k] as i64).collect();
        let got_n: Vec<i64> = g.next_state.iter().map(|&k| val[k] as i64).collect();
        if got_o != rec.outputs || got_n != rec.next {
            if bad < 3 {
                eprintln!(
                    "{tag}: record {r}: outputs {got_o:?} (want {:?}), next {got_n:?} (want {:?})",
                    rec.outputs, rec.next
                );
            }
            bad += 1;
        }
    }
    assert_eq!(bad, 0, "{tag}: {bad} of {n} records differ");
}

#[test]
fn every_test_program_matches_the_interpreter() {
    for name in names() {
        let p = program_as(&name, "vg");
        check(&p, &name, 3_000);
    }
}

#[test]
fn the_example_matches_the_interpreter() {
    let c = pmsmc::compile(&pmsmc_testkit::example_spec()).unwrap_or_else(|e| panic!("{e}"));
    check(&c.program, "pm270l8", 3_000);
}

/// The example at the least-current reference (its lookups over the torque command and the
/// bus-scaled speed, and the saturation flag in the status word).
#[test]
fn the_least_current_example_matches_the_interpreter() {
    let spec = pmsmc_testkit::example_spec().with_file_name("mtpa.toml");
    let c = pmsmc::compile(&spec).unwrap_or_else(|e| panic!("{e}"));
    check(&c.program, "pm270l8-mtpa", 2_000);
}

/// A wrong graph is caught: the check above fails when one product's operand is cut a bit
/// too narrow, or when a node computes something else.
#[test]
fn a_wrong_node_is_caught() {
    let c = pmsmc::compile(&pmsmc_testkit::example_spec()).unwrap_or_else(|e| panic!("{e}"));
    let p = &c.program;
    let (mut g, arrays) = graph_of(p).unwrap();
    let v = pmsmc::vectors::random(p, 200, true, 7);
    let out = g.outputs[0];
    // the first output one more than it should be
    let one = g.nodes.len();
    g.nodes.push(pmsmc::back::verilog::graph::Node {
        op: pmsmc::back::verilog::graph::Op::Const(1),
        w: g.nodes[out].w,
        signed: true,
        label: None,
    });
    g.nodes.push(pmsmc::back::verilog::graph::Node {
        op: pmsmc::back::verilog::graph::Op::Add(out, one),
        w: g.nodes[out].w,
        signed: g.nodes[out].signed,
        label: None,
    });
    g.outputs[0] = one + 1;
    let differ = v
        .records
        .iter()
        .filter(|rec| {
            let val = g.eval(&arrays, &rec.inputs, &rec.state).unwrap();
            val[g.outputs[0]] as i64 != rec.outputs[0]
        })
        .count();
    assert_eq!(differ, 200);
}

#[test]
fn the_area_schedule_respects_the_multiplier_count() {
    let c = pmsmc::compile(&pmsmc_testkit::example_spec()).unwrap_or_else(|e| panic!("{e}"));
    for m in [1u32, 2, 4, 8] {
        let s = summary(
            &c.program,
            &Options {
                prefix: None,
                multipliers: Some(m),
            },
        )
        .unwrap();
        assert!(s.multipliers.len() as u32 <= m);
        // a clock per product at most `m` per clock, plus the output clock
        assert!(s.area_latency as usize > s.products / m as usize);
    }
}

/// `pmsmc check --synthesis`: the synthesized figures beside the estimate, with the
/// difference; a report of another program, or without figures, is refused.
#[test]
fn synthesis_figures_are_put_beside_the_estimate() {
    let c = pmsmc::compile(&pmsmc_testkit::example_spec()).unwrap_or_else(|e| panic!("{e}"));
    let h = c.spec.hls.clone().unwrap();
    let e = pmsmc::back::hls::estimate(&c.program, &h).unwrap();
    let text = "# pmsmc FPGA figures of x (scripts/fpga.sh), prefix pm270\narea.xcup: lut=100 ff=10 dsp=8 bram=0\narea.ecp5: lut4=1 ccu2c=1 ff=1 mult18=16 ebr=0 fmax_mhz=50 latency=95\n";
    let o = pmsmc::report::synthesis_comparison(&c.program, &h, "r.txt", text).unwrap();
    let want = format!(
        "DSP48E2 8 synthesized (xcup) vs {} estimated: the estimate is {:+.0} % off",
        e.area.dsp,
        100.0 * (e.area.dsp as f64 - 8.0) / 8.0
    );
    assert!(o.contains(&want), "{o}");
    assert!(
        o.contains("routed Fmax 50 MHz (ecp5): 1.90 us a step"),
        "{o}"
    );
    let other = text.replace("prefix pm270", "prefix other");
    assert!(pmsmc::report::synthesis_comparison(&c.program, &h, "r.txt", &other).is_err());
    let empty = "# pmsmc FPGA figures of x (scripts/fpga.sh), prefix pm270\n";
    assert!(pmsmc::report::synthesis_comparison(&c.program, &h, "r.txt", empty).is_err());
}

/// The area schedule of the example, checked node by node: at most the given multipliers
/// start per clock; every operand is readable in the clock its reader is in (a product's
/// or table read's register from the clock after its own, a combinational value in its own
/// clock or, held, later); every chain of combinational operations within one clock stays
/// within the budget of the delay model (one operation alone may pass it); the outputs
/// come after every product.
#[test]
fn the_area_schedule_keeps_every_clock_within_its_budget() {
    use pmsmc::back::verilog::graph::Op;
    use pmsmc::back::verilog::schedule::{self, AREA_NS, MUX_NS, ROM_OUT_NS, ROM_SETUP_NS};
    let c = pmsmc::compile(&pmsmc_testkit::example_spec()).unwrap_or_else(|e| panic!("{e}"));
    let (g, _) = graph_of(&c.program).unwrap();
    let s = schedule::area(&g, 4);
    let mut starts = std::collections::BTreeMap::<u32, usize>::new();
    for u in &s.units {
        for &(cl, _) in &u.slots {
            *starts.entry(cl).or_default() += 1;
        }
    }
    assert!(starts.values().all(|&n| n <= 4), "{starts:?}");
    let fixed = |k: usize| matches!(g.nodes[k].op, Op::Input(_) | Op::State(_) | Op::Const(_));
    let reg = |k: usize| matches!(g.nodes[k].op, Op::Mul { .. } | Op::Rom { .. });
    // arrival within its clock of every combinational node, recomputed from the schedule
    let mut arr = vec![0f64; g.nodes.len()];
    let at = |d: usize, x: u32, arr: &[f64]| -> f64 {
        if fixed(d) || matches!(g.nodes[d].op, Op::Mul { .. }) {
            0.0
        } else if reg(d) {
            assert!(s.clock[d] < x, "table read t{d} read in its own clock");
            ROM_OUT_NS
        } else if s.clock[d] == x {
            arr[d]
        } else {
            assert!(s.clock[d] < x && s.held[d], "t{d} read in clock {x} unheld");
            0.0
        }
    };
    for k in 0..g.nodes.len() {
        let deps = g.nodes[k].op.deps();
        if fixed(k) {
            continue;
        }
        if let Op::Mul { .. } = g.nodes[k].op {
            let (l, _, _) = s.slot[k].expect("every product has a slot");
            assert_eq!(s.clock[k], l + 1);
            for &d in &deps {
                if matches!(g.nodes[d].op, Op::Mul { .. }) {
                    assert!(s.clock[d] < l, "product t{d} read before it is registered");
                }
                assert!(at(d, l, &arr) + MUX_NS <= AREA_NS + 1e-9);
            }
            continue;
        }
        let cl = s.clock[k];
        for &d in &deps {
            if matches!(g.nodes[d].op, Op::Mul { .. }) {
                assert!(s.clock[d] < cl, "product t{d} read before it is registered");
            }
        }
        let t_in = deps.iter().map(|&d| at(d, cl, &arr)).fold(0.0, f64::max);
        if let Op::Rom { .. } = g.nodes[k].op {
            assert!(t_in + ROM_SETUP_NS <= AREA_NS + 1e-9);
            continue;
        }
        let dk = schedule::delay(&g, k);
        arr[k] = t_in + dk;
        assert!(
            t_in == 0.0 || arr[k] <= AREA_NS + 1e-9,
            "t{k}: {:.2} ns in clock {cl}",
            arr[k]
        );
    }
    for &r in g.outputs.iter().chain(&g.next_state) {
        assert!(s.clock[r] <= s.last);
        let _ = at(r, s.last, &arr);
    }
    assert_eq!(s.latency, s.last + 1);
}
