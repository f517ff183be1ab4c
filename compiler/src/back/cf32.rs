//! The f32 C back end: the same program as the fixed-point C (the same nodes, the same stored
//! tables, dequantized), computed in single-precision float. For parts with an FPU, and the
//! baseline the fixed-point step is measured against (`scripts/bench.sh`).
//!
//! Owns: the float spelling of every op — engineering units throughout (A, V, rad, rad/s;
//! angles as float rad), locations as float positions, sine and cosine from a 64-sector table
//! and a Taylor step (no libm), the disk limit's `1/|v|` by a bit-level seed and three Newton
//! steps (no division, no square root). Must not: depend on the formats `quantize` chose
//! (only the tables' stored values).
//!
//! Accuracy: the float step approximates the same mathematics as the fixed-point one, so it
//! is checked against the f64 reference on the stored tables
//! (`compiler/tests/c_backend.rs`, `f32_step_tracks_the_reference`), not bit for bit.
//!
//! The API mirrors the fixed-point one: `foo_inputs_t`, `foo_outputs_t`, `foo_state_t` with
//! one `float` field per input, output and state (in engineering units; angles in rad), the
//! X-macros `FOO_INPUT_FIELDS(X)` etc. with `X(name, float, 0)`, `foo_reset` and `foo_step`.

use super::c::{CFiles, Options};
use super::sanitize;
use crate::error::{Diagnostic, Result};
use crate::ir::*;
use std::f64::consts::TAU;
use std::fmt::Write;

/// A float literal that round-trips.
fn fl(x: f64) -> String {
    let v = x as f32;
    if !v.is_finite() {
        return "0.0f".into();
    }
    let s = format!("{v:e}");
    format!("{s}f")
}

struct W<'p> {
    p: &'p Program,
    pf: String,
    /// Per node: its C expression(s) (a local name; Loc: i, j, w; Weights: w0..; pairs: parts).
    vals: Vec<Vec<String>>,
    body: Vec<String>,
    uses_trig: bool,
    uses_rsqrt: bool,
    uses_wrap: bool,
    uses_locate: bool,
    uses_clamp: bool,
}

impl W<'_> {
    fn v(&self, n: V) -> String {
        self.vals[n][0].clone()
    }
    fn name(&self, v: V) -> String {
        super::local_name(self.p, v)
    }
    fn let_f(&mut self, name: &str, e: String) -> String {
        self.body.push(format!("    const float {name} = {e};"));
        name.to_string()
    }
    fn node(&mut self, v: V) {
        let p = self.p;
        let n = &p.nodes[v];
        let name = self.name(v);
        self.body.push(format!(
            "    /* {} */",
            super::describe_plain(p, v).replace("*/", "* /")
        ));
        let vals = match &n.op {
            Op::Input(k) => {
                vec![self.let_f(&name, format!("in->{}", sanitize(&p.inputs[*k].name)))]
            }
            Op::State(k) => vec![self.let_f(&name, format!("s->{}", sanitize(&p.states[*k].name)))],
            Op::Const(c) => vec![self.let_f(&name, fl(*c))],
            Op::Add(a, b) => vec![self.let_f(&name, format!("{} + {}", self.v(*a), self.v(*b)))],
            Op::Sub(a, b) => vec![self.let_f(&name, format!("{} - {}", self.v(*a), self.v(*b)))],
            Op::Neg(a) => vec![self.let_f(&name, format!("-{}", self.v(*a)))],
            Op::Mul(a, b) => vec![self.let_f(&name, format!("{} * {}", self.v(*a), self.v(*b)))],
            Op::Rescale(a) => vec![self.v(*a)],
            Op::Clamp { x, lo, hi } => {
                self.uses_clamp = true;
                let x = self.v(*x);
                vec![self.let_f(
                    &name,
                    format!("{pf}_clampf({x}, {}, {})", fl(*lo), fl(*hi), pf = self.pf),
                )]
            }
            Op::Select {
                a,
                b,
                then,
                otherwise,
            } => vec![self.let_f(
                &name,
                format!(
                    "{} > {} ? {} : {}",
                    self.v(*a),
                    self.v(*b),
                    self.v(*then),
                    self.v(*otherwise)
                ),
            )],
            Op::Locate { axis, x, .. } => {
                self.uses_locate = true;
                self.uses_clamp = true;
                let ax = &p.axes[*axis];
                let len = ax.len;
                let x = self.v(*x);
                let (i, j, w) = (
                    format!("{name}_i"),
                    format!("{name}_j"),
                    format!("{name}_w"),
                );
                match ax.kind {
                    AxisKind::Linear { start, step } => {
                        let top = (len.max(2) - 2) as i64;
                        self.body.push(format!(
                            "    const float {name}_p = {pf}_clampf(({x} - {}) * {}, 0.0f, {});",
                            fl(start),
                            fl(1.0 / step),
                            fl((len - 1) as f64),
                            pf = self.pf
                        ));
                        self.body.push(format!(
                            "    const int32_t {i} = {pf}_mini((int32_t){name}_p, {top});",
                            pf = self.pf
                        ));
                        self.body.push(format!("    const int32_t {j} = {i} + 1;"));
                        self.body
                            .push(format!("    const float {w} = {name}_p - (float){i};"));
                    }
                    AxisKind::Angle { offset, period } => {
                        self.uses_wrap = true;
                        let k = period as f64 * len as f64 / TAU;
                        self.body.push(format!(
                            "    const float {name}_p = {pf}_wrapf(({x} - {}) * {}, {}, {});",
                            fl(offset),
                            fl(k),
                            fl(len as f64),
                            fl(1.0 / len as f64),
                            pf = self.pf
                        ));
                        self.body.push(format!(
                            "    const int32_t {i} = {pf}_mini((int32_t){name}_p, {});",
                            len - 1,
                            pf = self.pf
                        ));
                        self.body.push(format!(
                            "    const int32_t {j} = {i} + 1 == {len} ? 0 : {i} + 1;"
                        ));
                        self.body
                            .push(format!("    const float {w} = {name}_p - (float){i};"));
                    }
                }
                vec![i, j, w]
            }
            Op::Advance { theta, turns } => {
                vec![self.let_f(
                    &name,
                    format!("{} + {} * {}", self.v(*theta), fl(TAU), self.v(*turns)),
                )]
            }
            Op::Turns(x) => vec![self.let_f(&name, format!("{} * {}", fl(TAU), self.v(*x)))],
            Op::Status(cs) => {
                let mut terms = vec![];
                for (k, &c) in cs.iter().enumerate() {
                    let Op::Clamp { x, lo, hi } = p.nodes[c].op else {
                        unreachable!("quantize checked status flags")
                    };
                    let x = self.v(x);
                    terms.push(format!(
                        "(({x} < {} || {x} > {}) ? {}.0f : 0.0f)",
                        fl(lo),
                        fl(hi),
                        1u64 << k
                    ));
                }
                let e = if terms.is_empty() {
                    "0.0f".to_string()
                } else {
                    terms.join(" + ")
                };
                vec![self.let_f(&name, e)]
            }
            Op::Phase {
                theta, k, exact, ..
            } => {
                vec![self.let_f(
                    &name,
                    format!("{}.0f * {} + {}", k, self.v(*theta), fl(*exact)),
                )]
            }
            Op::Weights(locs) => {
                // as the contract orders them: axis by axis, the upper node's share split off
                let mut w: Vec<String> = vec!["1.0f".into()];
                for (k, &l) in locs.iter().enumerate() {
                    let wk = self.vals[l][2].clone();
                    let half = w.len();
                    let mut next = vec![String::new(); 2 * half];
                    for (m, x) in w.iter().enumerate() {
                        let u = if x == "1.0f" {
                            wk.clone()
                        } else {
                            self.let_f(&format!("{name}_u{k}_{m}"), format!("{x} * {wk}"))
                        };
                        next[m + half] = u.clone();
                        next[m] = self.let_f(&format!("{name}_w{k}_{m}"), format!("{x} - {u}"));
                    }
                    w = next;
                }
                w
            }
            Op::Trig(ph) => {
                self.uses_trig = true;
                let (c, s) = (format!("{name}_c"), format!("{name}_s"));
                self.body.push(format!("    float {c}, {s};"));
                self.body.push(format!(
                    "    {}_sincosf({}, &{c}, &{s});",
                    self.pf,
                    self.v(*ph)
                ));
                vec![c, s]
            }
            Op::Interp {
                table, at, basis, ..
            } => {
                let t = &p.tables[*table];
                let locs = p.weight_locs(*at).to_vec();
                let dims: Vec<usize> = t.axes.iter().map(|&a| p.axes[a].len).collect();
                let nax = dims.len();
                let mut stride = vec![1usize; nax];
                for k in (0..nax.saturating_sub(1)).rev() {
                    stride[k] = stride[k + 1] * dims[k + 1];
                }
                let index = |this: &Self, c: usize, rec: usize| -> String {
                    let terms: Vec<String> = (0..nax)
                        .map(|k| {
                            let node = &this.vals[locs[k]][if c >> k & 1 == 1 { 1 } else { 0 }];
                            if stride[k] * rec == 1 {
                                node.clone()
                            } else {
                                format!("{node} * {}", stride[k] * rec)
                            }
                        })
                        .collect();
                    if terms.is_empty() {
                        "0".into()
                    } else {
                        terms.join(" + ")
                    }
                };
                let tab = format!("{}_tab_{}", self.pf, sanitize(&t.name));
                let ws = self.vals[*at].clone();
                let mut acc = vec![];
                for (c, wc) in ws.iter().enumerate() {
                    let val = match &t.repr {
                        TableRepr::Grid { .. } => format!("{tab}[{}]", index(self, c, 1)),
                        TableRepr::Fourier { .. } => {
                            let rec = t.repr.record() - 1;
                            let node = format!("{name}_n{c}");
                            let ix = index(self, c, 1);
                            self.body.push(format!("    const int32_t {node} = {ix};"));
                            let mut s = format!("{tab}_mean[{node}]");
                            for (h, &b) in basis.iter().enumerate() {
                                let hi = if rec == 1 {
                                    node.clone()
                                } else {
                                    format!("{node} * {rec} + {h}")
                                };
                                let _ = write!(s, " + {tab}_harm[{hi}] * {}", self.v(b));
                            }
                            self.let_f(&format!("{name}_c{c}"), s)
                        }
                    };
                    acc.push(format!("{wc} * {val}"));
                }
                vec![self.let_f(&name, acc.join(" + "))]
            }
            Op::DiskLimit { x, y, r, .. } => {
                self.uses_rsqrt = true;
                let (x, y) = (self.v(*x), self.v(*y));
                let m2 = self.let_f(&format!("{name}_m2"), format!("{x} * {x} + {y} * {y}"));
                let sc = self.let_f(
                    &format!("{name}_s"),
                    format!(
                        "{m2} > {} ? {} * {}_rsqrtf({m2}) : 1.0f",
                        fl(r * r),
                        fl(*r),
                        self.pf
                    ),
                );
                let a = self.let_f(&format!("{name}_x"), format!("{x} * {sc}"));
                let b = self.let_f(&format!("{name}_y"), format!("{y} * {sc}"));
                vec![a, b, sc]
            }
            Op::Part(a, k) => vec![self.vals[*a][*k as usize].clone()],
        };
        self.vals[v] = vals;
    }
}

/// Append `(void)x;` after the declaration of every local `x` no later line reads (C warns
/// about unused variables; the lowering keeps one local per node).
fn void_unused(body: Vec<String>, tail: &[String]) -> Vec<String> {
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let reads = |line: &str, name: &str| {
        line.match_indices(name).any(|(k, _)| {
            let before = line[..k].chars().next_back().is_none_or(|c| !ident(c));
            let after = line[k + name.len()..]
                .chars()
                .next()
                .is_none_or(|c| !ident(c));
            before && after
        })
    };
    let declared = |line: &str| -> Vec<String> {
        let t = line.trim_start();
        let rest = if let Some(r) = t.strip_prefix("const float ") {
            r
        } else if let Some(r) = t.strip_prefix("const int32_t ") {
            r
        } else if let Some(r) = t.strip_prefix("float ") {
            return r
                .trim_end_matches(';')
                .split(", ")
                .map(str::to_string)
                .collect();
        } else {
            return vec![];
        };
        rest.split(" =")
            .next()
            .map(|n| vec![n.to_string()])
            .unwrap_or_default()
    };
    let mut out = vec![];
    for (k, line) in body.iter().enumerate() {
        out.push(line.clone());
        for n in declared(line) {
            let later = body[k + 1..]
                .iter()
                .any(|l| !l.trim_start().starts_with("/*") && reads(l, &n))
                || tail.iter().any(|l| reads(l, &n));
            let written_by_call = body[k + 1..].iter().any(|l| l.contains(&format!("&{n}")));
            if !later && !written_by_call {
                out.push(format!("    (void){n};"));
            }
        }
    }
    out
}

fn array(out: &mut String, name: &str, vals: &[f64], doc: &str) {
    let _ = writeln!(out, "\n/* {} */", doc.replace("*/", "* /"));
    let _ = writeln!(out, "static const float {name}[{}] = {{", vals.len());
    for chunk in vals.chunks(8) {
        let cells: Vec<String> = chunk.iter().map(|&v| fl(v)).collect();
        let _ = writeln!(out, "    {},", cells.join(", "));
    }
    let _ = writeln!(out, "}};");
}

/// Emit `p` as float C: the same two files as [`super::c::write`], with float fields.
pub fn write(p: &Program, opts: &Options) -> Result<CFiles> {
    let pf = sanitize(opts.prefix.as_deref().unwrap_or(&p.prefix));
    if pf.is_empty() || pf.starts_with(|c: char| c.is_ascii_digit()) {
        return Err(Diagnostic::internal(format!(
            "f32 C back end: prefix `{pf}` is not a C identifier"
        )));
    }
    let uc = pf.to_ascii_uppercase();
    let mut w = W {
        p,
        pf: pf.clone(),
        vals: vec![vec![]; p.nodes.len()],
        body: vec![],
        uses_trig: false,
        uses_rsqrt: false,
        uses_wrap: false,
        uses_locate: false,
        uses_clamp: false,
    };
    for v in 0..p.nodes.len() {
        w.node(v);
    }
    let mut tail: Vec<String> = p.outputs.iter().map(|o| w.v(o.value)).collect();
    tail.extend(p.states.iter().map(|s| w.v(s.next)));
    w.body = void_unused(std::mem::take(&mut w.body), &tail);
    let header_name = format!("{pf}.h");
    let source_name = format!("{pf}.c");
    let banner = |file: &str, what: &str| {
        let mut b = format!(
            "/* {file}: {what} of {}, generated by pmsmc {} (single-precision float; the same \
             program and tables as the fixed-point output). Do not edit. */\n",
            p.name,
            env!("CARGO_PKG_VERSION")
        );
        for l in &p.provenance {
            let _ = writeln!(b, "/* {} */", l.replace("*/", "* /"));
        }
        b
    };
    // header
    let mut h = banner(&header_name, "the API");
    let _ = writeln!(h, "#ifndef {uc}_H\n#define {uc}_H\n\n#include <stdint.h>\n");
    let list = |h: &mut String, what: &str, names: Vec<(String, String)>| {
        let _ = writeln!(h, "/* {what}: engineering units (angles in rad). */");
        let _ = writeln!(h, "#define {uc}_{}_FIELDS(X) \\", what.to_ascii_uppercase());
        for (k, (n, _)) in names.iter().enumerate() {
            let end = if k + 1 == names.len() { "" } else { " \\" };
            let _ = writeln!(h, "    X({n}, float, 0){end}");
        }
        if names.is_empty() {
            let _ = writeln!(h, "    /* none */");
        }
        let _ = writeln!(h, "typedef struct {{");
        for (n, d) in &names {
            let _ = writeln!(h, "    float {n}; /* {} */", d.replace("*/", "* /"));
        }
        if names.is_empty() {
            let _ = writeln!(h, "    char unused;");
        }
        let _ = writeln!(
            h,
            "}} {pf}_{}_t;\n",
            if what == "state" {
                "state".to_string()
            } else {
                format!("{what}s")
            }
        );
    };
    list(
        &mut h,
        "input",
        p.inputs
            .iter()
            .map(|i| (sanitize(&i.name), format!("{} [{}]", i.doc, i.unit)))
            .collect(),
    );
    list(
        &mut h,
        "output",
        p.outputs
            .iter()
            .map(|o| (sanitize(&o.name), o.doc.clone()))
            .collect(),
    );
    list(
        &mut h,
        "state",
        p.states
            .iter()
            .map(|s| (sanitize(&s.name), format!("{} [{}]", s.doc, s.unit)))
            .collect(),
    );
    let _ = writeln!(
        h,
        "void {pf}_reset({pf}_state_t *s);\nvoid {pf}_step({pf}_state_t *s, const {pf}_inputs_t *in, {pf}_outputs_t *out);\n\n#endif"
    );
    // source
    let mut c = banner(&source_name, "the step");
    let _ = writeln!(c, "#include \"{header_name}\"");
    if w.uses_clamp {
        let _ = writeln!(c, "\nstatic float {pf}_clampf(float x, float lo, float hi)\n{{\n    return x < lo ? lo : (x > hi ? hi : x);\n}}");
    }
    if w.uses_locate {
        let _ = writeln!(
            c,
            "\nstatic int32_t {pf}_mini(int32_t a, int32_t b)\n{{\n    return a < b ? a : b;\n}}"
        );
    }
    if w.uses_wrap {
        let _ = writeln!(
            c,
            "\n/* x mod len in [0, len), for |x| below 2^24 (inv_len = 1/len). */\nstatic float {pf}_wrapf(float x, float len, float inv_len)\n{{\n    float q = x * inv_len;\n    int32_t k = (int32_t)q;\n    if ((float)k > q) {{\n        k -= 1;\n    }}\n    x -= (float)k * len;\n    if (x >= len) {{\n        x -= len;\n    }}\n    if (x < 0.0f) {{\n        x += len;\n    }}\n    return x;\n}}"
        );
    }
    for t in &p.tables {
        let doc = format!("{} [{}]: {}", t.name, t.unit, t.choice);
        let name = format!("{pf}_tab_{}", sanitize(&t.name));
        match &t.repr {
            TableRepr::Grid { fmt, raw } => {
                let v: Vec<f64> = raw.iter().map(|&r| fmt.to_f64(r)).collect();
                array(&mut c, &name, &v, &doc);
            }
            TableRepr::Fourier {
                mean_fmt,
                harm_fmt,
                raw,
                ..
            } => {
                let rec = t.repr.record();
                let m: Vec<f64> = raw
                    .iter()
                    .step_by(rec)
                    .map(|&r| mean_fmt.to_f64(r))
                    .collect();
                let hs: Vec<f64> = raw
                    .chunks(rec)
                    .flat_map(|x| x[1..].iter().map(|&r| harm_fmt.to_f64(r)))
                    .collect();
                array(
                    &mut c,
                    &format!("{name}_mean"),
                    &m,
                    &format!("{doc} (mean)"),
                );
                array(
                    &mut c,
                    &format!("{name}_harm"),
                    &hs,
                    &format!("{doc} (harmonics)"),
                );
            }
        }
    }
    if w.uses_trig {
        let mut v = vec![];
        for i in 0..64 {
            let a = TAU * i as f64 / 64.0;
            v.push(a.cos());
            v.push(a.sin());
        }
        array(
            &mut c,
            &format!("{pf}_sector"),
            &v,
            "cos, sin of 2 pi i / 64, i = 0..63",
        );
        let _ = writeln!(
            c,
            "\n/* cos and sin of ph (rad, |ph| below 2^20): the nearest of 64 sectors and a Taylor step\n * over the rest (at most pi/64): fourth order in the cosine, third in the sine. */\nstatic void {pf}_sincosf(float ph, float *c, float *s)\n{{\n    const float x = ph * {k} + 0.5f;\n    int32_t n = (int32_t)x;\n    if ((float)n > x) {{\n        n -= 1;\n    }}\n    const float l = (x - 0.5f - (float)n) * {step};\n    const float l2 = l * l;\n    const float a = l2 * (0.5f - l2 * {k24});\n    const float b = l * (1.0f - l2 * {k6});\n    const uint32_t i = ((uint32_t)n & 63u) * 2u;\n    const float c0 = {pf}_sector[i], s0 = {pf}_sector[i + 1u];\n    *c = c0 - c0 * a - s0 * b;\n    *s = s0 - s0 * a + c0 * b;\n}}",
            k = fl(64.0 / TAU),
            step = fl(TAU / 64.0),
            k24 = fl(1.0 / 24.0),
            k6 = fl(1.0 / 6.0)
        );
    }
    if w.uses_rsqrt {
        let _ = writeln!(
            c,
            "\n/* 1/sqrt(x) for x > 0: a seed from the bits of x and three Newton steps (no division, no\n * square root). */\nstatic float {pf}_rsqrtf(float x)\n{{\n    union {{ float f; uint32_t u; }} v;\n    v.f = x;\n    v.u = 0x5f375a86u - (v.u >> 1);\n    float y = v.f;\n    y = y * (1.5f - 0.5f * x * y * y);\n    y = y * (1.5f - 0.5f * x * y * y);\n    y = y * (1.5f - 0.5f * x * y * y);\n    return y;\n}}"
        );
    }
    let _ = writeln!(c, "\nvoid {pf}_reset({pf}_state_t *s)\n{{");
    for st in &p.states {
        let _ = writeln!(c, "    s->{} = {};", sanitize(&st.name), fl(st.init));
    }
    if p.states.is_empty() {
        let _ = writeln!(c, "    (void)s;");
    }
    let _ = writeln!(
        c,
        "}}\n\nvoid {pf}_step({pf}_state_t *s, const {pf}_inputs_t *in, {pf}_outputs_t *out)\n{{"
    );
    for l in &w.body {
        let _ = writeln!(c, "{l}");
    }
    for o in &p.outputs {
        let _ = writeln!(c, "    out->{} = {};", sanitize(&o.name), w.v(o.value));
    }
    for st in &p.states {
        let _ = writeln!(c, "    s->{} = {};", sanitize(&st.name), w.v(st.next));
    }
    let _ = writeln!(c, "    (void)in;\n    (void)out;\n}}");
    Ok(CFiles {
        header_name,
        header: h,
        source_name,
        source: c,
    })
}
