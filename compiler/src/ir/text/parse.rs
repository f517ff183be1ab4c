//! The parser: text back to a [`Program`] (the grammar is in the parent module's head).
//!
//! Items are read one after another (each on its own line; a table's block and its raw
//! values span lines); references to axes and tables must follow their definitions, a node's
//! operands must be defined above it (topological order), and the ports' and outputs' node
//! references are resolved at the end. Then the program is checked as a whole
//! ([`super::check`]).

use super::lex::{self, Pos, Tok, Token};
use super::{check, intern};
use crate::error::{Diagnostic, Result};
use crate::ir::*;
use std::collections::HashMap;

/// The largest angle-axis period a program may declare (the harmonic symmetry of a machine
/// is far below it).
const MAX_PERIOD: u32 = 1 << 16;

pub(super) fn err(pos: Pos, msg: impl Into<String>) -> Diagnostic {
    Diagnostic::input(msg).at(pos.line, pos.col)
}

fn show(t: &Tok) -> String {
    match t {
        Tok::Atom(s) => format!("`{s}`"),
        Tok::Str(s) => format!("the string {}", lex::quote(s)),
        Tok::Punct(c) => format!("`{c}`"),
    }
}

/// A value after `key=`: a word or number, a string, or a list in `[ ]` or `( )` whose items
/// are separated by commas (an item is one or more words).
#[derive(Clone, Debug)]
enum Val {
    Flag,
    Atom(String),
    Str(String),
    List(Vec<Vec<(String, Pos)>>),
}

/// The `key=value` attributes of an item, taken one by one; [`Fields::done`] refuses the
/// ones nobody took.
struct Fields {
    what: String,
    start: Pos,
    items: Vec<(String, Pos, Val)>,
}

impl Fields {
    fn take(&mut self, key: &str) -> Option<(Pos, Val)> {
        let k = self.items.iter().position(|(n, _, _)| n == key)?;
        let (_, pos, v) = self.items.remove(k);
        Some((pos, v))
    }
    fn req(&mut self, key: &str) -> Result<(Pos, Val)> {
        self.take(key)
            .ok_or_else(|| err(self.start, format!("{} needs `{key}=`", self.what)))
    }
    fn scalar(&self, key: &str, pos: Pos, v: Val) -> Result<String> {
        match v {
            Val::Atom(s) => Ok(s),
            _ => Err(err(
                pos,
                format!("`{key}` of {}: expected a number or word", self.what),
            )),
        }
    }
    fn f64(&mut self, key: &str) -> Result<f64> {
        let (pos, v) = self.req(key)?;
        float(&self.scalar(key, pos, v)?, pos, key)
    }
    fn opt_f64(&mut self, key: &str) -> Result<Option<f64>> {
        match self.take(key) {
            Some((pos, v)) => Ok(Some(float(&self.scalar(key, pos, v)?, pos, key)?)),
            None => Ok(None),
        }
    }
    fn int<T: TryFrom<i128>>(&mut self, key: &str) -> Result<T> {
        let (pos, v) = self.req(key)?;
        int(&self.scalar(key, pos, v)?, pos, key)
    }
    fn opt_int<T: TryFrom<i128>>(&mut self, key: &str) -> Result<Option<T>> {
        match self.take(key) {
            Some((pos, v)) => Ok(Some(int(&self.scalar(key, pos, v)?, pos, key)?)),
            None => Ok(None),
        }
    }
    fn bool(&mut self, key: &str) -> Result<bool> {
        let (pos, v) = self.req(key)?;
        match self.scalar(key, pos, v)?.as_str() {
            "true" => Ok(true),
            "false" => Ok(false),
            s => Err(err(
                pos,
                format!("`{key}`: expected true or false, found `{s}`"),
            )),
        }
    }
    fn word<'a>(&mut self, key: &str, options: &[&'a str]) -> Result<&'a str> {
        let (pos, v) = self.req(key)?;
        let s = self.scalar(key, pos, v)?;
        options.iter().find(|o| **o == s).copied().ok_or_else(|| {
            err(
                pos,
                format!(
                    "`{key}`: expected one of {}, found `{s}`",
                    options.join(", ")
                ),
            )
        })
    }
    fn flag(&mut self, key: &str) -> Result<bool> {
        match self.take(key) {
            None => Ok(false),
            Some((_, Val::Flag)) => Ok(true),
            Some((pos, _)) => Err(err(pos, format!("`{key}` is a flag; it takes no value"))),
        }
    }
    fn opt_text(&mut self, key: &str) -> Result<Option<String>> {
        match self.take(key) {
            None => Ok(None),
            Some((_, Val::Atom(s) | Val::Str(s))) => Ok(Some(s)),
            Some((pos, _)) => Err(err(pos, format!("`{key}`: expected a string"))),
        }
    }
    fn text(&mut self, key: &str) -> Result<String> {
        let start = self.start;
        self.opt_text(key)?
            .ok_or_else(|| err(start, format!("{} needs `{key}=`", self.what)))
    }
    fn fmt(&mut self, key: &str) -> Result<Format> {
        let (pos, v) = self.req(key)?;
        format(&self.scalar(key, pos, v)?, pos)
    }
    fn opt_range(&mut self, key: &str) -> Result<Option<(f64, f64)>> {
        match self.take(key) {
            None => Ok(None),
            Some((pos, Val::List(items))) => match items.as_slice() {
                [a, b] if a.len() == 1 && b.len() == 1 => Ok(Some((
                    float(&a[0].0, a[0].1, key)?,
                    float(&b[0].0, b[0].1, key)?,
                ))),
                _ => Err(err(pos, format!("`{key}`: expected `[lo, hi]`"))),
            },
            Some((pos, _)) => Err(err(pos, format!("`{key}`: expected `[lo, hi]`"))),
        }
    }
    fn range(&mut self, key: &str) -> Result<(f64, f64)> {
        let start = self.start;
        self.opt_range(key)?
            .ok_or_else(|| err(start, format!("{} needs `{key}=[lo, hi]`", self.what)))
    }
    fn list(&mut self, key: &str) -> Result<Vec<Vec<(String, Pos)>>> {
        match self.req(key)? {
            (_, Val::List(items)) => Ok(items),
            (pos, _) => Err(err(pos, format!("`{key}`: expected a list in `( )`"))),
        }
    }
    fn done(self) -> Result<()> {
        match self.items.first() {
            None => Ok(()),
            Some((k, pos, _)) => Err(err(*pos, format!("{} has no attribute `{k}`", self.what))),
        }
    }
}

/// An `f64`: a decimal (as Rust reads it: `0.1`, `-1e-12`, `inf`), or `#` and the 16 hex
/// digits of its bits.
pub(super) fn float(s: &str, pos: Pos, what: &str) -> Result<f64> {
    let bits = s
        .strip_prefix('#')
        .filter(|h| h.len() == 16)
        .and_then(|h| u64::from_str_radix(h, 16).ok());
    if let Some(b) = bits {
        return Ok(f64::from_bits(b));
    }
    let numeric = s.starts_with(|c: char| c.is_ascii_digit() || c == '-' || c == '.' || c == '+')
        || matches!(s, "inf" | "NaN");
    match s.parse::<f64>() {
        Ok(x) if numeric => Ok(x),
        _ => Err(err(
            pos,
            format!("`{what}`: expected a number, found `{s}`"),
        )),
    }
}

/// An integer: decimal or `0x` hex, with an optional `-`, within `T`'s range.
pub(super) fn int<T: TryFrom<i128>>(s: &str, pos: Pos, what: &str) -> Result<T> {
    let (neg, body) = match s.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, s),
    };
    let mag = match body.strip_prefix("0x") {
        Some(h) => i128::from_str_radix(h, 16).ok(),
        None if !body.is_empty() && body.bytes().all(|b| b.is_ascii_digit()) => {
            body.parse::<i128>().ok()
        }
        None => None,
    };
    let Some(m) = mag else {
        return Err(err(
            pos,
            format!("`{what}`: expected an integer, found `{s}`"),
        ));
    };
    T::try_from(if neg { -m } else { m })
        .map_err(|_| err(pos, format!("`{what}`: {s} is out of range")))
}

fn is_format(s: &str) -> bool {
    let num = |t: &str| {
        let t = t.strip_prefix('-').unwrap_or(t);
        !t.is_empty() && t.bytes().all(|b| b.is_ascii_digit())
    };
    s.strip_prefix('Q')
        .and_then(|r| r.split_once('.'))
        .is_some_and(|(a, b)| num(a) && num(b))
}

/// `Q<int>.<frac>`, width `int + frac + 1` from 1 to 64.
pub(super) fn format(s: &str, pos: Pos) -> Result<Format> {
    let bad = || {
        err(
            pos,
            format!("expected a format `Q<int>.<frac>` (e.g. Q2.29), found `{s}`"),
        )
    };
    if !is_format(s) {
        return Err(bad());
    }
    let (a, b) = s[1..].split_once('.').ok_or_else(bad)?;
    let (i, f): (i64, i64) = (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
    let width = i.checked_add(f).and_then(|w| w.checked_add(1));
    match (width, i32::try_from(f)) {
        (Some(w @ 1..=64), Ok(f)) => Ok(Format::new(w as u32, f)),
        _ => Err(err(
            pos,
            format!("format `{s}`: its width ({i} + {f} + 1) must be from 1 to 64 bits"),
        )),
    }
}

/// The number after `prefix` in a reference (`v12`, `a0`, `t3`).
fn id(s: &str, prefix: char) -> Option<u64> {
    let d = s.strip_prefix(prefix)?;
    (!d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
        .then(|| d.parse().ok())
        .flatten()
}

/// A reference resolved at the end.
#[derive(Clone, Copy)]
struct Ref {
    id: u64,
    pos: Pos,
}

/// What has been read so far.
#[derive(Default)]
struct Draft {
    program: Option<(String, String)>,
    costs: Option<Costs>,
    budget: Option<Budget>,
    settings: Option<(u32, TrigMode, i32, DiskMode, bool)>,
    header_pos: HashMap<&'static str, Pos>,
    provenance: Vec<String>,
    axes: Vec<Axis>,
    axis_ids: HashMap<u64, usize>,
    tables: Vec<Table>,
    table_ids: HashMap<u64, usize>,
    inputs: Vec<(Port, Ref, Pos)>,
    states: Vec<(StateVar, Ref, Ref, Pos)>,
    outputs: Vec<(Output, Ref)>,
    nodes: Vec<Node>,
    node_ids: HashMap<u64, usize>,
    node_pos: Vec<Pos>,
}

pub(super) struct Parser {
    toks: Vec<Token>,
    k: usize,
    end: Pos,
}

impl Parser {
    pub(super) fn new(text: &str) -> Result<Parser> {
        let lines = text.lines().count();
        Ok(Parser {
            toks: lex::tokens(text)?,
            k: 0,
            end: Pos {
                line: lines.max(1),
                col: text.lines().last().map_or(0, |l| l.chars().count()) + 1,
            },
        })
    }
    fn peek(&self) -> Option<&Token> {
        self.toks.get(self.k)
    }
    fn pos(&self) -> Pos {
        self.peek().map_or(self.end, |t| t.pos)
    }
    fn next(&mut self, what: &str) -> Result<Token> {
        match self.toks.get(self.k) {
            Some(t) => {
                self.k += 1;
                Ok(t.clone())
            }
            None => Err(err(
                self.end,
                format!("expected {what}, found the end of the file"),
            )),
        }
    }
    fn unexpected<T>(&self, t: &Token, what: &str) -> Result<T> {
        Err(err(
            t.pos,
            format!("expected {what}, found {}", show(&t.tok)),
        ))
    }
    fn is_punct(&self, c: char) -> bool {
        matches!(self.peek(), Some(Token { tok: Tok::Punct(p), .. }) if *p == c)
    }
    fn eat(&mut self, c: char) -> bool {
        let yes = self.is_punct(c);
        if yes {
            self.k += 1;
        }
        yes
    }
    fn punct(&mut self, c: char) -> Result<()> {
        let t = self.next(&format!("`{c}`"))?;
        match t.tok {
            Tok::Punct(p) if p == c => Ok(()),
            _ => self.unexpected(&t, &format!("`{c}`")),
        }
    }
    fn atom(&mut self, what: &str) -> Result<(String, Pos)> {
        let t = self.next(what)?;
        match t.tok {
            Tok::Atom(s) => Ok((s, t.pos)),
            _ => self.unexpected(&t, what),
        }
    }
    /// A word or a quoted string.
    fn text(&mut self, what: &str) -> Result<(String, Pos)> {
        let t = self.next(what)?;
        match t.tok {
            Tok::Atom(s) | Tok::Str(s) => Ok((s, t.pos)),
            _ => self.unexpected(&t, what),
        }
    }
    fn float(&mut self, what: &str) -> Result<f64> {
        let (s, pos) = self.atom(what)?;
        float(&s, pos, what)
    }
    fn int<T: TryFrom<i128>>(&mut self, what: &str) -> Result<T> {
        let (s, pos) = self.atom(what)?;
        int(&s, pos, what)
    }
    /// Whether the next token is an atom on `line`.
    fn atom_on(&self, line: usize) -> bool {
        matches!(self.peek(), Some(Token { tok: Tok::Atom(_), pos }) if pos.line == line)
    }
    /// Each item ends its line: nothing may follow it there.
    fn line_end(&self, line: usize, what: &str) -> Result<()> {
        match self.peek() {
            Some(t) if t.pos.line == line => Err(err(
                t.pos,
                format!("unexpected {} after {what}", show(&t.tok)),
            )),
            _ => Ok(()),
        }
    }

    /// `key=value` attributes and flags while the next token is a word (on `line`, if given).
    fn fields(&mut self, line: Option<usize>, what: &str) -> Result<Fields> {
        let mut f = Fields {
            what: what.to_string(),
            start: self.pos(),
            items: vec![],
        };
        while match line {
            Some(l) => self.atom_on(l),
            None => matches!(
                self.peek(),
                Some(Token {
                    tok: Tok::Atom(_),
                    ..
                })
            ),
        } {
            let (key, pos) = self.atom("an attribute")?;
            if f.items.iter().any(|(k, _, _)| *k == key) {
                return Err(err(pos, format!("{what}: `{key}` is given twice")));
            }
            let v = if self.eat('=') {
                self.value(&key)?
            } else {
                Val::Flag
            };
            f.items.push((key, pos, v));
        }
        Ok(f)
    }

    fn value(&mut self, key: &str) -> Result<Val> {
        let what = format!("a value of `{key}`");
        let close = if self.eat('[') {
            ']'
        } else if self.eat('(') {
            ')'
        } else {
            let t = self.next(&what)?;
            return match t.tok {
                Tok::Atom(s) => Ok(Val::Atom(s)),
                Tok::Str(s) => Ok(Val::Str(s)),
                _ => self.unexpected(&t, &what),
            };
        };
        let mut items: Vec<Vec<(String, Pos)>> = vec![];
        if self.eat(close) {
            return Ok(Val::List(items));
        }
        loop {
            let mut item = vec![self.text(&what)?];
            while matches!(
                self.peek(),
                Some(Token {
                    tok: Tok::Atom(_) | Tok::Str(_),
                    ..
                })
            ) {
                item.push(self.text(&what)?);
            }
            items.push(item);
            if self.eat(close) {
                return Ok(Val::List(items));
            }
            self.punct(',')?;
        }
    }

    /// The whole program.
    pub(super) fn program(mut self) -> Result<Program> {
        let mut d = Draft::default();
        while let Some(t) = self.peek().cloned() {
            let Tok::Atom(word) = &t.tok else {
                return self.unexpected(&t, "an item (program, costs, budget, settings, provenance, axis, table, input, state, a node `vN = ...`, output)");
            };
            match word.as_str() {
                "program" | "costs" | "budget" | "settings" => self.header(&mut d)?,
                "provenance" => {
                    self.k += 1;
                    d.provenance.push(self.text("a provenance string")?.0);
                    self.line_end(t.pos.line, "the provenance")?;
                }
                "axis" => self.axis(&mut d)?,
                "table" => self.table(&mut d)?,
                "input" => self.input(&mut d)?,
                "state" => self.state(&mut d)?,
                "output" => self.output(&mut d)?,
                w if id(w, 'v').is_some() => self.node(&mut d)?,
                _ => return self.unexpected(&t, "an item (program, costs, budget, settings, provenance, axis, table, input, state, a node `vN = ...`, output)"),
            }
        }
        self.finish(d)
    }

    fn header(&mut self, d: &mut Draft) -> Result<()> {
        let (word, pos) = self.atom("an item")?;
        let key: &'static str = match word.as_str() {
            "program" => "program",
            "costs" => "costs",
            "budget" => "budget",
            _ => "settings",
        };
        if let Some(p) = d.header_pos.insert(key, pos) {
            return Err(err(
                pos,
                format!("a second `{key}` line (the first is on line {})", p.line),
            ));
        }
        let line = pos.line;
        match key {
            "program" => {
                let name = self.text("the program's name")?.0;
                let mut f = self.fields(Some(line), "`program`")?;
                d.program = Some((name, f.text("prefix")?));
                f.done()?;
            }
            "costs" => {
                let mut f = self.fields(Some(line), "`costs`")?;
                d.costs = Some(Costs {
                    target: f.text("target")?,
                    word_bits: f.int("word_bits")?,
                    mul_64: f.bool("mul_64")?,
                });
                f.done()?;
            }
            "budget" => {
                let mut f = self.fields(Some(line), "`budget`")?;
                d.budget = Some(Budget {
                    voltage: f.f64("voltage")?,
                    torque: f.f64("torque")?,
                    current: f.f64("current")?,
                    model_current: f.f64("model_current")?,
                });
                f.done()?;
            }
            _ => {
                let mut f = self.fields(Some(line), "`settings`")?;
                let wb = f.int("weight_bits")?;
                let trig = match f.word("trig", &["lerp16", "taylor32"])? {
                    "lerp16" => TrigMode::Lerp16,
                    _ => TrigMode::Taylor32,
                };
                let bf = f.int("basis_frac")?;
                let disk = disk_mode(f.word("disk", &["narrow", "wide"])?);
                d.settings = Some((wb, trig, bf, disk, f.bool("mul_hi")?));
                f.done()?;
            }
        }
        self.line_end(line, &format!("the `{key}` line"))
    }

    fn axis(&mut self, d: &mut Draft) -> Result<()> {
        let line = self.atom("`axis`")?.1.line;
        let (r, pos) = self.atom("an axis id `aN`")?;
        let Some(n) = id(&r, 'a') else {
            return Err(err(pos, format!("expected an axis id `aN`, found `{r}`")));
        };
        if d.axis_ids.insert(n, d.axes.len()).is_some() {
            return Err(err(pos, format!("axis `{r}` is defined twice")));
        }
        let name = self.text("the axis's name")?.0;
        let unit = intern(&self.text("the axis's unit")?.0);
        let (kind, kpos) = self.atom("`linear` or `angle`")?;
        let what = format!("axis `{r}`");
        let mut f = self.fields(Some(line), &what)?;
        let kind = match kind.as_str() {
            "linear" => AxisKind::Linear {
                start: f.f64("start")?,
                step: f.f64("step")?,
            },
            "angle" => AxisKind::Angle {
                offset: f.f64("offset")?,
                period: f.int("period")?,
            },
            k => {
                return Err(err(
                    kpos,
                    format!("{what}: expected `linear` or `angle`, found `{k}`"),
                ))
            }
        };
        let len = f.int("len")?;
        f.done()?;
        if len == 0 || matches!(kind, AxisKind::Angle { period: 0, .. }) {
            return Err(err(
                pos,
                format!("{what}: the length and the period are at least 1"),
            ));
        }
        // the lowering forms (theta - offset + 2^32) * period in 64 bits
        if matches!(kind, AxisKind::Angle { period, .. } if period > MAX_PERIOD) {
            return Err(err(
                pos,
                format!("{what}: the period is at most {MAX_PERIOD} per revolution"),
            ));
        }
        d.axes.push(Axis {
            name,
            unit,
            kind,
            len,
        });
        self.line_end(line, &what)
    }

    fn axis_ref(&mut self, d: &Draft) -> Result<AxisId> {
        let (r, pos) = self.atom("an axis `aN`")?;
        id(&r, 'a')
            .and_then(|n| d.axis_ids.get(&n).copied())
            .ok_or_else(|| err(pos, format!("`{r}` is not an axis defined above")))
    }

    /// An operand: a node defined above.
    fn operand(&mut self, d: &Draft) -> Result<V> {
        let (r, pos) = self.atom("an operand `vN`")?;
        match id(&r, 'v') {
            None => Err(err(pos, format!("expected an operand `vN`, found `{r}`"))),
            Some(n) => d.node_ids.get(&n).copied().ok_or_else(|| {
                err(
                    pos,
                    format!("`{r}` is not defined above (a node's operands come before it)"),
                )
            }),
        }
    }

    fn node_ref(&mut self, what: &str) -> Result<Ref> {
        let (r, pos) = self.atom(what)?;
        match id(&r, 'v') {
            Some(id) => Ok(Ref { id, pos }),
            None => Err(err(pos, format!("expected {what}, found `{r}`"))),
        }
    }
}

fn disk_mode(s: &str) -> DiskMode {
    match s {
        "narrow" => DiskMode::Narrow,
        _ => DiskMode::Wide,
    }
}

fn budget_kind(f: &mut Fields) -> Result<BudgetKind> {
    Ok(
        match f.word(
            "budget",
            &["voltage", "torque", "current", "model_current", "none"],
        )? {
            "voltage" => BudgetKind::Voltage,
            "torque" => BudgetKind::Torque,
            "current" => BudgetKind::Current,
            "model_current" => BudgetKind::ModelCurrent,
            _ => BudgetKind::None,
        },
    )
}

fn ty_word(s: &str) -> Option<Ty> {
    Some(match s {
        "fixed" => Ty::Fixed,
        "angle" => Ty::Angle,
        "loc" => Ty::Loc,
        "weights" => Ty::Weights,
        "pair" => Ty::Pair,
        _ => return None,
    })
}

mod items;
mod ops;
