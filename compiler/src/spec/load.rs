//! Reading `pmsmc.toml`: the text through `toml_edit` (keeping spans, [`Spans`]) into the raw
//! serde structs of `raw.rs`, then each section checked and converted to SI by its own function
//! (`sections.rs`, `tables.rs`, `hardware.rs`). Every error is a [`Diagnostic`] with the spec
//! file, the 1-based line and column of the offending key or value (from [`Spans`], by the
//! key's dotted path) and the dotted key.

use super::depth::nesting_beyond;
use super::raw::RawSpec;
use super::spans::{field_of_line, line_col, Pos};
use super::*;
use crate::error::{Diagnostic, Result};
use std::path::Path;
use toml_edit::{ImDocument, Item, Value};

/// The largest spec file read, bytes (a spec is a page of text; this bounds memory and time).
pub const MAX_SPEC_BYTES: u64 = 1 << 20;

/// The deepest nesting of arrays and inline tables accepted in a spec (the example needs 2).
pub(super) const MAX_NESTING: usize = 16;

/// Read and check the spec file at `path`. Relative table paths are resolved against the
/// spec file's folder.
pub fn load(path: &Path) -> Result<Spec> {
    load_all(path).map(|(spec, _)| spec)
}

/// [`load`], with the front ends' options ([`IngestOptions`]).
pub fn load_all(path: &Path) -> Result<(Spec, IngestOptions)> {
    let text = read_limited(path)?;
    parse_all(&text, path)
}

/// Read the spec file, refusing one larger than [`MAX_SPEC_BYTES`] before reading it whole.
fn read_limited(path: &Path) -> Result<String> {
    use std::io::Read;
    let cannot =
        |e: std::io::Error| Diagnostic::input(format!("cannot read the spec file: {e}")).file(path);
    let f = std::fs::File::open(path).map_err(cannot)?;
    let mut bytes = Vec::new();
    f.take(MAX_SPEC_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > MAX_SPEC_BYTES {
        return Err(Diagnostic::input(format!(
            "the spec file is larger than {} KiB; a spec is a page of TOML (the tables go in \
             the file named by tables.file)",
            MAX_SPEC_BYTES >> 10
        ))
        .file(path));
    }
    String::from_utf8(bytes).map_err(|e| {
        let valid = e.utf8_error().valid_up_to();
        let text = std::str::from_utf8(&e.as_bytes()[..valid]).unwrap_or("");
        let at = line_col(text, text.len());
        Diagnostic::input("the spec file is not valid UTF-8 text; save it as UTF-8")
            .file(path)
            .at(at.line, at.column)
    })
}

/// Check the spec text `text` as if it had been read from `path` (used for error locations and
/// to resolve the table file; the spec file itself is not read).
pub fn parse(text: &str, path: &Path) -> Result<Spec> {
    parse_all(text, path).map(|(spec, _)| spec)
}

/// [`parse`], with the front ends' options.
pub fn parse_all(text: &str, path: &Path) -> Result<(Spec, IngestOptions)> {
    if text.len() as u64 > MAX_SPEC_BYTES {
        return Err(Diagnostic::input(format!(
            "the spec text is larger than {} KiB",
            MAX_SPEC_BYTES >> 10
        ))
        .file(path));
    }
    let unparsed = |offset: usize, message: String| {
        let at = line_col(text, offset);
        let d = Diagnostic::input(message).file(path).at(at.line, at.column);
        match field_of_line(text, offset) {
            f if f.is_empty() => d,
            f => d.field(f),
        }
    };
    // The toml parser recurses per nesting level: refuse deep nesting before it runs.
    if let Some(off) = nesting_beyond(text, MAX_NESTING) {
        return Err(unparsed(
            off,
            format!(
                "arrays or inline tables nested more than {MAX_NESTING} deep; a pmsmc spec \
                 needs at most 2 levels"
            ),
        ));
    }
    // Syntax first, so that a deserialization error below is always about the schema.
    let doc = ImDocument::parse(text.to_string()).map_err(|e| {
        let message = format!("invalid TOML: {}", one_line(e.message()));
        match e.span() {
            Some(s) => unparsed(s.start, message),
            None => Diagnostic::input(message).file(path),
        }
    })?;
    let spans = Spans::of(&doc, text);
    let cx = Cx {
        path,
        spans: &spans,
    };
    cx.sections(doc.as_table())?;
    let raw: RawSpec = toml_edit::de::from_document(doc).map_err(|e| cx.schema_error(&e, text))?;
    cx.check(raw)
}

/// The sections that must be single tables (`[machine]`, not `[[machine]]`).
const SECTIONS: &[&str] = &[
    "controller",
    "tables",
    "machine",
    "sampling",
    "inverter",
    "ranges",
    "torque_controller",
    "current_controller",
    "target",
    "hls",
];

/// The checking context: where the spec is, and where each of its keys is.
pub(super) struct Cx<'a> {
    pub(super) path: &'a Path,
    pub(super) spans: &'a Spans,
}

/// A list of names for messages: `"a", "b"`.
pub(super) fn list(items: &[&str]) -> String {
    items
        .iter()
        .map(|s| format!("\"{s}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

impl Cx<'_> {
    /// Each known section is one table: `[[machine]]` (an array of tables) or `machine = 1`
    /// gets a message that says what to write instead.
    fn sections(&self, root: &toml_edit::Table) -> Result<()> {
        for (name, item) in root.iter() {
            if item.is_table_like() {
                if name == "tables" {
                    for sub in ["columns", "resample"] {
                        match item.get(sub) {
                            Some(v) if !v.is_table_like() => {
                                self.not_a_table(&format!("tables.{sub}"), v)?
                            }
                            _ => {}
                        }
                    }
                }
                continue;
            }
            if SECTIONS.contains(&name) {
                self.not_a_table(name, item)?;
            }
        }
        Ok(())
    }

    fn not_a_table(&self, key: &str, item: &Item) -> Result<()> {
        // An array of tables at its first header; any other value at its key.
        let tables = match item {
            Item::ArrayOfTables(_) => Some(self.spans.at(key)),
            Item::Value(Value::Array(a)) if a.iter().all(Value::is_inline_table) => {
                Some(self.spans.key_at(key))
            }
            _ => None,
        };
        let (at, message) = if let Some(at) = tables {
            (
                at,
                format!(
                    "`[[{key}]]` declares an array of tables; `{key}` is one table: write \
                     `[{key}]` (single brackets), once"
                ),
            )
        } else {
            (
                self.spans.key_at(key),
                format!(
                    "`{key}` must be a table (a `[{key}]` section), found {}",
                    match item.type_name() {
                        "inline table" => "table",
                        t => t,
                    }
                ),
            )
        };
        Err(located(Diagnostic::input(message).file(self.path), at).field(key))
    }

    /// An error about `key`, located at it (at its value where it has one); `key` may name
    /// an array element (`controller.emit[1]`), the field is then the array's key.
    pub(super) fn err(&self, key: &str, message: impl Into<String>) -> Diagnostic {
        let field = key.split('[').next().unwrap_or(key);
        self.err_at(key, field, message)
    }

    /// An error about `field`, located at `at` (a key that is there when `field` is not; or,
    /// when the spec does not have `at`, at its nearest enclosing key).
    pub(super) fn err_at(&self, at: &str, field: &str, message: impl Into<String>) -> Diagnostic {
        located(
            Diagnostic::input(message).file(self.path),
            self.spans.nearest(at),
        )
        .field(field)
    }

    /// The 1-based line of `key` (0 when the spec does not set it).
    pub(super) fn line_of(&self, key: &str) -> usize {
        self.spans.at(key).map_or(0, |p| p.line)
    }

    /// A serde error (unknown key, missing key, wrong type) with the key path of its span.
    fn schema_error(&self, e: &toml_edit::de::Error, text: &str) -> Diagnostic {
        let msg = one_line(e.message());
        let span = e.span().unwrap_or(0..0);
        let base = if span.is_empty() {
            String::new()
        } else {
            self.spans.field_at(span.start)
        };
        let at = line_col(text, span.start);
        let here = |field: String, message: String| {
            let d = Diagnostic::input(message)
                .file(self.path)
                .at(at.line, at.column);
            if field.is_empty() {
                d
            } else {
                d.field(field)
            }
        };
        let within = |path: &str, name: &str| match path {
            "" => name.to_string(),
            p => format!("{p}.{name}"),
        };
        if let Some(name) = backticked(&msg, "missing field `") {
            let message = if base.is_empty() {
                format!("missing section [{name}]; see docs/spec.md for the layout")
            } else {
                format!("missing required key `{name}` in [{base}]")
            };
            return here(within(&base, &name), message);
        }
        if let Some(name) = backticked(&msg, "unknown field `") {
            let expected = msg
                .split_once(", expected ")
                .map(|(_, rest)| format!("; expected {rest}"))
                .unwrap_or_default();
            let path = if base == name || base.ends_with(&format!(".{name}")) {
                base
            } else {
                within(&base, &name)
            };
            let table = path.rsplit_once('.').map(|(t, _)| t);
            let message = match table {
                Some(t) => format!("unknown key `{name}` in [{t}]{expected}"),
                None => format!("unknown key `{name}`{expected}"),
            };
            return here(path, message);
        }
        here(base, wrong_value(&msg))
    }
}

/// `d` at `at`, when known.
fn located(d: Diagnostic, at: Option<Pos>) -> Diagnostic {
    match at {
        Some(p) => d.at(p.line, p.column),
        None => d,
    }
}

/// serde's wrong-type and wrong-value messages in plain words.
fn wrong_value(msg: &str) -> String {
    if let Some(rest) = msg.strip_prefix("invalid type: ") {
        match rest.split_once(", expected ") {
            Some((found, expected)) => {
                format!(
                    "wrong type: found {found}, expected {}",
                    plain_type(expected)
                )
            }
            None => format!("wrong type: {rest}"),
        }
    } else if let Some(rest) = msg.strip_prefix("invalid value: ") {
        match rest.split_once(", expected ") {
            Some((found, expected)) => {
                format!("invalid value {found}, expected {}", plain_type(expected))
            }
            None => format!("invalid value: {rest}"),
        }
    } else {
        msg.to_string()
    }
}

/// Value checks shared by every section: each takes the value and its key, and refuses with
/// the key's location.
impl Cx<'_> {
    /// A finite number that satisfies `ok`; `expected` says what is wanted.
    pub(super) fn num(
        &self,
        x: f64,
        key: &str,
        ok: impl Fn(f64) -> bool,
        expected: &str,
    ) -> Result<f64> {
        if x.is_finite() && ok(x) {
            Ok(x)
        } else {
            Err(self.err(key, format!("expected {expected}, got {x}")))
        }
    }

    /// [`Cx::num`] of an optional key, `default` when absent.
    pub(super) fn opt_num(
        &self,
        v: Option<f64>,
        default: f64,
        key: &str,
        ok: impl Fn(f64) -> bool,
        expected: &str,
    ) -> Result<f64> {
        match v {
            Some(x) => self.num(x, key, ok, expected),
            None => Ok(default),
        }
    }

    /// An integer in `lo..=hi`; `what` says what it counts.
    pub(super) fn int(&self, n: i64, key: &str, lo: i64, hi: i64, what: &str) -> Result<i64> {
        if (lo..=hi).contains(&n) {
            Ok(n)
        } else {
            Err(self.err(key, format!("expected {what} from {lo} to {hi}, got {n}")))
        }
    }

    /// One of `choices` (string values), or the default when absent.
    pub(super) fn choice<T: Copy>(
        &self,
        v: Option<&String>,
        key: &str,
        choices: &[(&str, T)],
        default: T,
    ) -> Result<T> {
        let Some(v) = v else { return Ok(default) };
        match choices.iter().find(|(n, _)| *n == v.as_str()) {
            Some((_, t)) => Ok(*t),
            None => {
                let names: Vec<&str> = choices.iter().map(|(n, _)| *n).collect();
                Err(self.err(
                    key,
                    format!("unknown value \"{v}\"; expected one of {}", list(&names)),
                ))
            }
        }
    }

    /// `[lo, hi]` with `lo < hi`, wider than a millionth of its magnitude.
    pub(super) fn range(&self, xs: &[f64], key: &str, unit: &str) -> Result<Range> {
        match xs {
            [lo, hi]
                if lo.is_finite()
                    && hi.is_finite()
                    && lo < hi
                    && (hi - lo) < 1e-6 * lo.abs().max(hi.abs()) =>
            {
                Err(self.err(
                    key,
                    format!(
                        "the range [{lo}, {hi}] {unit} is narrower than a millionth of its magnitude; \
                         a range that narrow is a constant: widen it"
                    ),
                ))
            }
            [lo, hi] if lo.is_finite() && hi.is_finite() && lo < hi => {
                Ok(Range { lo: *lo, hi: *hi })
            }
            [lo, hi] if lo.is_finite() && hi.is_finite() => Err(self.err(
                key,
                format!("expected [lo, hi] with lo < hi ({unit}), got [{lo}, {hi}]"),
            )),
            _ => Err(self.err(
                key,
                format!(
                    "expected two finite numbers [lo, hi] with lo < hi ({unit}), got {} value(s)",
                    xs.len()
                ),
            )),
        }
    }

    /// A one-line name that the generated files can quote in comments.
    pub(super) fn nonempty_name(&self, s: &str, key: &str, what: &str) -> Result<String> {
        if s.trim().is_empty() {
            return Err(self.err(key, format!("expected a non-empty {what}")));
        }
        if s.chars().count() > 200 {
            return Err(self.err(
                key,
                format!(
                    "the {what} is {} characters long, more than 200 (it heads the generated \
                     files); shorten it",
                    s.chars().count()
                ),
            ));
        }
        if s.chars().any(char::is_control) || s.contains("*/") {
            return Err(self.err(
                key,
                format!(
                    "the {what} is copied into comments of the generated code: it must be one \
                     line without control characters or `*/`"
                ),
            ));
        }
        Ok(s.to_string())
    }
}

/// Multi-line toml messages on one line.
fn one_line(msg: &str) -> String {
    msg.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// The name between backticks right after `prefix`, if `msg` starts with it.
fn backticked(msg: &str, prefix: &str) -> Option<String> {
    let rest = msg.strip_prefix(prefix)?;
    let end = rest.find('`')?;
    Some(rest[..end].to_string())
}

/// serde's type names in plain words.
fn plain_type(expected: &str) -> String {
    let e = expected.trim();
    match e {
        "f64" | "f32" => "a number".to_string(),
        "i64" | "i32" | "u32" | "u64" | "usize" => "an integer".to_string(),
        "a sequence" => "an array".to_string(),
        "a boolean" | "a string" => e.to_string(),
        _ if e.starts_with("struct ") || e == "a map" => "a table".to_string(),
        _ => e.to_string(),
    }
}
