//! A small synthetic controller program with every op kind, for the back-end tests: two
//! linear axes and an angle axis, a 1-axis and a 3-axis table, a state variable, a disk
//! limit, and outputs of both value types. Shared by `rust_backend.rs` (snapshot) and
//! `rust_backend_exec.rs` (runs the snapshot against the interpreter).

#![allow(dead_code)]

use pmsmc::build::Builder;
use pmsmc::ir::{AxisKind, Program, Ty};
use std::path::PathBuf;

/// The synthetic program, quantized, for `word_bits` 32 (prefix `synth`) or 16 (`synth16`).
pub fn program(word_bits: u32) -> Program {
    let (prefix, table_bits) = match word_bits {
        32 => ("synth", 16),
        _ => ("synth16", 8),
    };
    let mut b = Builder::new("synthetic test program", prefix, word_bits, table_bits);
    b.p.provenance =
        vec!["built by compiler/tests/synthetic/mod.rs (no spec, no FEA file)".to_string()];
    let ax_x = b.axis(
        "x",
        "A",
        AxisKind::Linear {
            start: -2.0,
            step: 0.5,
        },
        9,
    );
    let ax_y = b.axis(
        "y",
        "A",
        AxisKind::Linear {
            start: 0.0,
            step: 1.0,
        },
        4,
    );
    let ax_t = b.axis("theta", "rad", AxisKind::Angle { offset: 0.1 }, 6);

    let x_in = b.input("x", "A", Ty::Fixed, -2.5, 2.5, "test input x");
    let y_in = b.input("y", "A", Ty::Fixed, -1.0, 4.0, "test input y");
    let theta = b.input(
        "theta",
        "rad",
        Ty::Angle,
        0.0,
        std::f64::consts::TAU,
        "test angle",
    );
    let x = b.clamp(x_in, -2.5, 2.5);
    b.name(x, "x_c");
    let y = b.clamp(y_in, -1.0, 4.0);
    b.name(y, "y_c");
    let (k_acc, acc) = b.state("acc", "A", -8.0, 8.0, 0.3, "accumulator");

    let lx = b.locate(ax_x, x);
    let ly = b.locate(ax_y, y);
    let lt = b.locate(ax_t, theta);
    let gain_vals: Vec<f64> = (0..9)
        .map(|k| 1.0 + 0.1 * k as f64 - 0.02 * (k * k) as f64)
        .collect();
    let gain = b.table(
        "gain",
        "1",
        "gain(x) = 1 + 0.1 k - 0.02 k^2 at node k".to_string(),
        vec![ax_x],
        gain_vals,
    );
    let mut sv = vec![];
    for i in 0..9 {
        for j in 0..4 {
            for t in 0..6 {
                let xv = -2.0 + 0.5 * i as f64;
                let yv = j as f64;
                let th = 0.1 + t as f64 * std::f64::consts::TAU / 6.0;
                sv.push(0.3 * xv - 0.2 * yv + 0.5 * th.sin());
            }
        }
    }
    let surf = b.table(
        "surface",
        "V",
        "surface(x, y, theta) = 0.3 x - 0.2 y + 0.5 sin(theta)".to_string(),
        vec![ax_x, ax_y, ax_t],
        sv,
    );
    let g = b.interp(gain, vec![lx]);
    b.name(g, "gain");
    let s = b.interp(surf, vec![lx, ly, lt]);
    b.name(s, "surface");

    let k = b.c(0.75, "1", "K = test.k");
    let kx = b.mul(k, x, "A");
    let a = b.add(kx, y);
    b.name(a, "a");
    let d = b.sub(a, g);
    let n = b.neg(d);
    b.name(n, "neg");
    let sq = b.mul(x, x, "A^2");
    let one = b.c(1.0, "A^2", "one");
    let sq1 = b.add(sq, one);
    let r = b.rsqrt(sq1, "1/A");
    b.name(r, "r");
    let sel = b.select(x, y, n, s);
    b.name(sel, "sel");
    let (dx, dy, ds) = b.disk_limit(a, s, 1.5);
    // Contract corner cases: operand scales more than 30 bits apart (`align` rounds the
    // finer one) and a clamp narrower than one LSB (both bounds collapse onto one raw value).
    let big_k = b.c(1.0e4, "1", "ten thousand");
    let big = b.mul(big_k, x, "A");
    b.name(big, "big");
    let tiny = b.c(3.0e-13, "A", "a tiny offset");
    b.name(tiny, "tiny");
    let big_tiny = b.add(big, tiny);
    let pinned = b.clamp(x, 0.1, 0.1 + 1e-12);

    let eighth = b.c(0.125, "1", "1/8 = test.leak");
    let step = b.mul(eighth, sel, "A");
    let sum = b.add(acc, step);
    let next = b.clamp(sum, -8.0, 8.0);
    b.name(next, "acc_next");
    b.set_next(k_acc, next);

    b.output("a", "0.75 x + y", a);
    b.output("neg", "gain(x) - a", n);
    b.output("r", "1 / sqrt(x^2 + 1)", r);
    b.output("sel", "x > y ? neg : surface", sel);
    b.output("dx", "(a, surface) limited to radius 1.5, first", dx);
    b.output("dy", "(a, surface) limited to radius 1.5, second", dy);
    b.output("ds", "the scale factor of that limit", ds);
    b.output(
        "big_tiny",
        "1e4 x + 3e-13: scales over 30 bits apart",
        big_tiny,
    );
    b.output(
        "pinned",
        "x clamped to [0.1, 0.1 + 1e-12], narrower than an LSB",
        pinned,
    );
    b.output("theta_out", "the angle, passed through", theta);
    b.output("acc", "the accumulator before the step", acc);
    let mut p = b.p;
    pmsmc::quantize::quantize(&mut p).unwrap_or_else(|e| panic!("{e}"));
    p
}

/// The snapshot of the emitted Rust for `program(word_bits)`.
pub fn fixture(word_bits: u32) -> PathBuf {
    let name = match word_bits {
        32 => "_expected_synthetic.rs",
        _ => "_expected_synthetic16.rs",
    };
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}
