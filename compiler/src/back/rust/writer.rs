//! The writer of the Rust back end: the module's items and the step body, one statement
//! per node, as `quote` tokens.
//!
//! Every fixed-point operation is spelled with the runtime's primitives and literal
//! shift amounts, chosen here from the formats `quantize` fixed: `rescale(x, from, to)`
//! becomes `x`, `mul_pow2(x, to - from)` or `round_shr(x, from - to)`. Raw values are kept
//! in the word type (`i32`/`i16`) between nodes and widened to `i64` for the arithmetic,
//! as the contract says.

use super::Options;
use crate::back::{const_comment, field_comment, local_name, sanitize, table_comment};
use crate::error::{Diagnostic, Result};
use crate::ir::*;
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};

pub(super) struct Writer<'p> {
    p: &'p Program,
    module: Ident,
    /// Path of the runtime crate (imported as `rt` in the module).
    runtime: TokenStream,
    /// `rt`: how the emitted code names the runtime.
    rt: TokenStream,
    /// The word type (`i32` or `i16`) and its saturation function.
    word: TokenStream,
    sat: Ident,
    /// Table storage type (`i8`, `i16`, `i32`).
    sample: TokenStream,
    /// The `const` holding each axis' length.
    axis_len: Vec<Ident>,
    /// The `static` holding each table.
    table: Vec<Ident>,
    /// How node `v` is referred to: its local, or its `const` for a constant.
    val: Vec<Ident>,
    /// Rust identifiers of the input, output and state fields.
    in_field: Vec<Ident>,
    out_field: Vec<Ident>,
    state_field: Vec<Ident>,
}

impl<'p> Writer<'p> {
    /// Check what the writer relies on and choose the names. Fails (internal error) on a
    /// program the back end cannot express; never panics.
    pub(super) fn new(p: &'p Program, opts: &Options) -> Result<Self> {
        let bad = |m: String| Diagnostic::internal(format!("Rust back end: {m}"));
        let (word, sat) = match p.word_bits {
            32 => (quote!(i32), format_ident!("sat32")),
            16 => (quote!(i16), format_ident!("sat16")),
            w => return Err(bad(format!("no Rust type for a {w}-bit word (16 or 32)"))),
        };
        let sample = match p.table_bits {
            8 => quote!(i8),
            16 => quote!(i16),
            32 => quote!(i32),
            w => {
                return Err(bad(format!(
                    "no Rust type for {w}-bit table values (8, 16 or 32)"
                )))
            }
        };
        if !(1..=30).contains(&p.weight_bits) {
            return Err(bad(format!("weight_bits {} out of 1..=30", p.weight_bits)));
        }
        for (v, n) in p.nodes.iter().enumerate() {
            let fixed = matches!(n.ty, Ty::Fixed | Ty::Pair);
            match n.fmt {
                Some(f) if fixed && f.width != p.word_bits => {
                    return Err(bad(format!(
                        "node {v} is {} bits wide, the word is {}",
                        f.width, p.word_bits
                    )))
                }
                None if fixed => {
                    return Err(bad(format!(
                        "node {v} has no format (program not quantized)"
                    )))
                }
                _ => {}
            }
            if let Op::Locate { params: None, .. } | Op::DiskLimit { params: None, .. } = n.op {
                return Err(bad(format!(
                    "{} node {v} has no parameters (program not quantized)",
                    n.op.mnemonic()
                )));
            }
            if let Op::Part(a, k) = n.op {
                if p.nodes[a].ty != Ty::Pair || k > 2 {
                    return Err(bad(format!(
                        "node {v}: part {k} of a value that is not a pair"
                    )));
                }
            }
            if n.ty == Ty::Loc && !matches!(n.op, Op::Locate { .. }) {
                return Err(bad(format!("node {v}: only locate produces a location")));
            }
        }
        for t in &p.tables {
            let TableRepr::Grid { values, fmt, raw } = &t.repr;
            match fmt {
                Some(f) if f.width == p.table_bits && raw.len() == values.len() => {}
                _ => {
                    return Err(bad(format!(
                        "table {} is not quantized to {} bits",
                        t.name, p.table_bits
                    )))
                }
            }
            let dims: usize = t.axes.iter().map(|&a| p.axes[a].len).product();
            if dims != raw.len() {
                return Err(bad(format!(
                    "table {} has {} values for a {dims}-node grid",
                    t.name,
                    raw.len()
                )));
            }
        }
        for o in &p.outputs {
            if matches!(p.nodes[o.value].ty, Ty::Loc | Ty::Pair) {
                return Err(bad(format!(
                    "output {} is not a number or an angle",
                    o.name
                )));
            }
        }
        for s in &p.states {
            if p.nodes[s.next].ty != Ty::Fixed {
                return Err(bad(format!(
                    "the next value of state {} is not a fixed-point number",
                    s.name
                )));
            }
        }
        let module = opts.module.clone().unwrap_or_else(|| p.prefix.clone());
        let module = syn::parse_str::<Ident>(&module)
            .map_err(|_| bad(format!("module name `{module}` is not a Rust identifier")))?;
        let rt: syn::Path = syn::parse_str(&opts.runtime).map_err(|_| {
            bad(format!(
                "runtime path `{}` is not a Rust path",
                opts.runtime
            ))
        })?;
        let fields = |names: Vec<&str>, what: &str| -> Result<Vec<Ident>> {
            let ids: Vec<Ident> = names.iter().map(|n| field_ident(n)).collect();
            for (k, a) in ids.iter().enumerate() {
                if ids[..k].contains(a) {
                    return Err(bad(format!("two {what} fields are named `{a}`")));
                }
            }
            Ok(ids)
        };
        let in_field = fields(p.inputs.iter().map(|x| x.name.as_str()).collect(), "input")?;
        let out_field = fields(
            p.outputs.iter().map(|x| x.name.as_str()).collect(),
            "output",
        )?;
        let state_field = fields(p.states.iter().map(|x| x.name.as_str()).collect(), "state")?;
        let mut used = vec![];
        let axis_len = p
            .axes
            .iter()
            .enumerate()
            .map(|(k, a)| unique(&mut used, format!("AXIS_{}_LEN", upper(&a.name)), k))
            .collect();
        let table = p
            .tables
            .iter()
            .enumerate()
            .map(|(k, t)| unique(&mut used, upper(&t.name), k))
            .collect();
        let val = (0..p.nodes.len()).map(|v| value_ident(p, v)).collect();
        Ok(Writer {
            p,
            module,
            runtime: quote!(#rt),
            rt: quote!(rt),
            word,
            sat,
            sample,
            axis_len,
            table,
            val,
            in_field,
            out_field,
            state_field,
        })
    }

    /// The whole `pub mod <prefix> { ... }`.
    pub(super) fn module(&self) -> TokenStream {
        let p = self.p;
        let module = &self.module;
        let mut text = format!(
            "{}: the fixed-point controller step generated by pmsmc.\n\n\
             Call [`step`] once per sampling period with the inputs raw in their formats \
             (see [`format`]); start from [`State::reset`]. The step is bit-exact with pmsmc's \
             interpreter (the numeric contract), uses no floating point and no allocation, and \
             runs in constant time.\n\n\
             {}-bit words, {}-bit tables ({} bytes), interpolation weights of {} bits.",
            p.name,
            p.word_bits,
            p.table_bits,
            p.table_bytes(),
            p.weight_bits
        );
        if !p.provenance.is_empty() {
            text.push_str("\n\nProvenance:");
            for l in &p.provenance {
                text.push_str(&format!("\n- {l}"));
            }
        }
        let lines = text.lines().map(|l| {
            if l.is_empty() {
                String::new()
            } else {
                format!(" {l}")
            }
        });
        let doc = quote! { #(#![doc = #lines])* };
        let structs = self.structs();
        let format = self.format();
        let step = self.step();
        let consts = self.consts();
        let tables = self.tables();
        let wb = Literal::u32_unsuffixed(p.weight_bits);
        let word_bits = Literal::u32_unsuffixed(p.word_bits);
        let runtime = &self.runtime;
        quote! {
            #[allow(clippy::unreadable_literal, clippy::excessive_precision)]
            pub mod #module {
                #doc
                #[allow(unused_imports)]
                use #runtime as rt;
                /// Signal word length in bits.
                pub const WORD_BITS: u32 = #word_bits;
                /// Fraction bits of interpolation weights: a location's weight is in `[0, 2^WEIGHT_BITS]`.
                pub const WEIGHT_BITS: u32 = #wb;
                #structs
                #format
                #step
                #consts
                #tables
            }
        }
    }

    fn fixed_ty(&self, ty: Ty) -> TokenStream {
        match ty {
            Ty::Angle => quote!(u32),
            _ => self.word.clone(),
        }
    }

    fn structs(&self) -> TokenStream {
        let p = self.p;
        let derive = quote! {
            #[repr(C)]
            #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        };
        let inputs = p.inputs.iter().zip(&self.in_field).map(|(port, f)| {
            let d = doc(&field_comment(p, port.node, port.lo, port.hi, &port.doc));
            let ty = self.fixed_ty(port.ty);
            quote! { #d pub #f: #ty, }
        });
        let outputs = p.outputs.iter().zip(&self.out_field).map(|(o, f)| {
            let i = p.nodes[o.value].info;
            let (lo, hi) = i.map(|i| (i.lo, i.hi)).unwrap_or((f64::NAN, f64::NAN));
            let d = doc(&field_comment(p, o.value, lo, hi, &o.doc));
            let ty = self.fixed_ty(p.nodes[o.value].ty);
            quote! { #d pub #f: #ty, }
        });
        let word = &self.word;
        let states = p.states.iter().zip(&self.state_field).map(|(s, f)| {
            let d = doc(&field_comment(p, s.node, s.lo, s.hi, &s.doc));
            quote! { #d pub #f: #word, }
        });
        let resets = p
            .states
            .iter()
            .enumerate()
            .zip(&self.state_field)
            .map(|((k, s), f)| {
                let raw = int(p.state_fmt(k).quantize(s.init));
                quote! { #f: #raw, }
            });
        let reset_doc = doc(&format!(
            "The state after reset: {}.",
            if p.states.is_empty() {
                "no state".to_string()
            } else {
                p.states
                    .iter()
                    .map(|s| format!("`{}` = {} {}", s.name, s.init, s.unit))
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        ));
        let inputs_raw = self.raw_impl(
            quote!(Inputs),
            &self.in_field,
            p.inputs.iter().map(|x| x.ty).collect(),
        );
        let outputs_raw = self.raw_impl(
            quote!(Outputs),
            &self.out_field,
            p.outputs.iter().map(|o| p.nodes[o.value].ty).collect(),
        );
        let state_raw = self.raw_impl(
            quote!(State),
            &self.state_field,
            vec![Ty::Fixed; p.states.len()],
        );
        quote! {
            /// The inputs of one step, raw in their formats.
            #derive
            pub struct Inputs { #(#inputs)* }
            #inputs_raw
            /// The outputs of one step, raw in their formats.
            #derive
            pub struct Outputs { #(#outputs)* }
            #outputs_raw
            /// The controller state carried from one step to the next, raw in its formats.
            /// `Default` is [`State::reset`].
            #[repr(C)]
            #[derive(Clone, Copy, Debug, PartialEq, Eq)]
            pub struct State { #(#states)* }
            impl State {
                #reset_doc
                pub const fn reset() -> State {
                    State { #(#resets)* }
                }
            }
            #state_raw
            impl Default for State {
                fn default() -> State {
                    State::reset()
                }
            }
        }
    }

    /// `LEN`, `to_raw` and `from_raw` of a struct: its fields as `i64` in IR order, the
    /// interpreter's representation (for harnesses, logging and tests).
    fn raw_impl(&self, name: TokenStream, fields: &[Ident], tys: Vec<Ty>) -> TokenStream {
        let n = Literal::usize_unsuffixed(fields.len());
        let to = fields.iter().map(|f| quote!(self.#f as i64));
        let from = fields.iter().zip(&tys).enumerate().map(|(k, (f, &ty))| {
            let ty = self.fixed_ty(ty);
            let k = Literal::usize_unsuffixed(k);
            quote!(#f: at(#k) as #ty)
        });
        let at = if fields.is_empty() {
            quote!(let _ = raw;)
        } else {
            quote!(let at = |k: usize| match raw.get(k) { Some(&x) => x, None => 0 };)
        };
        quote! {
            impl #name {
                /// Number of fields.
                pub const LEN: usize = #n;
                /// The fields in declaration (IR) order as `i64`, angles as their `u32`
                /// value: the interpreter's representation.
                pub const fn to_raw(&self) -> [i64; #n] {
                    [#(#to),*]
                }
                /// From raw values in declaration (IR) order, each truncated to its field
                /// type (the caller passes in-range values); missing values are 0.
                pub fn from_raw(raw: &[i64]) -> #name {
                    debug_assert!(raw.len() == Self::LEN);
                    #at
                    #name { #(#from),* }
                }
            }
        }
    }

    /// `pub mod format`: the fraction bits of every fixed-point field.
    fn format(&self) -> TokenStream {
        let p = self.p;
        let mut items = vec![];
        let mut one = |prefix: &str, what: &str, field: &Ident, v: V, lo: f64, hi: f64, d: &str| {
            if p.nodes[v].ty != Ty::Fixed {
                return;
            }
            let name = format_ident!(
                "{}{}_FRAC",
                prefix,
                upper(&field.to_string().replace("r#", ""))
            );
            let frac = int(p.fmt(v).frac as i64);
            let d = doc(&format!(
                "Fraction bits of `{what}::{field}`: {}",
                field_comment(p, v, lo, hi, d)
            ));
            items.push(quote! { #d pub const #name: i32 = #frac; });
        };
        for (port, f) in p.inputs.iter().zip(&self.in_field) {
            one("", "Inputs", f, port.node, port.lo, port.hi, &port.doc);
        }
        for (o, f) in p.outputs.iter().zip(&self.out_field) {
            let (lo, hi) = p.nodes[o.value]
                .info
                .map(|i| (i.lo, i.hi))
                .unwrap_or((f64::NAN, f64::NAN));
            one("OUT_", "Outputs", f, o.value, lo, hi, &o.doc);
        }
        for (s, f) in p.states.iter().zip(&self.state_field) {
            one("STATE_", "State", f, s.node, s.lo, s.hi, &s.doc);
        }
        quote! {
            /// Fraction bits of the fixed-point fields: `value = raw * 2^-FRAC`. Inputs are
            /// `<FIELD>_FRAC`, outputs `OUT_<FIELD>_FRAC`, state `STATE_<FIELD>_FRAC`.
            pub mod format {
                #(#items)*
            }
        }
    }

    /// The axis lengths and the constants of the step: constant nodes, clamp bounds,
    /// locate parameters.
    fn consts(&self) -> TokenStream {
        let p = self.p;
        let mut items = vec![];
        for (a, id) in p.axes.iter().zip(&self.axis_len) {
            let len = Literal::usize_unsuffixed(a.len);
            let d = match &a.kind {
                AxisKind::Linear { start, step } => format!(
                    "Axis `{}`: {} nodes from {} {} in steps of {} {}, clamped at both ends.",
                    a.name,
                    a.len,
                    start,
                    a.unit,
                    step,
                    a.unit
                ),
                AxisKind::Angle { offset } => format!(
                    "Axis `{}`: {} positions per electrical revolution, node 0 at {} rad ({:.4} deg) electrical, periodic.",
                    a.name,
                    a.len,
                    offset,
                    offset.to_degrees()
                ),
            };
            let d = doc(&d);
            items.push(quote! { #d pub const #id: usize = #len; });
        }
        let word = &self.word;
        for (v, n) in p.nodes.iter().enumerate() {
            let base = upper(&local_name(p, v));
            let what = p.value_name(v);
            match &n.op {
                Op::Const(c) => {
                    let id = &self.val[v];
                    let raw = int(p.fmt(v).quantize(*c));
                    let d = doc(&const_comment(p, v));
                    items.push(quote! { #d pub const #id: #word = #raw; });
                }
                Op::Clamp { lo, hi, .. } => {
                    let f = p.fmt(v);
                    let (l, h) = clamp_bounds(*lo, *hi, f);
                    for (suffix, raw, bound, which) in
                        [("LO", l, lo, "Lower"), ("HI", h, hi, "Upper")]
                    {
                        let id = format_ident!("{}_{}", base, suffix);
                        let d = doc(&format!(
                            "{which} clamp bound of `{what}`: {bound} {} as {}, rounded inwards and limited to the format = {raw}",
                            n.unit,
                            f.q()
                        ));
                        let raw = int(raw);
                        items.push(quote! { #d pub const #id: i64 = #raw; });
                    }
                }
                Op::DiskLimit {
                    x,
                    y,
                    r,
                    params: Some(d),
                } => {
                    let id = format_ident!("{}_DISK", base);
                    let rt = &self.rt;
                    let text = format!(
                        "Limiting (`{}`, `{}`) to the disk of radius {r} {}: operands rounded to {} fraction bits; \
                         limited when X^2 + Y^2 > r2 = {} ({} fraction bits); w = rsqrt(X^2 + Y^2) with {} fraction bits; \
                         r = {} with {} fraction bits ({:+.2e} %).",
                        p.value_name(*x),
                        p.value_name(*y),
                        n.unit,
                        d.f,
                        d.r2,
                        2 * d.f,
                        d.fw,
                        d.r_raw,
                        d.fr,
                        (d.r_raw as f64 * (-(d.fr as f64)).exp2() - r) / r * 100.0
                    );
                    let dc = doc(&text);
                    let (f, r2, fw, r_raw, fr) = (
                        int(d.f as i64),
                        Literal::u64_unsuffixed(d.r2),
                        int(d.fw as i64),
                        int(d.r_raw),
                        int(d.fr as i64),
                    );
                    items.push(quote! {
                        #dc
                        pub const #id: #rt::Disk = #rt::Disk { f: #f, r2: #r2, fw: #fw, r_raw: #r_raw, fr: #fr };
                    });
                }
                Op::Locate {
                    axis,
                    x,
                    params: Some(params),
                } => {
                    let a = &p.axes[*axis];
                    let xn = p.value_name(*x);
                    match (params, &a.kind) {
                        (
                            LocateParams::Linear {
                                x0,
                                t_max,
                                k,
                                shift,
                            },
                            AxisKind::Linear { start, step },
                        ) => {
                            let q = p.fmt(*x).q();
                            let end = (a.len.max(1) - 1) as f64 * step;
                            let defs = [
                                ("X0", *x0, format!("start of axis `{}` ({start} {}) raw in the format of `{xn}`, {q}", a.name, a.unit)),
                                ("T_MAX", *t_max, format!("length of axis `{}` ({end} {}) raw in {q}", a.name, a.unit)),
                                ("K", *k, format!("`(t * K) >> SHIFT` maps `t` (raw {q}) to 2^-{} segments of {step} {}: K * 2^-SHIFT = 2^{} / (step * 2^frac), rounded up", p.weight_bits, a.unit, p.weight_bits)),
                            ];
                            for (suffix, value, text) in defs {
                                let id = format_ident!("{}_{}", base, suffix);
                                let d =
                                    doc(&format!("Locating `{xn}` on axis `{}`: {text}.", a.name));
                                let value = int(value);
                                items.push(quote! { #d pub const #id: i64 = #value; });
                            }
                            let id = format_ident!("{}_SHIFT", base);
                            let d = doc(&format!(
                                "Locating `{xn}` on axis `{}`: the shift of `{base}_K`.",
                                a.name
                            ));
                            let s = Literal::u32_unsuffixed(*shift);
                            items.push(quote! { #d pub const #id: u32 = #s; });
                        }
                        (LocateParams::Angle { offset }, _) => {
                            let id = format_ident!("{}_OFFSET", base);
                            let rad = if let AxisKind::Angle { offset } = a.kind {
                                offset
                            } else {
                                f64::NAN
                            };
                            let d = doc(&format!(
                                "Locating `{xn}` on axis `{}`: binary angle of node 0 ({rad} rad electrical, rounded to nearest).",
                                a.name
                            ));
                            let off = Literal::u32_unsuffixed(*offset);
                            items.push(quote! { #d pub const #id: u32 = #off; });
                        }
                        // `quantize` pairs linear parameters with linear axes; emit something
                        // that fails loudly rather than panic.
                        _ => {
                            let msg = format!(
                                "pmsmc: locate node {v} has parameters of the wrong axis kind"
                            );
                            items.push(quote! { ::core::compile_error!(#msg); });
                        }
                    }
                }
                _ => {}
            }
        }
        quote! { #(#items)* }
    }

    fn tables(&self) -> TokenStream {
        let p = self.p;
        let sample = &self.sample;
        let items = p.tables.iter().zip(&self.table).map(|(t, id)| {
            let TableRepr::Grid { raw, .. } = &t.repr;
            let d = doc(&table_comment(p, t));
            let len = Literal::usize_unsuffixed(raw.len());
            let vals = raw.iter().map(|&r| int(r));
            quote! {
                #d
                pub static #id: [#sample; #len] = [#(#vals),*];
            }
        });
        quote! { #(#items)* }
    }

    /// `rescale(x, from, to)` with literal shifts (`x` is an `i64` expression).
    fn rescale(&self, x: TokenStream, from: i32, to: i32) -> TokenStream {
        let rt = &self.rt;
        if to == from {
            x
        } else if to > from {
            let s = Literal::u32_unsuffixed((to - from) as u32);
            quote!(#rt::mul_pow2(#x, #s))
        } else {
            let s = Literal::u32_unsuffixed((from - to) as u32);
            quote!(#rt::round_shr(#x, #s))
        }
    }

    /// Node `v` widened to `i64`.
    fn wide(&self, v: V) -> TokenStream {
        let x = &self.val[v];
        quote!(i64::from(#x))
    }

    /// Node `v`, widened and rescaled to `to` fraction bits.
    fn at(&self, v: V, to: i32) -> TokenStream {
        self.rescale(self.wide(v), self.p.fmt(v).frac, to)
    }

    fn saturate(&self, x: TokenStream) -> TokenStream {
        let (rt, sat) = (&self.rt, &self.sat);
        quote!(#rt::#sat(#x))
    }

    /// The statement computing node `v` (nothing for a constant: it is a `const`).
    fn node(&self, v: V) -> TokenStream {
        let p = self.p;
        let n = &p.nodes[v];
        let rt = &self.rt;
        let name = &self.val[v];
        let fo = n.fmt.map(|f| f.frac).unwrap_or(0);
        let base = upper(&local_name(p, v));
        let wb = quote!(WEIGHT_BITS);
        let (ty, expr) = match &n.op {
            Op::Const(_) => return quote!(),
            Op::Input(k) => {
                let f = &self.in_field[*k];
                (self.fixed_ty(n.ty), quote!(i.#f))
            }
            Op::State(k) => {
                let f = &self.state_field[*k];
                (self.word.clone(), quote!(s.#f))
            }
            Op::Add(a, b) | Op::Sub(a, b) => {
                let f = align_frac(p.fmt(*a).frac, p.fmt(*b).frac);
                let (x, y) = (self.at(*a, f), self.at(*b, f));
                let sum = if matches!(n.op, Op::Add(..)) {
                    quote!(#x + #y)
                } else {
                    quote!(#x - #y)
                };
                (self.word.clone(), self.saturate(self.rescale(sum, f, fo)))
            }
            Op::Neg(a) => {
                let x = self.wide(*a);
                (
                    self.word.clone(),
                    self.saturate(self.rescale(quote!(-#x), p.fmt(*a).frac, fo)),
                )
            }
            Op::Mul(a, b) => {
                let (x, y) = (self.wide(*a), self.wide(*b));
                let f = p.fmt(*a).frac + p.fmt(*b).frac;
                (
                    self.word.clone(),
                    self.saturate(self.rescale(quote!(#x * #y), f, fo)),
                )
            }
            Op::Clamp { x, .. } => {
                let r = self.at(*x, fo);
                let (lo, hi) = (format_ident!("{}_LO", base), format_ident!("{}_HI", base));
                let word = &self.word;
                (self.word.clone(), quote!(#rt::clamp(#r, #lo, #hi) as #word))
            }
            Op::Select {
                a,
                b,
                then,
                otherwise,
            } => {
                let f = align_frac(p.fmt(*a).frac, p.fmt(*b).frac);
                let (x, y) = (self.at(*a, f), self.at(*b, f));
                let t = self.saturate(self.at(*then, fo));
                let e = self.saturate(self.at(*otherwise, fo));
                (self.word.clone(), quote!(if #x > #y { #t } else { #e }))
            }
            Op::Rsqrt(x) => {
                let fx = int(p.fmt(*x).frac as i64);
                let x = self.wide(*x);
                let fo = int(fo as i64);
                (
                    self.word.clone(),
                    self.saturate(quote!(#rt::rsqrt(#x, #fx, #fo))),
                )
            }
            Op::Locate { axis, x, params } => {
                let len = &self.axis_len[*axis];
                let expr = match params {
                    Some(LocateParams::Linear { .. }) => {
                        let x = self.wide(*x);
                        let c = |s: &str| format_ident!("{}_{}", base, s);
                        let (x0, t_max, k, shift) = (c("X0"), c("T_MAX"), c("K"), c("SHIFT"));
                        quote!(#rt::locate_linear(#x, #x0, #t_max, #k, #shift, #len, #wb))
                    }
                    _ => {
                        let x = &self.val[*x];
                        let off = format_ident!("{}_OFFSET", base);
                        quote!(#rt::locate_angle(#x, #off, #len, #wb))
                    }
                };
                (quote!(#rt::Loc), expr)
            }
            Op::Interp { table, locs } => {
                let t = &p.tables[*table];
                let TableRepr::Grid { fmt, .. } = &t.repr;
                let ft = int(fmt.map(|f| f.frac).unwrap_or(0) as i64);
                let tab = &self.table[*table];
                let dims = t.axes.iter().map(|&a| &self.axis_len[a]);
                let ls = locs.iter().map(|&l| &self.val[l]);
                let fo = int(fo as i64);
                let call = match locs.len() {
                    1 => quote!(#rt::interp1(&#tab, [#(#dims),*], #ft, #fo, #wb, [#(#ls),*])),
                    2 => quote!(#rt::interp2(&#tab, [#(#dims),*], #ft, #fo, #wb, [#(#ls),*])),
                    3 => quote!(#rt::interp3(&#tab, [#(#dims),*], #ft, #fo, #wb, [#(#ls),*])),
                    _ => quote!(#rt::interp_n(&#tab, &[#(#dims),*], #ft, #fo, #wb, &[#(#ls),*])),
                };
                (self.word.clone(), self.saturate(call))
            }
            Op::DiskLimit { x, y, .. } => {
                let (fx, fy) = (int(p.fmt(*x).frac as i64), int(p.fmt(*y).frac as i64));
                let (x, y) = (self.wide(*x), self.wide(*y));
                let d = format_ident!("{}_DISK", base);
                let fo = int(fo as i64);
                let (a, b) = (self.saturate(quote!(a)), self.saturate(quote!(b)));
                let word = &self.word;
                let expr = quote! {{
                    let (a, b, s) = #rt::disk_limit(#x, #fx, #y, #fy, #fo, &#d);
                    (#a, #b, s)
                }};
                (quote!((#word, #word, i64)), expr)
            }
            Op::Part(a, 2) => {
                let a = &self.val[*a];
                let fo = int(fo as i64);
                let s = self.saturate(quote!(#rt::rescale(#a.2, 30, #fo)));
                (self.word.clone(), s)
            }
            Op::Part(a, k) => {
                let a = &self.val[*a];
                let k = Literal::usize_unsuffixed(*k as usize);
                (self.word.clone(), quote!(#a.#k))
            }
        };
        quote! { let #name: #ty = #expr; }
    }

    fn step(&self) -> TokenStream {
        let p = self.p;
        let body = (0..p.nodes.len()).map(|v| self.node(v));
        let outs = p.outputs.iter().zip(&self.out_field).map(|(o, f)| {
            let x = &self.val[o.value];
            quote!(#f: #x)
        });
        let next = p
            .states
            .iter()
            .enumerate()
            .zip(&self.state_field)
            .map(|((k, st), f)| {
                let x = self.saturate(self.at(st.next, p.state_fmt(k).frac));
                quote! { s.#f = #x; }
            });
        quote! {
            /// One controller step: reads the inputs and the state, returns the outputs and
            /// stores the next state. One statement per IR node, in the program's order.
            #[allow(unused_variables, clippy::let_and_return)]
            pub fn step(s: &mut State, i: &Inputs) -> Outputs {
                #(#body)*
                let out = Outputs { #(#outs),* };
                #(#next)*
                out
            }
        }
    }
}

/// `#[doc = " line"]` for every line of `text`. Text is Markdown, except that a bracketed
/// unit or name (`[Nm]`) is escaped so rustdoc does not take it for an intra-doc link.
fn doc(text: &str) -> TokenStream {
    let lines = text.lines().map(|l| {
        if l.is_empty() {
            String::new()
        } else {
            format!(" {}", escape_links(l))
        }
    });
    quote! { #(#[doc = #lines])* }
}

/// `[Word]` -> `\[Word\]` unless it is a code link (`` [`step`] ``) or followed by `(`.
fn escape_links(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut rest = line;
    while let Some(open) = rest.find('[') {
        out.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        let close = after.find(']');
        let word = close.map(|c| &after[..c]);
        let is_path = word.is_some_and(|w| {
            !w.is_empty()
                && w.chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':')
        });
        match (word, close) {
            (Some(w), Some(c)) if is_path && !after[c + 1..].starts_with('(') => {
                out.push_str(&format!("\\[{w}\\]"));
                rest = &after[c + 1..];
            }
            _ => {
                out.push('[');
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

/// An integer literal, with a separate minus sign (negative literals do not round-trip
/// through every token stream).
fn int(v: i64) -> TokenStream {
    let lit = Literal::u64_unsuffixed(v.unsigned_abs());
    if v < 0 {
        quote!(-#lit)
    } else {
        quote!(#lit)
    }
}

/// `SCREAMING_CASE` identifier text: sanitized, runs of `_` collapsed, and never starting
/// with a digit.
fn upper(s: &str) -> String {
    let mut out = String::new();
    for c in sanitize(s).chars() {
        if c == '_' && (out.is_empty() || out.ends_with('_')) {
            continue;
        }
        out.push(c.to_ascii_uppercase());
    }
    let out = out.trim_end_matches('_').to_string();
    match out.chars().next() {
        None => "X".to_string(),
        Some(c) if c.is_ascii_digit() => format!("X{out}"),
        _ => out,
    }
}

/// `name`, or `name_<k>` when another item already took it.
fn unique(used: &mut Vec<String>, name: String, k: usize) -> Ident {
    let name = if used.contains(&name) {
        format!("{name}_{k}")
    } else {
        name
    };
    used.push(name.clone());
    Ident::new(&name, Span::call_site())
}

/// A field identifier for an IR port name: sanitized; a keyword becomes a raw identifier.
fn field_ident(name: &str) -> Ident {
    let mut s = sanitize(name);
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
    }
    if s == "_" {
        s.push('_');
    }
    if syn::parse_str::<Ident>(&s).is_ok() {
        return Ident::new(&s, Span::call_site());
    }
    match s.as_str() {
        "self" | "super" | "crate" | "Self" => Ident::new(&format!("{s}_"), Span::call_site()),
        _ => Ident::new_raw(&s, Span::call_site()),
    }
}

/// The local of node `v` (`n12_torque_err`), or for a constant its `const` (`N7_R`,
/// named after the start of its provenance when the node has no name).
fn value_ident(p: &Program, v: V) -> Ident {
    let n = &p.nodes[v];
    if let Op::Const(_) = n.op {
        let what = match (&n.name, &n.doc) {
            (Some(name), _) => upper(name),
            (None, Some(d)) => d
                .split(" = ")
                .next()
                .filter(|_| d.contains(" = "))
                .map(upper)
                .unwrap_or_default(),
            _ => String::new(),
        };
        let what = if what == "X" { String::new() } else { what };
        let name = if what.is_empty() {
            format!("N{v}")
        } else {
            format!("N{v}_{what}")
        };
        return Ident::new(&name, Span::call_site());
    }
    Ident::new(&local_name(p, v), Span::call_site())
}
