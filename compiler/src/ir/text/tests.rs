//! Round trips of built and quantized programs, odd values, and located errors.

use super::*;
use crate::controller::Builder;
use crate::ir::*;

/// A small program with a grid lookup, a clamp, a state and a status word.
fn small() -> Program {
    let mut b = Builder::generic("small \"test\" program", "small", 32);
    b.p.provenance = vec!["line one".into(), "line\ttwo ; not a comment".into()];
    let ax = b.axis(
        "x",
        "A",
        AxisKind::Linear {
            start: -1.0,
            step: 0.5,
        },
        5,
    );
    let x_in = b.input("x", "A", Ty::Fixed, -1.0, 1.0, "input x");
    let x = b.clamp(x_in, -1.0, 1.0);
    b.name(x, "x_c");
    let (k, acc) = b.state("acc", "A", -4.0, 4.0, 0.1, "accumulator");
    let raw: Vec<i64> = vec![-300, -100, 0, 100, 300];
    let t = b.table(Table {
        name: "tab".into(),
        unit: "V/A",
        doc: "a test table".into(),
        axes: vec![ax],
        repr: TableRepr::Grid {
            fmt: Format::new(16, 8),
            raw,
        },
        error: TableError {
            bound: 1e-3,
            node_max: 5e-4,
            node_rms: 2e-4,
            held_out_theta: None,
            held_out_current: Some(7e-4),
            midpoint_max: None,
            between_max: Some(9e-4),
            max_abs: 1.2,
        },
        choice: "grid".into(),
        quantity: "test".into(),
        slice: Some(-0.0),
    });
    let l = b.locate(ax, x);
    let w = b.weights(vec![l]);
    let g = b.interp(t, w, vec![]);
    let c = b.c(0.1, "1", "K = 0.1");
    let m = b.mul(c, g, "V/A");
    let s = b.add(acc, m);
    let next = b.clamp(s, -4.0, 4.0);
    b.set_next(k, next);
    b.output("g", "the lookup", g, BudgetKind::None);
    let st = b.status(vec![x]);
    b.output("status", "x outside", st, BudgetKind::None);
    b.p
}

fn round_trip(p: &Program) {
    let text = print(p);
    let q = parse(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(&q, p, "\n{text}");
    assert_eq!(print(&q), text);
}

#[test]
fn built_and_quantized_programs_round_trip() {
    let mut p = small();
    round_trip(&p);
    crate::quantize::quantize(&mut p).unwrap();
    assert!(p.nodes.iter().all(|n| n.info.is_some()));
    round_trip(&p);
}

#[test]
fn floats_round_trip_bit_for_bit() {
    let mut p = small();
    crate::quantize::quantize(&mut p).unwrap();
    let odd = [
        -0.0,
        f64::MIN_POSITIVE,
        5e-324,
        f64::MAX,
        f64::NEG_INFINITY,
        0.1 + 0.2,
        1.0 / 3.0,
        f64::from_bits(0x7ff8_0000_0000_0001),
    ];
    for (k, x) in odd.into_iter().enumerate() {
        let mut q = p.clone();
        q.nodes[0].info.as_mut().unwrap().err_tables = x;
        q.budget.torque = x;
        q.inputs[0].doc = format!("odd {k}");
        let back = parse(&print(&q)).unwrap();
        let a = back.nodes[0].info.unwrap().err_tables;
        assert_eq!(a.to_bits(), x.to_bits(), "{x:?}");
        assert_eq!(back.budget.torque.to_bits(), x.to_bits());
    }
}

#[test]
fn odd_names_and_units_round_trip() {
    let mut p = small();
    p.nodes[2].unit = "Q1.5";
    p.nodes[3].unit = "";
    p.nodes[4].unit = "basis";
    p.nodes[2].name = Some("with space".into());
    p.inputs[0].name = "fixed".into();
    p.prefix = "1bad".into();
    p.tables[0].unit = "[x]";
    round_trip(&p);
}

fn error_at(text: &str) -> (usize, usize, String) {
    let e = parse(text).unwrap_err();
    assert_eq!(e.kind, crate::error::Kind::Input);
    (e.line.unwrap(), e.column.unwrap(), e.message)
}

/// The printed small program with line `k` (0-based) changed by `f`.
fn edited(k: usize, f: impl Fn(&str) -> String) -> String {
    let text = print(&small());
    text.lines()
        .enumerate()
        .map(|(i, l)| if i == k { f(l) } else { l.to_string() })
        .collect::<Vec<_>>()
        .join("\n")
}

fn line_of(text: &str, start: &str) -> usize {
    text.lines().position(|l| l.starts_with(start)).unwrap()
}

#[test]
fn errors_name_line_and_column() {
    let text = print(&small());
    // an operand that is not defined above
    let k = line_of(&text, "v1 = clamp");
    let t = edited(k, |l| l.replace("v0,", "v9,"));
    let (line, col, m) = error_at(&t);
    assert_eq!(
        (line, col),
        (k + 1, t.lines().nth(k).unwrap().find("v9").unwrap() + 1)
    );
    assert!(m.contains("`v9` is not defined above"), "{m}");
    // an unknown op
    let t = edited(k, |l| l.replace("clamp", "clomp"));
    let (line, _, m) = error_at(&t);
    assert_eq!(line, k + 1);
    assert!(m.contains("unknown op `clomp`"), "{m}");
    // a bad format
    let kv = line_of(&text, "v0 = ");
    let t = edited(kv, |l| format!("{l} pin=Q40.40"));
    let (line, _, m) = error_at(&t);
    assert_eq!(line, kv + 1);
    assert!(m.contains("width"), "{m}");
    // an unknown attribute
    let t = edited(kv, |l| format!("{l} colour=red"));
    let (_, col, m) = error_at(&t);
    assert_eq!(col, t.lines().nth(kv).unwrap().find("colour").unwrap() + 1);
    assert!(m.contains("no attribute `colour`"), "{m}");
    // a table with a missing value
    let kt = line_of(&text, "        -300");
    let t = edited(kt, |l| l.replace(" 300", ""));
    let (line, _, m) = error_at(&t);
    assert_eq!(line, line_of(&text, "table t0") + 1);
    assert!(m.contains("4 raw values"), "{m}");
    // a port whose node is not its own
    let ki = line_of(&text, "input x");
    let t = edited(ki, |l| l.replace("node=v0", "node=v1"));
    let (line, _, m) = error_at(&t);
    assert_eq!(line, ki + 1);
    assert!(m.contains("must be `input 0`"), "{m}");
    // a type error (caught by the structural check), on the node's line
    let t = edited(k, |l| l.replace(": fixed", ": angle"));
    let (line, _, m) = error_at(&t);
    assert_eq!(line, k + 1, "{m}");
    assert!(m.contains("malformed program"), "{m}");
    // missing header
    let kp = line_of(&text, "budget ");
    let t = edited(kp, |_| String::new());
    assert!(error_at(&t).2.contains("no `budget` line"));
    // garbage never panics
    for cut in (0..text.len()).step_by(37) {
        if text.is_char_boundary(cut) {
            let _ = parse(&text[..cut]);
        }
    }
}

/// Lines removed, doubled or cut, and words swapped, never panic the parser.
#[test]
fn mangled_text_never_panics() {
    let mut p = small();
    crate::quantize::quantize(&mut p).unwrap();
    let text = print(&p);
    let lines: Vec<&str> = text.lines().collect();
    let join = |ls: Vec<&str>| ls.join("\n");
    for k in 0..lines.len() {
        let mut a = lines.clone();
        a.remove(k);
        let _ = parse(&join(a));
        let mut b = lines.clone();
        b.insert(k, lines[k]);
        let _ = parse(&join(b));
        let words: Vec<&str> = lines[k].split(' ').collect();
        for w in 0..words.len() {
            let mut c = lines.clone();
            let mut ws = words.clone();
            ws[w] = ["", "v99", "-1", "Q0.0", "[", "=", "\"", "0x", "inf", "#zz"][(k + w) % 10];
            let l = ws.join(" ");
            c[k] = &l;
            let _ = parse(&join(c));
        }
    }
}

/// The example of docs/ir-text.md is a program: it parses, is quantized and prints back as
/// itself (less its comment).
#[test]
fn the_documented_example_parses() {
    let doc = include_str!("../../../../docs/ir-text.md");
    let start = doc.find("```text\n").expect("an example") + 8;
    let text = &doc[start..start + doc[start..].find("```").unwrap()];
    let p = parse(text).unwrap_or_else(|e| panic!("docs/ir-text.md's example: {e}"));
    assert!(p.nodes.iter().all(|n| n.info.is_some()));
    let printed = print(&p);
    let body = |t: &str| -> Vec<String> {
        t.lines()
            .filter(|l| !l.starts_with(';'))
            .map(String::from)
            .collect()
    };
    assert_eq!(body(&printed), body(text));
    let mut it = crate::interp::Interpreter::new(&p);
    let mut st = vec![];
    // line(-0.5) = -0.25 V: -2^22 in Q7.24
    assert_eq!(it.step(&mut st, &[-(1 << 29)]), vec![-(1 << 22)]);
}
