//! The HLS C++ writer: fills the askama skeletons (`templates/hls/header.h`,
//! `templates/hls/source.cpp`) with the fields, the tables, the helpers the program uses and
//! the step body, printed from the shared statement lowering ([`crate::back::lir`]).
//!
//! Every printed expression has exactly the type the lowering gave it (`s32` for `I32`, an
//! `ap_int<32>`, and so on): each operation's result is converted back to its type, which the
//! lowering proved it fits, so the C++ computes the same bits as the C. Products are the
//! exception that makes the hardware small: their operands are converted to the widths their
//! values need ([`super::ranges`]), a value-preserving conversion, and the full product
//! (ap_int multiplies exactly) is converted to the product's type. The out-of-line lookups
//! ([`crate::back::lir::Func`]) are printed inline as blocks.

use askama::Template;

use super::estimate::{self, Storage};
use super::ranges::{type_range, Ranges};
use super::Options;
use crate::back::lir::{self, Helper, Lir, Stmt, E, T};
use crate::back::{field_comment, sanitize, table_comment};
use crate::error::{Diagnostic, Result};
use crate::ir::*;
use crate::spec::{Hls, HlsSetting};

/// Table values per initializer row.
const ROW: usize = 12;
/// Comment lines are wrapped at this column.
const WRAP: usize = 96;

/// One struct field of the API.
pub(super) struct Field {
    pub name: String,
    /// `ap_int<W>` / `ap_uint<32>`.
    pub ty: String,
    pub frac: i32,
    pub signed: bool,
    pub doc: String,
}

#[derive(Template)]
#[template(path = "hls/header.h", escape = "none")]
struct Header<'a> {
    banner: &'a str,
    guard: String,
    pf: &'a str,
    uc: &'a str,
    defines: Vec<String>,
    inputs: &'a [Field],
    outputs: &'a [Field],
    states: &'a [Field],
    step_role: &'a str,
    top_role: &'a str,
}

#[derive(Template)]
#[template(path = "hls/source.cpp", escape = "none")]
struct Source<'a> {
    banner: &'a str,
    header_name: &'a str,
    pf: &'a str,
    uses_clamp32: bool,
    uses_clamp64: bool,
    uses_trig16: bool,
    uses_trig32: bool,
    uses_disk: bool,
    uses_disk64: bool,
    trig16_table: String,
    trig16_name: String,
    trig32_table: String,
    trig32_name: String,
    rsqrt64_table: String,
    rsqrt64_name: String,
    rsqrt_table: String,
    rsqrt_name: String,
    reset: Vec<String>,
    reset_init: String,
    no_states: bool,
    step_pragmas: Vec<String>,
    top_pragmas: Vec<String>,
    body: Vec<String>,
    step_role: &'a str,
    top_role: &'a str,
}

/// The C++ name of a lowering type.
fn tyname(t: T) -> &'static str {
    match t {
        T::I8 => "s8",
        T::I16 => "s16",
        T::I32 => "s32",
        T::I64 => "s64",
        T::U16 => "u16",
        T::U32 => "u32",
        T::U64 => "u64",
    }
}

/// The C element type of a table array (exactly its width).
fn elem_ctype(t: T) -> &'static str {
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

/// An integer literal of C++ (`int`, or `long long` beyond 32 bits).
pub(super) fn int_lit(v: i64) -> String {
    if v == i32::MIN as i64 {
        "(-2147483647 - 1)".to_string()
    } else if (i32::MIN as i64..=i32::MAX as i64).contains(&v) {
        v.to_string()
    } else if v == i64::MIN {
        "(-9223372036854775807LL - 1)".to_string()
    } else {
        format!("{v}LL")
    }
}

fn lit(v: i64, t: T) -> String {
    match t {
        T::U16 | T::U32 => format!("{}({v}u)", tyname(t)),
        T::U64 => format!("{}({v}ULL)", tyname(t)),
        _ => format!("{}({})", tyname(t), int_lit(v)),
    }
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

/// `text` as `//` comment lines indented by `indent` (one string, lines joined).
pub(super) fn comment(text: &str, indent: &str) -> String {
    let mut out = vec![];
    for para in text.lines() {
        for l in wrap(para, WRAP - indent.len() - 3) {
            out.push(format!("{indent}// {l}").trim_end().to_string());
        }
    }
    out.join("\n")
}

/// Comma-separated initializer rows, right-aligned, indented by `indent`.
fn rows(vals: &[String], per: usize, indent: &str) -> String {
    let w = vals.iter().map(|v| v.len()).max().unwrap_or(0);
    let n = vals.len();
    vals.chunks(per)
        .enumerate()
        .map(|(r, chunk)| {
            let cells: Vec<String> = chunk
                .iter()
                .enumerate()
                .map(|(c, v)| format!("{v:>w$}{}", if r * per + c + 1 == n { "" } else { "," }))
                .collect();
            format!("{indent}{}", cells.join(" "))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

pub(super) struct Writer<'p> {
    pub p: &'p Program,
    pub lir: Lir,
    pub pf: String,
    pub uc: String,
    pub arr_names: Vec<String>,
    pub hls: Hls,
}

/// What the printing of the step found (which helpers it needs).
struct Flags {
    clamp32: bool,
    clamp64: bool,
}

struct Printer<'a> {
    w: &'a Writer<'a>,
    r: Ranges<'a>,
    flags: Flags,
    /// The variable holding each function's result, once its block is printed.
    call_var: Vec<Option<String>>,
    used: Vec<bool>,
}

impl<'p> Writer<'p> {
    pub(super) fn new(p: &'p Program, opts: &Options) -> Result<Writer<'p>> {
        let pf = sanitize(opts.prefix.as_deref().unwrap_or(&p.prefix));
        if pf.is_empty() || pf.starts_with(|c: char| c.is_ascii_digit()) {
            return Err(Diagnostic::internal(format!(
                "HLS back end: prefix `{pf}` is not a C++ identifier"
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
            uc: pf.to_ascii_uppercase(),
            pf,
            lir,
            arr_names,
            hls: opts.hls.clone(),
        })
    }

    pub(super) fn banner(&self, file: &str, what: &str) -> String {
        let p = self.p;
        let h = &self.hls;
        let mut lines = vec![
            format!("{file}: {}, {what}.", p.name),
            format!(
                "Generated by pmsmc {} (`pmsmc compile --target hls`). Do not edit: change the spec and regenerate.",
                env!("CARGO_PKG_VERSION")
            ),
        ];
        lines.extend(p.provenance.iter().cloned());
        lines.push(format!(
            "Fixed point: {}-bit words, {}-bit interpolation weights, sine and cosine by {:?}; bit-exact against the pmsmc interpreter (docs/numeric-contract.md). HLS C++ (C++14, ap_int.h) for Vitis HLS: part {}, {} MHz, {}.",
            p.costs.word_bits,
            p.weight_bits,
            p.trig,
            h.part,
            h.clock_mhz,
            setting_text(h)
        ));
        lines
            .iter()
            .map(|l| comment(l, ""))
            .collect::<Vec<_>>()
            .join("\n")
    }

    pub(super) fn fields(&self) -> (Vec<Field>, Vec<Field>, Vec<Field>) {
        let p = self.p;
        let field = |name: &str, v: V, lo: f64, hi: f64, doc: &str| {
            let (ty, frac, signed) = match p.nodes[v].ty {
                Ty::Angle => ("ap_uint<32>".to_string(), 0, false),
                _ => (format!("ap_int<{}>", p.fmt(v).width), p.fmt(v).frac, true),
            };
            Field {
                name: sanitize(name),
                ty,
                frac,
                signed,
                doc: comment(&field_comment(p, v, lo, hi, doc), "    "),
            }
        };
        let inputs = p
            .inputs
            .iter()
            .map(|i| field(&i.name, i.node, i.lo, i.hi, &i.doc))
            .collect();
        let outputs = p
            .outputs
            .iter()
            .map(|o| {
                let (lo, hi) = match p.nodes[o.value].ty {
                    Ty::Fixed => (p.info(o.value).lo, p.info(o.value).hi),
                    _ => (0.0, 0.0),
                };
                field(&o.name, o.value, lo, hi, &o.doc)
            })
            .collect();
        let states = p
            .states
            .iter()
            .map(|s| field(&s.name, s.node, s.lo, s.hi, &s.doc))
            .collect();
        (inputs, outputs, states)
    }

    /// The top of each setting, and what the two functions are in it.
    pub(super) fn roles(&self) -> (String, String) {
        let pf = &self.pf;
        match self.hls.setting {
            HlsSetting::Throughput => (
                format!(
                    "the HLS top of the throughput setting: PIPELINE II={}, the state through its ports",
                    self.hls.ii.unwrap_or(1)
                ),
                format!("for C simulation in the throughput setting, whose top is {pf}_step"),
            ),
            HlsSetting::Area => (
                format!("inlined into {pf}_top, the HLS top of the area setting"),
                format!(
                    "the HLS top of the area setting: at most {} multipliers shared through ALLOCATION, {}",
                    self.hls.multipliers_max.unwrap_or(4),
                    match self.hls.ii {
                        Some(ii) => format!("PIPELINE II={ii}"),
                        None => "not pipelined".to_string(),
                    }
                ),
            ),
        }
    }

    /// The storage of every array, for the selected setting.
    pub(super) fn storage(&self) -> Vec<Storage> {
        let rd = estimate::reads(&self.lir);
        self.lir
            .arrays
            .iter()
            .enumerate()
            .map(|(k, a)| estimate::storage(&self.arr_names[k], a, rd[k], self.hls.setting))
            .collect()
    }

    pub(super) fn header(&self, header_name: &str) -> Result<String> {
        let (inputs, outputs, states) = self.fields();
        let mut defines = vec![];
        for (kind, list) in [("IN", &inputs), ("OUT", &outputs), ("STATE", &states)] {
            for f in list.iter().filter(|f| f.signed) {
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
        let (step_role, top_role) = self.roles();
        let banner = self.banner(header_name, "the interface");
        let text = Header {
            banner: &banner,
            guard: format!("{}_HLS_H", self.uc),
            pf: &self.pf,
            uc: &self.uc,
            defines,
            inputs: &inputs,
            outputs: &outputs,
            states: &states,
            step_role: &step_role,
            top_role: &top_role,
        }
        .render()
        .map_err(|e| Diagnostic::internal(format!("HLS back end: template: {e}")))?;
        Ok(with_newline(text))
    }

    pub(super) fn source(&self, header_name: &str, source_name: &str) -> Result<String> {
        let p = self.p;
        let storage = self.storage();
        let mut pr = Printer {
            w: self,
            r: Ranges::new(p, &self.lir),
            flags: Flags {
                clamp32: false,
                clamp64: false,
            },
            call_var: vec![None; self.lir.funcs.len()],
            used: used_locals(&self.lir),
        };
        let mut body = vec![];
        // the tables the step reads, as ROMs inside it
        for (k, a) in self.lir.arrays.iter().enumerate() {
            if let Some(t) = a.table {
                body.push(comment(&table_comment(p, &p.tables[t], a.part), "    "));
                body.push(self.array_decl(k, "    "));
                body.extend(estimate::pragmas(&storage[k]));
            }
        }
        let stmts = self.lir.body.clone();
        for st in &stmts {
            pr.stmt(st, "    ", &mut body);
        }
        body.push(String::new());
        body.push("    // outputs".into());
        for (o, e) in p.outputs.iter().zip(&self.lir.outputs) {
            let x = pr.expr(e);
            body.push(format!("    out.{} = {x};", sanitize(&o.name)));
        }
        body.push(String::new());
        body.push("    // next state, in the state formats".into());
        for (s, e) in p.states.iter().zip(&self.lir.next_state) {
            let x = pr.expr(e);
            body.push(format!("    next.{} = {x};", sanitize(&s.name)));
        }
        let helper = |name: &str| -> (String, String) {
            match self
                .lir
                .arrays
                .iter()
                .position(|a| a.table.is_none() && a.name == name)
            {
                Some(k) => {
                    let mut s = self.array_decl(k, "    ");
                    for l in estimate::pragmas(&storage[k]) {
                        s.push('\n');
                        s.push_str(&l);
                    }
                    (s, self.arr_names[k].clone())
                }
                None => (String::new(), String::new()),
            }
        };
        let (trig16_table, trig16_name) = helper(lir::TRIG16_ARRAY);
        let (trig32_table, trig32_name) = helper(lir::TRIG32_ARRAY);
        let (rsqrt64_table, rsqrt64_name) = helper(lir::RSQRT64_ARRAY);
        let (rsqrt_table, rsqrt_name) = helper(lir::RSQRT_ARRAY);
        let (inputs, outputs, states) = self.fields();
        let mut reset = vec![];
        let mut init = vec![];
        for (k, (s, f)) in p.states.iter().zip(&states).enumerate() {
            let fm = p.state_fmt(k);
            let raw = fm.quantize(s.init);
            reset.push(comment(
                &format!(
                    "{}: reset value {} {} as {}",
                    s.name,
                    s.init,
                    s.unit,
                    fm.q()
                ),
                "    ",
            ));
            reset.push(format!("    s.{} = {}({});", f.name, f.ty, int_lit(raw)));
            init.push(format!("{}({})", f.ty, int_lit(raw)));
        }
        if p.states.is_empty() {
            reset.push("    (void)s;".into());
        }
        let (step_role, top_role) = self.roles();
        let (step_pragmas, top_pragmas) = self.interface_pragmas(&inputs, &outputs, &states);
        let has = |h: Helper| self.lir.helpers.contains(&h);
        let banner = self.banner(source_name, "the step");
        let text = Source {
            banner: &banner,
            header_name,
            pf: &self.pf,
            uses_clamp32: pr.flags.clamp32,
            uses_clamp64: pr.flags.clamp64,
            uses_trig16: has(Helper::Trig16),
            uses_trig32: has(Helper::Trig32),
            uses_disk: has(Helper::Disk),
            uses_disk64: has(Helper::Disk64),
            trig16_table,
            trig16_name,
            trig32_table,
            trig32_name,
            rsqrt64_table,
            rsqrt64_name,
            rsqrt_table,
            rsqrt_name,
            reset,
            reset_init: if init.is_empty() {
                "{}".to_string()
            } else {
                format!("{{ {} }}", init.join(", "))
            },
            no_states: p.states.is_empty(),
            step_pragmas,
            top_pragmas,
            body,
            step_role: &step_role,
            top_role: &top_role,
        }
        .render()
        .map_err(|e| Diagnostic::internal(format!("HLS back end: template: {e}")))?;
        Ok(with_newline(text))
    }

    fn interface_pragmas(
        &self,
        inputs: &[Field],
        outputs: &[Field],
        states: &[Field],
    ) -> (Vec<String>, Vec<String>) {
        let h = &self.hls;
        let port = |mode: &str, name: &str, nonempty: bool| -> Vec<String> {
            if nonempty {
                vec![
                    format!("#pragma HLS INTERFACE mode={mode} port={name}"),
                    format!("#pragma HLS DISAGGREGATE variable={name}"),
                ]
            } else {
                vec![]
            }
        };
        let mut step = vec![];
        let mut top = vec![];
        match h.setting {
            HlsSetting::Throughput => {
                step.push("#pragma HLS INTERFACE mode=ap_ctrl_hs port=return".to_string());
                step.extend(port("ap_none", "in", !inputs.is_empty()));
                step.extend(port("ap_none", "s", !states.is_empty()));
                step.extend(port("ap_vld", "out", !outputs.is_empty()));
                step.extend(port("ap_vld", "next", !states.is_empty()));
                step.push(format!("#pragma HLS PIPELINE II={}", h.ii.unwrap_or(1)));
            }
            HlsSetting::Area => {
                step.push("#pragma HLS INLINE".to_string());
                top.push("#pragma HLS INTERFACE mode=ap_ctrl_hs port=return".to_string());
                top.extend(port("ap_none", "in", !inputs.is_empty()));
                top.extend(port("ap_vld", "out", !outputs.is_empty()));
                top.push("#pragma HLS INTERFACE mode=ap_none port=reset".to_string());
                top.push(format!(
                    "#pragma HLS ALLOCATION operation instances=mul limit={}",
                    h.multipliers_max.unwrap_or(4)
                ));
                if let Some(ii) = h.ii {
                    top.push(format!("#pragma HLS PIPELINE II={ii}"));
                }
            }
        }
        (step, top)
    }

    fn array_decl(&self, k: usize, indent: &str) -> String {
        let a = &self.lir.arrays[k];
        let lits: Vec<String> = a.values.iter().map(|&v| int_lit(v)).collect();
        format!(
            "{indent}static const {} {}[{}] = {{\n{}\n{indent}}};",
            elem_ctype(a.elem),
            self.arr_names[k],
            a.values.len().max(1),
            if lits.is_empty() {
                format!("{indent}    0")
            } else {
                rows(&lits, ROW, &format!("{indent}    "))
            }
        )
    }
}

/// Which locals are read anywhere (by the step, the functions, the outputs or next state).
fn used_locals(l: &Lir) -> Vec<bool> {
    let mut used = vec![false; l.locals.len()];
    let mut rd = lir::reads(&l.body, None);
    for f in &l.funcs {
        rd.extend(lir::reads(&f.body, Some(&f.result)));
    }
    for e in l.outputs.iter().chain(&l.next_state) {
        lir::locals_of(e, &mut rd);
    }
    for k in rd {
        used[k] = true;
    }
    used
}

pub(super) fn setting_text(h: &Hls) -> String {
    match h.setting {
        HlsSetting::Throughput => format!("throughput setting (PIPELINE II={})", h.ii.unwrap_or(1)),
        HlsSetting::Area => format!(
            "area setting (ALLOCATION of {} multipliers{})",
            h.multipliers_max.unwrap_or(4),
            match h.ii {
                Some(ii) => format!(", PIPELINE II={ii}"),
                None => ", not pipelined".to_string(),
            }
        ),
    }
}

impl Printer<'_> {
    fn ty(&self, e: &E) -> T {
        self.r.ty(e)
    }

    /// `e` without conversions that keep its value (for the operands of a product).
    fn strip<'e>(&self, e: &'e E) -> &'e E {
        match e {
            E::Cast(t, x) => {
                let iv = self.r.expr(x);
                let tr = type_range(*t);
                if iv.0 >= tr.0 && iv.1 <= tr.1 {
                    self.strip(x)
                } else {
                    e
                }
            }
            _ => e,
        }
    }

    fn expr(&mut self, e: &E) -> String {
        let t = self.ty(e);
        let tn = tyname(t);
        let p = self.w.p;
        match e {
            E::Local(k) => self.w.lir.locals[*k].name.clone(),
            E::Call(k) => self.call_var[*k].clone().unwrap_or_else(|| "0".into()),
            E::Input(k) => format!("{tn}(in.{})", sanitize(&p.inputs[*k].name)),
            E::State(k) => format!("{tn}(s.{})", sanitize(&p.states[*k].name)),
            E::Lit(v, t) => lit(*v, *t),
            E::Cast(t, a) => format!("{}({})", tyname(*t), self.expr(a)),
            E::Add(a, b) => format!("{tn}({} + {})", self.expr(a), self.expr(b)),
            E::Sub(a, b) => format!("{tn}({} - {})", self.expr(a), self.expr(b)),
            E::Mul(a, b) => {
                let ap = if t.signed() { "ap_int" } else { "ap_uint" };
                let (wa, wb) = (self.r.width(a), self.r.width(b));
                let (sa, sb) = (self.strip(a), self.strip(b));
                let (xa, xb) = (self.expr(sa), self.expr(sb));
                format!("{tn}({ap}<{wa}>({xa}) * {ap}<{wb}>({xb}))")
            }
            E::Neg(a) => format!("{tn}(-{})", self.expr(a)),
            E::Shr(a, s) => {
                if *s == 0 {
                    self.expr(a)
                } else {
                    format!("{tn}({} >> {s})", self.expr(a))
                }
            }
            E::MulPow2(a, s) => {
                if *s == 0 {
                    self.expr(a)
                } else {
                    format!("{tn}({} << {s})", self.expr(a))
                }
            }
            E::And(a, m) => format!("{tn}({} & {})", self.expr(a), lit(*m, t)),
            E::Clamp(a, lo, hi) => {
                let x = self.expr(a);
                if t == T::I64 {
                    self.flags.clamp64 = true;
                    format!("clamp64({x}, {}, {})", lit(*lo, T::I64), lit(*hi, T::I64))
                } else {
                    self.flags.clamp32 = true;
                    let c = format!(
                        "clamp32(s32({x}), {}, {})",
                        lit(*lo, T::I32),
                        lit(*hi, T::I32)
                    );
                    if t == T::I32 {
                        c
                    } else {
                        format!("{tn}({c})")
                    }
                }
            }
            E::Select(a, b, th, o) => format!(
                "({} > {} ? {tn}({}) : {tn}({}))",
                self.expr(a),
                self.expr(b),
                self.expr(th),
                self.expr(o)
            ),
            E::Table(arr, i) => {
                let x = self.expr(i);
                format!("{tn}({}[({x}).to_int()])", self.w.arr_names[*arr])
            }
        }
    }

    /// A helper's argument: plain `int` for the 32-bit constants (their parameters are
    /// `int`), the expression otherwise.
    fn arg(&mut self, e: &E) -> String {
        match e {
            E::Lit(v, T::I32) => int_lit(*v),
            _ => self.expr(e),
        }
    }

    /// Print the blocks of the functions `e` calls (before the statement that reads them).
    fn hoist(&mut self, e: &E, dst: Option<usize>, indent: &str, out: &mut Vec<String>) {
        let mut calls = vec![];
        super::ranges::calls_of(e, &mut calls);
        for k in calls {
            if self.call_var[k].is_some() {
                continue;
            }
            let f = self.w.lir.funcs[k].clone();
            let var = match (dst, e) {
                (Some(d), E::Call(j)) if *j == k => self.w.lir.locals[d].name.clone(),
                _ => format!("{}_r", f.name),
            };
            out.push(format!("{indent}s32 {var};"));
            out.push(format!("{indent}{{"));
            let inner = format!("{indent}    ");
            out.push(comment(&f.doc, &inner));
            for st in &f.body {
                self.stmt(st, &inner, out);
            }
            let r = self.expr(&f.result);
            out.push(format!("{inner}{var} = {r};"));
            out.push(format!("{indent}}}"));
            self.call_var[k] = Some(var);
        }
    }

    fn stmt(&mut self, s: &Stmt, indent: &str, out: &mut Vec<String>) {
        match s {
            Stmt::Comment(c) => out.push(comment(c, indent)),
            Stmt::Let { dst, e } => {
                self.hoist(e, Some(*dst), indent, out);
                let l = self.w.lir.locals[*dst].clone();
                if let E::Call(k) = e {
                    if self.call_var[*k].as_deref() == Some(l.name.as_str()) {
                        if !self.used[*dst] {
                            out.push(format!("{indent}(void){};", l.name));
                        }
                        return;
                    }
                }
                let x = self.expr(e);
                out.push(format!("{indent}const {} {} = {x};", tyname(l.ty), l.name));
                if !self.used[*dst] {
                    out.push(format!("{indent}(void){};", l.name));
                }
            }
            Stmt::Call { dst, helper, args } => {
                let a: Vec<String> = args.iter().map(|x| self.arg(x)).collect();
                let names: Vec<String> = dst
                    .iter()
                    .map(|&d| self.w.lir.locals[d].name.clone())
                    .collect();
                match helper {
                    Helper::Trig16 | Helper::Trig32 => {
                        let f = if *helper == Helper::Trig16 {
                            "trig16_pair"
                        } else {
                            "trig32_pair"
                        };
                        out.push(format!("{indent}s32 {}, {};", names[0], names[1]));
                        out.push(format!(
                            "{indent}{f}({}, {}, {});",
                            a[0], names[0], names[1]
                        ));
                    }
                    Helper::Disk | Helper::Disk64 => {
                        let tmp = format!("{}_r", names[0].trim_end_matches("_x"));
                        let f = if *helper == Helper::Disk {
                            "disk"
                        } else {
                            "disk64"
                        };
                        out.push(format!(
                            "{indent}const disk_t {tmp} = {f}({});",
                            a.join(", ")
                        ));
                        for (n, part) in names.iter().zip(["x", "y", "s"]) {
                            out.push(format!("{indent}const s32 {n} = {tmp}.{part};"));
                        }
                    }
                }
                for (d, n) in dst.iter().zip(&names) {
                    if !self.used[*d] {
                        out.push(format!("{indent}(void){n};"));
                    }
                }
            }
        }
    }
}

pub(super) fn with_newline(mut s: String) -> String {
    while s.ends_with("\n\n") {
        s.pop();
    }
    if !s.ends_with('\n') {
        s.push('\n');
    }
    s
}
