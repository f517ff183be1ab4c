//! The C writer: fills the askama skeletons (`templates/c/header.h`, `templates/c/source.c`)
//! with the fields, the tables, the helpers the program uses and the step body.
//!
//! Every expression follows the numeric contract literally: values are read into
//! `int64_t`, rescaled (multiplication by a power of two upwards, round-half-up shift
//! downwards), saturated to the node width and stored with an explicit cast. Helpers that
//! the program does not use are not emitted (`-Wunused-function` stays quiet).

use std::collections::BTreeSet;

use askama::Template;

use super::{CFiles, Options};
use crate::back::{const_comment, field_comment, local_name, sanitize, table_comment};
use crate::error::{Diagnostic, Result};
use crate::ir::*;

/// Table values per initializer row.
const ROW: usize = 12;
/// Comment lines are wrapped at this column.
const WRAP: usize = 96;

/// One struct field of the API.
struct Field {
    name: String,
    ctype: &'static str,
    /// Fraction bits (0 for binary angles).
    frac: i32,
    /// The field's documentation, as indented comment lines.
    doc: String,
}

#[derive(Template)]
#[template(path = "c/header.h", escape = "none")]
struct Header<'a> {
    banner: &'a str,
    guard: String,
    pf: &'a str,
    uc: &'a str,
    word_bits: u32,
    defines: Vec<String>,
    inputs: Vec<Field>,
    outputs: Vec<Field>,
    states: Vec<Field>,
    /// C99 has no empty structs: a placeholder member for an empty field list.
    no_inputs: bool,
    no_outputs: bool,
    no_states: bool,
}

/// One table as a C array.
struct CTable {
    comment: String,
    name: String,
    len: usize,
    rows: Vec<String>,
}

/// Which helpers the step uses.
#[derive(Default)]
struct Uses {
    sat: bool,
    floor_shr: bool,
    round_shr: bool,
    clamp: bool,
    loc: bool,
    locate_linear: bool,
    locate_angle: bool,
    rsqrt: bool,
    disk_limit: bool,
    /// Arities of the interpolation helpers.
    interp: BTreeSet<usize>,
}

#[derive(Template)]
#[template(path = "c/source.c", escape = "none")]
struct Source<'a> {
    banner: &'a str,
    header_name: &'a str,
    pf: &'a str,
    wt: &'static str,
    tt: &'static str,
    wmin: &'static str,
    wmax: &'static str,
    /// `Program::weight_bits` and derived literals.
    wb: u32,
    wb_mask: String,
    word_bits: u32,
    angle_shift: u32,
    uses: &'a Uses,
    seed: Vec<String>,
    interp_helpers: Vec<String>,
    tables: Vec<CTable>,
    reset: Vec<String>,
    body: Vec<String>,
}

pub(super) struct Writer<'p> {
    p: &'p Program,
    /// Lower-case symbol prefix, and its upper-case form for macros.
    pf: String,
    uc: String,
    /// C type of a signal word and of a table entry.
    wt: &'static str,
    tt: &'static str,
    names: Vec<String>,
    tab_names: Vec<String>,
    uses: Uses,
}

impl<'p> Writer<'p> {
    pub(super) fn new(p: &'p Program, opts: &Options) -> Result<Writer<'p>> {
        let pf = sanitize(opts.prefix.as_deref().unwrap_or(&p.prefix));
        if pf.is_empty() || pf.starts_with(|c: char| c.is_ascii_digit()) {
            return Err(Diagnostic::internal(format!(
                "C back end: prefix `{pf}` is not a C identifier"
            )));
        }
        let wt = match p.word_bits {
            16 => "int16_t",
            32 => "int32_t",
            w => {
                return Err(Diagnostic::internal(format!(
                    "C back end: no C type for {w}-bit words"
                )))
            }
        };
        let tt = match p.table_bits {
            8 => "int8_t",
            16 => "int16_t",
            32 => "int32_t",
            w => {
                return Err(Diagnostic::internal(format!(
                    "C back end: no C type for {w}-bit tables"
                )))
            }
        };
        if p.weight_bits == 0 || p.weight_bits > 30 {
            return Err(Diagnostic::internal(format!(
                "C back end: weight_bits {} not in 1..=30",
                p.weight_bits
            )));
        }
        for (v, n) in p.nodes.iter().enumerate() {
            let ok = match n.ty {
                Ty::Fixed => n.fmt.is_some_and(|f| f.width == p.word_bits) && n.info.is_some(),
                Ty::Loc => matches!(
                    n.op,
                    Op::Locate {
                        params: Some(_),
                        ..
                    }
                ),
                Ty::Pair => {
                    matches!(
                        n.op,
                        Op::DiskLimit {
                            params: Some(_),
                            ..
                        }
                    ) && n.fmt.is_some_and(|f| f.width == p.word_bits)
                }
                Ty::Angle => true,
            };
            if !ok {
                return Err(Diagnostic::internal(format!(
                    "C back end: node {v} ({}) is not quantized for {}-bit words",
                    p.value_name(v),
                    p.word_bits
                )));
            }
            // The interpolation helpers rescale table values upwards only (contract).
            if let Op::Interp { table, .. } = n.op {
                let TableRepr::Grid { fmt, .. } = &p.tables[table].repr;
                if fmt.is_some_and(|ft| n.fmt.is_some_and(|fo| fo.frac < ft.frac)) {
                    return Err(Diagnostic::internal(format!(
                        "C back end: node {v} interpolates to fewer fraction bits than its table has"
                    )));
                }
            }
        }
        let mut tab_names: Vec<String> = vec![];
        for (k, t) in p.tables.iter().enumerate() {
            let TableRepr::Grid { fmt, raw, values } = &t.repr;
            if fmt.map(|f| f.width) != Some(p.table_bits) || raw.len() != values.len() {
                return Err(Diagnostic::internal(format!(
                    "C back end: table {} is not quantized",
                    t.name
                )));
            }
            let mut n = format!("{pf}_tab_{}", sanitize(&t.name));
            if tab_names.contains(&n) {
                n = format!("{n}_{k}");
            }
            tab_names.push(n);
        }
        for o in &p.outputs {
            if !matches!(p.nodes[o.value].ty, Ty::Fixed | Ty::Angle) {
                return Err(Diagnostic::internal(format!(
                    "C back end: output {} is not a number",
                    o.name
                )));
            }
        }
        let names = (0..p.nodes.len()).map(|v| local_name(p, v)).collect();
        Ok(Writer {
            p,
            uc: pf.to_ascii_uppercase(),
            pf,
            wt,
            tt,
            names,
            tab_names,
            uses: Uses::default(),
        })
    }

    pub(super) fn finish(mut self) -> Result<CFiles> {
        let p = self.p;
        let header_name = format!("{}.h", self.pf);
        let source_name = format!("{}.c", self.pf);
        let body = self.step_body();
        let reset = self.reset_body();
        let tables = self.tables();
        let interp_helpers = self
            .uses
            .interp
            .iter()
            .map(|&n| self.interp_helper(n))
            .collect();
        let render_err =
            |e: askama::Error| Diagnostic::internal(format!("C back end: template: {e}"));

        let header_banner = self.banner(&header_name, "the API");
        let (inputs, outputs, states) = self.fields();
        let mut defines = vec![];
        for (kind, list) in [("IN", &inputs), ("OUT", &outputs), ("STATE", &states)] {
            for f in list.iter().filter(|f| f.ctype != "uint32_t") {
                let frac = if f.frac < 0 {
                    format!("({})", f.frac)
                } else {
                    f.frac.to_string()
                };
                defines.push(format!(
                    "#define {}_{kind}_{}_FRAC {frac}",
                    self.uc,
                    f.name.to_ascii_uppercase()
                ));
            }
        }
        let header = Header {
            banner: &header_banner,
            guard: format!("{}_H", self.uc),
            pf: &self.pf,
            uc: &self.uc,
            word_bits: p.word_bits,
            defines,
            no_inputs: inputs.is_empty(),
            no_outputs: outputs.is_empty(),
            no_states: states.is_empty(),
            inputs,
            outputs,
            states,
        }
        .render()
        .map_err(render_err)?;

        let source_banner = self.banner(&source_name, "the step");
        let wb = p.weight_bits;
        let (wmin, wmax) = if p.word_bits == 16 {
            ("INT16_MIN", "INT16_MAX")
        } else {
            ("INT32_MIN", "INT32_MAX")
        };
        let source = Source {
            banner: &source_banner,
            header_name: &header_name,
            pf: &self.pf,
            wt: self.wt,
            tt: self.tt,
            wmin,
            wmax,
            wb,
            wb_mask: format!("0x{:X}u", (1u64 << wb) - 1),
            word_bits: p.word_bits,
            angle_shift: 32 - wb,
            uses: &self.uses,
            seed: rows(
                &rsqrt_seed()
                    .iter()
                    .map(|v| v.to_string())
                    .collect::<Vec<_>>(),
                5,
            ),
            interp_helpers,
            tables,
            reset,
            body,
        }
        .render()
        .map_err(render_err)?;
        Ok(CFiles {
            header_name,
            header: with_newline(header),
            source_name,
            source: with_newline(source),
        })
    }

    fn banner(&self, file: &str, what: &str) -> String {
        let p = self.p;
        let mut lines = vec![
            format!("{file}: {}, {what}.", p.name),
            format!(
                "Generated by pmsmc {}. Do not edit: change the spec and regenerate.",
                env!("CARGO_PKG_VERSION")
            ),
        ];
        lines.extend(p.provenance.iter().cloned());
        lines.push(format!(
            "Fixed point: {}-bit signals, {}-bit tables, {}-bit interpolation weights; bit-exact \
             against the pmsmc interpreter (docs/numeric-contract.md). C99, stdint.h only.",
            p.word_bits, p.table_bits, p.weight_bits
        ));
        let mut s = String::from("/*\n");
        for l in lines {
            for w in wrap(&l.replace("*/", "* /"), WRAP - 3) {
                s.push_str(&format!(" * {w}\n").replace(" \n", "\n"));
            }
        }
        s.push_str(" */");
        s
    }

    fn field(&self, name: &str, v: V, lo: f64, hi: f64, doc: &str) -> Field {
        let n = &self.p.nodes[v];
        let (ctype, frac) = match n.ty {
            Ty::Angle => ("uint32_t", 0),
            _ => (self.wt, self.p.fmt(v).frac),
        };
        Field {
            name: sanitize(name),
            ctype,
            frac,
            doc: comment(&field_comment(self.p, v, lo, hi, doc), "    "),
        }
    }

    fn fields(&self) -> (Vec<Field>, Vec<Field>, Vec<Field>) {
        let p = self.p;
        let inputs = p
            .inputs
            .iter()
            .map(|i| self.field(&i.name, i.node, i.lo, i.hi, &i.doc))
            .collect();
        let outputs = p
            .outputs
            .iter()
            .map(|o| {
                let (lo, hi) = match p.nodes[o.value].ty {
                    Ty::Fixed => (p.info(o.value).lo, p.info(o.value).hi),
                    _ => (0.0, 0.0),
                };
                self.field(&o.name, o.value, lo, hi, &o.doc)
            })
            .collect();
        let states = p
            .states
            .iter()
            .map(|s| self.field(&s.name, s.node, s.lo, s.hi, &s.doc))
            .collect();
        (inputs, outputs, states)
    }

    fn tables(&self) -> Vec<CTable> {
        let p = self.p;
        p.tables
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let TableRepr::Grid { raw, .. } = &t.repr;
                let lits: Vec<String> = raw.iter().map(|&r| c_int(r)).collect();
                CTable {
                    comment: comment(&table_comment(p, t), ""),
                    name: self.tab_names[k].clone(),
                    len: raw.len(),
                    rows: rows(&lits, ROW),
                }
            })
            .collect()
    }

    fn reset_body(&self) -> Vec<String> {
        let p = self.p;
        let mut out = vec![];
        if p.states.is_empty() {
            out.push("    (void)s;".to_string());
        }
        for (k, s) in p.states.iter().enumerate() {
            let f = p.state_fmt(k);
            let raw = f.quantize(s.init);
            out.push(comment(
                &format!("{}: reset value {} {} as {}", s.name, s.init, s.unit, f.q()),
                "    ",
            ));
            out.push(format!("    s->{} = {};", sanitize(&s.name), c_int(raw)));
        }
        out
    }

    /// `(int64_t)n<v>`: a node's value as a 64-bit intermediate.
    fn val(&self, v: V) -> String {
        format!("(int64_t){}", self.names[v])
    }

    /// The contract's `rescale(x, from, to)` as a C expression (`x` must be an operand of
    /// a multiplication: an identifier, a cast identifier or parenthesized).
    fn rescale(&mut self, x: &str, from: i32, to: i32) -> String {
        match to.cmp(&from) {
            std::cmp::Ordering::Equal => x.to_string(),
            std::cmp::Ordering::Greater => format!("{x} * ((int64_t)1 << {})", to - from),
            std::cmp::Ordering::Less => {
                self.uses.round_shr = true;
                self.uses.floor_shr = true;
                format!("{}_round_shr({x}, {})", self.pf, from - to)
            }
        }
    }

    /// `(wt)sat(x)`.
    fn sat(&mut self, x: &str) -> String {
        self.uses.sat = true;
        format!("({}){}_sat({x})", self.wt, self.pf)
    }

    fn frac(&self, v: V) -> i32 {
        self.p.fmt(v).frac
    }

    /// A short description of a fixed-point node: op, unit, format, proven range.
    fn describe(&self, v: V) -> String {
        format!("{} {}", self.p.nodes[v].op.mnemonic(), self.value(v))
    }

    /// Unit, format and proven range of a fixed-point node.
    fn value(&self, v: V) -> String {
        let p = self.p;
        let n = &p.nodes[v];
        let f = p.fmt(v);
        let i = p.info(v);
        let unit = if n.unit.is_empty() {
            String::new()
        } else {
            format!("{} ", n.unit)
        };
        format!("{unit}as {}, range [{:.6e}, {:.6e}]", f.q(), i.lo, i.hi)
    }

    fn step_body(&mut self) -> Vec<String> {
        let p = self.p;
        let mut out: Vec<String> = vec![];
        let mut used = vec![false; p.nodes.len()];
        for n in &p.nodes {
            for o in n.op.operands() {
                used[o] = true;
            }
        }
        for o in &p.outputs {
            used[o.value] = true;
        }
        for s in &p.states {
            used[s.next] = true;
        }
        if p.inputs.is_empty() {
            out.push("    (void)in;".into());
        }
        if p.outputs.is_empty() {
            out.push("    (void)out;".into());
        }
        if p.states.is_empty() {
            out.push("    (void)s;".into());
        }
        for (v, &is_used) in used.iter().enumerate() {
            let (what, stmt) = self.node(v);
            out.extend(comment(&what, "    ").lines().map(String::from));
            out.push(format!("    {stmt}"));
            if !is_used {
                out.push(format!("    (void){};", self.names[v]));
            }
        }
        out.push(String::new());
        out.push("    /* outputs */".into());
        for o in &p.outputs {
            out.push(format!(
                "    out->{} = {};",
                sanitize(&o.name),
                self.names[o.value]
            ));
        }
        out.push(String::new());
        out.push("    /* next state, in the state formats */".into());
        for (k, s) in p.states.iter().enumerate() {
            let x = self.val(s.next);
            let r = self.rescale(&x, self.frac(s.next), p.state_fmt(k).frac);
            let st = self.sat(&r);
            out.push(format!("    s->{} = {st};", sanitize(&s.name)));
        }
        out
    }

    /// The comment and the C statement of node `v`.
    fn node(&mut self, v: V) -> (String, String) {
        let p = self.p;
        let n = &p.nodes[v];
        let name = self.names[v].clone();
        let pf = self.pf.clone();
        let wt = self.wt;
        match &n.op {
            Op::Input(k) => {
                let port = &p.inputs[*k];
                let ty = if n.ty == Ty::Angle { "uint32_t" } else { wt };
                let what = if n.ty == Ty::Angle {
                    format!("input {}: binary angle", port.name)
                } else {
                    format!("input {}: {}", port.name, self.value(v))
                };
                (
                    what,
                    format!("const {ty} {name} = in->{};", sanitize(&port.name)),
                )
            }
            Op::State(k) => {
                let s = &p.states[*k];
                (
                    format!("state {}: {}", s.name, self.value(v)),
                    format!("const {wt} {name} = s->{};", sanitize(&s.name)),
                )
            }
            Op::Const(c) => {
                let raw = p.fmt(v).quantize(*c);
                (
                    const_comment(p, v),
                    format!("const {wt} {name} = {};", c_int(raw)),
                )
            }
            Op::Add(a, b) | Op::Sub(a, b) => {
                let (fa, fb, fo) = (self.frac(*a), self.frac(*b), self.frac(v));
                let f = align_frac(fa, fb);
                let x = self.rescale(&self.val(*a), fa, f);
                let y = self.rescale(&self.val(*b), fb, f);
                let op = if matches!(n.op, Op::Add(..)) {
                    "+"
                } else {
                    "-"
                };
                let r = self.rescale(&format!("({x} {op} {y})"), f, fo);
                (
                    self.describe(v),
                    format!("const {wt} {name} = {};", self.sat(&r)),
                )
            }
            Op::Neg(a) => {
                let r = self.rescale(&format!("(-{})", self.val(*a)), self.frac(*a), self.frac(v));
                (
                    self.describe(v),
                    format!("const {wt} {name} = {};", self.sat(&r)),
                )
            }
            Op::Mul(a, b) => {
                let x = format!("({} * {})", self.val(*a), self.val(*b));
                let r = self.rescale(&x, self.frac(*a) + self.frac(*b), self.frac(v));
                (
                    self.describe(v),
                    format!("const {wt} {name} = {};", self.sat(&r)),
                )
            }
            Op::Clamp { x, lo, hi } => {
                let fo = p.fmt(v);
                let (l, h) = clamp_bounds(*lo, *hi, fo);
                let r = self.rescale(&self.val(*x), self.frac(*x), fo.frac);
                self.uses.clamp = true;
                let what = format!(
                    "{}; bounds [{lo}, {hi}] {} = [{}, {}] raw",
                    self.describe(v),
                    n.unit,
                    l,
                    h
                );
                (
                    what,
                    format!(
                        "const {wt} {name} = ({wt}){pf}_clamp({r}, {}, {});",
                        c_int(l),
                        c_int(h)
                    ),
                )
            }
            Op::Select {
                a,
                b,
                then,
                otherwise,
            } => {
                let (fa, fb, fo) = (self.frac(*a), self.frac(*b), self.frac(v));
                let f = align_frac(fa, fb);
                let x = self.rescale(&self.val(*a), fa, f);
                let y = self.rescale(&self.val(*b), fb, f);
                let t = self.rescale(&self.val(*then), self.frac(*then), fo);
                let e = self.rescale(&self.val(*otherwise), self.frac(*otherwise), fo);
                let what = format!(
                    "{}: {} > {} ? {} : {}",
                    self.describe(v),
                    self.names[*a],
                    self.names[*b],
                    self.names[*then],
                    self.names[*otherwise]
                );
                let s = self.sat(&format!("{x} > {y} ? {t} : {e}"));
                (what, format!("const {wt} {name} = {s};"))
            }
            Op::Rsqrt(x) => {
                self.uses.rsqrt = true;
                self.uses.floor_shr = true;
                self.uses.round_shr = true;
                let xn = &self.names[*x];
                let r = format!(
                    "{xn} > 0 ? {pf}_rsqrt((uint64_t){xn}, {}, {}) : INT64_MAX",
                    self.frac(*x),
                    self.frac(v)
                );
                (
                    format!(
                        "{} = 1/sqrt({xn}), operand as {}",
                        self.describe(v),
                        p.fmt(*x).q()
                    ),
                    format!("const {wt} {name} = {};", self.sat(&r)),
                )
            }
            Op::DiskLimit { x, y, r, params } => {
                let d = params.expect("checked in Writer::new");
                self.uses.disk_limit = true;
                self.uses.rsqrt = true;
                self.uses.sat = true;
                self.uses.floor_shr = true;
                self.uses.round_shr = true;
                let fo = p.fmt(v);
                let (fx, fy) = (self.frac(*x), self.frac(*y));
                let xf = self.rescale(&self.val(*x), fx, d.f);
                let yf = self.rescale(&self.val(*y), fy, d.f);
                let xo = self.rescale(&self.val(*x), fx, fo.frac);
                let yo = self.rescale(&self.val(*y), fy, fo.frac);
                let r2 = d.r2 as f64 * (-2.0 * d.f as f64).exp2();
                let what = format!(
                    "({}, {}) limited to the disk of radius {r} {u}, as {}: operands rounded to {} fraction bits, \
                     limited when x^2 + y^2 > {} ({} {u}^2); radius {} = {r} {u} with {} fraction bits, 1/|v| with {}",
                    self.names[*x],
                    self.names[*y],
                    fo.q(),
                    d.f,
                    d.r2,
                    r2,
                    d.r_raw,
                    d.fr,
                    d.fw,
                    u = n.unit
                );
                let stmt = format!(
                    "const {pf}_pair_t {name} = {pf}_disk_limit({xf}, {yf}, {xo}, {yo}, UINT64_C({}), {}, {}, {}, {}, {});",
                    d.r2,
                    2 * d.f,
                    d.fw,
                    c_i64(d.r_raw),
                    d.fr + d.fw - 30,
                    30 + d.f - fo.frac
                );
                (what, stmt)
            }
            Op::Part(a, 2) => {
                let s = self.rescale(&format!("{}.s", self.names[*a]), 30, self.frac(v));
                (
                    format!("scale factor of {}: {}", self.names[*a], self.value(v)),
                    format!("const {wt} {name} = {};", self.sat(&s)),
                )
            }
            Op::Part(a, k) => (
                format!("component {k} of {}: {}", self.names[*a], self.value(v)),
                format!("const {wt} {name} = {}.v[{k}];", self.names[*a]),
            ),
            Op::Locate { axis, x, params } => {
                self.uses.loc = true;
                let ax = &p.axes[*axis];
                let params = params.expect("checked in Writer::new");
                if ax.len == 1 {
                    return (
                        format!("locate on axis {} (a single node)", ax.name),
                        format!(
                            "const {pf}_loc_t {name} = {{ 0, 0, 0 }}; (void){};",
                            self.names[*x]
                        ),
                    );
                }
                match (params, &ax.kind) {
                    (
                        LocateParams::Linear {
                            x0,
                            t_max,
                            k,
                            shift,
                        },
                        AxisKind::Linear { start, step },
                    ) => {
                        self.uses.locate_linear = true;
                        self.uses.clamp = true;
                        let fx = p.fmt(*x);
                        let what = format!(
                            "locate {} on axis {} (linear, {} nodes from {start} {u} step {step} {u}), input as {}: \
                             x0 = start, t_max = (len-1)*step, k * 2^-shift = 2^{} / step, all raw in the input format",
                            self.names[*x],
                            ax.name,
                            ax.len,
                            fx.q(),
                            p.weight_bits,
                            u = ax.unit
                        );
                        let stmt = format!(
                            "const {pf}_loc_t {name} = {pf}_locate_linear({}, {}, {}, {}, {shift}, {});",
                            self.val(*x),
                            c_i64(x0),
                            c_i64(t_max),
                            c_i64(k),
                            ax.len
                        );
                        (what, stmt)
                    }
                    (LocateParams::Angle { offset }, AxisKind::Angle { offset: rad }) => {
                        self.uses.locate_angle = true;
                        let what = format!(
                            "locate {} on axis {} (angle, {} positions per electrical revolution, node 0 at {rad} rad el = binary angle 0x{offset:08X})",
                            self.names[*x],
                            ax.name,
                            ax.len
                        );
                        let stmt = format!(
                            "const {pf}_loc_t {name} = {pf}_locate_angle({}, 0x{offset:08X}u, {}u);",
                            self.names[*x], ax.len
                        );
                        (what, stmt)
                    }
                    _ => unreachable!("quantize chooses the parameters for the axis kind"),
                }
            }
            Op::Interp { table, locs } => {
                let t = &p.tables[*table];
                let TableRepr::Grid { fmt, .. } = &t.repr;
                let ft = fmt.expect("checked in Writer::new");
                let fo = p.fmt(v);
                let up = fo.frac - ft.frac;
                let scale = if up > 0 {
                    format!("(int64_t)1 << {up}")
                } else {
                    "1".to_string()
                };
                self.uses.interp.insert(locs.len());
                self.uses.round_shr = true;
                self.uses.floor_shr = true;
                let mut args = vec![self.tab_names[*table].clone()];
                args.extend(t.axes.iter().skip(1).map(|&a| p.axes[a].len.to_string()));
                args.extend(locs.iter().map(|&l| self.names[l].clone()));
                args.push(scale);
                let axes: Vec<&str> = t.axes.iter().map(|&a| p.axes[a].name.as_str()).collect();
                let what = format!(
                    "interp {} [{}] over ({}), table {} rescaled to {}, range [{:.6e}, {:.6e}]",
                    t.name,
                    t.unit,
                    axes.join(", "),
                    ft.q(),
                    fo.q(),
                    p.info(v).lo,
                    p.info(v).hi
                );
                let r = format!("{pf}_interp{}({})", locs.len(), args.join(", "));
                (what, format!("const {wt} {name} = {};", self.sat(&r)))
            }
        }
    }

    /// `pf_interpN`: multilinear interpolation over `n` axes (contract, "interp"): the
    /// `2^n` corners rescaled by `scale`, reduced axis 0 first.
    fn interp_helper(&self, n: usize) -> String {
        let pf = &self.pf;
        let mut params = vec![format!("const {} *tab", self.tt)];
        params.extend((1..n).map(|k| format!("int32_t d{k}")));
        params.extend((0..n).map(|k| format!("{pf}_loc_t l{k}")));
        params.push("int64_t scale".into());
        let mut s = comment(
            &format!(
                "Multilinear interpolation over {n} {}: the {} corner values (bit k of the corner index \
                 selects node j instead of i on axis k) rescaled by `scale`, then reduced axis 0 first \
                 (row-major table, last axis fastest; d_k is the length of axis k).",
                if n == 1 { "axis" } else { "axes" },
                1usize << n
            ),
            "",
        );
        s.push('\n');
        s.push_str(&format!(
            "static int64_t {pf}_interp{n}({})\n{{\n",
            params.join(", ")
        ));
        s.push_str(&format!("    int64_t c[{}];\n", 1usize << n));
        for mask in 0..1usize << n {
            let mut idx = String::new();
            for k in 0..n {
                let node = format!("l{k}.{}", if mask >> k & 1 == 1 { 'j' } else { 'i' });
                idx = if k == 0 {
                    node
                } else if k == 1 {
                    format!("{idx} * d{k} + {node}")
                } else {
                    format!("({idx}) * d{k} + {node}")
                };
            }
            s.push_str(&format!("    c[{mask}] = (int64_t)tab[{idx}] * scale;\n"));
        }
        let mut m = 1usize << n;
        for k in 0..n {
            s.push_str(&format!("    /* axis {k} */\n"));
            m /= 2;
            for i in 0..m {
                s.push_str(&format!(
                    "    c[{i}] = {pf}_lerp(c[{}], c[{}], l{k}.w);\n",
                    2 * i,
                    2 * i + 1
                ));
            }
        }
        s.push_str("    return c[0];\n}");
        s
    }
}

/// A raw value as a C integer constant (any width up to 32 bits).
fn c_int(v: i64) -> String {
    if v == i32::MIN as i64 {
        "(-2147483647 - 1)".to_string()
    } else if (i32::MIN as i64..=i32::MAX as i64).contains(&v) {
        v.to_string()
    } else {
        c_i64(v)
    }
}

/// A 64-bit C constant.
fn c_i64(v: i64) -> String {
    if v == i64::MIN {
        "(-INT64_C(9223372036854775807) - 1)".to_string()
    } else if v < 0 {
        format!("-INT64_C({})", -v)
    } else {
        format!("INT64_C({v})")
    }
}

/// Comma-separated initializer rows of `per` values, right-aligned.
fn rows(vals: &[String], per: usize) -> Vec<String> {
    let w = vals.iter().map(|v| v.len()).max().unwrap_or(0);
    let n = vals.len();
    vals.chunks(per)
        .enumerate()
        .map(|(r, chunk)| {
            let cells: Vec<String> = chunk
                .iter()
                .enumerate()
                .map(|(c, v)| {
                    let last = r * per + c + 1 == n;
                    format!("{v:>w$}{}", if last { "" } else { "," })
                })
                .collect();
            cells.join(" ")
        })
        .collect()
}

/// Wrap `text` into lines of at most `width` characters (longer words stay whole).
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = vec![];
    let mut cur = String::new();
    for word in text.split_whitespace() {
        if !cur.is_empty() && cur.len() + 1 + word.len() > width {
            lines.push(std::mem::take(&mut cur));
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
        cur.push_str(word);
    }
    if !cur.is_empty() || lines.is_empty() {
        lines.push(cur);
    }
    lines
}

/// `text` as a C block comment indented by `indent`, wrapped; `*/` inside is defused.
fn comment(text: &str, indent: &str) -> String {
    let text = text.replace("*/", "* /").replace("/*", "/ *");
    let one = format!("{indent}/* {text} */");
    if one.len() <= WRAP {
        return one;
    }
    let lines = wrap(&text, WRAP - indent.len() - 3);
    let mut s = String::new();
    for (k, l) in lines.iter().enumerate() {
        let lead = if k == 0 { "/*" } else { " *" };
        s.push_str(&format!("{indent}{lead} {l}"));
        if k + 1 == lines.len() {
            s.push_str(" */");
        } else {
            s.push('\n');
        }
    }
    s
}

fn with_newline(mut s: String) -> String {
    while s.ends_with("\n\n") {
        s.pop();
    }
    if !s.ends_with('\n') {
        s.push('\n');
    }
    s
}
