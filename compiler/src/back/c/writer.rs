//! The C writer: fills the askama skeletons (`templates/c/header.h`, `templates/c/source.c`)
//! with the fields, the arrays, the helpers the program uses and the step body, printed
//! from the shared statement lowering ([`crate::back::lir`]).
//!
//! The lowering decides every integer width; this writer only spells it: one `const`
//! declaration per statement, every conversion an explicit cast, literals of the right type.
//! Helpers that the program does not use are not emitted (`-Wunused-function` stays quiet).

use askama::Template;

use super::{CFiles, Options};
use crate::back::lir::{self, Helper, Lir, Stmt, E, T};
use crate::back::{field_comment, is_integer_field, sanitize, status_flags, table_comment};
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
    /// The caller-side conversions (integer, then float under a guard), as lines.
    conversions: Vec<String>,
    /// C99 has no empty structs: a placeholder member for an empty field list.
    no_inputs: bool,
    no_outputs: bool,
    no_states: bool,
}

/// One array of the program.
struct CArray {
    comment: String,
    ctype: &'static str,
    name: String,
    len: usize,
    rows: Vec<String>,
}

#[derive(Template)]
#[template(path = "c/source.c", escape = "none")]
struct Source<'a> {
    banner: &'a str,
    header_name: &'a str,
    pf: &'a str,
    uses_clamp64: bool,
    uses_trig16: bool,
    uses_trig32: bool,
    uses_disk: bool,
    uses_disk64: bool,
    arrays: Vec<CArray>,
    reset: Vec<String>,
    /// The frame's members (empty: no frame) and the out-of-line lookups.
    frame: Vec<String>,
    funcs: Vec<String>,
    body: Vec<String>,
}

pub(super) struct Writer<'p> {
    p: &'p Program,
    lir: Lir,
    /// Lower-case symbol prefix, and its upper-case form for macros.
    pf: String,
    uc: String,
    /// C names of the arrays.
    arr_names: Vec<String>,
    uses_clamp64: bool,
    /// Printing a function body (frame locals are `f->x`) rather than the step (`f.x`).
    in_func: bool,
}

fn ctype(t: T) -> &'static str {
    match t {
        T::I8 => "int8_t",
        T::I16 => "int16_t",
        T::I32 => "int32_t",
        T::I64 => "int64_t",
        T::U16 => "uint16_t",
        T::U32 => "uint32_t",
        T::U64 => "uint64_t",
    }
}

impl<'p> Writer<'p> {
    pub(super) fn new(p: &'p Program, opts: &Options) -> Result<Writer<'p>> {
        let pf = sanitize(opts.prefix.as_deref().unwrap_or(&p.prefix));
        if pf.is_empty() || pf.starts_with(|c: char| c.is_ascii_digit()) {
            return Err(Diagnostic::internal(format!(
                "C back end: prefix `{pf}` is not a C identifier"
            )));
        }
        let lir = lir::lower(p)?;
        let mut arr_names: Vec<String> = vec![];
        for (k, a) in lir.arrays.iter().enumerate() {
            let mut n = match a.table {
                Some(_) => format!("{pf}_tab_{}", a.name),
                None => format!("{pf}_{}", a.name),
            };
            if arr_names.contains(&n) {
                n = format!("{n}_{k}");
            }
            arr_names.push(n);
        }
        Ok(Writer {
            p,
            lir,
            uc: pf.to_ascii_uppercase(),
            pf,
            arr_names,
            uses_clamp64: false,
            in_func: false,
        })
    }

    pub(super) fn finish(mut self) -> Result<CFiles> {
        let p = self.p;
        let header_name = format!("{}.h", self.pf);
        let source_name = format!("{}.c", self.pf);
        let body = self.step_body();
        let funcs = self.funcs();
        let frame = self.frame();
        let reset = self.reset_body();
        let arrays = self.arrays();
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
            word_bits: p.costs.word_bits,
            defines,
            no_inputs: inputs.is_empty(),
            no_outputs: outputs.is_empty(),
            no_states: states.is_empty(),
            conversions: self.conversions(),
            inputs,
            outputs,
            states,
        }
        .render()
        .map_err(render_err)?;

        let source_banner = self.banner(&source_name, "the step");
        let has = |h: Helper| self.lir.helpers.contains(&h);
        let source = Source {
            banner: &source_banner,
            header_name: &header_name,
            pf: &self.pf,
            uses_clamp64: self.uses_clamp64,
            uses_trig16: has(Helper::Trig16),
            uses_trig32: has(Helper::Trig32),
            uses_disk: has(Helper::Disk),
            uses_disk64: has(Helper::Disk64),
            arrays,
            reset,
            frame,
            funcs,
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
            "Fixed point: {}-bit words, {}-bit interpolation weights, sine and cosine by {:?}; \
             bit-exact against the pmsmc interpreter (docs/numeric-contract.md). C99, stdint.h only.",
            p.costs.word_bits, p.weight_bits, p.trig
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
        let ctype = ctype(lir::field_type(self.p, v));
        let frac = match n.ty {
            Ty::Angle => 0,
            _ => self.p.fmt(v).frac,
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
            .map(|i| {
                let name = sanitize(&i.name);
                let set = if p.nodes[i.node].ty == Ty::Angle {
                    format!("set with {pf}_in_{name}_from_raw(int64_t: low 32 bits) or {pf}_in_{name}_from_si(float rad, wraps)", pf = self.pf)
                } else {
                    format!("set with {pf}_in_{name}_from_raw(int64_t, saturates) or {pf}_in_{name}_from_si(float {}, saturates)", p.nodes[i.node].unit, pf = self.pf)
                };
                self.field(&i.name, i.node, i.lo, i.hi, &format!("{}; {set}", i.doc))
            })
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

    /// The caller-side conversions of the header: per input field `<pf>_in_<field>_from_raw`
    /// (a raw value of the field's format in an `int64_t`, saturated; an angle's low 32 bits)
    /// and, unless `<PF>_NO_FLOAT` is defined, `<pf>_in_<field>_from_si` (engineering units
    /// in `float`, rounded to nearest with ties away from zero and saturated, NaN to the
    /// minimum; angles in rad wrap) and per fixed-point output `<pf>_out_<field>_to_si`;
    /// the status bits as `<PF>_STATUS_<INPUT>`. All `static inline`: not linked unless
    /// called, and the step never calls them.
    fn conversions(&self) -> Vec<String> {
        let p = self.p;
        let (pf, uc) = (&self.pf, &self.uc);
        let mut o = vec![];
        let mut fl = vec![];
        for port in &p.inputs {
            let name = sanitize(&port.name);
            let t = lir::field_type(p, port.node);
            let ct = ctype(t);
            if p.nodes[port.node].ty == Ty::Angle {
                o.push(format!("/* {name}: a raw binary angle's low 32 bits (2^32 per electrical revolution). */"));
                o.push(format!(
                    "static inline uint32_t {pf}_in_{name}_from_raw(int64_t x) {{ return (uint32_t)((uint64_t)x & 0xffffffffu); }}"
                ));
                fl.push(format!("/* {name} from rad, wrapped to one revolution (to about 2^-24 of |rad|); NaN and infinities give 0. */"));
                fl.push(format!(
                    "static inline uint32_t {pf}_in_{name}_from_si(float rad)
{{
    const float t = rad * 0.159154943f; /* turns */
    if (!(t > -16777216.0f && t < 16777216.0f)) {{ /* |turns| < 2^24 */
        return 0u;
    }}
    return (uint32_t)((uint64_t)(int64_t)(t * 0x1p32f) & 0xffffffffu);
}}"
                ));
                continue;
            }
            let (min, max, w) = if t == T::I16 {
                ("INT16_MIN", "INT16_MAX", 15)
            } else {
                ("INT32_MIN", "INT32_MAX", 31)
            };
            let frac = p.fmt(port.node).frac;
            let unit = if p.nodes[port.node].unit.is_empty() {
                "1"
            } else {
                p.nodes[port.node].unit
            };
            o.push(format!("/* {name}: a raw value of its format (Q{}.{frac}) in a wider integer, saturated to {ct}. */", w - frac));
            o.push(format!(
                "static inline {ct} {pf}_in_{name}_from_raw(int64_t x) {{ return x > {max} ? ({ct}){max} : x < {min} ? ({ct}){min} : ({ct})x; }}"
            ));
            if !(-120..=120).contains(&frac) {
                fl.push(format!(
                    "/* {name}: no float conversion (2^{frac} is beyond float's range). */"
                ));
                continue;
            }
            let what = if is_integer_field(p, port.node) {
                "counts"
            } else {
                unit
            };
            fl.push(format!("/* {name} from {what} (float), rounded to nearest (ties away from zero), saturated to its format; NaN gives the minimum. */"));
            fl.push(format!(
                "static inline {ct} {pf}_in_{name}_from_si(float x)
{{
    const float y = x * 0x1p{frac}f;
    if (!(y > -0x1p{w}f)) {{
        return ({ct}){min};
    }}
    if (y >= 0x1p{w}f) {{
        return ({ct}){max};
    }}
    {{
        /* y - n is exact (adding 0.5f to y would round wrongly near 2^23) */
        {ct} n = ({ct})y;
        const float r = y - (float)n;
        if (r >= 0.5f) {{
            n++;
        }} else if (r <= -0.5f) {{
            n--;
        }}
        return n;
    }}
}}"
            ));
        }
        for out in &p.outputs {
            let v = out.value;
            let name = sanitize(&out.name);
            let ct = ctype(lir::field_type(p, v));
            if is_integer_field(p, v) {
                continue;
            }
            if p.nodes[v].ty == Ty::Angle {
                fl.push(format!("/* out.{name} in rad, [0, 2 pi). */"));
                fl.push(format!("static inline float {pf}_out_{name}_to_si(uint32_t a) {{ return (float)a * (0x1p-32f * 6.28318531f); }}"));
                continue;
            }
            let frac = p.fmt(v).frac;
            if !(-120..=120).contains(&frac) {
                continue;
            }
            let unit = if p.nodes[v].unit.is_empty() {
                "1"
            } else {
                p.nodes[v].unit
            };
            fl.push(format!("/* out.{name} in {unit}. */"));
            fl.push(format!("static inline float {pf}_out_{name}_to_si({ct} x) {{ return (float)x * 0x1p{}f; }}", -frac));
        }
        let flags = status_flags(p);
        if !flags.is_empty() {
            o.push("/* The bits of out.status: input k was outside its declared range and the step clamped it. */".into());
            for (k, f) in flags.iter().enumerate() {
                o.push(format!(
                    "#define {uc}_STATUS_{} (1u << {k})",
                    sanitize(f).to_ascii_uppercase()
                ));
            }
        }
        if !fl.is_empty() {
            o.push(format!(
                "/* Engineering units in and out, in float, for parts with a floating-point unit (and host\n * tests); define {uc}_NO_FLOAT to leave them out. The step itself uses no floating point. */"
            ));
            o.push(format!("#ifndef {uc}_NO_FLOAT"));
            o.extend(fl);
            o.push(format!("#endif /* {uc}_NO_FLOAT */"));
        }
        o
    }

    fn arrays(&self) -> Vec<CArray> {
        let p = self.p;
        self.lir
            .arrays
            .iter()
            .enumerate()
            .map(|(k, a)| {
                let text = match a.table {
                    Some(t) => table_comment(p, &p.tables[t], a.part),
                    None => match a.name.as_str() {
                        lir::TRIG16_ARRAY => "round(32767 cos(2 pi i / 256)), i = 0..256: the sine and cosine of every harmonic's phase, interpolated linearly (contract, trig, Lerp16)".to_string(),
                        lir::TRIG32_ARRAY => "(round(2^30 cos(2 pi i / 64)), round(2^30 sin(2 pi i / 64))), i = 0..63: the sectors of the Taylor sine and cosine (contract, trig, Taylor32)".to_string(),
                        lir::RSQRT64_ARRAY => "round(2^30 / sqrt(1 + i / 8)), i = 0..24: the seed of the reciprocal square root of the disk limit (wide)".to_string(),
                        _ => "round(2^15 / sqrt(1 + i / 32)), i = 0..96: the seed of the reciprocal square root of the disk limit".to_string(),
                    },
                };
                let lits: Vec<String> = a.values.iter().map(|&r| c_int(r)).collect();
                CArray {
                    comment: comment(&text, ""),
                    ctype: ctype(a.elem),
                    name: self.arr_names[k].clone(),
                    len: a.values.len(),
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
            out.push(format!(
                "    s->{} = ({}){};",
                sanitize(&s.name),
                ctype(lir::field_type(p, s.node)),
                c_int(raw)
            ));
        }
        out
    }

    /// The type of an expression.
    fn ty(&self, e: &E) -> T {
        match e {
            E::Local(k) => self.lir.locals[*k].ty,
            E::Input(k) => lir::field_type(self.p, self.p.inputs[*k].node),
            E::State(k) => lir::field_type(self.p, self.p.states[*k].node),
            E::Lit(_, t) | E::Cast(t, _) => *t,
            E::Add(a, _) | E::Sub(a, _) | E::Mul(a, _) | E::Neg(a) | E::Shr(a, _) => self.ty(a),
            E::MulPow2(a, _) | E::And(a, _) | E::Clamp(a, _, _) => self.ty(a),
            E::Select(_, _, t, _) => self.ty(t),
            E::Table(a, _) => self.lir.arrays[*a].elem,
            E::Call(_) => T::I32,
        }
    }

    /// The frame's member declarations, in local order.
    fn frame(&self) -> Vec<String> {
        self.lir
            .locals
            .iter()
            .filter(|l| l.frame)
            .map(|l| format!("    {} {};", ctype(l.ty), l.name))
            .collect()
    }

    /// The out-of-line lookups: each reads the frame and returns its value.
    fn funcs(&mut self) -> Vec<String> {
        let mut out = vec![];
        let funcs = self.lir.funcs.clone();
        self.in_func = true;
        for f in &funcs {
            out.push(String::new());
            out.push(comment(&f.doc, ""));
            out.push(format!(
                "static {}_NOINLINE int32_t {}_{}(const {}_frame_t *f)",
                self.uc, self.pf, f.name, self.pf
            ));
            out.push("{".into());
            let used = used_locals(&f.body, Some(&f.result), self.lir.locals.len());
            for st in &f.body {
                self.stmt(st, &used, &mut out);
            }
            let r = self.expr(&f.result);
            out.push(format!("    return {r};"));
            out.push("}".into());
        }
        self.in_func = false;
        out
    }

    fn lit(&self, v: i64, t: T) -> String {
        match t {
            T::I64 => c_i64(v),
            T::U32 => format!("{v}u"),
            T::U64 => format!("UINT64_C({v})"),
            _ => c_int(v),
        }
    }

    /// An expression in C; every operator's operands have the expression's type.
    fn expr(&mut self, e: &E) -> String {
        match e {
            E::Local(k) => {
                let l = &self.lir.locals[*k];
                match (l.frame, self.in_func) {
                    (false, _) => l.name.clone(),
                    (true, false) => format!("f.{}", l.name),
                    (true, true) => format!("f->{}", l.name),
                }
            }
            E::Call(k) => format!("{}_{}(&f)", self.pf, self.lir.funcs[*k].name),
            E::Input(k) => format!("in->{}", sanitize(&self.p.inputs[*k].name)),
            E::State(k) => format!("s->{}", sanitize(&self.p.states[*k].name)),
            E::Lit(v, t) => self.lit(*v, *t),
            E::Cast(t, a) => format!("({}){}", ctype(*t), self.paren(a)),
            E::Add(a, b) => format!("({} + {})", self.expr(a), self.expr(b)),
            E::Sub(a, b) => format!("({} - {})", self.expr(a), self.expr(b)),
            E::Mul(a, b) => format!("({} * {})", self.expr(a), self.expr(b)),
            E::Neg(a) => format!("(-{})", self.paren(a)),
            E::Shr(a, s) => {
                if *s == 0 {
                    self.expr(a)
                } else {
                    format!("({} >> {s})", self.expr(a))
                }
            }
            E::MulPow2(a, s) => {
                if *s == 0 {
                    self.expr(a)
                } else {
                    let t = self.ty(a);
                    format!("({} * {})", self.expr(a), self.lit(1i64 << s, t))
                }
            }
            E::And(a, m) => {
                let t = self.ty(a);
                format!("({} & {})", self.expr(a), self.lit(*m, t))
            }
            E::Clamp(a, lo, hi) => {
                let t = self.ty(a);
                if t == T::I64 {
                    self.uses_clamp64 = true;
                    let x = self.expr(a);
                    format!("{}_clamp64({x}, {}, {})", self.pf, c_i64(*lo), c_i64(*hi))
                } else {
                    let x = self.expr(a);
                    format!("{}_clamp32({x}, {}, {})", self.pf, c_int(*lo), c_int(*hi))
                }
            }
            E::Select(a, b, t, o) => format!(
                "({} > {} ? {} : {})",
                self.expr(a),
                self.expr(b),
                self.expr(t),
                self.expr(o)
            ),
            E::Table(arr, i) => {
                let x = self.expr(i);
                format!("{}[{x}]", self.arr_names[*arr])
            }
        }
    }

    /// An operand that needs parentheses unless it is an identifier or a call.
    fn paren(&mut self, e: &E) -> String {
        let s = self.expr(e);
        if s.starts_with('(') || s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            s
        } else {
            format!("({s})")
        }
    }

    /// One statement (in the step or a function).
    fn stmt(&mut self, s: &Stmt, used: &[bool], out: &mut Vec<String>) {
        match s {
            Stmt::Comment(c) => out.extend(comment(c, "    ").lines().map(String::from)),
            Stmt::Let { dst, e } => {
                let l = self.lir.locals[*dst].clone();
                let x = self.expr(e);
                if l.frame {
                    out.push(format!("    f.{} = {x};", l.name));
                } else {
                    out.push(format!("    const {} {} = {};", ctype(l.ty), l.name, x));
                    if !used[*dst] {
                        out.push(format!("    (void){};", l.name));
                    }
                }
            }
            Stmt::Call { dst, helper, args } => {
                let a: Vec<String> = args.iter().map(|x| self.expr(x)).collect();
                let names: Vec<String> = dst
                    .iter()
                    .map(|&d| self.lir.locals[d].name.clone())
                    .collect();
                let frame: Vec<bool> = dst.iter().map(|&d| self.lir.locals[d].frame).collect();
                match helper {
                    Helper::Trig16 | Helper::Trig32 => {
                        let f = if *helper == Helper::Trig16 {
                            "trig16_pair"
                        } else {
                            "trig32_pair"
                        };
                        out.push(format!("    int32_t {}, {};", names[0], names[1]));
                        out.push(format!(
                            "    {}_{f}({}, &{}, &{});",
                            self.pf, a[0], names[0], names[1]
                        ));
                        for (n, fr) in names.iter().zip(&frame).take(2) {
                            if *fr {
                                out.push(format!("    f.{n} = {n};"));
                            }
                        }
                    }
                    Helper::Disk | Helper::Disk64 => {
                        let tmp = format!("{}_r", names[0].trim_end_matches("_x"));
                        let f = if *helper == Helper::Disk {
                            "disk"
                        } else {
                            "disk64"
                        };
                        out.push(format!(
                            "    const {}_disk_t {tmp} = {}_{f}({});",
                            self.pf,
                            self.pf,
                            a.join(", ")
                        ));
                        for ((n, f), fr) in names.iter().zip(["x", "y", "s"]).zip(&frame) {
                            out.push(format!("    const int32_t {n} = {tmp}.{f};"));
                            if *fr {
                                out.push(format!("    f.{n} = {n};"));
                            }
                        }
                    }
                }
                for (d, n) in dst.iter().zip(&names) {
                    if !used[*d] {
                        out.push(format!("    (void){n};"));
                    }
                }
            }
        }
    }

    fn step_body(&mut self) -> Vec<String> {
        let p = self.p;
        let mut out: Vec<String> = vec![];
        // locals that are never read get a (void) so -Wunused stays quiet
        let mut used = used_locals(&self.lir.body, None, self.lir.locals.len());
        let mut rest = vec![];
        for e in self.lir.outputs.iter().chain(&self.lir.next_state) {
            lir::locals_of(e, &mut rest);
        }
        for f in &self.lir.funcs {
            rest.extend(lir::reads(&f.body, Some(&f.result)));
        }
        for k in rest {
            used[k] = true;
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
        if !self.lir.funcs.is_empty() {
            out.push(format!("    {}_frame_t f;", self.pf));
        }
        let body = self.lir.body.clone();
        for st in &body {
            self.stmt(st, &used, &mut out);
        }
        out.push(String::new());
        out.push("    /* outputs */".into());
        let outs = self.lir.outputs.clone();
        for (o, e) in p.outputs.iter().zip(&outs) {
            let x = self.expr(e);
            out.push(format!("    out->{} = {x};", sanitize(&o.name)));
        }
        out.push(String::new());
        out.push("    /* next state, in the state formats */".into());
        let nexts = self.lir.next_state.clone();
        for (s, e) in p.states.iter().zip(&nexts) {
            let x = self.expr(e);
            out.push(format!("    s->{} = {x};", sanitize(&s.name)));
        }
        out
    }
}

/// Which locals `stmts` (and `result`) read.
fn used_locals(stmts: &[Stmt], result: Option<&E>, n: usize) -> Vec<bool> {
    let mut used = vec![false; n];
    for k in lir::reads(stmts, result) {
        used[k] = true;
    }
    used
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
