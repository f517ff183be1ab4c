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
use crate::back::c::print::ctype;
use crate::back::lir::{self, Helper, Stmt, E, T};
use crate::back::namer::Namer;
use crate::back::table_comment;
use crate::back::writer::{int32_lit, rows, with_newline, wrap, Base, HELPERS, ROW, WRAP};
use crate::error::{Diagnostic, Result};
use crate::ir::*;
use crate::spec::{Hls, HlsSetting};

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
        T::F32 => unreachable!("the HLS back end prints the fixed-point lowering"),
    }
}

/// An integer literal of C++ (`int`, or `long long` beyond 32 bits).
pub(super) fn int_lit(v: i64) -> String {
    match int32_lit(v) {
        Some(s) => s,
        None if v == i64::MIN => "(-9223372036854775807LL - 1)".to_string(),
        None => format!("{v}LL"),
    }
}

fn lit(v: i64, t: T) -> String {
    match t {
        T::U16 | T::U32 => format!("{}({v}u)", tyname(t)),
        T::U64 => format!("{}({v}ULL)", tyname(t)),
        _ => format!("{}({})", tyname(t), int_lit(v)),
    }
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
fn indented_rows(vals: &[String], per: usize, indent: &str) -> String {
    rows(vals, per)
        .iter()
        .map(|r| format!("{indent}{r}"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The names the HLS skeletons spell beyond the API and the shared helpers: the functions'
/// parameters, the integer types and the 32-bit logarithm; and the top (after the prefix).
const PLAIN: &[&str] = &[
    "in", "s", "out", "next", "reset", "st", "s8", "s16", "s32", "s64", "u16", "u32", "u64",
    "log2_32",
];
const PREFIXED: &[&str] = &["top"];

pub(super) struct Writer<'p> {
    pub b: Base<'p>,
    pub hls: Hls,
    /// Per out-of-line lookup (printed inline as a block): the variable of its result.
    call_vars: Vec<String>,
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
        let lir = lir::lower(p)?;
        let mut b = Base::new(
            p,
            lir,
            opts.prefix.as_deref(),
            Namer::cpp(),
            (&[PLAIN, HELPERS], &[PREFIXED]),
            "HLS back end",
        )?;
        let labels: Vec<String> = b
            .lir
            .funcs
            .iter()
            .map(|f| format!("{}_r", f.name))
            .collect();
        let call_vars = labels.iter().map(|l| b.namer.call(l)).collect();
        Ok(Writer {
            b,
            hls: opts.hls.clone(),
            call_vars,
        })
    }

    pub(super) fn banner(&self, file: &str, what: &str) -> String {
        let p = self.b.p;
        let h = &self.hls;
        let numeric = format!(
            "Fixed point: {}-bit words, {}-bit interpolation weights, sine and cosine by {:?}; bit-exact against the pmsmc interpreter (docs/numeric-contract.md). HLS C++ (C++14, ap_int.h) for Vitis HLS: part {}, {} MHz, {}.",
            p.costs.word_bits,
            p.weight_bits,
            p.trig,
            h.part,
            h.clock_mhz,
            setting_text(h)
        );
        self.b
            .banner_lines(file, what, " (`pmsmc compile --target hls`)", numeric)
            .iter()
            .map(|l| comment(l, ""))
            .collect::<Vec<_>>()
            .join("\n")
    }

    pub(super) fn fields(&self) -> (Vec<Field>, Vec<Field>, Vec<Field>) {
        let p = self.b.p;
        let field = |f: &crate::back::writer::Field| {
            let (ty, signed) = match p.nodes[f.node].ty {
                Ty::Angle => ("ap_uint<32>".to_string(), false),
                _ => (format!("ap_int<{}>", p.fmt(f.node).width), true),
            };
            Field {
                name: f.name.clone(),
                ty,
                frac: f.frac,
                signed,
                doc: comment(&f.comment(p, f.doc), "    "),
            }
        };
        let [inputs, outputs, states] = self.b.ports();
        let list = |l: Vec<crate::back::writer::Field>| l.iter().map(field).collect();
        (list(inputs), list(outputs), list(states))
    }

    /// The top of each setting, and what the two functions are in it.
    pub(super) fn roles(&self) -> (String, String) {
        let pf = &self.b.pf;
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
        let rd = estimate::reads(&self.b.lir);
        self.b
            .lir
            .arrays
            .iter()
            .enumerate()
            .map(|(k, a)| estimate::storage(&self.b.names.arrays[k], a, rd[k], self.hls.setting))
            .collect()
    }

    pub(super) fn header(&self, header_name: &str) -> Result<String> {
        let b = &self.b;
        let (inputs, outputs, states) = self.fields();
        let defines = b.frac_defines(|f| b.p.nodes[f.node].ty != Ty::Angle);
        let (step_role, top_role) = self.roles();
        let banner = self.banner(header_name, "the interface");
        let text = Header {
            banner: &banner,
            guard: format!("{}_HLS_H", b.uc),
            pf: &b.pf,
            uc: &b.uc,
            defines,
            inputs: &inputs,
            outputs: &outputs,
            states: &states,
            step_role: &step_role,
            top_role: &top_role,
        }
        .render()
        .map_err(render_err)?;
        Ok(with_newline(text))
    }

    /// The step's body: the tables it reads (as ROMs inside it), the statements, the outputs
    /// and the next state; and which clamps it calls.
    fn step_body(&self, storage: &[Storage]) -> (Vec<String>, Flags) {
        let b = &self.b;
        let p = b.p;
        let mut pr = Printer {
            w: self,
            r: Ranges::new(p, &b.lir),
            flags: Flags {
                clamp32: false,
                clamp64: false,
            },
            call_var: vec![None; b.lir.funcs.len()],
            used: lir::used_locals(&b.lir),
        };
        let mut body = vec![];
        for (k, a) in b.lir.arrays.iter().enumerate() {
            if let Some(t) = a.table {
                body.push(comment(&table_comment(p, &p.tables[t], a.part), "    "));
                body.push(self.array_decl(k, "    "));
                body.extend(estimate::pragmas(&storage[k]));
            }
        }
        for st in &b.lir.body {
            pr.stmt(st, "    ", &mut body);
        }
        body.push(String::new());
        body.push("    // outputs".into());
        for (name, e) in b.names.outputs.iter().zip(&b.lir.outputs) {
            let x = pr.expr(e);
            body.push(format!("    out.{name} = {x};"));
        }
        body.push(String::new());
        body.push("    // next state, in the state formats".into());
        for (name, e) in b.names.states.iter().zip(&b.lir.next_state) {
            let x = pr.expr(e);
            body.push(format!("    next.{name} = {x};"));
        }
        (body, pr.flags)
    }

    /// A helper's table as a ROM inside the helper, and its name (empty when the program
    /// does not use it).
    fn helper_table(&self, storage: &[Storage], name: &str) -> (String, String) {
        match self.b.helper_array(name) {
            Some(k) => {
                let mut s = self.array_decl(k, "    ");
                for l in estimate::pragmas(&storage[k]) {
                    s.push('\n');
                    s.push_str(&l);
                }
                (s, self.b.names.arrays[k].clone())
            }
            None => (String::new(), String::new()),
        }
    }

    pub(super) fn source(&self, header_name: &str, source_name: &str) -> Result<String> {
        let b = &self.b;
        let storage = self.storage();
        let (body, flags) = self.step_body(&storage);
        let (trig16_table, trig16_name) = self.helper_table(&storage, lir::TRIG16_ARRAY);
        let (trig32_table, trig32_name) = self.helper_table(&storage, lir::TRIG32_ARRAY);
        let (rsqrt64_table, rsqrt64_name) = self.helper_table(&storage, lir::RSQRT64_ARRAY);
        let (rsqrt_table, rsqrt_name) = self.helper_table(&storage, lir::RSQRT_ARRAY);
        let (inputs, outputs, states) = self.fields();
        let mut reset = vec![];
        let mut init = vec![];
        for (r, f) in b.resets().iter().zip(&states) {
            reset.push(comment(&r.note, "    "));
            reset.push(format!("    s.{} = {}({});", r.field, f.ty, int_lit(r.raw)));
            init.push(format!("{}({})", f.ty, int_lit(r.raw)));
        }
        if b.p.states.is_empty() {
            reset.push("    (void)s;".into());
        }
        let (step_role, top_role) = self.roles();
        let (step_pragmas, top_pragmas) = self.interface_pragmas(&inputs, &outputs, &states);
        let has = |h: Helper| b.lir.helpers.contains(&h);
        let banner = self.banner(source_name, "the step");
        let text = Source {
            banner: &banner,
            header_name,
            pf: &b.pf,
            uses_clamp32: flags.clamp32,
            uses_clamp64: flags.clamp64,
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
            no_states: b.p.states.is_empty(),
            step_pragmas,
            top_pragmas,
            body,
            step_role: &step_role,
            top_role: &top_role,
        }
        .render()
        .map_err(render_err)?;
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
        let a = &self.b.lir.arrays[k];
        let lits: Vec<String> = a.values.iter().map(|&v| int_lit(v)).collect();
        format!(
            "{indent}static const {} {}[{}] = {{\n{}\n{indent}}};",
            ctype(a.elem),
            self.b.names.arrays[k],
            a.values.len().max(1),
            if lits.is_empty() {
                format!("{indent}    0")
            } else {
                indented_rows(&lits, ROW, &format!("{indent}    "))
            }
        )
    }
}

fn render_err(e: askama::Error) -> Diagnostic {
    Diagnostic::internal(format!("HLS back end: template: {e}"))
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
        let names = &self.w.b.names;
        match e {
            E::Local(k) => names.locals[*k].clone(),
            E::Call(k) => self.call_var[*k].clone().unwrap_or_else(|| "0".into()),
            E::Input(k) => format!("{tn}(in.{})", names.inputs[*k]),
            E::State(k) => format!("{tn}(s.{})", names.states[*k]),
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
                format!("{tn}({}[({x}).to_int()])", names.arrays[*arr])
            }
            E::Float(_) | E::Apply(..) => {
                unreachable!("the HLS back end prints the fixed-point lowering")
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
            let b = &self.w.b;
            let f = &b.lir.funcs[k];
            let var = match (dst, e) {
                (Some(d), E::Call(j)) if *j == k => b.names.locals[d].clone(),
                _ => self.w.call_vars[k].clone(),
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
        let b = &self.w.b;
        match s {
            Stmt::Comment(c) => out.push(comment(c, indent)),
            Stmt::Let { dst, e } => {
                self.hoist(e, Some(*dst), indent, out);
                let name = &b.names.locals[*dst];
                let inline = matches!(e, E::Call(k) if self.call_var[*k].as_ref() == Some(name));
                if !inline {
                    let x = self.expr(e);
                    let t = tyname(b.lir.locals[*dst].ty);
                    out.push(format!("{indent}const {t} {name} = {x};"));
                }
                self.void_unused(*dst, indent, out);
            }
            Stmt::Call { dst, helper, args } => {
                let a: Vec<String> = args.iter().map(|x| self.arg(x)).collect();
                let names: Vec<&String> = dst.iter().map(|&d| &b.names.locals[d]).collect();
                let f = helper.function();
                if helper.pair() {
                    out.push(format!("{indent}s32 {}, {};", names[0], names[1]));
                    out.push(format!(
                        "{indent}{f}({}, {}, {});",
                        a[0], names[0], names[1]
                    ));
                } else {
                    let tmp = &b.names.results[&dst[0]];
                    out.push(format!(
                        "{indent}const disk_t {tmp} = {f}({});",
                        a.join(", ")
                    ));
                    for (n, part) in names.iter().zip(["x", "y", "s"]) {
                        out.push(format!("{indent}const s32 {n} = {tmp}.{part};"));
                    }
                }
                for &d in dst {
                    self.void_unused(d, indent, out);
                }
            }
        }
    }

    fn void_unused(&self, d: usize, indent: &str, out: &mut Vec<String>) {
        if !self.used[d] {
            out.push(format!("{indent}(void){};", self.w.b.names.locals[d]));
        }
    }
}
