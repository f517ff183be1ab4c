//! The text form of a [`Program`]: [`print`] and [`parse`], with `parse(&print(p)) == *p`
//! for every program, quantized or not, bit for bit (floats included).
//!
//! Owns: the syntax (this head is its definition), the printer, the lexer and the parser
//! with its located errors. Must not: do I/O, or change what it reads (a parsed program is
//! the one printed; `parse` only refuses what is malformed).
//!
//! The layout follows Cranelift's CLIF: a header with the program's settings, its axes and
//! tables and its ports, then one node per line in topological order, then the outputs:
//!
//! ```text
//! program "line: one grid lookup" prefix=line
//! costs target=generic word_bits=32 mul_64=true
//! ...
//! axis a0 x A linear start=-1.0 step=0.5 len=5
//! table t0 line V (a0) { ... grid Q7.8 [ -256 -64 0 64 256 ] }
//! input x A fixed range=[-1.0, 1.0] node=v0 doc="x"
//! v0 = input 0 : Q1.30 A [-1.0, 1.0] err=0.0 name=x
//! v1 = clamp v0, -1.0, 1.0 : Q1.30 A [-1.0, 1.0] err=0.0 name=x_c
//! ...
//! output line v4 budget=none doc="line(x)"
//! ```
//!
//! (`docs/ir-text.md` has this example whole; a test parses it from there.)
//!
//! Grammar (one item per line, except a table's block; `WORD`, `NAME` and `UNIT` are a bare
//! identifier or a quoted string, `F` a float, `I` an integer in decimal or `0x` hex, `FMT` a format
//! `Q<int>.<frac>` of width `int + frac + 1`; `key=value` attributes may come in any order):
//!
//! ```text
//! program STRING prefix=WORD
//! costs target=WORD word_bits=I mul_64=BOOL
//! budget voltage=F torque=F current=F model_current=F
//! settings weight_bits=I trig=lerp16|taylor32 basis_frac=I disk=narrow|wide mul_hi=BOOL
//! provenance STRING                                   (one per line, in order)
//! axis aN NAME UNIT linear start=F step=F len=I
//! axis aN NAME UNIT angle offset=F period=I len=I
//! table tN NAME UNIT (aI, ...) {
//!     doc STRING
//!     choice STRING
//!     quantity STRING                                 (omitted: "")
//!     slice F                                         (omitted: none)
//!     error bound=F node_max=F node_rms=F max_abs=F [held_out_theta=F] [held_out_current=F] [midpoint_max=F] [between_max=F]
//!     grid FMT [ I ... ]                              (row-major, last axis fastest)
//!   | fourier origin=F mean=FMT harm=FMT harmonics=(K [cos_only], ...) [ I ... ]
//! }                                                   (a record per node: mean, a1, b1, ...)
//! input NAME UNIT fixed|angle range=[F, F] node=vN doc=STRING
//! state NAME UNIT range=[F, F] init=F node=vN next=vN budget=KIND doc=STRING
//! vN = OP : TYPE UNIT [[F, F] err=F [tables=F] [jump=F]] [name=WORD] [hint=[F, F]]
//!           [pin=FMT] [width=I] [basis] [chain] [doc=STRING]
//! output NAME vN budget=KIND doc=STRING
//!
//! TYPE := FMT (a fixed-point value) | fixed | angle | loc | weights | pair [FMT]
//! KIND := voltage | torque | current | model_current | none
//! OP   := input I | state I | const F | add vA, vB | sub vA, vB | mul vA, vB | neg vA
//!       | rescale vA | clamp vA, F, F | select vA, vB, vThen, vElse
//!       | locate aN, vX [{linear x0=I t_max=I s1=I k=I s2=I} | {angle offset=I period=I pre=I}]
//!       | phase vA k=I offset=I exact=F | advance vTheta, vTurns | turns vA
//!       | status [vA, ...] | weights vA, ... | trig vA
//!       | interp tN, vW [basis(vA, ...)] [{pre=I post=I wide_corner=BOOL wide=BOOL}]
//!       | disklimit vX, vY r=F [{mode=narrow|wide f=I r_raw=I fr=I r2=I fw=I}]
//!       | part vA, I
//! ```
//!
//! Values are numbered `vN`, axes `aN` and tables `tN`; the printer numbers them by their
//! index, the parser by their order of definition (so a hand-edited file may skip numbers).
//! A node's operands, and the axes and tables an item names, are defined above it; the
//! ports' and outputs' nodes anywhere. The `[lo, hi] err=..` group is the node's
//! [`Info`](crate::ir::Info)
//! (present once `quantize` ran). Floats print as the shortest decimal that reads back to
//! the same bits, `inf`/`-inf`, or `#` and 16 hex digits of the bits (a NaN). Binary-angle
//! offsets print in hex. Strings escape `\\`, `\"`, `\n`, `\r`, `\t` and `\u{HEX}`.
//!
//! `parse` refuses, with the line and column, what does not follow the grammar, references
//! that do not resolve, tables whose raw values do not fill their axes or fit their storage
//! formats, ports whose node is not theirs, and what fails the structural check `quantize` starts with (operand types,
//! lookups on their tables' axes, basis counts). Units are `&'static str` in the IR: each
//! distinct unit read is stored once for the life of the process.

mod lex;
mod parse;
mod print;

use crate::error::{Diagnostic, Result};
use crate::ir::Program;
use lex::Pos;
use std::collections::HashSet;
use std::sync::{Mutex, OnceLock};

/// The program as text.
pub fn print(p: &Program) -> String {
    print::program(p)
}

/// The program a text describes; errors carry the line and column (the caller adds the
/// file).
pub fn parse(text: &str) -> Result<Program> {
    parse::Parser::new(text)?.program()
}

/// One node's line, as [`print`] writes it.
pub fn node_line(p: &Program, v: crate::ir::V) -> String {
    print::node(p, v)
}

/// `f64` as the text form writes it (reads back to the same bits).
pub fn float(x: f64) -> String {
    print::float(x)
}

/// A unit as the `&'static str` the IR holds: each distinct one is allocated once.
fn intern(s: &str) -> &'static str {
    static UNITS: OnceLock<Mutex<HashSet<&'static str>>> = OnceLock::new();
    let mut set = UNITS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    if let Some(u) = set.get(s) {
        return u;
    }
    let u: &'static str = Box::leak(s.to_string().into_boxed_str());
    set.insert(u);
    u
}

/// The structural check `quantize` starts with, its error placed on the line of the node it
/// names (`node N (..)`), or at the end of the file.
fn check(p: &Program, node_pos: &[Pos], end: Pos) -> Result<()> {
    crate::quantize::check::types(p).map_err(|e| {
        let v = e
            .message
            .strip_prefix("node ")
            .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
            .and_then(|n| n.parse::<usize>().ok())
            .filter(|&v| v < node_pos.len());
        let pos = v.map_or(end, |v| node_pos[v]);
        Diagnostic::input(format!("malformed program: {}", e.message)).at(pos.line, pos.col)
    })
}

#[cfg(test)]
mod tests;
