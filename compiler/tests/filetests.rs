//! File tests in Cranelift's style: `tests/filetests/*.pmir`, each a program in the IR's
//! text form (`pmsmc::ir::text`) with what to do with it and what must come out.
//!
//! A file starts with its directives, one per line, before the program:
//!
//! - `test interpret`: the `; run:` lines run on the interpreter; `test interpret c` runs
//!   them on the emitted C too (built with `targets/host/harness.c` by gcc under the strict
//!   flags, and by clang with the sanitizers where it is there). Every output and next state
//!   must be the line's.
//! - `test quantize`: the program (unquantized) is quantized; the printed result must be
//!   the file's `quantize` block.
//! - `test c precise-output`, `test rust precise-output`, `test hls precise-output`: the
//!   emitted files (C: `.h`, `.c`; Rust: `.rs`; HLS: `.h`, `.cpp`) must be the file's blocks.
//!
//! An unquantized program is quantized before it is run or emitted. A run line gives raw
//! values by name (decimal, or `0x` hex), the state as `reset`, `prev` (the state the line
//! above left) or values; the state parts are left out for a program without states:
//!
//! ```text
//! ; run: x=1024 y=-3 | reset -> sum=1021 diff=1027 | acc=7
//! ```
//!
//! The expected output follows the program, as comments: from the first line
//! `; ==== <what> ====` to the end of the file, blocks named `quantize`, `c <file>`,
//! `rust <file>`, `hls <file>`, each line of the output behind `; ` (`;` alone for an empty
//! one). `PMSMC_BLESS=1 cargo test -p pmsmc --test root filetests` rewrites the blocks and the
//! expected part (after `->`) of every run line from what the compiler and the interpreter
//! give now (the emitted C must still agree with the interpreter); review the diff. A failure
//! names the file and line.

use pmsmc_testkit as common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{c_harness, pmir::is_quantized};
use pmsmc::back::{c, hls, rust};
use pmsmc::interp::Interpreter;
use pmsmc::ir::{text, Program};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/filetests")
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Directive {
    Interpret { c: bool },
    Quantize,
    Precise(Backend),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Backend {
    C,
    Rust,
    Hls,
}

#[derive(Clone, Debug, PartialEq)]
enum StateSpec {
    Reset,
    Prev,
    Values(Vec<i64>),
}

/// A `; run:` line, resolved against the program.
struct Run {
    /// 0-based line.
    line: usize,
    inputs: Vec<i64>,
    state: StateSpec,
    outputs: Vec<i64>,
    next: Vec<i64>,
}

/// An expected block: its name, the 0-based line of its header, its text.
struct Block {
    name: String,
    line: usize,
    text: String,
}

/// What a file asks, and the failures found reading it.
struct FileTest<'a> {
    name: String,
    lines: Vec<&'a str>,
    directives: Vec<Directive>,
    /// Where the expected blocks begin (0-based line), or the end.
    region: usize,
    blocks: Vec<Block>,
    failures: Vec<String>,
}

const BLOCK: &str = "; ==== ";

impl<'a> FileTest<'a> {
    fn new(name: &str, text: &'a str) -> FileTest<'a> {
        let lines: Vec<&str> = text.lines().collect();
        let region = lines
            .iter()
            .position(|l| l.starts_with(BLOCK))
            .unwrap_or(lines.len());
        let mut t = FileTest {
            name: name.to_string(),
            lines,
            directives: vec![],
            region,
            blocks: vec![],
            failures: vec![],
        };
        t.read_directives();
        t.read_blocks();
        t
    }

    fn fail(&mut self, line: usize, msg: impl AsRef<str>) {
        let m = format!("{}:{}: {}", self.name, line + 1, msg.as_ref());
        self.failures.push(m);
    }

    fn read_directives(&mut self) {
        for k in 0..self.region {
            let l = self.lines[k].trim();
            if l.is_empty() || l.starts_with(';') {
                continue;
            }
            let Some(rest) = l.strip_prefix("test ") else {
                break;
            };
            let words: Vec<&str> = rest.split_whitespace().collect();
            let d = match words.as_slice() {
                ["interpret"] => Directive::Interpret { c: false },
                ["interpret", "c"] => Directive::Interpret { c: true },
                ["quantize"] => Directive::Quantize,
                ["c", "precise-output"] => Directive::Precise(Backend::C),
                ["rust", "precise-output"] => Directive::Precise(Backend::Rust),
                ["hls", "precise-output"] => Directive::Precise(Backend::Hls),
                _ => {
                    self.fail(k, format!("unknown directive `{l}` (test interpret [c], test quantize, test c|rust|hls precise-output)"));
                    continue;
                }
            };
            if self.directives.contains(&d) {
                self.fail(k, format!("`{l}` is given twice"));
            }
            self.directives.push(d);
        }
        if self.directives.is_empty() {
            self.fail(0, "no `test` directive at the top of the file");
        }
    }

    fn read_blocks(&mut self) {
        for k in self.region..self.lines.len() {
            let l = self.lines[k];
            if let Some(h) = l.strip_prefix(BLOCK) {
                match h.strip_suffix(" ====") {
                    Some(name) => self.blocks.push(Block {
                        name: name.to_string(),
                        line: k,
                        text: String::new(),
                    }),
                    None => self.fail(k, "a block header is `; ==== <name> ====`"),
                }
                continue;
            }
            if l.trim().is_empty() {
                continue; // between blocks
            }
            let body = if l == ";" {
                Some("")
            } else {
                l.strip_prefix("; ")
            };
            match (body, self.blocks.last_mut()) {
                (Some(b), Some(block)) => {
                    block.text.push_str(b);
                    block.text.push('\n');
                }
                _ => self.fail(k, "after the first block, every line is `; ` and output"),
            }
        }
    }

    /// The program's text: the file without its directive lines (kept as blank lines, so
    /// the parser's line numbers are the file's).
    fn program_text(&self) -> String {
        let mut out = String::new();
        let mut in_head = true;
        for l in &self.lines[..self.region] {
            let t = l.trim();
            in_head &= t.is_empty() || t.starts_with(';') || t.starts_with("test ");
            if !(in_head && t.starts_with("test ")) {
                out.push_str(l);
            }
            out.push('\n');
        }
        out
    }
}

/// Index of each name, or a failure message for a name that is not unique.
fn index<'n>(names: impl Iterator<Item = &'n str>) -> HashMap<&'n str, usize> {
    let mut m = HashMap::new();
    for (k, n) in names.enumerate() {
        m.entry(n).or_insert(k);
    }
    m
}

/// `name=value ...` for exactly the names of `order`.
fn assignments(part: &str, order: &[&str], what: &str) -> Result<Vec<i64>, String> {
    let idx = index(order.iter().copied());
    let mut vals: Vec<Option<i64>> = vec![None; order.len()];
    for tok in part.split_whitespace() {
        let (n, v) = tok
            .split_once('=')
            .ok_or_else(|| format!("`{tok}`: expected `name=raw`"))?;
        let k = *idx
            .get(n)
            .ok_or_else(|| format!("`{n}` is not an {what} of the program"))?;
        let x = match v.strip_prefix("0x") {
            Some(h) => i64::from_str_radix(h, 16).ok(),
            None => v.parse().ok(),
        }
        .ok_or_else(|| format!("`{tok}`: the raw value is not an integer"))?;
        if vals[k].replace(x).is_some() {
            return Err(format!("{what} `{n}` is given twice"));
        }
    }
    vals.iter()
        .zip(order)
        .map(|(v, n)| v.ok_or_else(|| format!("no value for {what} `{n}`")))
        .collect()
}

/// One `; run:` line (after the `; run:`).
fn parse_run(p: &Program, line: usize, body: &str) -> Result<Run, String> {
    let (args, expect) = body
        .split_once("->")
        .ok_or_else(|| "a run line is `inputs [| state] -> outputs [| next state]`".to_string())?;
    let ins: Vec<&str> = p.inputs.iter().map(|i| i.name.as_str()).collect();
    let outs: Vec<&str> = p.outputs.iter().map(|o| o.name.as_str()).collect();
    let sts: Vec<&str> = p.states.iter().map(|s| s.name.as_str()).collect();
    let split = |s: &str| match s.split_once('|') {
        Some((a, b)) => (a.to_string(), Some(b.trim().to_string())),
        None => (s.to_string(), None),
    };
    let ((a_in, a_st), (e_out, e_next)) = (split(args), split(expect));
    if a_st.is_some() == sts.is_empty() || e_next.is_some() == sts.is_empty() {
        return Err(if sts.is_empty() {
            "the program has no state: no `|` parts".into()
        } else {
            "the program has state: `inputs | state -> outputs | next state`".into()
        });
    }
    let state = match a_st.as_deref() {
        None => StateSpec::Values(vec![]),
        Some("reset") => StateSpec::Reset,
        Some("prev") => StateSpec::Prev,
        Some(s) => StateSpec::Values(assignments(s, &sts, "state")?),
    };
    Ok(Run {
        line,
        inputs: assignments(&a_in, &ins, "input")?,
        state,
        outputs: assignments(&e_out, &outs, "output")?,
        next: assignments(e_next.as_deref().unwrap_or(""), &sts, "state")?,
    })
}

/// `name=v ...` of `vals`.
fn show(names: &[&str], vals: &[i64]) -> String {
    names
        .iter()
        .zip(vals)
        .map(|(n, v)| format!("{n}={v}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The expected part of a run line for these outputs and next state.
fn expectation(p: &Program, outs: &[i64], next: &[i64]) -> String {
    let on: Vec<&str> = p.outputs.iter().map(|o| o.name.as_str()).collect();
    let sn: Vec<&str> = p.states.iter().map(|s| s.name.as_str()).collect();
    let mut e = show(&on, outs);
    if !sn.is_empty() {
        e.push_str(" | ");
        e.push_str(&show(&sn, next));
    }
    e
}

/// The outputs and next state of each run.
type Steps = Vec<(Vec<i64>, Vec<i64>)>;

/// What each run gives on the interpreter, and how often it saturated.
fn interpret(p: &Program, runs: &[Run]) -> (Steps, u64) {
    let mut it = Interpreter::new(p);
    let mut state = it.reset_state();
    let mut got = vec![];
    for r in runs {
        match &r.state {
            StateSpec::Reset => state = it.reset_state(),
            StateSpec::Prev => {}
            StateSpec::Values(v) => state = v.clone(),
        }
        let outs = it.step(&mut state, &r.inputs);
        got.push((outs, state.clone()));
    }
    (got, it.overflows)
}

/// The first difference of the outputs and next state `got` from those `want`ed.
fn differ(p: &Program, want: (&[i64], &[i64]), got: (&[i64], &[i64])) -> Option<String> {
    for (k, o) in p.outputs.iter().enumerate() {
        if got.0[k] != want.0[k] {
            return Some(format!(
                "output `{}` is {}, expected {}",
                o.name, got.0[k], want.0[k]
            ));
        }
    }
    for (k, s) in p.states.iter().enumerate() {
        if got.1[k] != want.1[k] {
            return Some(format!(
                "next state `{}` is {}, expected {}",
                s.name, got.1[k], want.1[k]
            ));
        }
    }
    None
}

/// The emitted C on the runs: its answers against the file's (or, blessing, the
/// interpreter's) outputs and next states.
fn run_c(t: &mut FileTest, p: &Program, runs: &[Run], interp: &Steps, bless: bool) {
    let files = match c::write(p, &Default::default()) {
        Ok(f) => f,
        Err(e) => return t.fail(0, format!("the C back end refuses the program: {e}")),
    };
    let join = |v: &[i64]| v.iter().map(|x| format!(" {x}")).collect::<String>();
    let mut cmds = String::new();
    for r in runs {
        match &r.state {
            StateSpec::Reset => cmds.push_str("r\n"),
            StateSpec::Prev => {}
            StateSpec::Values(v) => cmds.push_str(&format!("s{}\n", join(v))),
        }
        cmds.push_str(&format!("i{}\n", join(&r.inputs)));
    }
    // a folder of its own for every build (tests run in parallel)
    static BUILDS: AtomicUsize = AtomicUsize::new(0);
    let stem = t
        .name
        .rsplit('/')
        .next()
        .unwrap_or(&t.name)
        .replace(".pmir", "");
    for (cc, flags) in c_harness::compilers(&t.name) {
        let n = BUILDS.fetch_add(1, Ordering::Relaxed);
        let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("filetests/{stem}_{cc}_{n}"));
        let exe = c_harness::build(&files, &d, cc, &flags);
        let answers = c_harness::run(&exe, cmds.clone(), &t.name);
        let mut steps = answers.lines().filter(|l| !l.starts_with('r'));
        for (k, r) in runs.iter().enumerate() {
            let Some(line) = steps.next() else {
                t.fail(r.line, format!("run: the C ({cc}) gave no answer"));
                break;
            };
            let vals: Vec<i64> = line
                .split_whitespace()
                .skip(1)
                .filter_map(|x| x.parse().ok())
                .collect();
            let (outs, next) = vals.split_at(p.outputs.len().min(vals.len()));
            // blessing, the C must agree with the interpreter
            let want = if bless {
                (&interp[k].0[..], &interp[k].1[..])
            } else {
                (&r.outputs[..], &r.next[..])
            };
            if outs.len() != p.outputs.len() || next.len() != p.states.len() {
                t.fail(r.line, format!("run: the C ({cc}) answered `{line}`"));
            } else if let Some(d) = differ(p, want, (outs, next)) {
                t.fail(r.line, format!("run: C ({cc} {}): {d}", flags.join(" ")));
            }
        }
    }
}

/// The files a directive compares, as `(block name, text)`.
fn emitted(d: Directive, p: &Program) -> Result<Vec<(String, String)>, String> {
    Ok(match d {
        Directive::Interpret { .. } => vec![],
        Directive::Quantize => vec![("quantize".into(), text::print(p))],
        Directive::Precise(Backend::C) => {
            let f = c::write(p, &Default::default()).map_err(|e| e.to_string())?;
            vec![
                (format!("c {}", f.header_name), f.header),
                (format!("c {}", f.source_name), f.source),
            ]
        }
        Directive::Precise(Backend::Rust) => {
            let s = rust::source(p, &Default::default()).map_err(|e| e.to_string())?;
            vec![(format!("rust {}.rs", p.prefix), s)]
        }
        Directive::Precise(Backend::Hls) => {
            let opts = hls::Options::default();
            let h = hls::write(p, &opts).map_err(|e| e.to_string())?;
            [format!("{}.h", p.prefix), format!("{}.cpp", p.prefix)]
                .into_iter()
                .map(|n| {
                    let text = h.get(&n).unwrap_or_default().to_string();
                    (format!("hls {n}"), text)
                })
                .collect()
        }
    })
}

/// Compare the blocks the directives produce with the file's.
fn compare_blocks(t: &mut FileTest, want: &[(String, String)]) {
    for (name, text) in want {
        let Some(b) = t.blocks.iter().find(|b| b.name == *name) else {
            t.fail(
                t.region,
                format!("no `; ==== {name} ====` block (PMSMC_BLESS=1 writes it)"),
            );
            continue;
        };
        if b.text == *text {
            continue;
        }
        let (line, k) = (
            b.line,
            b.text.lines().zip(text.lines()).position(|(a, b)| a != b),
        );
        let k = k.unwrap_or(b.text.lines().count().min(text.lines().count()));
        let msg = format!(
            "{name} differs: the file has {:?}, the output {:?} (PMSMC_BLESS=1 rewrites the block)",
            b.text.lines().nth(k).unwrap_or("(end)"),
            text.lines().nth(k).unwrap_or("(end)")
        );
        t.fail(line + 1 + k, msg);
    }
    let stale: Vec<(usize, String)> = t
        .blocks
        .iter()
        .filter(|b| !want.iter().any(|(n, _)| *n == b.name))
        .map(|b| (b.line, b.name.clone()))
        .collect();
    for (line, name) in stale {
        t.fail(line, format!("block `{name}` belongs to no directive"));
    }
}

/// Run one file: its failures, and with `bless` its new text where it changes.
fn run_file(name: &str, text: &str, bless: bool) -> (Vec<String>, Option<String>) {
    let mut t = FileTest::new(name, text);
    let parsed = text::parse(&t.program_text());
    let mut p = match parsed {
        Ok(p) => p,
        Err(e) => {
            let at = format!(
                "{}:{}:{}: {}",
                name,
                e.line.unwrap_or(0),
                e.column.unwrap_or(0),
                e.message
            );
            t.failures.push(at);
            return (t.failures, None);
        }
    };
    let was_quantized = is_quantized(&p);
    if t.directives.contains(&Directive::Quantize) && was_quantized {
        t.fail(0, "`test quantize` needs an unquantized program");
    }
    if !was_quantized {
        if let Err(e) = pmsmc::quantize::quantize(&mut p) {
            t.fail(0, format!("quantize refuses the program: {e}"));
            return (t.failures, None);
        }
    }
    // the run lines
    let mut runs = vec![];
    for k in 0..t.region {
        if let Some(body) = t.lines[k].trim_start().strip_prefix("; run:") {
            match parse_run(&p, k, body) {
                Ok(r) => runs.push(r),
                Err(m) => t.fail(k, format!("run: {m}")),
            }
        }
    }
    let (interp, overflows) = interpret(&p, &runs);
    let mut blocks = vec![];
    for d in t.directives.clone() {
        if let Directive::Interpret { c } = d {
            if runs.is_empty() {
                t.fail(0, "`test interpret` without `; run:` lines");
            }
            if overflows > 0 {
                t.fail(0, format!("the interpreter saturated {overflows} times"));
            }
            if !bless {
                for (r, (outs, next)) in runs.iter().zip(&interp) {
                    if let Some(d) = differ(&p, (&r.outputs, &r.next), (outs, next)) {
                        t.fail(r.line, format!("run: interpreter: {d}"));
                    }
                }
            }
            if c {
                run_c(&mut t, &p, &runs, &interp, bless);
            }
        }
        match emitted(d, &p) {
            Ok(b) => blocks.extend(b),
            Err(e) => t.fail(0, format!("{d:?}: {e}")),
        }
    }
    if !bless {
        compare_blocks(&mut t, &blocks);
        return (t.failures, None);
    }
    let new = blessed(&t, &p, &runs, &interp, &blocks);
    (t.failures, (new != text).then_some(new))
}

/// The file with its run lines' expectations and its blocks rewritten.
fn blessed(
    t: &FileTest,
    p: &Program,
    runs: &[Run],
    interp: &Steps,
    blocks: &[(String, String)],
) -> String {
    let mut lines: Vec<String> = t.lines[..t.region].iter().map(|l| l.to_string()).collect();
    for (r, (outs, next)) in runs.iter().zip(interp) {
        let l = &lines[r.line];
        let head = &l[..l.find("->").expect("a run line has `->`")];
        lines[r.line] = format!("{head}-> {}", expectation(p, outs, next));
    }
    while lines.last().is_some_and(|l| l.trim().is_empty()) {
        lines.pop();
    }
    let mut out = lines.join("\n");
    out.push('\n');
    for (name, text) in blocks {
        out.push_str(&format!("\n{BLOCK}{name} ====\n"));
        for l in text.lines() {
            if l.is_empty() {
                out.push_str(";\n");
            } else {
                out.push_str(&format!("; {l}\n"));
            }
        }
    }
    out
}

fn files() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir())
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "pmir"))
        .collect();
    v.sort();
    v
}

fn label(path: &Path) -> String {
    format!(
        "compiler/tests/filetests/{}",
        path.file_name().unwrap().to_string_lossy()
    )
}

#[test]
fn filetests() {
    let bless = common::snapshot::blessing();
    let mut failures = vec![];
    let files = files();
    assert!(!files.is_empty(), "no file tests in {}", dir().display());
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let (f, new) = run_file(&label(path), &text, bless);
        failures.extend(f);
        if let Some(new) = new {
            std::fs::write(path, new).unwrap();
        }
    }
    assert!(
        failures.is_empty(),
        "{} failure(s) in {} file tests:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

/// The text of file test `name` with its first line that `pick` chooses changed by `f`,
/// and that line's index (0-based).
fn edited(
    name: &str,
    pick: impl Fn(usize, &str) -> bool,
    f: impl Fn(&str) -> String,
) -> (String, usize) {
    let text = std::fs::read_to_string(dir().join(name)).unwrap();
    let k = text
        .lines()
        .enumerate()
        .position(|(i, l)| pick(i, l))
        .unwrap_or_else(|| panic!("{name}: no such line"));
    let new: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| if i == k { f(l) } else { l.to_string() })
        .collect();
    (new.join("\n") + "\n", k)
}

/// A run line with one bit of one expected output flipped fails on the interpreter and on
/// the emitted C, at that line.
#[test]
fn a_flipped_expected_bit_fails_interpret() {
    let name = "arith.pmir";
    let (text, k) = edited(
        name,
        |_, l| l.starts_with("; run:"),
        |l| {
            let (head, tail) = l.split_once("-> ").unwrap();
            let (first, rest) = tail.split_once(' ').unwrap();
            let (n, v) = first.split_once('=').unwrap();
            format!("{head}-> {n}={} {rest}", v.parse::<i64>().unwrap() ^ 1)
        },
    );
    let (fails, _) = run_file(name, &text, false);
    let at = format!("{name}:{}: run: ", k + 1);
    assert!(
        fails
            .iter()
            .any(|f| f.starts_with(&at) && f.contains("interpreter: output")),
        "{fails:#?}"
    );
    assert!(
        fails
            .iter()
            .any(|f| f.starts_with(&at) && f.contains("C (gcc")),
        "{fails:#?}"
    );
    // unchanged, the file passes
    let text = std::fs::read_to_string(dir().join(name)).unwrap();
    assert_eq!(run_file(name, &text, false).0, Vec::<String>::new());
}

/// One changed line of an expected block fails precise-output (and quantize) at that line.
#[test]
fn a_changed_line_fails_precise_output() {
    for (name, block) in [
        ("status.pmir", "; ==== c status.c ===="),
        ("status.pmir", "; ==== rust status.rs ===="),
        ("status.pmir", "; ==== hls status.cpp ===="),
        ("arith.pmir", "; ==== quantize ===="),
    ] {
        let text = std::fs::read_to_string(dir().join(name)).unwrap();
        let start = text
            .lines()
            .position(|l| l == block)
            .unwrap_or_else(|| panic!("{name}: no {block}"));
        let (text, k) = edited(name, |i, _| i == start + 5, |l| format!("{l} changed"));
        let (fails, _) = run_file(name, &text, false);
        let at = format!("{name}:{}: ", k + 1);
        assert!(
            fails
                .iter()
                .any(|f| f.starts_with(&at) && f.contains("differs")),
            "{block}: {fails:#?}"
        );
    }
}
