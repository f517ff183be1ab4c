//! The writer of the Rust back end: the module printed from the shared statement lowering
//! ([`crate::back::lir`]), as source text (parsed into tokens for the proc-macro).
//!
//! Every expression has the type the lowering gave it; conversions are explicit `as` casts
//! and literals carry their type suffix, so the Rust computes the same bits as the C. The
//! helpers with data-dependent control flow (sine and cosine, the disk limit) are the
//! runtime crate's, an implementation of the contract independent of the interpreter.

use super::Options;
use crate::back::lir::{self, Lir, Stmt, E, T};
use crate::back::namer::{Namer, Names, Style};
use crate::back::{field_comment, is_integer_field, status_flags, table_comment};
use crate::error::{Diagnostic, Result};
use crate::ir::*;
use std::fmt::Write;

pub(super) struct Writer<'p> {
    p: &'p Program,
    lir: Lir,
    module: String,
    runtime: String,
    /// Rust identifiers of the input, output and state fields.
    in_field: Vec<String>,
    out_field: Vec<String>,
    state_field: Vec<String>,
    /// Every name of the module.
    names: Names,
    /// The module's namespace (for the names of `status`).
    namer: Namer,
    /// The frames of the out-of-line parts ([`frame_segments`]): each frame's locals, and
    /// per part the locals it reads and the frames holding them.
    frames: Vec<Vec<usize>>,
    reads: Vec<Vec<usize>>,
    part_frames: Vec<Vec<usize>>,
    /// The Fourier tables' statics ([`fourier_groups`]): each one's name and the arrays of its
    /// mean and harmonics; and per array, the place the code reads it from.
    fourier: Vec<(String, usize, usize)>,
    array_path: Vec<String>,
}

fn rty(t: T) -> &'static str {
    match t {
        T::I8 => "i8",
        T::I16 => "i16",
        T::I32 => "i32",
        T::I64 => "i64",
        T::U16 => "u16",
        T::U32 => "u32",
        T::U64 => "u64",
        T::F32 => "f32",
    }
}

/// The frame locals out-of-line part `k` reads (the step writes them), in local order.
fn frame_args(lir: &Lir, k: usize) -> Vec<usize> {
    fn walk(e: &E, lir: &Lir, out: &mut Vec<usize>) {
        if let E::Local(l) = e {
            if lir.locals[*l].frame && !out.contains(l) {
                out.push(*l);
            }
        }
        for c in e.children() {
            walk(c, lir, out);
        }
    }
    let f = &lir.funcs[k];
    let mut out = vec![];
    for st in &f.body {
        match st {
            Stmt::Let { e, .. } => walk(e, lir, &mut out),
            Stmt::Call { args, .. } => args.iter().for_each(|a| walk(a, lir, &mut out)),
            Stmt::Comment(_) => {}
        }
    }
    walk(&f.result, lir, &mut out);
    out.sort_unstable();
    out
}

fn calls_part(e: &E) -> bool {
    matches!(e, E::Call(_)) || e.children().into_iter().any(calls_part)
}

/// The frames of the out-of-line parts: the locals of the step that the parts read, split
/// where the step calls a part, so that every frame is complete before it is first passed and
/// each value is stored once. A part takes the frames holding what it reads (the table
/// lookups at one point and angle read one or two). Returns each frame's locals.
fn frame_segments(lir: &Lir, reads: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let read = |l: usize| reads.iter().any(|r| r.contains(&l));
    let mut frames: Vec<Vec<usize>> = vec![vec![]];
    for st in &lir.body {
        let (dst, calls): (&[usize], bool) = match st {
            Stmt::Let { dst, e } => (std::slice::from_ref(dst), calls_part(e)),
            Stmt::Call { dst, args, .. } => (dst, args.iter().any(calls_part)),
            Stmt::Comment(_) => (&[], false),
        };
        if calls && frames.last().is_some_and(|f| !f.is_empty()) {
            frames.push(vec![]);
        }
        if let Some(f) = frames.last_mut() {
            f.extend(dst.iter().copied().filter(|&d| read(d)));
        }
    }
    frames.retain(|f| !f.is_empty());
    frames
}

/// The Fourier tables: the mean and the harmonics of each in one static (a lookup reads both,
/// and then materializes one base address, not two; as the C's section anchors). Returns each
/// static's name with the arrays of its two parts, and per array the place the code reads it
/// from (`NAME.mean`, `NAME.harmonics`, or the array's own static).
fn fourier_groups(
    lir: &Lir,
    names: &Names,
    namer: &mut Namer,
) -> (Vec<(String, usize, usize)>, Vec<String>) {
    let mut groups = vec![];
    let mut path = names.arrays.clone();
    for (m, a) in lir.arrays.iter().enumerate() {
        let Some(t) = a.table else { continue };
        if a.part != "mean" {
            continue;
        }
        let h = lir
            .arrays
            .iter()
            .position(|b| b.table == Some(t) && b.part == "harmonics");
        if let Some(h) = h {
            let label = names.arrays[m].trim_end_matches("_MEAN").to_string();
            let name = namer.call_upper(&label);
            path[m] = format!("{name}.mean");
            path[h] = format!("{name}.harmonics");
            groups.push((name, m, h));
        }
    }
    (groups, path)
}

/// `///` doc lines.
fn doc(text: &str, indent: &str) -> String {
    let mut o = String::new();
    for l in text.lines() {
        let l = l.replace('\r', "");
        if l.is_empty() {
            let _ = writeln!(o, "{indent}///");
        } else {
            let _ = writeln!(o, "{indent}/// {l}");
        }
    }
    o
}

/// How an API field is typed in Rust.
#[derive(Clone, Debug, PartialEq)]
enum FieldTy {
    /// A plain integer (counts, the status word): the lowering's field type.
    Plain(&'static str),
    /// A type with `from_bits`/`to_bits`: a `fixed` type of exactly the field's format, or a
    /// `pmsmc_runtime::boundary` wrapper for a format `fixed` cannot name. `ty` is its
    /// spelling in type position, `path` in expression position; `bits` the raw integer.
    Typed {
        ty: String,
        path: String,
        bits: &'static str,
        kind: Typed,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Typed {
    /// A `fixed` number (`FixedI32<Frac>`, `FixedI16<Frac>`).
    Fixed,
    /// A binary angle (`U0F32`: turns).
    Angle,
    /// `RawI32<FRAC>` or `RawI16<FRAC>`.
    Raw,
}

impl FieldTy {
    fn ty(&self) -> String {
        match self {
            FieldTy::Plain(t) => t.to_string(),
            FieldTy::Typed { ty, .. } => ty.clone(),
        }
    }
    /// The raw integer of the field `x`.
    fn bits_of(&self, x: &str) -> String {
        match self {
            FieldTy::Plain(_) => x.to_string(),
            FieldTy::Typed { .. } => format!("{x}.to_bits()"),
        }
    }
    /// The field from the raw integer expression `e`.
    fn wrap_bits(&self, e: &str) -> String {
        match self {
            FieldTy::Plain(_) => e.to_string(),
            FieldTy::Typed { path, .. } => format!("{path}::from_bits({e})"),
        }
    }
    fn bits(&self) -> &'static str {
        match self {
            FieldTy::Plain(t) => t,
            FieldTy::Typed { bits, .. } => bits,
        }
    }
}

impl<'p> Writer<'p> {
    /// The Rust type of the API field holding node `v`.
    fn field_kind(&self, v: V) -> FieldTy {
        let p = self.p;
        let bits = rty(lir::field_type(p, v));
        if is_integer_field(p, v) {
            return FieldTy::Plain(bits);
        }
        if p.nodes[v].ty == Ty::Angle {
            let t = "rt::fixed::types::U0F32".to_string();
            return FieldTy::Typed {
                ty: t.clone(),
                path: t,
                bits,
                kind: Typed::Angle,
            };
        }
        let f = p.fmt(v);
        let w: i32 = if bits == "i16" { 16 } else { 32 };
        if (0..=w).contains(&f.frac) {
            let t = format!("rt::fixed::types::I{}F{}", w - f.frac, f.frac);
            FieldTy::Typed {
                ty: t.clone(),
                path: t,
                bits,
                kind: Typed::Fixed,
            }
        } else {
            let arg = if f.frac < 0 {
                format!("{{ {} }}", f.frac)
            } else {
                f.frac.to_string()
            };
            FieldTy::Typed {
                ty: format!("rt::boundary::RawI{w}<{arg}>"),
                path: format!("rt::boundary::RawI{w}::<{arg}>"),
                bits,
                kind: Typed::Raw,
            }
        }
    }

    /// Check what the writer relies on and choose the names. Fails (internal error) on a
    /// program the back end cannot express; never panics.
    pub(super) fn new(p: &'p Program, opts: &Options) -> Result<Self> {
        let bad = |m: String| Diagnostic::internal(format!("Rust back end: {m}"));
        let mut lir = lir::lower(p)?;
        if !p.costs.mul_64 {
            lir::split_products(&mut lir, p);
        }
        let module = opts.module.clone().unwrap_or_else(|| p.prefix.clone());
        syn::parse_str::<syn::Ident>(&module)
            .map_err(|_| bad(format!("module name `{module}` is not a Rust identifier")))?;
        syn::parse_str::<syn::Path>(&opts.runtime).map_err(|_| {
            bad(format!(
                "runtime path `{}` is not a Rust path",
                opts.runtime
            ))
        })?;
        // the module's own items and the step's parameters
        let mut namer = Namer::rust();
        for n in [
            "rt",
            "s",
            "i",
            "f",
            "Inputs",
            "Outputs",
            "State",
            "step",
            "format",
            "status",
            "WORD_BITS",
            "Fourier",
        ] {
            namer.reserve(n);
        }
        let reads: Vec<Vec<usize>> = (0..lir.funcs.len()).map(|k| frame_args(&lir, k)).collect();
        let frames = frame_segments(&lir, &reads);
        let part_frames: Vec<Vec<usize>> = reads
            .iter()
            .map(|r| {
                (0..frames.len())
                    .filter(|&g| frames[g].iter().any(|l| r.contains(l)))
                    .collect()
            })
            .collect();
        for g in 0..frames.len() {
            namer.reserve(&format!("frame{g}"));
            namer.reserve(&format!("Frame{g}"));
            namer.reserve(&format!("f{g}"));
        }
        let names = Names::new(p, &lir, &mut namer, Style::Rust);
        let (fourier, array_path) = fourier_groups(&lir, &names, &mut namer);
        Ok(Writer {
            fourier,
            array_path,
            frames,
            reads,
            part_frames,
            p,
            lir,
            module,
            runtime: opts.runtime.clone(),
            in_field: names.inputs.clone(),
            out_field: names.outputs.clone(),
            state_field: names.states.clone(),
            names,
            namer,
        })
    }

    /// The whole `pub mod <prefix> { ... }` as source text.
    pub(super) fn module_text(&self) -> String {
        let p = self.p;
        let mut o = String::new();
        let _ = writeln!(o, "#[allow(clippy::unreadable_literal, clippy::excessive_precision, clippy::identity_op, clippy::erasing_op, clippy::double_parens, clippy::unnecessary_cast, clippy::too_many_lines, clippy::let_and_return)]");
        let _ = writeln!(o, "pub mod {} {{", self.module);
        let mut text = format!(
            "{}: the fixed-point controller step generated by pmsmc.\n\n\
             Call [`step`] once per sampling period; start from [`State::reset`]. The fields of \
             [`Inputs`], [`Outputs`] and [`State`] are `fixed` numbers of exactly their formats \
             (the runtime's re-export of `fixed`; `to_bits`/`from_bits` give the raw view, \
             [`format`] the fraction bits), counts and the status word plain integers; \
             [`Inputs::from_si`] and the per-field `*_from_si`/`*_from_raw` saturate, never wrap. The step is bit-exact with pmsmc's \
             interpreter (the numeric contract), uses no floating point and no allocation, and \
             runs in bounded time.\n\n\
             {}-bit words, {} bytes of tables, interpolation weights of {} bits, sine and cosine by {:?}, disk limit {:?}.",
            p.name,
            p.costs.word_bits,
            p.table_bytes(),
            p.weight_bits,
            p.trig,
            p.disk
        );
        if !p.provenance.is_empty() {
            text.push_str("\n\nProvenance:");
            for l in &p.provenance {
                text.push_str(&format!("\n- {l}"));
            }
        }
        for l in text.lines() {
            if l.is_empty() {
                let _ = writeln!(o, "    //!");
            } else {
                let _ = writeln!(o, "    //! {l}");
            }
        }
        let _ = writeln!(
            o,
            "    #[allow(unused_imports)]\n    use {} as rt;",
            self.runtime
        );
        let _ = writeln!(
            o,
            "    /// Signal word length in bits.\n    pub const WORD_BITS: u32 = {};",
            p.costs.word_bits
        );
        let _ = writeln!(
            o,
            "    /// Fraction bits of locations and interpolation weights.\n    pub const WEIGHT_BITS: u32 = {};",
            p.weight_bits
        );
        o.push_str(&self.structs());
        o.push_str(&self.format());
        o.push_str(&self.frames());
        o.push_str(&self.step());
        o.push_str(&self.funcs());
        o.push_str(&self.arrays());
        o.push_str("}\n");
        o
    }

    fn structs(&self) -> String {
        let p = self.p;
        let mut o = String::new();
        let derive = "    #[repr(C)]\n    #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]\n";
        let _ = writeln!(o, "    /// The inputs of one step, each a `fixed` number of its format (or an integer count).\n{derive}    pub struct Inputs {{");
        for (port, f) in p.inputs.iter().zip(&self.in_field) {
            o.push_str(&doc(
                &field_comment(p, port.node, port.lo, port.hi, &port.doc),
                "        ",
            ));
            let _ = writeln!(o, "        pub {f}: {},", self.field_kind(port.node).ty());
        }
        let _ = writeln!(o, "    }}");
        o.push_str(&self.raw_impl(
            "Inputs",
            &self.in_field,
            p.inputs.iter().map(|x| x.node).collect(),
        ));
        o.push_str(&self.input_conversions());
        let _ = writeln!(o, "    /// The outputs of one step, each a `fixed` number of its format (or an integer).\n{derive}    pub struct Outputs {{");
        for (out, f) in p.outputs.iter().zip(&self.out_field) {
            let (lo, hi) = p.nodes[out.value]
                .info
                .map(|i| (i.lo, i.hi))
                .unwrap_or((f64::NAN, f64::NAN));
            o.push_str(&doc(
                &field_comment(p, out.value, lo, hi, &out.doc),
                "        ",
            ));
            let _ = writeln!(o, "        pub {f}: {},", self.field_kind(out.value).ty());
        }
        let _ = writeln!(o, "    }}");
        o.push_str(&self.raw_impl(
            "Outputs",
            &self.out_field,
            p.outputs.iter().map(|x| x.value).collect(),
        ));
        o.push_str(&self.output_conversions());
        let _ = writeln!(
            o,
            "    /// The controller state carried from one step to the next, in its formats.\n    /// `Default` is [`State::reset`].\n    #[repr(C)]\n    #[derive(Clone, Copy, Debug, PartialEq, Eq)]\n    pub struct State {{"
        );
        for (s, f) in p.states.iter().zip(&self.state_field) {
            o.push_str(&doc(
                &field_comment(p, s.node, s.lo, s.hi, &s.doc),
                "        ",
            ));
            let _ = writeln!(o, "        pub {f}: {},", self.field_kind(s.node).ty());
        }
        let _ = writeln!(o, "    }}");
        let resets: Vec<String> = p
            .states
            .iter()
            .enumerate()
            .zip(&self.state_field)
            .map(|((k, s), f)| {
                let fk = self.field_kind(s.node);
                format!(
                    "{f}: {}",
                    fk.wrap_bits(&format!("{}{}", p.state_fmt(k).quantize(s.init), fk.bits()))
                )
            })
            .collect();
        let what = if p.states.is_empty() {
            "no state".to_string()
        } else {
            p.states
                .iter()
                .map(|s| format!("`{}` = {} {}", s.name, s.init, s.unit))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            o,
            "    impl State {{\n        /// The state after reset: {what}.\n        pub const fn reset() -> State {{\n            State {{ {} }}\n        }}\n    }}",
            resets.join(", ")
        );
        o.push_str(&self.raw_impl(
            "State",
            &self.state_field,
            p.states.iter().map(|s| s.node).collect(),
        ));
        let _ = writeln!(o, "    impl Default for State {{\n        fn default() -> State {{\n            State::reset()\n        }}\n    }}");
        o
    }

    /// The caller-side constructors of `Inputs`: per field from engineering units (`f32`,
    /// saturated to the field's format, never wrapped) and from a raw value of a wider
    /// integer (saturated), and `from_si` for the whole struct.
    fn input_conversions(&self) -> String {
        let p = self.p;
        let mut o = String::from("    /// Caller-side constructors: engineering units in (`f32`; the step itself uses no\n    /// floating point, and these are not linked unless called) or raw values of a wider\n    /// integer. A value beyond the field's format saturates, never wraps; the step then clamps\n    /// it to the declared range and, where the program has a `status` output, sets the input's\n    /// bit ([`status`]).\n    impl Inputs {\n");
        let mut args = vec![];
        let mut inits = vec![];
        for (port, f) in p.inputs.iter().zip(&self.in_field) {
            let fk = self.field_kind(port.node);
            let name = f;
            let ty = fk.ty();
            let unit = if port.unit.is_empty() { "1" } else { port.unit };
            let (si, si_arg) = match &fk {
                FieldTy::Plain(_) => (format!("rt::boundary::sat_{}(x)", fk.bits()), "i64"),
                FieldTy::Typed {
                    kind: Typed::Fixed, ..
                } => ("rt::boundary::from_f32(x)".to_string(), "f32"),
                FieldTy::Typed {
                    kind: Typed::Angle, ..
                } => ("rt::boundary::angle_from_rad(x)".to_string(), "f32"),
                FieldTy::Typed {
                    kind: Typed::Raw,
                    path,
                    ..
                } => (format!("{path}::saturating_from_f32(x)"), "f32"),
            };
            let what = match &fk {
                FieldTy::Plain(_) => "counts, saturated to the field's integer type".to_string(),
                FieldTy::Typed { kind: Typed::Angle, .. } => "rad, wrapped to one revolution (an angle does not saturate); NaN gives 0".to_string(),
                _ => format!("{unit}, rounded to nearest and saturated to the field's format; NaN gives its minimum"),
            };
            let _ = writeln!(o, "        /// `{name}` from {what}.");
            let _ = writeln!(o, "        #[inline]\n        pub fn {name}_from_si(x: {si_arg}) -> {ty} {{\n            {si}\n        }}");
            let raw = match &fk {
                FieldTy::Plain(_) => format!("rt::boundary::sat_{}(x)", fk.bits()),
                FieldTy::Typed {
                    kind: Typed::Angle,
                    path,
                    ..
                } => format!("{path}::from_bits(x as u32)"),
                FieldTy::Typed {
                    kind: Typed::Raw,
                    path,
                    ..
                } => format!("{path}::saturating_from_raw(x)"),
                FieldTy::Typed { path, .. } => {
                    format!("{path}::from_bits(rt::boundary::sat_{}(x))", fk.bits())
                }
            };
            let rawdoc = if matches!(
                fk,
                FieldTy::Typed {
                    kind: Typed::Angle,
                    ..
                }
            ) {
                "the low 32 bits of a raw binary angle (2^32 per revolution)"
            } else {
                "a raw value of its format held in a wider integer, saturated"
            };
            let _ = writeln!(o, "        /// `{name}` from {rawdoc}.");
            let _ = writeln!(o, "        #[inline]\n        pub const fn {name}_from_raw(x: i64) -> {ty} {{\n            {raw}\n        }}");
            args.push(format!("{name}: {si_arg}"));
            inits.push(format!("{f}: Inputs::{name}_from_si({name})"));
        }
        let list: Vec<String> = p
            .inputs
            .iter()
            .map(|port| {
                format!(
                    "`{}` [{}]",
                    port.name,
                    if port.unit.is_empty() { "1" } else { port.unit }
                )
            })
            .collect();
        let _ = writeln!(
            o,
            "        /// All inputs from engineering units, in field order: {}. Each field as its\n        /// `*_from_si` converts it.\n        #[allow(clippy::too_many_arguments)]\n        pub fn from_si({}) -> Inputs {{\n            Inputs {{ {} }}\n        }}\n    }}",
            list.join(", "),
            args.join(", "),
            inits.join(", ")
        );
        let flags = status_flags(p);
        let mut ns = self.namer.namespace();
        if !flags.is_empty() {
            let _ = writeln!(o, "    /// The bits of `Outputs::status`: bit `k` set when input `k` of this list was outside its\n    /// declared range and the step clamped it.\n    pub mod status {{");
            for (k, name) in flags.iter().enumerate() {
                let _ = writeln!(o, "        /// `Inputs::{name}` was clamped to its declared range.\n        pub const {}: u32 = 1 << {k};", ns.call_upper(name));
            }
            let _ = writeln!(o, "    }}");
        }
        o
    }

    /// Caller-side readers of `Outputs`: each fixed-point field in engineering units (`f32`).
    fn output_conversions(&self) -> String {
        let p = self.p;
        let mut o = String::from("    /// Caller-side readers: each fixed-point output in engineering units (`f32`; not linked\n    /// unless called). The fields themselves are `fixed` numbers: `to_num`, `to_bits` and\n    /// friends work on them too.\n    impl Outputs {\n");
        for (out, f) in p.outputs.iter().zip(&self.out_field) {
            let fk = self.field_kind(out.value);
            let name = f;
            let e = match &fk {
                FieldTy::Plain(_) => continue,
                FieldTy::Typed {
                    kind: Typed::Fixed, ..
                } => format!("self.{f}.to_num::<f32>()"),
                FieldTy::Typed {
                    kind: Typed::Angle, ..
                } => format!("rt::boundary::angle_to_rad(self.{f})"),
                FieldTy::Typed {
                    kind: Typed::Raw, ..
                } => format!("self.{f}.to_f32()"),
            };
            let unit = if p.nodes[out.value].unit.is_empty() {
                "1"
            } else {
                p.nodes[out.value].unit
            };
            let _ = writeln!(o, "        /// `{name}` in {unit}.\n        #[inline]\n        pub fn {name}_si(&self) -> f32 {{\n            {e}\n        }}");
        }
        o.push_str("    }\n");
        o
    }

    /// `LEN`, `to_raw` and `from_raw` of a struct: its fields as `i64` in IR order, the
    /// interpreter's representation (for harnesses, logging and tests).
    fn raw_impl(&self, name: &str, fields: &[String], tys: Vec<V>) -> String {
        let n = fields.len();
        let to: Vec<String> = fields
            .iter()
            .zip(&tys)
            .map(|(f, &v)| {
                format!(
                    "{} as i64",
                    self.field_kind(v).bits_of(&format!("self.{f}"))
                )
            })
            .collect();
        let from: Vec<String> = fields
            .iter()
            .zip(&tys)
            .enumerate()
            .map(|(k, (f, &v))| {
                let fk = self.field_kind(v);
                format!(
                    "{f}: {}",
                    fk.wrap_bits(&format!("at({k}) as {}", fk.bits()))
                )
            })
            .collect();
        let at = if fields.is_empty() {
            "let _ = raw;".to_string()
        } else {
            "let at = |k: usize| match raw.get(k) { Some(&x) => x, None => 0 };".to_string()
        };
        format!(
            "    impl {name} {{\n        /// Number of fields.\n        pub const LEN: usize = {n};\n        /// The fields in declaration (IR) order as `i64`, angles as their `u32` value: the\n        /// interpreter's representation.\n        pub const fn to_raw(self) -> [i64; {n}] {{\n            [{}]\n        }}\n        /// From raw values in declaration (IR) order, each truncated to its field type (the\n        /// caller passes in-range values); missing values are 0.\n        pub fn from_raw(raw: &[i64]) -> {name} {{\n            {at}\n            {name} {{ {} }}\n        }}\n    }}\n",
            to.join(", "),
            from.join(", ")
        )
    }

    /// `pub mod format`: the fraction bits of every fixed-point field.
    fn format(&self) -> String {
        let p = self.p;
        let mut o = String::from(
            "    /// Fraction bits of the fixed-point fields: `value = raw * 2^-FRAC`. Inputs are\n    /// `<FIELD>_FRAC`, outputs `OUT_<FIELD>_FRAC`, state `STATE_<FIELD>_FRAC`.\n    pub mod format {\n",
        );
        let mut one = |prefix: &str, what: &str, field: &str, v: V, lo: f64, hi: f64, d: &str| {
            if p.nodes[v].ty != Ty::Fixed {
                return;
            }
            let name = format!("{prefix}{}_FRAC", field.to_ascii_uppercase());
            o.push_str(&doc(
                &format!(
                    "Fraction bits of `{what}::{field}`: {}",
                    field_comment(p, v, lo, hi, d)
                ),
                "        ",
            ));
            let _ = writeln!(o, "        pub const {name}: i32 = {};", p.fmt(v).frac);
        };
        for (port, f) in p.inputs.iter().zip(&self.in_field) {
            one("", "Inputs", f, port.node, port.lo, port.hi, &port.doc);
        }
        for (out, f) in p.outputs.iter().zip(&self.out_field) {
            let (lo, hi) = p.nodes[out.value]
                .info
                .map(|i| (i.lo, i.hi))
                .unwrap_or((f64::NAN, f64::NAN));
            one("OUT_", "Outputs", f, out.value, lo, hi, &out.doc);
        }
        for (s, f) in p.states.iter().zip(&self.state_field) {
            one("STATE_", "State", f, s.node, s.lo, s.hi, &s.doc);
        }
        o.push_str("    }\n");
        o
    }

    fn ty(&self, e: &E) -> T {
        self.lir.ty(self.p, e)
    }

    /// The call of out-of-line part `k`: it reads its frame.
    fn call(&self, k: usize) -> String {
        let args: Vec<String> = self.part_frames[k]
            .iter()
            .map(|g| format!("&frame{g}"))
            .collect();
        format!("{}({})", self.names.funcs[k], args.join(", "))
    }

    /// The frames: the locals of the step that the out-of-line parts read, as structs
    /// passed by reference (one store per value, not one argument per call). The step declares
    /// them at its start and stores each value into its frame where the value is defined, as
    /// the C does: the value need not stay live (or be spilled and reloaded) until the first
    /// call, and the compiler drops the declaration's zeros, all overwritten before the frame
    /// is first passed.
    fn frames(&self) -> String {
        let mut o = String::new();
        for (g, locals) in self.frames.iter().enumerate() {
            let fields: Vec<String> = locals
                .iter()
                .map(|&l| {
                    format!(
                        "        {}: {},",
                        self.names.locals[l],
                        rty(self.lir.locals[l].ty)
                    )
                })
                .collect();
            let _ = writeln!(
                o,
                "    /// Values of the step that table lookups read (frame {g}).\n    #[derive(Clone, Copy, Default)]\n    #[allow(non_snake_case, non_camel_case_types)]\n    struct Frame{g} {{\n{}\n    }}",
                fields.join("\n")
            );
        }
        o
    }

    /// After the step's definition of local `l`: its store into its frame, if a part reads it.
    fn store_frame(&self, l: usize, indent: &str, o: &mut String) {
        if let Some(g) = self.frames.iter().position(|f| f.contains(&l)) {
            let name = &self.names.locals[l];
            let _ = writeln!(o, "{indent}frame{g}.{name} = {name};");
        }
    }

    /// The out-of-line parts of the lowering (the table lookups), each a function of its
    /// own, never inlined: as in the C, a lookup's loads and products then stay within one
    /// small function's registers instead of spilling across the whole step's.
    fn funcs(&self) -> String {
        let mut o = String::new();
        for (k, f) in self.lir.funcs.iter().enumerate() {
            o.push_str(&doc(&f.doc, "    "));
            let _ = writeln!(
                o,
                "    #[inline(never)]\n    #[allow(unused_variables, unused_parens, non_snake_case, clippy::all)]\n    fn {}({}) -> i32 {{",
                self.names.funcs[k],
                self.part_frames[k]
                    .iter()
                    .map(|g| format!("f{g}: &Frame{g}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            for &l in &self.reads[k] {
                let name = &self.names.locals[l];
                let g = self.frames.iter().position(|f| f.contains(&l)).unwrap_or(0);
                let _ = writeln!(
                    o,
                    "        let {name}: {} = f{g}.{name};",
                    rty(self.lir.locals[l].ty)
                );
            }
            for st in &f.body {
                self.stmt(st, "        ", &mut o);
                // The contract keeps the cell's first element within [0, max]; saying so
                // lets the compiler drop the index checks of every element read (the
                // values are unchanged).
                if matches!(st, Stmt::Let { dst, .. } if *dst == f.base.0) {
                    let name = &self.names.locals[f.base.0];
                    let _ = writeln!(
                        o,
                        "        let {name}: i32 = ({name} as u32).min({}u32) as i32;",
                        f.base.1
                    );
                }
            }
            let _ = writeln!(o, "        {}\n    }}", self.expr(&f.result));
        }
        o
    }

    /// One statement: a comment, a `let`, or a helper's call (its table passed along).
    fn stmt(&self, st: &Stmt, indent: &str, o: &mut String) {
        match st {
            Stmt::Comment(c) => {
                for l in c.lines() {
                    let _ = writeln!(o, "{indent}// {l}");
                }
            }
            Stmt::Let { dst, e } => {
                let name = &self.names.locals[*dst];
                let t = rty(self.lir.locals[*dst].ty);
                let _ = writeln!(o, "{indent}let {name}: {t} = {};", self.expr(e));
                self.store_frame(*dst, indent, o);
            }
            Stmt::Call { dst, helper, args } => {
                let names: Vec<&str> = dst.iter().map(|&d| self.names.locals[d].as_str()).collect();
                let a: Vec<String> = args.iter().map(|x| self.expr(x)).collect();
                let tab = self
                    .lir
                    .arrays
                    .iter()
                    .position(|x| x.table.is_none() && x.name == helper.array())
                    .map(|k| self.array_path[k].clone())
                    .unwrap_or_default();
                let _ = writeln!(
                    o,
                    "{indent}let ({}) = rt::{}({}, &{tab});",
                    names.join(", "),
                    helper.function(),
                    a.join(", ")
                );
                for &d in dst {
                    self.store_frame(d, indent, o);
                }
            }
        }
    }

    fn lit(v: i64, t: T) -> String {
        if v < 0 {
            format!("({v}{})", rty(t))
        } else {
            format!("{v}{}", rty(t))
        }
    }

    fn expr(&self, e: &E) -> String {
        match e {
            E::Local(k) => self.names.locals[*k].clone(),
            E::Call(k) => self.call(*k),
            E::Input(k) => self
                .field_kind(self.p.inputs[*k].node)
                .bits_of(&format!("i.{}", self.in_field[*k])),
            E::State(k) => self
                .field_kind(self.p.states[*k].node)
                .bits_of(&format!("s.{}", self.state_field[*k])),
            E::Lit(v, t) => Self::lit(*v, *t),
            E::Cast(t, a) => format!("({} as {})", self.expr(a), rty(*t)),
            E::Add(a, b) => format!("({} + {})", self.expr(a), self.expr(b)),
            E::Sub(a, b) => format!("({} - {})", self.expr(a), self.expr(b)),
            E::Mul(a, b) => format!("({} * {})", self.expr(a), self.expr(b)),
            E::Neg(a) => format!("(-{})", self.expr(a)),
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
                    format!("({} * {})", self.expr(a), Self::lit(1i64 << s, self.ty(a)))
                }
            }
            E::And(a, m) => format!("({} & {})", self.expr(a), Self::lit(*m, self.ty(a))),
            E::Clamp(a, lo, hi) => {
                let t = self.ty(a);
                let f = if t == T::I64 { "clamp64" } else { "clamp32" };
                format!(
                    "rt::{f}({}, {}, {})",
                    self.expr(a),
                    Self::lit(*lo, t),
                    Self::lit(*hi, t)
                )
            }
            E::Select(a, b, t, o) => format!(
                "(if {} > {} {{ {} }} else {{ {} }})",
                self.expr(a),
                self.expr(b),
                self.expr(t),
                self.expr(o)
            ),
            E::Table(arr, i) => format!(
                "({}[{} as usize] as {})",
                self.array_path[*arr],
                self.expr(i),
                rty(self.lir.arrays[*arr].elem)
            ),
            E::Float(_) | E::Apply(..) => {
                unreachable!("the Rust back end prints the fixed-point lowering")
            }
        }
    }

    fn step(&self) -> String {
        let p = self.p;
        let mut o = String::from(
            "    /// One control step: reads `i` and the state `s`, returns the outputs and writes the\n    /// next state to `s`. Integer arithmetic only, no allocation, bounded time.\n    #[allow(unused_variables, unused_parens, unused_mut, non_snake_case, clippy::all)]\n    pub fn step(s: &mut State, i: &Inputs) -> Outputs {\n",
        );
        for g in 0..self.frames.len() {
            let _ = writeln!(o, "        let mut frame{g} = Frame{g}::default();");
        }
        for st in &self.lir.body {
            self.stmt(st, "        ", &mut o);
        }
        let _ = writeln!(o, "        // next state, in the state formats");
        for (k, e) in self.lir.next_state.iter().enumerate() {
            let fk = self.field_kind(p.states[k].node);
            let _ = writeln!(
                o,
                "        s.{} = {};",
                self.state_field[k],
                fk.wrap_bits(&self.expr(e))
            );
        }
        let outs: Vec<String> = self
            .lir
            .outputs
            .iter()
            .enumerate()
            .map(|(k, e)| {
                format!(
                    "{}: {}",
                    self.out_field[k],
                    self.field_kind(p.outputs[k].value).wrap_bits(&self.expr(e))
                )
            })
            .collect();
        let _ = writeln!(o, "        Outputs {{ {} }}", outs.join(", "));
        let _ = p;
        o.push_str("    }\n");
        o
    }

    /// The tables and the helpers' constant arrays, each a `pub static` with its comment; a
    /// Fourier table's two parts `pub const`s, and the fields of the table's one static
    /// ([`fourier_groups`]).
    fn arrays(&self) -> String {
        let p = self.p;
        let mut o = String::new();
        for (k, a) in self.lir.arrays.iter().enumerate() {
            let text = match a.table {
                Some(t) => table_comment(p, &p.tables[t], a.part),
                None => match a.name.as_str() {
                    lir::TRIG16_ARRAY => "round(32767 cos(2 pi i / 256)), i = 0..256 (contract, trig, Lerp16)".to_string(),
                    lir::TRIG32_ARRAY => "(round(2^30 cos(2 pi i / 64)), round(2^30 sin(2 pi i / 64))), i = 0..63 (contract, trig, Taylor32)".to_string(),
                    lir::RSQRT64_ARRAY => "round(2^30 / sqrt(1 + i / 8)), i = 0..24 (contract, disklimit, wide)".to_string(),
                    _ => "round(2^15 / sqrt(1 + i / 32)), i = 0..96 (contract, disklimit)".to_string(),
                },
            };
            let name = &self.names.arrays[k];
            let item = if self.array_path[k] == *name {
                "static"
            } else {
                "const"
            };
            o.push_str(&doc(&text, "    "));
            let vals: Vec<String> = a.values.iter().map(|v| v.to_string()).collect();
            let _ = writeln!(
                o,
                "    pub {item} {name}: [{}; {}] = [{}];",
                rty(a.elem),
                a.values.len(),
                vals.join(", ")
            );
        }
        if !self.fourier.is_empty() {
            o.push_str("    /// The two parts of a Fourier table, in one static: a lookup addresses both from one\n    /// base.\n    pub struct Fourier<M, H> {\n        /// Per grid point, the mean over the angle.\n        pub mean: M,\n        /// Per grid point, the harmonics' coefficients.\n        pub harmonics: H,\n    }\n");
        }
        for (g, m, h) in &self.fourier {
            let (am, ah) = (&self.lir.arrays[*m], &self.lir.arrays[*h]);
            let (nm, nh) = (&self.names.arrays[*m], &self.names.arrays[*h]);
            let _ = writeln!(
                o,
                "    /// [`{nm}`] and [`{nh}`].\n    pub static {g}: Fourier<[{}; {}], [{}; {}]> = Fourier {{ mean: {nm}, harmonics: {nh} }};",
                rty(am.elem),
                am.values.len(),
                rty(ah.elem),
                ah.values.len()
            );
        }
        o
    }
}
