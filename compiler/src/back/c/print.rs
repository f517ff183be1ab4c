//! The C spelling of the lowering ([`crate::back::lir`]): expressions, statements, the
//! step's body and its out-of-line lookups, for both the fixed-point C and the f32 C.
//!
//! Owns: one `const` declaration per statement, every conversion an explicit cast, literals
//! of the right type, `(void)` for a local nothing reads (`-Wunused` stays quiet), the
//! step's frame. Must not: decide a width or a name (the lowering and the namer do).

use std::collections::BTreeSet;

use crate::back::lir::{self, Helper, Pure, Stmt, E, T};
use crate::back::writer::{int32_lit, wrap, Base, WRAP};

/// The C type of a lowering type.
pub(crate) fn ctype(t: T) -> &'static str {
    match t {
        T::I8 => "int8_t",
        T::I16 => "int16_t",
        T::I32 => "int32_t",
        T::I64 => "int64_t",
        T::U16 => "uint16_t",
        T::U32 => "uint32_t",
        T::U64 => "uint64_t",
        T::F32 => "float",
    }
}

/// A raw value as a C integer constant (any width up to 32 bits; wider as `INT64_C`).
pub(crate) fn c_int(v: i64) -> String {
    int32_lit(v).unwrap_or_else(|| c_i64(v))
}

/// A 64-bit C constant.
pub(crate) fn c_i64(v: i64) -> String {
    if v == i64::MIN {
        "(-INT64_C(9223372036854775807) - 1)".to_string()
    } else if v < 0 {
        format!("-INT64_C({})", -v)
    } else {
        format!("INT64_C({v})")
    }
}

/// A float constant that reads back as `v` (`0.0f` for a value float cannot hold).
pub(crate) fn c_float(v: f32) -> String {
    if v.is_finite() {
        format!("{v:e}f")
    } else {
        "0.0f".into()
    }
}

/// `text` as a C block comment indented by `indent`, wrapped; `*/` inside is defused.
pub(crate) fn comment(text: &str, indent: &str) -> String {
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

/// Prints the lowering of `base` as C, noting the helpers the printed code calls.
pub(crate) struct Printer<'a, 'p> {
    b: &'a Base<'p>,
    used: Vec<bool>,
    /// Printing a function body (frame locals are `f->x`) rather than the step (`f.x`).
    in_func: bool,
    /// A 64-bit clamp was printed.
    pub uses_clamp64: bool,
    /// The float helpers printed.
    pub pures: BTreeSet<Pure>,
}

impl<'a, 'p> Printer<'a, 'p> {
    pub fn new(b: &'a Base<'p>) -> Printer<'a, 'p> {
        Printer {
            b,
            used: lir::used_locals(&b.lir),
            in_func: false,
            uses_clamp64: false,
            pures: BTreeSet::new(),
        }
    }

    fn lit(&self, v: i64, t: T) -> String {
        match t {
            T::I64 => c_i64(v),
            T::U32 => format!("{v}u"),
            T::U64 => format!("UINT64_C({v})"),
            _ => c_int(v),
        }
    }

    fn local(&self, k: usize) -> String {
        let name = &self.b.names.locals[k];
        match (self.b.lir.locals[k].frame, self.in_func) {
            (false, _) => name.clone(),
            (true, false) => format!("f.{name}"),
            (true, true) => format!("f->{name}"),
        }
    }

    /// An expression in C; every operator's operands have the expression's type.
    pub fn expr(&mut self, e: &E) -> String {
        let (b, pf) = (self.b, &self.b.pf);
        match e {
            E::Local(k) => self.local(*k),
            E::Call(k) => format!("{}(&f)", b.names.funcs[*k]),
            E::Input(k) => format!("in->{}", b.names.inputs[*k]),
            E::State(k) => format!("s->{}", b.names.states[*k]),
            E::Lit(v, t) => self.lit(*v, *t),
            E::Float(v) => c_float(*v),
            E::Cast(t, a) => format!("({}){}", ctype(*t), self.paren(a)),
            E::Add(x, y) => format!("({} + {})", self.expr(x), self.expr(y)),
            E::Sub(x, y) => format!("({} - {})", self.expr(x), self.expr(y)),
            E::Mul(x, y) => format!("({} * {})", self.expr(x), self.expr(y)),
            E::Neg(a) => format!("(-{})", self.paren(a)),
            E::Shr(a, 0) | E::MulPow2(a, 0) => self.expr(a),
            E::Shr(a, s) => format!("({} >> {s})", self.expr(a)),
            E::MulPow2(a, s) => {
                let t = b.lir.ty(b.p, a);
                format!("({} * {})", self.expr(a), self.lit(1i64 << s, t))
            }
            E::And(a, m) => {
                let t = b.lir.ty(b.p, a);
                format!("({} & {})", self.expr(a), self.lit(*m, t))
            }
            E::Clamp(a, lo, hi) => {
                let x = self.expr(a);
                if b.lir.ty(b.p, a) == T::I64 {
                    self.uses_clamp64 = true;
                    format!("{pf}_clamp64({x}, {}, {})", c_i64(*lo), c_i64(*hi))
                } else {
                    format!("{pf}_clamp32({x}, {}, {})", c_int(*lo), c_int(*hi))
                }
            }
            E::Select(x, y, t, o) => format!(
                "({} > {} ? {} : {})",
                self.expr(x),
                self.expr(y),
                self.expr(t),
                self.expr(o)
            ),
            E::Table(arr, i) => {
                let x = self.expr(i);
                format!("{}[{x}]", b.names.arrays[*arr])
            }
            E::Apply(f, args) => {
                self.pures.insert(*f);
                let a: Vec<String> = args.iter().map(|x| self.expr(x)).collect();
                format!("{pf}_{}({})", pure_name(*f), a.join(", "))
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
    pub fn stmt(&mut self, s: &Stmt, out: &mut Vec<String>) {
        match s {
            Stmt::Comment(c) => out.extend(comment(c, "    ").lines().map(String::from)),
            Stmt::Let { dst, e } => {
                let x = self.expr(e);
                let name = &self.b.names.locals[*dst];
                if self.b.lir.locals[*dst].frame {
                    out.push(format!("    f.{name} = {x};"));
                } else {
                    let t = ctype(self.b.lir.locals[*dst].ty);
                    out.push(format!("    const {t} {name} = {x};"));
                    self.void_unused(*dst, out);
                }
            }
            Stmt::Call { dst, helper, args } => {
                let a: Vec<String> = args.iter().map(|x| self.expr(x)).collect();
                self.call(dst, *helper, &a, out);
                for &d in dst {
                    self.void_unused(d, out);
                }
            }
        }
    }

    fn void_unused(&self, d: usize, out: &mut Vec<String>) {
        if !self.used[d] {
            out.push(format!("    (void){};", self.b.names.locals[d]));
        }
    }

    /// A helper's call: a pair through pointers, or the disk limit's struct taken apart.
    fn call(&self, dst: &[usize], helper: Helper, a: &[String], out: &mut Vec<String>) {
        let b = self.b;
        let names: Vec<&String> = dst.iter().map(|&d| &b.names.locals[d]).collect();
        let f = format!("{}_{}", b.pf, helper.function());
        let to_frame = |k: usize, out: &mut Vec<String>| {
            if b.lir.locals[dst[k]].frame {
                out.push(format!("    f.{0} = {0};", names[k]));
            }
        };
        if helper.pair() {
            let t = ctype(b.lir.locals[dst[0]].ty);
            out.push(format!("    {t} {}, {};", names[0], names[1]));
            out.push(format!("    {f}({}, &{}, &{});", a[0], names[0], names[1]));
            to_frame(0, out);
            to_frame(1, out);
        } else {
            let tmp = &b.names.results[&dst[0]];
            out.push(format!(
                "    const {}_disk_t {tmp} = {f}({});",
                b.pf,
                a.join(", ")
            ));
            for (k, part) in ["x", "y", "s"].into_iter().enumerate() {
                out.push(format!("    const int32_t {} = {tmp}.{part};", names[k]));
                to_frame(k, out);
            }
        }
    }

    /// The step's body: the statements, then the outputs and the next state (`next` is
    /// the comment above the latter).
    pub fn step_body(&mut self, next: &str) -> Vec<String> {
        let b = self.b;
        let p = b.p;
        let mut out: Vec<String> = vec![];
        for (empty, arg) in [
            (p.inputs.is_empty(), "in"),
            (p.outputs.is_empty(), "out"),
            (p.states.is_empty(), "s"),
        ] {
            if empty {
                out.push(format!("    (void){arg};"));
            }
        }
        if !b.lir.funcs.is_empty() {
            out.push(format!("    {}_frame_t f;", b.pf));
        }
        for st in &b.lir.body {
            self.stmt(st, &mut out);
        }
        out.push(String::new());
        out.push("    /* outputs */".into());
        for (name, e) in b.names.outputs.iter().zip(&b.lir.outputs) {
            let x = self.expr(e);
            out.push(format!("    out->{name} = {x};"));
        }
        out.push(String::new());
        out.push(format!("    /* {next} */"));
        for (name, e) in b.names.states.iter().zip(&b.lir.next_state) {
            let x = self.expr(e);
            out.push(format!("    s->{name} = {x};"));
        }
        out
    }

    /// The out-of-line lookups: each reads the frame and returns its value.
    pub fn funcs(&mut self) -> Vec<String> {
        let b = self.b;
        let mut out = vec![];
        self.in_func = true;
        for (f, name) in b.lir.funcs.iter().zip(&b.names.funcs) {
            out.push(String::new());
            out.push(comment(&f.doc, ""));
            out.push(format!(
                "static {}_NOINLINE int32_t {name}(const {}_frame_t *f)",
                b.uc, b.pf
            ));
            out.push("{".into());
            for st in &f.body {
                self.stmt(st, &mut out);
            }
            let r = self.expr(&f.result);
            out.push(format!("    return {r};"));
            out.push("}".into());
        }
        self.in_func = false;
        out
    }

    /// The frame's member declarations, in local order.
    pub fn frame(&self) -> Vec<String> {
        let b = self.b;
        b.lir
            .locals
            .iter()
            .zip(&b.names.locals)
            .filter(|(l, _)| l.frame)
            .map(|(l, name)| format!("    {} {name};", ctype(l.ty)))
            .collect()
    }
}

/// The C name of a float helper, after the prefix.
fn pure_name(f: Pure) -> &'static str {
    match f {
        Pure::Clamp => "clampf",
        Pure::Wrap => "wrapf",
        Pure::Rsqrt => "rsqrtf",
        Pure::Min => "mini",
    }
}
