//! Reading `pmsmc.toml`: TOML into raw serde structs (every key spanned), then checks and unit
//! conversion into [`Spec`]. Every error is a [`Diagnostic`] with the spec file, the 1-based
//! line and column of the offending key or value, and the dotted key.

use super::locate::{header_offset, key_path_at, line_col, nesting_beyond};
use super::target::{profile, profile_names};
use super::*;
use crate::error::{Diagnostic, Result};
use serde::Deserialize;
use std::f64::consts::PI;
use std::path::Path;
use toml::Spanned;

type S<T> = Spanned<T>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpec {
    controller: RawController,
    tables: RawTables,
    machine: RawMachine,
    sampling: RawSampling,
    inverter: RawInverter,
    ranges: RawRanges,
    torque_controller: Option<RawTorque>,
    current_controller: Option<RawCurrent>,
    target: S<RawTarget>,
    budget: Option<RawBudget>,
    model: Option<RawModel>,
    hls: Option<S<RawHls>>,
    sensors: Option<S<RawSensors>>,
    pwm: Option<S<RawPwm>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensors {
    current_phases: Option<S<i64>>,
    current_adc_bits: Option<S<i64>>,
    current_a_per_count: S<f64>,
    current_offset_counts: Option<S<f64>>,
    encoder_counts: S<i64>,
    encoder_offset_counts: Option<S<i64>>,
    speed_filter_s: S<f64>,
    dc_link_v_per_count: Option<S<f64>>,
    dc_link_adc_bits: Option<S<i64>>,
    dc_link_min_v: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPwm {
    timer_top: S<i64>,
    alignment: Option<S<String>>,
    modulation: Option<S<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHls {
    part: Option<S<String>>,
    clock_mhz: Option<S<f64>>,
    setting: Option<S<String>>,
    ii: Option<S<i64>>,
    multipliers_max: Option<S<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBudget {
    voltage_v: Option<S<f64>>,
    torque_nm: Option<S<f64>>,
    current_a: Option<S<f64>>,
    model_current_a: Option<S<f64>>,
    tables_percent: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    fit_tolerance_percent: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawController {
    name: S<String>,
    prefix: S<String>,
    emit: S<Vec<S<String>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTables {
    file: S<String>,
    format: Option<S<String>>,
    point_column: Option<S<String>>,
    snap_tolerance_a: Option<S<f64>>,
    snap_tolerance_deg: Option<S<f64>>,
    duplicates: Option<S<String>>,
    periodicity_tolerance: Option<S<f64>>,
    form: Option<S<String>>,
    beta: Option<S<String>>,
    resample: Option<S<RawResample>>,
    repair: Option<S<String>>,
    torque_tolerance_pct: Option<S<f64>>,
    flux_range_vs: Option<S<Vec<f64>>>,
    dims: Option<S<Vec<S<String>>>>,
    columns: Option<S<RawColumns>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawResample {
    id_a: S<Vec<f64>>,
    iq_a: S<Vec<f64>>,
    nodes: S<Vec<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawColumns {
    id: Option<S<RawColumn>>,
    iq: Option<S<RawColumn>>,
    i: Option<S<RawColumn>>,
    beta: Option<S<RawColumn>>,
    theta: Option<S<RawThetaColumn>>,
    psi_d: Option<S<RawColumn>>,
    psi_q: Option<S<RawColumn>>,
    ld: Option<S<RawColumn>>,
    lq: Option<S<RawColumn>>,
    psi_m: Option<S<RawColumn>>,
    torque: Option<S<RawColumn>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawColumn {
    name: S<String>,
    unit: S<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawThetaColumn {
    name: S<String>,
    unit: S<String>,
    frame: Option<S<String>>,
    offset_deg: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMachine {
    pole_pairs: S<i64>,
    resistance_ohm: S<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSampling {
    period_s: S<f64>,
    delay_samples: Option<S<i64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInverter {
    dc_link_v: S<f64>,
    limit: Option<S<String>>,
    dead_time_s: Option<S<f64>>,
    dead_time_band_a: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRanges {
    id_a: S<Vec<f64>>,
    iq_a: S<Vec<f64>>,
    speed_rpm: S<Vec<f64>>,
    torque_nm: S<Vec<f64>>,
    current_step_a: Option<S<f64>>,
    torque_step_nm: Option<S<f64>>,
    grid_check: Option<S<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTorque {
    kp_a_per_nm: S<f64>,
    ki_a_per_nm_s: S<f64>,
    id_ref_a: Option<S<f64>>,
    inversion: Option<S<bool>>,
    current_reference: Option<S<String>>,
    current_max_a: Option<S<f64>>,
    voltage_margin_pct: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCurrent {
    feedforward: Option<S<String>>,
    compensation: Option<S<bool>>,
    model_voltage: Option<S<String>>,
    model_tracking: Option<S<f64>>,
    kp_d_v_per_a: S<f64>,
    kp_q_v_per_a: S<f64>,
    ki_d_v_per_a_s: S<f64>,
    ki_q_v_per_a_s: S<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTarget {
    profile: Option<S<String>>,
    word_bits: Option<S<i64>>,
    table_bits: Option<S<i64>>,
    mul_64: Option<S<bool>>,
    hardware_divide: Option<S<bool>>,
    fpu: Option<S<bool>>,
    optimize: Option<S<String>>,
    table_bytes_max: Option<S<i64>>,
    tables: Option<S<String>>,
}

/// The largest spec file read, bytes (a spec is a page of text; this bounds memory and time).
pub const MAX_SPEC_BYTES: u64 = 1 << 20;

/// The deepest nesting of arrays and inline tables accepted in a spec (the example needs 2).
const MAX_NESTING: usize = 16;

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
        let (line, column) = line_col_bytes(e.as_bytes(), e.utf8_error().valid_up_to());
        Diagnostic::input("the spec file is not valid UTF-8 text; save it as UTF-8")
            .file(path)
            .at(line, column)
    })
}

/// 1-based line and column of a byte offset in bytes that are valid UTF-8 up to it.
fn line_col_bytes(bytes: &[u8], offset: usize) -> (usize, usize) {
    let valid = std::str::from_utf8(&bytes[..offset.min(bytes.len())]).unwrap_or("");
    line_col(valid, valid.len())
}

/// Check the spec text `text` as if it had been read from `path` (used for error locations and
/// to resolve the table file; the spec file itself is not read).
pub fn parse(text: &str, path: &Path) -> Result<Spec> {
    parse_all(text, path).map(|(spec, _)| spec)
}

/// [`parse`], with the front ends' options.
pub fn parse_all(text: &str, path: &Path) -> Result<(Spec, IngestOptions)> {
    let cx = Cx { src: text, path };
    if text.len() as u64 > MAX_SPEC_BYTES {
        return Err(Diagnostic::input(format!(
            "the spec text is larger than {} KiB",
            MAX_SPEC_BYTES >> 10
        ))
        .file(path));
    }
    // The toml parser recurses per nesting level: refuse deep nesting before it runs.
    if let Some(off) = nesting_beyond(text, MAX_NESTING) {
        return Err(cx.diag_at(
            off,
            &key_path_at(text, off).join("."),
            format!(
                "arrays or inline tables nested more than {MAX_NESTING} deep; a pmsmc spec \
                 needs at most 2 levels"
            ),
        ));
    }
    // Syntax first, so that a deserialization error below is always about the schema.
    let table = match toml::from_str::<toml::Table>(text) {
        Ok(t) => t,
        Err(e) => return Err(cx.syntax_error(&e)),
    };
    cx.sections(&table)?;
    let raw: RawSpec = toml::from_str(text).map_err(|e| cx.schema_error(&e))?;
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

struct Cx<'a> {
    src: &'a str,
    path: &'a Path,
}

const C_KEYWORDS: &[&str] = &[
    "auto",
    "break",
    "case",
    "char",
    "const",
    "continue",
    "default",
    "do",
    "double",
    "else",
    "enum",
    "extern",
    "float",
    "for",
    "goto",
    "if",
    "inline",
    "int",
    "long",
    "register",
    "restrict",
    "return",
    "short",
    "signed",
    "sizeof",
    "static",
    "struct",
    "switch",
    "typedef",
    "union",
    "unsigned",
    "void",
    "volatile",
    "while",
    "alignas",
    "alignof",
    "bool",
    "constexpr",
    "false",
    "nullptr",
    "static_assert",
    "thread_local",
    "true",
    "typeof",
    "typeof_unqual",
];

/// C++ keywords not already C keywords (the HLS back end emits C++).
const CPP_KEYWORDS: &[&str] = &[
    "and",
    "and_eq",
    "asm",
    "bitand",
    "bitor",
    "catch",
    "char8_t",
    "char16_t",
    "char32_t",
    "class",
    "compl",
    "concept",
    "consteval",
    "constinit",
    "const_cast",
    "co_await",
    "co_return",
    "co_yield",
    "decltype",
    "delete",
    "dynamic_cast",
    "explicit",
    "export",
    "friend",
    "mutable",
    "namespace",
    "new",
    "noexcept",
    "not",
    "not_eq",
    "operator",
    "or",
    "or_eq",
    "private",
    "protected",
    "public",
    "reinterpret_cast",
    "requires",
    "static_cast",
    "template",
    "this",
    "throw",
    "try",
    "typeid",
    "typename",
    "using",
    "virtual",
    "wchar_t",
    "xor",
    "xor_eq",
];

const RUST_KEYWORDS: &[&str] = &[
    "as", "async", "await", "break", "const", "continue", "crate", "dyn", "else", "enum", "extern",
    "false", "fn", "for", "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub",
    "ref", "return", "self", "Self", "static", "struct", "super", "trait", "true", "type",
    "unsafe", "use", "where", "while", "abstract", "become", "box", "do", "final", "gen", "macro",
    "override", "priv", "try", "typeof", "unsized", "virtual", "yield", "union",
];

/// Why `s` cannot be the symbol prefix, or `None` if it can.
fn prefix_problem(s: &str) -> Option<String> {
    let mut chars = s.chars();
    let first_ok = matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_');
    if !first_ok || !s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Some(format!(
            "`{s}` is not a C identifier: expected a letter or `_` followed by letters, digits \
             or `_` (e.g. \"pm270\")"
        ));
    }
    if s == "_" {
        return Some(
            "`_` alone cannot be a prefix (a Rust placeholder); choose a name".to_string(),
        );
    }
    let reserved_c = s.starts_with("__")
        || (s.starts_with('_') && s[1..].starts_with(|c: char| c.is_ascii_uppercase()));
    if reserved_c {
        return Some(format!(
            "`{s}` is reserved in C (it starts with `__` or `_` and a capital letter); choose \
             another prefix"
        ));
    }
    if C_KEYWORDS.contains(&s) || CPP_KEYWORDS.contains(&s) {
        return Some(format!("`{s}` is a C/C++ keyword; choose another prefix"));
    }
    if RUST_KEYWORDS.contains(&s) {
        return Some(format!("`{s}` is a Rust keyword; choose another prefix"));
    }
    if s.len() > MAX_PREFIX {
        return Some(format!(
            "the prefix is {} characters long, more than {MAX_PREFIX}: with the suffixes the C \
             back end adds (`_locate_linear`, 15 characters) the longest symbol must stay within \
             C99's 63 significant characters of an identifier; choose a shorter prefix",
            s.len()
        ));
    }
    if s.chars().any(|c| c.is_ascii_uppercase()) {
        return Some(format!(
            "`{s}` has capital letters: the C back end writes symbols in lower case and macros \
             in upper case, so `{s}` would become `{}`; write the prefix in lower case",
            s.to_ascii_lowercase()
        ));
    }
    if C_HEADERS.contains(&s) {
        return Some(format!(
            "`{s}.h` would shadow the C standard header <{s}.h> for code that puts the output \
             folder on its include path; choose another prefix"
        ));
    }
    if let Some(why) = c_reserved_prefix(s) {
        return Some(format!(
            "symbols `{s}_...` are reserved by the C standard ({why}); choose another prefix"
        ));
    }
    if RUST_RESERVED_MODULES.contains(&s) {
        return Some(format!(
            "`{s}` would shadow the Rust crate `{s}` in the module that includes the output; \
             choose another prefix"
        ));
    }
    None
}

/// The longest prefix: 63 significant characters (C99 5.2.4.1) less the longest suffix.
const MAX_PREFIX: usize = 48;

/// C standard library headers (C99 to C23) and the common POSIX ones: `<prefix>.h` must not
/// shadow them.
const C_HEADERS: &[&str] = &[
    "assert",
    "complex",
    "ctype",
    "errno",
    "fenv",
    "float",
    "inttypes",
    "iso646",
    "limits",
    "locale",
    "math",
    "setjmp",
    "signal",
    "stdalign",
    "stdarg",
    "stdatomic",
    "stdbit",
    "stdbool",
    "stdckdint",
    "stddef",
    "stdint",
    "stdio",
    "stdlib",
    "stdnoreturn",
    "string",
    "tgmath",
    "threads",
    "time",
    "uchar",
    "wchar",
    "wctype",
    "unistd",
    "fcntl",
    "strings",
    "pthread",
    "sched",
    "semaphore",
    "dirent",
    "poll",
    "termios",
    "syslog",
    "dlfcn",
    "regex",
    "glob",
    "libgen",
    "netdb",
    "search",
    "spawn",
    "utime",
    "memory",
    "malloc",
    "alloca",
];

/// Which reservation of the C standard (7.1.3, 7.31 "future library directions") covers
/// external names that begin with `<s>_`, if any.
fn c_reserved_prefix(s: &str) -> Option<&'static str> {
    let lower_after = |p: &str| {
        s.strip_prefix(p)
            .and_then(|r| r.chars().next())
            .is_some_and(|c| c.is_ascii_lowercase())
    };
    if lower_after("is") || lower_after("to") {
        return Some(
            "names beginning with `is` or `to` and a lower-case letter belong to <ctype.h>",
        );
    }
    if lower_after("str") || lower_after("mem") || lower_after("wcs") {
        return Some("names beginning with `str`, `mem` or `wcs` and a lower-case letter belong to <string.h>");
    }
    if s.starts_with('e') && s[1..].starts_with(|c: char| c.is_ascii_alphanumeric()) {
        return Some("its upper-case macros `E<letter or digit>...` belong to <errno.h>");
    }
    if s.starts_with("sig")
        || s.starts_with("lc_")
        || s.starts_with("prix")
        || s.starts_with("scnx")
    {
        return Some("its upper-case macros `SIG...`, `LC_...`, `PRIX...` or `SCNX...` belong to <signal.h>, <locale.h> or <inttypes.h>");
    }
    if s.starts_with("int") || s.starts_with("uint") {
        return Some("its upper-case macros `INT..._MAX`/`UINT...` and types `int..._t` belong to <stdint.h>");
    }
    if s.starts_with("atomic_")
        || s.starts_with("memory_")
        || s.starts_with("cnd_")
        || s.starts_with("mtx_")
        || s.starts_with("thrd_")
        || s.starts_with("tss_")
    {
        return Some("names beginning like this belong to <stdatomic.h> or <threads.h>");
    }
    None
}

/// Crates every Rust program can name: a module of that name shadows them.
const RUST_RESERVED_MODULES: &[&str] = &["core", "std", "alloc", "proc_macro", "test"];

/// Units accepted per quantity, with the factor to SI.
const CURRENT_UNITS: &[(&str, f64)] = &[("A", 1.0), ("mA", 1e-3), ("kA", 1e3)];
const FLUX_UNITS: &[(&str, f64)] = &[("Vs", 1.0), ("mVs", 1e-3), ("Wb", 1.0), ("mWb", 1e-3)];
const TORQUE_UNITS: &[(&str, f64)] = &[("Nm", 1.0), ("kNm", 1e3)];
const ANGLE_UNITS: &[(&str, f64)] = &[("deg", PI / 180.0), ("rad", 1.0)];
const INDUCTANCE_UNITS: &[(&str, f64)] = &[("H", 1.0), ("mH", 1e-3), ("uH", 1e-6)];

fn list(items: &[&str]) -> String {
    items
        .iter()
        .map(|s| format!("\"{s}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

impl Cx<'_> {
    /// Each known section is one table: `[[machine]]` (an array of tables) or `machine = 1`
    /// gets a message that says what to write instead.
    fn sections(&self, table: &toml::Table) -> Result<()> {
        for (name, value) in table {
            let sub = match value {
                toml::Value::Table(t) => {
                    if name == "tables" {
                        if let Some(v) = t.get("columns") {
                            if !v.is_table() {
                                self.not_a_table(&["tables", "columns"], v)?;
                            }
                        }
                        if let Some(v) = t.get("resample") {
                            if !v.is_table() {
                                self.not_a_table(&["tables", "resample"], v)?;
                            }
                        }
                    }
                    continue;
                }
                v => v,
            };
            if SECTIONS.contains(&name.as_str()) {
                self.not_a_table(&[name.as_str()], sub)?;
            }
        }
        Ok(())
    }

    fn not_a_table(&self, path: &[&str], v: &toml::Value) -> Result<()> {
        let dotted = path.join(".");
        let (off, message) = match v {
            toml::Value::Array(items) if items.iter().all(toml::Value::is_table) => (
                header_offset(self.src, path, true),
                format!(
                    "`[[{dotted}]]` declares an array of tables; `{dotted}` is one table: write \
                     `[{dotted}]` (single brackets), once"
                ),
            ),
            other => (
                header_offset(self.src, path, false),
                format!(
                    "`{dotted}` must be a table (a `[{dotted}]` section), found {}",
                    other.type_str()
                ),
            ),
        };
        let off = off.unwrap_or(0);
        Err(self.diag_at(off, &dotted, message))
    }

    fn diag_at(&self, offset: usize, field: &str, message: String) -> Diagnostic {
        let (line, column) = line_col(self.src, offset);
        let d = Diagnostic::input(message).file(self.path).at(line, column);
        if field.is_empty() {
            d
        } else {
            d.field(field)
        }
    }

    fn err<T>(&self, v: &S<T>, field: &str, message: impl Into<String>) -> Diagnostic {
        self.diag_at(v.span().start, field, message.into())
    }

    fn line_of<T>(&self, v: &S<T>) -> usize {
        line_col(self.src, v.span().start).0
    }

    fn syntax_error(&self, e: &toml::de::Error) -> Diagnostic {
        let message = format!("invalid TOML: {}", one_line(e.message()));
        match e.span() {
            Some(s) => self.diag_at(s.start, &key_path_at(self.src, s.start).join("."), message),
            None => Diagnostic::input(message).file(self.path),
        }
    }

    /// A serde error (unknown key, missing key, wrong type) with the key path recovered from
    /// the span.
    fn schema_error(&self, e: &toml::de::Error) -> Diagnostic {
        let msg = one_line(e.message());
        let span = e.span().unwrap_or(0..0);
        let base = if span.is_empty() {
            Vec::new()
        } else {
            key_path_at(self.src, span.start)
        };
        if let Some(name) = backticked(&msg, "missing field `") {
            let mut path = base;
            let message = if path.is_empty() {
                format!("missing section [{name}]; see docs/spec.md for the layout")
            } else {
                format!("missing required key `{name}` in [{}]", path.join("."))
            };
            path.push(name);
            return self.diag_at(span.start, &path.join("."), message);
        }
        if let Some(name) = backticked(&msg, "unknown field `") {
            let expected = msg
                .split_once(", expected ")
                .map(|(_, rest)| format!("; expected {rest}"))
                .unwrap_or_default();
            let mut path = base;
            if path.last().map(String::as_str) != Some(name.as_str()) {
                path.push(name.clone());
            }
            let within = if path.len() > 1 {
                format!(" in [{}]", path[..path.len() - 1].join("."))
            } else {
                String::new()
            };
            return self.diag_at(
                span.start,
                &path.join("."),
                format!("unknown key `{name}`{within}{expected}"),
            );
        }
        let message = if let Some(rest) = msg.strip_prefix("invalid type: ") {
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
            msg
        };
        self.diag_at(span.start, &base.join("."), message)
    }

    /// A finite number that satisfies `ok`; `expected` says what is wanted.
    fn num(
        &self,
        v: &S<f64>,
        field: &str,
        ok: impl Fn(f64) -> bool,
        expected: &str,
    ) -> Result<f64> {
        let x = *v.get_ref();
        if x.is_finite() && ok(x) {
            Ok(x)
        } else {
            Err(self.err(v, field, format!("expected {expected}, got {x}")))
        }
    }

    fn opt_num(
        &self,
        v: &Option<S<f64>>,
        default: f64,
        field: &str,
        ok: impl Fn(f64) -> bool,
        expected: &str,
    ) -> Result<f64> {
        match v {
            Some(v) => self.num(v, field, ok, expected),
            None => Ok(default),
        }
    }

    /// One of `choices` (string values), or the default when absent.
    fn choice<T: Copy>(
        &self,
        v: &Option<S<String>>,
        field: &str,
        choices: &[(&str, T)],
        default: T,
    ) -> Result<T> {
        let Some(v) = v else { return Ok(default) };
        match choices.iter().find(|(n, _)| *n == v.get_ref().as_str()) {
            Some((_, t)) => Ok(*t),
            None => {
                let names: Vec<&str> = choices.iter().map(|(n, _)| *n).collect();
                Err(self.err(
                    v,
                    field,
                    format!(
                        "unknown value \"{}\"; expected one of {}",
                        v.get_ref(),
                        list(&names)
                    ),
                ))
            }
        }
    }

    fn range(&self, v: &S<Vec<f64>>, field: &str, unit: &str) -> Result<Range> {
        let xs = v.get_ref();
        match xs.as_slice() {
            [lo, hi]
                if lo.is_finite()
                    && hi.is_finite()
                    && lo < hi
                    && (hi - lo) < 1e-6 * lo.abs().max(hi.abs()) =>
            {
                Err(self.err(
                    v,
                    field,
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
                v,
                field,
                format!("expected [lo, hi] with lo < hi ({unit}), got [{lo}, {hi}]"),
            )),
            _ => Err(self.err(
                v,
                field,
                format!(
                    "expected two finite numbers [lo, hi] with lo < hi ({unit}), got {} value(s)",
                    xs.len()
                ),
            )),
        }
    }

    fn nonempty_name(&self, v: &S<String>, field: &str, what: &str) -> Result<String> {
        let s = v.get_ref();
        if s.trim().is_empty() {
            return Err(self.err(v, field, format!("expected a non-empty {what}")));
        }
        if s.chars().count() > 200 {
            return Err(self.err(
                v,
                field,
                format!(
                    "the {what} is {} characters long, more than 200 (it heads the generated \
                     files); shorten it",
                    s.chars().count()
                ),
            ));
        }
        if s.chars().any(char::is_control) || s.contains("*/") {
            return Err(self.err(
                v,
                field,
                format!(
                    "the {what} is copied into comments of the generated code: it must be one \
                     line without control characters or `*/`"
                ),
            ));
        }
        Ok(s.clone())
    }

    fn column(
        &self,
        raw: &S<RawColumn>,
        key: &str,
        units: &[(&str, f64)],
        what: &str,
    ) -> Result<Column> {
        let r = raw.get_ref();
        self.column_parts(raw, &r.name, &r.unit, key, units, what)
    }

    fn column_parts<T>(
        &self,
        entry: &S<T>,
        name: &S<String>,
        unit: &S<String>,
        key: &str,
        units: &[(&str, f64)],
        what: &str,
    ) -> Result<Column> {
        let field = format!("tables.columns.{key}");
        if name.get_ref().is_empty() {
            return Err(self.err(
                name,
                &format!("{field}.name"),
                "expected the non-empty header name of the column",
            ));
        }
        let to_si = match units.iter().find(|(u, _)| *u == unit.get_ref().as_str()) {
            Some((_, f)) => *f,
            None => {
                let names: Vec<&str> = units.iter().map(|(u, _)| *u).collect();
                return Err(self.err(
                    unit,
                    &format!("{field}.unit"),
                    format!(
                        "unknown unit \"{}\" for {what}; expected one of {}",
                        unit.get_ref(),
                        list(&names)
                    ),
                ));
            }
        };
        Ok(Column {
            name: name.get_ref().clone(),
            unit: unit.get_ref().clone(),
            to_si,
            spec_line: self.line_of(entry),
        })
    }

    /// `[tables.columns]` (with `tables.form`, `tables.beta` and `tables.resample`): the legacy
    /// [`Columns`] view and the front ends' [`Currents`] and [`Values`].
    fn columns(&self, t: &RawTables, format: TableFormat) -> Result<(Columns, Currents, Values)> {
        let synthetic = |name: &str, unit: &str| Column {
            name: name.to_string(),
            unit: unit.to_string(),
            to_si: 1.0,
            spec_line: 0,
        };
        if format == TableFormat::Femag {
            if let Some(c) = &t.columns {
                return Err(self.err(
                    c,
                    "tables.columns",
                    "a FEMAG result file names its own quantities (phase currents, flux \
                     linkages, torque, in A, Vs and Nm): remove [tables.columns]",
                ));
            }
            for (v, key) in [
                (t.form.as_ref(), "tables.form"),
                (t.beta.as_ref(), "tables.beta"),
                (t.point_column.as_ref(), "tables.point_column"),
            ] {
                if let Some(v) = v {
                    return Err(self.err(
                        v,
                        key,
                        "does not apply to a FEMAG result file (flux linkages over (id, iq) per \
                         rotor position): remove it",
                    ));
                }
            }
            if let Some(v) = &t.resample {
                return Err(self.err(
                    v,
                    "tables.resample",
                    "does not apply to a FEMAG result file: remove it",
                ));
            }
            let (id, iq) = (synthetic("id", "A"), synthetic("iq", "A"));
            let (psi_d, psi_q) = (synthetic("psi_d", "Vs"), synthetic("psi_q", "Vs"));
            let columns = Columns {
                id: id.clone(),
                iq: iq.clone(),
                theta: Some(synthetic("theta", "rad")),
                theta_frame: AngleFrame::Electrical,
                theta_offset: 0.0,
                psi_d: psi_d.clone(),
                psi_q: psi_q.clone(),
                torque: Some(synthetic("torque", "Nm")),
            };
            return Ok((
                columns,
                Currents::Dq { id, iq },
                Values::Flux { psi_d, psi_q },
            ));
        }
        let Some(cols_s) = &t.columns else {
            return Err(self.err(
                &t.file,
                "tables.columns",
                "missing [tables.columns]: map the quantities to the file's columns, e.g. \
                 id = { name = \"id_A\", unit = \"A\" } (see docs/spec.md)",
            ));
        };
        let cols = cols_s.get_ref();
        // One header name per key.
        let mut seen: Vec<(String, String)> = Vec::new();
        let entries: [(&str, Option<&S<String>>); 11] = [
            ("id", cols.id.as_ref().map(|c| &c.get_ref().name)),
            ("iq", cols.iq.as_ref().map(|c| &c.get_ref().name)),
            ("i", cols.i.as_ref().map(|c| &c.get_ref().name)),
            ("beta", cols.beta.as_ref().map(|c| &c.get_ref().name)),
            ("theta", cols.theta.as_ref().map(|c| &c.get_ref().name)),
            ("psi_d", cols.psi_d.as_ref().map(|c| &c.get_ref().name)),
            ("psi_q", cols.psi_q.as_ref().map(|c| &c.get_ref().name)),
            ("ld", cols.ld.as_ref().map(|c| &c.get_ref().name)),
            ("lq", cols.lq.as_ref().map(|c| &c.get_ref().name)),
            ("psi_m", cols.psi_m.as_ref().map(|c| &c.get_ref().name)),
            ("torque", cols.torque.as_ref().map(|c| &c.get_ref().name)),
        ];
        for (key, entry) in entries {
            let Some(name) = entry else { continue };
            if let Some((other, _)) = seen.iter().find(|(_, n)| n == name.get_ref()) {
                return Err(self.err(
                    name,
                    &format!("tables.columns.{key}.name"),
                    format!(
                        "column \"{}\" is mapped twice, by tables.columns.{other} and \
                         tables.columns.{key}; each quantity needs its own column",
                        name.get_ref()
                    ),
                ));
            }
            seen.push((key.to_string(), name.get_ref().clone()));
        }
        if let Some(p) = &t.point_column {
            if let Some((other, _)) = seen.iter().find(|(_, n)| n == p.get_ref()) {
                return Err(self.err(
                    p,
                    "tables.point_column",
                    format!(
                        "column \"{}\" is mapped twice, as tables.point_column and \
                         tables.columns.{other}; the point column names the operating points",
                        p.get_ref()
                    ),
                ));
            }
        }
        let need = |c: &Option<S<RawColumn>>, key: &str, why: &str| -> Result<()> {
            if c.is_none() {
                return Err(self.err(
                    cols_s,
                    &format!("tables.columns.{key}"),
                    format!("missing column mapping `{key}` ({why})"),
                ));
            }
            Ok(())
        };
        let refuse = |c: &Option<S<RawColumn>>, key: &str, why: &str| -> Result<()> {
            if let Some(c) = c {
                return Err(self.err(c, &format!("tables.columns.{key}"), why.to_string()));
            }
            Ok(())
        };
        let col = |c: &Option<S<RawColumn>>, key: &str, units: &[(&str, f64)], what: &str| match c {
            Some(c) => self.column(c, key, units, what),
            None => Err(Diagnostic::internal("column checked above")),
        };
        // Currents: (id, iq) or (i, beta).
        let polar = cols.i.is_some() || cols.beta.is_some();
        let (legacy_id, legacy_iq, currents) = if polar {
            refuse(
                &cols.id,
                "id",
                "a table in (I, beta) has no id column; map `i` and `beta`, or `id` and `iq`",
            )?;
            refuse(
                &cols.iq,
                "iq",
                "a table in (I, beta) has no iq column; map `i` and `beta`, or `id` and `iq`",
            )?;
            need(&cols.i, "i", "the current amplitude of an (I, beta) table")?;
            need(
                &cols.beta,
                "beta",
                "the current phase of an (I, beta) table",
            )?;
            let i = col(&cols.i, "i", CURRENT_UNITS, "a current")?;
            let beta = col(&cols.beta, "beta", ANGLE_UNITS, "an angle")?;
            let Some(b) = &t.beta else {
                return Err(self.err(
                    cols_s,
                    "tables.beta",
                    "an (I, beta) table needs its sign convention: tables.beta = \"from-q\" \
                     (id = -I sin beta, iq = I cos beta) or \"from-d\" (id = I cos beta, iq = I \
                     sin beta)",
                ));
            };
            let convention = self.choice(
                &Some(b.clone()),
                "tables.beta",
                &[
                    ("from-q", BetaConvention::FromQ),
                    ("from-d", BetaConvention::FromD),
                ],
                BetaConvention::FromQ,
            )?;
            let Some(rs) = &t.resample else {
                return Err(self.err(
                    cols_s,
                    "tables.resample",
                    "an (I, beta) table is resampled onto a uniform (id, iq) grid: add \
                     tables.resample = { id_a = [lo, hi], iq_a = [lo, hi], nodes = [n_id, n_iq] }",
                ));
            };
            let r = rs.get_ref();
            let id = self.range(&r.id_a, "tables.resample.id_a", "A")?;
            let iq = self.range(&r.iq_a, "tables.resample.iq_a", "A")?;
            let nodes = match r.nodes.get_ref().as_slice() {
                [a, b] if (2..=1000).contains(a) && (2..=1000).contains(b) => {
                    [*a as usize, *b as usize]
                }
                _ => {
                    return Err(self.err(
                        &r.nodes,
                        "tables.resample.nodes",
                        "expected [n_id, n_iq], each from 2 to 1000 nodes",
                    ))
                }
            };
            (
                i.clone(),
                beta.clone(),
                Currents::Polar {
                    i,
                    beta,
                    convention,
                    resample: Resample { id, iq, nodes },
                },
            )
        } else {
            need(&cols.id, "id", "the d-axis current")?;
            need(&cols.iq, "iq", "the q-axis current")?;
            if let Some(b) = &t.beta {
                return Err(self.err(
                    b,
                    "tables.beta",
                    "applies to a table in (I, beta) (columns `i` and `beta`): remove it",
                ));
            }
            if let Some(r) = &t.resample {
                return Err(self.err(
                    r,
                    "tables.resample",
                    "applies to a table in (I, beta) (columns `i` and `beta`): remove it",
                ));
            }
            let id = col(&cols.id, "id", CURRENT_UNITS, "a current")?;
            let iq = col(&cols.iq, "iq", CURRENT_UNITS, "a current")?;
            (id.clone(), iq.clone(), Currents::Dq { id, iq })
        };
        // Values: flux (psi_d, psi_q) or inductance (ld, lq, psi_m).
        let inductance = self.choice(
            &t.form,
            "tables.form",
            &[("flux", false), ("inductance", true)],
            false,
        )?;
        let (legacy_d, legacy_q, values) = if inductance {
            let why = "the inductance form (tables.form = \"inductance\") maps ld, lq and psi_m, not flux columns";
            refuse(&cols.psi_d, "psi_d", why)?;
            refuse(&cols.psi_q, "psi_q", why)?;
            need(
                &cols.ld,
                "ld",
                "the apparent d-axis inductance of the inductance form",
            )?;
            need(
                &cols.lq,
                "lq",
                "the apparent q-axis inductance of the inductance form",
            )?;
            need(
                &cols.psi_m,
                "psi_m",
                "the magnet flux linkage of the inductance form",
            )?;
            let ld = col(&cols.ld, "ld", INDUCTANCE_UNITS, "an inductance")?;
            let lq = col(&cols.lq, "lq", INDUCTANCE_UNITS, "an inductance")?;
            let psi_m = col(&cols.psi_m, "psi_m", FLUX_UNITS, "a flux linkage")?;
            (ld.clone(), lq.clone(), Values::Inductance { ld, lq, psi_m })
        } else {
            let why = "ld, lq and psi_m are the inductance form: set tables.form = \"inductance\" (and map no psi_d, psi_q)";
            refuse(&cols.ld, "ld", why)?;
            refuse(&cols.lq, "lq", why)?;
            refuse(&cols.psi_m, "psi_m", why)?;
            need(&cols.psi_d, "psi_d", "the d-axis flux linkage")?;
            need(&cols.psi_q, "psi_q", "the q-axis flux linkage")?;
            let psi_d = col(&cols.psi_d, "psi_d", FLUX_UNITS, "a flux linkage")?;
            let psi_q = col(&cols.psi_q, "psi_q", FLUX_UNITS, "a flux linkage")?;
            (psi_d.clone(), psi_q.clone(), Values::Flux { psi_d, psi_q })
        };
        let torque = match &cols.torque {
            Some(c) => Some(self.column(c, "torque", TORQUE_UNITS, "a torque")?),
            None => None,
        };
        let (theta, theta_frame, theta_offset) = match &cols.theta {
            Some(entry) => {
                let r = entry.get_ref();
                let col =
                    self.column_parts(entry, &r.name, &r.unit, "theta", ANGLE_UNITS, "an angle")?;
                let frame = self.choice(
                    &r.frame,
                    "tables.columns.theta.frame",
                    &[
                        ("electrical", AngleFrame::Electrical),
                        ("mechanical", AngleFrame::Mechanical),
                    ],
                    AngleFrame::Electrical,
                )?;
                let offset = self.opt_num(
                    &r.offset_deg,
                    0.0,
                    "tables.columns.theta.offset_deg",
                    |_| true,
                    "a finite electrical angle in deg",
                )?;
                (Some(col), frame, offset.to_radians())
            }
            None => (None, AngleFrame::Electrical, 0.0),
        };
        let columns = Columns {
            id: legacy_id,
            iq: legacy_iq,
            theta,
            theta_frame,
            theta_offset,
            psi_d: legacy_d,
            psi_q: legacy_q,
            torque,
        };
        Ok((columns, currents, values))
    }

    fn check(&self, raw: RawSpec) -> Result<(Spec, IngestOptions)> {
        // [controller]
        let c = &raw.controller;
        let name = self.nonempty_name(&c.name, "controller.name", "controller name")?;
        if let Some(problem) = prefix_problem(c.prefix.get_ref()) {
            return Err(self.err(&c.prefix, "controller.prefix", problem));
        }
        let prefix = c.prefix.get_ref().clone();
        let mut emit = Emit {
            torque_ripple: false,
            current: false,
            status: false,
        };
        let mut torque_item: Option<&S<String>> = None;
        let mut current_item: Option<&S<String>> = None;
        let mut status_item: Option<&S<String>> = None;
        for item in c.emit.get_ref() {
            let slot = match item.get_ref().as_str() {
                "torque-ripple" => (&mut emit.torque_ripple, &mut torque_item),
                "current" => (&mut emit.current, &mut current_item),
                "status" => (&mut emit.status, &mut status_item),
                other => {
                    return Err(self.err(
                        item,
                        "controller.emit",
                        format!(
                            "unknown controller \"{other}\"; expected \"torque-ripple\" and/or \"current\" (and optionally \"status\")"
                        ),
                    ))
                }
            };
            if *slot.0 {
                return Err(self.err(
                    item,
                    "controller.emit",
                    format!("\"{}\" is listed twice", item.get_ref()),
                ));
            }
            *slot.0 = true;
            *slot.1 = Some(item);
        }
        if !emit.torque_ripple && !emit.current {
            return Err(self.err(
                &c.emit,
                "controller.emit",
                "expected at least one controller: [\"torque-ripple\"], [\"current\"] or both",
            ));
        }

        // [machine] (before [ranges]: the speed range needs the pole pairs)
        let m = &raw.machine;
        let pp = *m.pole_pairs.get_ref();
        if !(1..=1000).contains(&pp) {
            return Err(self.err(
                &m.pole_pairs,
                "machine.pole_pairs",
                format!("expected an integer number of pole pairs from 1 to 1000, got {pp}"),
            ));
        }
        let pole_pairs = pp as u32;
        let resistance = self.num(
            &m.resistance_ohm,
            "machine.resistance_ohm",
            |x| x >= 0.0,
            "a phase resistance >= 0 ohm",
        )?;

        // [tables]
        let t = &raw.tables;
        let format = self.choice(
            &t.format,
            "tables.format",
            &[
                ("csv", TableFormat::Csv),
                ("femag", TableFormat::Femag),
                ("mat", TableFormat::Mat),
                ("json", TableFormat::Json),
            ],
            TableFormat::Csv,
        )?;
        let file_str = t.file.get_ref();
        if file_str.trim().is_empty() {
            return Err(self.err(
                &t.file,
                "tables.file",
                "expected the path of the table file",
            ));
        }
        let base = match self.path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let file = base.join(file_str);
        if !file.exists() {
            return Err(self.err(
                &t.file,
                "tables.file",
                format!(
                    "table file not found: {} (a relative path is relative to the spec's folder)",
                    file.display()
                ),
            ));
        }
        if !file.is_file() {
            return Err(self.err(
                &t.file,
                "tables.file",
                format!("{} is not a file", file.display()),
            ));
        }
        let point_column = match &t.point_column {
            Some(p) if p.get_ref().is_empty() => {
                return Err(self.err(
                    p,
                    "tables.point_column",
                    "expected a non-empty column name (or remove the key)",
                ))
            }
            Some(p) => Some(p.get_ref().clone()),
            None => None,
        };
        let snap_current = self.opt_num(
            &t.snap_tolerance_a,
            0.05,
            "tables.snap_tolerance_a",
            |x| x > 0.0,
            "a current tolerance > 0 A",
        )?;
        let snap_deg = self.opt_num(
            &t.snap_tolerance_deg,
            0.05,
            "tables.snap_tolerance_deg",
            |x| x > 0.0 && x < 90.0,
            "an angle tolerance > 0 and < 90 deg",
        )?;
        let duplicates = self.choice(
            &t.duplicates,
            "tables.duplicates",
            &[
                ("first", DuplicateRule::First),
                ("last", DuplicateRule::Last),
                ("mean", DuplicateRule::Mean),
                ("error", DuplicateRule::Error),
            ],
            DuplicateRule::Error,
        )?;
        let periodicity_tolerance = self.opt_num(
            &t.periodicity_tolerance,
            0.02,
            "tables.periodicity_tolerance",
            |x| (0.0..=1.0).contains(&x),
            "a fraction of the table's max |value| from 0 to 1",
        )?;
        let (columns, currents, values) = self.columns(t, format)?;
        let torque_tolerance = self.opt_num(
            &t.torque_tolerance_pct,
            100.0 * DEFAULT_TORQUE_TOLERANCE,
            "tables.torque_tolerance_pct",
            |x| x > 0.0,
            "a tolerance > 0 % (the mean torque against 1.5 p (psi_d iq - psi_q id))",
        )? / 100.0;
        let flux_range = match &t.flux_range_vs {
            Some(v) => {
                let r = self.range(v, "tables.flux_range_vs", "Vs")?;
                if r.lo <= 0.0 {
                    return Err(self.err(
                        v,
                        "tables.flux_range_vs",
                        format!("expected 0 < lo < hi Vs, got lo = {}", r.lo),
                    ));
                }
                r
            }
            None => DEFAULT_FLUX_RANGE,
        };
        let repair = self.choice(
            &t.repair,
            "tables.repair",
            &[
                ("none", Repair::None),
                ("smooth", Repair::Smooth),
                ("monotone", Repair::Monotone),
            ],
            Repair::None,
        )?;
        let dims = match &t.dims {
            None => None,
            Some(d) => {
                if !matches!(format, TableFormat::Mat | TableFormat::Json) {
                    return Err(self.err(
                        d,
                        "tables.dims",
                        "`dims` orders the dimensions of gridded arrays; it applies to format = \
                         \"mat\" or \"json\" only: remove it",
                    ));
                }
                let mut names = Vec::new();
                for item in d.get_ref() {
                    let n = item.get_ref().as_str();
                    if !["id", "iq", "theta"].contains(&n) {
                        return Err(self.err(
                            item,
                            "tables.dims",
                            format!("unknown dimension \"{n}\"; expected \"id\", \"iq\" and (for a 3-D map) \"theta\""),
                        ));
                    }
                    if names.iter().any(|x: &String| x == n) {
                        return Err(self.err(
                            item,
                            "tables.dims",
                            format!("\"{n}\" is listed twice"),
                        ));
                    }
                    names.push(n.to_string());
                }
                let want = if columns.theta.is_some() { 3 } else { 2 };
                if names.len() != want {
                    return Err(self.err(
                        d,
                        "tables.dims",
                        format!(
                            "expected {want} dimensions ({}), got {}",
                            if want == 3 {
                                "id, iq and theta in storage order"
                            } else {
                                "id and iq in storage order"
                            },
                            names.len()
                        ),
                    ));
                }
                Some(names)
            }
        };
        let line_of_opt = |v: &Option<S<f64>>| v.as_ref().map_or(0, |v| self.line_of(v));
        let tables = TableSource {
            file,
            format,
            point_column,
            columns,
            snap_current,
            snap_angle: snap_deg.to_radians(),
            duplicates,
            periodicity_tolerance,
        };
        let mut options = IngestOptions {
            currents,
            values,
            repair,
            torque_tolerance,
            flux_range,
            dims,
            grid_check: GridCheck::Error,
            lines: OptionLines {
                torque_tolerance: line_of_opt(&t.torque_tolerance_pct),
                flux_range: t.flux_range_vs.as_ref().map_or(0, |v| self.line_of(v)),
                id_range: 0,
                iq_range: 0,
            },
        };

        // [sampling], [inverter]
        let ts = self.num(
            &raw.sampling.period_s,
            "sampling.period_s",
            |x| x > 0.0 && x < 1.0,
            "a sampling period in seconds, > 0 and < 1 (e.g. 50e-6)",
        )?;
        let delay_samples = match &raw.sampling.delay_samples {
            None => 0,
            Some(v) => match *v.get_ref() {
                d @ (0 | 1) => d as u32,
                d => {
                    return Err(self.err(
                        v,
                        "sampling.delay_samples",
                        format!(
                            "expected 0 (the voltage applies at the sample it is computed from) or 1 (from the next sample, as on an MCU that computes during the period), got {d}"
                        ),
                    ))
                }
            },
        };
        let vdc = self.num(
            &raw.inverter.dc_link_v,
            "inverter.dc_link_v",
            |x| x > 0.0,
            "a DC-link voltage > 0 V",
        )?;
        let limit = self.choice(
            &raw.inverter.limit,
            "inverter.limit",
            &[("circle", VoltageLimit::Circle)],
            VoltageLimit::Circle,
        )?;
        let dead_time = match &raw.inverter.dead_time_s {
            Some(v) => self.num(
                v,
                "inverter.dead_time_s",
                |x| (0.0..0.25 * ts).contains(&x),
                "a dead time >= 0 s, under a quarter of sampling.period_s",
            )?,
            None => 0.0,
        };
        let dead_time_band = match &raw.inverter.dead_time_band_a {
            Some(v) => self.num(
                v,
                "inverter.dead_time_band_a",
                |x| x > 0.0,
                "a current band > 0 A",
            )?,
            None => 2.0,
        };

        // [ranges]
        let r = &raw.ranges;
        let id_range = self.range(&r.id_a, "ranges.id_a", "A")?;
        let iq_range = self.range(&r.iq_a, "ranges.iq_a", "A")?;
        let rpm = self.range(&r.speed_rpm, "ranges.speed_rpm", "mechanical rpm")?;
        let torque_range = self.range(&r.torque_nm, "ranges.torque_nm", "Nm")?;
        options.grid_check = self.choice(
            &r.grid_check,
            "ranges.grid_check",
            &[("error", GridCheck::Error), ("warn", GridCheck::Warn)],
            GridCheck::Error,
        )?;
        options.lines.id_range = self.line_of(&r.id_a);
        options.lines.iq_range = self.line_of(&r.iq_a);
        let rpm_to_el = pole_pairs as f64 * 2.0 * PI / 60.0;
        let ranges = Ranges {
            id: id_range,
            iq: iq_range,
            omega: Range {
                lo: rpm.lo * rpm_to_el,
                hi: rpm.hi * rpm_to_el,
            },
            torque: torque_range,
            current_step: match &raw.ranges.current_step_a {
                Some(v) => Some(self.num(
                    v,
                    "ranges.current_step_a",
                    |x| x > 0.0,
                    "a current change per sample in A, > 0",
                )?),
                None => None,
            },
            torque_step: match &raw.ranges.torque_step_nm {
                Some(v) => Some(self.num(
                    v,
                    "ranges.torque_step_nm",
                    |x| x > 0.0,
                    "a torque-command change per sample in Nm, > 0",
                )?),
                None => None,
            },
        };

        // [torque_controller]
        let torque_controller = match &raw.torque_controller {
            Some(tc) => {
                let kp = self.num(
                    &tc.kp_a_per_nm,
                    "torque_controller.kp_a_per_nm",
                    |x| x >= 0.0,
                    "a gain >= 0 A/Nm",
                )?;
                let ki = self.num(
                    &tc.ki_a_per_nm_s,
                    "torque_controller.ki_a_per_nm_s",
                    |x| x >= 0.0,
                    "a gain >= 0 A/(Nm s)",
                )?;
                let reference = self.current_reference(tc, &ranges)?;
                let id_ref = match &tc.id_ref_a {
                    _ if reference != CurrentReference::Constant => 0.0,
                    Some(v) => self.num(
                        v,
                        "torque_controller.id_ref_a",
                        |x| x >= id_range.lo && x <= id_range.hi,
                        &format!(
                            "a d-axis current inside ranges.id_a = [{}, {}] A",
                            id_range.lo, id_range.hi
                        ),
                    )?,
                    None if id_range.lo <= 0.0 && 0.0 <= id_range.hi => 0.0,
                    None => {
                        return Err(self.err(
                            &r.id_a,
                            "ranges.id_a",
                            format!(
                            "the default torque_controller.id_ref_a = 0 A is outside [{}, {}] A; \
                                 set id_ref_a or widen the range",
                            id_range.lo, id_range.hi
                        ),
                        ))
                    }
                };
                Some(TorqueController {
                    kp,
                    ki,
                    id_ref,
                    reference,
                    inversion: tc.inversion.as_ref().map(|b| *b.get_ref()).unwrap_or(true),
                })
            }
            None => None,
        };
        if let (Some(item), None) = (torque_item, &torque_controller) {
            return Err(self.err(
                item,
                "controller.emit",
                "\"torque-ripple\" is emitted but the [torque_controller] section is missing; add it \
                 (kp_a_per_nm, ki_a_per_nm_s, id_ref_a)",
            ));
        }

        // [current_controller]
        let current_controller = match &raw.current_controller {
            Some(cc) => {
                let gain = |v: &S<f64>, key: &str, unit: &str| {
                    self.num(
                        v,
                        &format!("current_controller.{key}"),
                        |x| x >= 0.0,
                        &format!("a gain >= 0 {unit}"),
                    )
                };
                Some(CurrentController {
                    feedforward: self.choice(
                        &cc.feedforward,
                        "current_controller.feedforward",
                        &[
                            ("flux-map", FeedForward::FluxMap),
                            ("inductance", FeedForward::Inductance),
                        ],
                        FeedForward::FluxMap,
                    )?,
                    compensation: match &cc.compensation {
                        Some(b) => *b.get_ref(),
                        None => true,
                    },
                    model_voltage: self.choice(
                        &cc.model_voltage,
                        "current_controller.model_voltage",
                        &[
                            ("model-based", ModelVoltage::ModelBased),
                            ("applied", ModelVoltage::Applied),
                        ],
                        ModelVoltage::ModelBased,
                    )?,
                    model_tracking: match &cc.model_tracking {
                        Some(v) => self.num(
                            v,
                            "current_controller.model_tracking",
                            |x| (0.0..=1.0).contains(&x),
                            "a fraction of the model's error per sample, 0 to 1",
                        )?,
                        None => 0.0,
                    },
                    kp_d: gain(&cc.kp_d_v_per_a, "kp_d_v_per_a", "V/A")?,
                    kp_q: gain(&cc.kp_q_v_per_a, "kp_q_v_per_a", "V/A")?,
                    ki_d: gain(&cc.ki_d_v_per_a_s, "ki_d_v_per_a_s", "V/(A s)")?,
                    ki_q: gain(&cc.ki_q_v_per_a_s, "ki_q_v_per_a_s", "V/(A s)")?,
                })
            }
            None => None,
        };
        if let (Some(item), None) = (current_item, &current_controller) {
            return Err(self.err(
                item,
                "controller.emit",
                "\"current\" is emitted but the [current_controller] section is missing; add it \
                 (kp_d_v_per_a, kp_q_v_per_a, ki_d_v_per_a_s, ki_q_v_per_a_s)",
            ));
        }

        let target = self.target(&raw.target)?;
        let budget = self.budget(raw.budget.as_ref(), &ranges, vdc)?;
        let model = self.model(raw.model.as_ref())?;
        let hls = match &raw.hls {
            Some(h) => Some(self.hls(h.get_ref())?),
            None => None,
        };
        let pwm = match &raw.pwm {
            Some(p) => {
                if let Some(l) = &raw.inverter.limit {
                    return Err(self.err(
                        l,
                        "inverter.limit",
                        "with [pwm] the modulator sets the voltage limit (the hexagon for modulation = \"svm\", the circle Vdc/2 for \"sine\"); remove `inverter.limit`",
                    ));
                }
                if !emit.current {
                    return Err(self.err(
                        &p.get_ref().timer_top,
                        "pwm.timer_top",
                        "[pwm] turns the current controller's voltage into compare values, but controller.emit has no \"current\"; add it or remove [pwm]",
                    ));
                }
                Some(self.pwm(p.get_ref())?)
            }
            None => None,
        };
        let sensors = match &raw.sensors {
            Some(x) => Some(self.sensors(x, &ranges, pole_pairs, ts, vdc)?),
            None => None,
        };

        let spec = Spec {
            path: self.path.to_path_buf(),
            name,
            prefix,
            emit,
            tables,
            pole_pairs,
            resistance,
            ts,
            delay_samples,
            vdc,
            limit,
            dead_time,
            dead_time_band,
            ranges,
            torque_controller,
            current_controller,
            target,
            budget,
            model,
            hls,
            sensors,
            pwm,
        };
        Ok((spec, options))
    }

    /// `torque_controller.current_reference` and the keys of `"mtpa"`.
    fn current_reference(&self, tc: &RawTorque, ranges: &Ranges) -> Result<CurrentReference> {
        let kind = self.choice(
            &tc.current_reference,
            "torque_controller.current_reference",
            &[("constant", false), ("mtpa", true)],
            false,
        )?;
        if !kind {
            let only = "applies to current_reference = \"mtpa\" only (the constant reference is id_ref_a): remove it or set current_reference = \"mtpa\"";
            if let Some(v) = &tc.current_max_a {
                return Err(self.err(
                    v,
                    "torque_controller.current_max_a",
                    format!("current_max_a {only}"),
                ));
            }
            if let Some(v) = &tc.voltage_margin_pct {
                return Err(self.err(
                    v,
                    "torque_controller.voltage_margin_pct",
                    format!("voltage_margin_pct {only}"),
                ));
            }
            return Ok(CurrentReference::Constant);
        }
        if let Some(v) = &tc.id_ref_a {
            return Err(self.err(
                v,
                "torque_controller.id_ref_a",
                "with current_reference = \"mtpa\" the d-axis current comes from the behavior model; id_ref_a is the constant reference's: remove it",
            ));
        }
        let reach = (-ranges.id.lo).min(ranges.iq.hi);
        let current_max = match &tc.current_max_a {
            Some(v) => self.num(
                v,
                "torque_controller.current_max_a",
                |x| x > 0.0 && x <= reach,
                &format!(
                    "a current magnitude > 0 A within the declared ranges (at most min(-ranges.id_a lo, ranges.iq_a hi) = {reach} A)"
                ),
            )?,
            None if reach > 0.0 => reach,
            None => {
                return Err(self.err(
                    tc.current_reference.as_ref().expect("the choice was given"),
                    "torque_controller.current_reference",
                    format!(
                        "the minimum-current reference needs negative d-axis and positive q-axis currents, but ranges.id_a starts at {} A and ranges.iq_a ends at {} A; widen the ranges",
                        ranges.id.lo, ranges.iq.hi
                    ),
                ))
            }
        };
        let voltage_margin = self.opt_num(
            &tc.voltage_margin_pct,
            5.0,
            "torque_controller.voltage_margin_pct",
            |x| (0.0..50.0).contains(&x),
            "a share of the voltage limit from 0 to under 50 %",
        )? / 100.0;
        Ok(CurrentReference::Mtpa(Mtpa {
            current_max,
            voltage_margin,
        }))
    }

    fn target(&self, raw: &S<RawTarget>) -> Result<Target> {
        let t = raw.get_ref();
        let known = profile_names().join(", ");
        let (name, word_bits, mul_64, hardware_divide, fpu) = match (&t.profile, &t.word_bits) {
            (Some(p), None) => {
                for (flag, key) in [
                    (&t.mul_64, "mul_64"),
                    (&t.hardware_divide, "hardware_divide"),
                    (&t.fpu, "fpu"),
                ] {
                    if let Some(f) = flag {
                        return Err(self.err(
                            f,
                            &format!("target.{key}"),
                            format!(
                                "`{key}` is set by the profile \"{}\"; remove it, or replace the \
                                 profile by `word_bits` for a generic target",
                                p.get_ref()
                            ),
                        ));
                    }
                }
                match profile(p.get_ref())? {
                    Some(pr) => (pr.name, pr.word_bits, pr.mul_64, pr.hardware_divide, pr.fpu),
                    None => {
                        return Err(self.err(
                            p,
                            "target.profile",
                            format!(
                                "unknown target profile \"{}\"; known profiles: {known}",
                                p.get_ref()
                            ),
                        ))
                    }
                }
            }
            (None, Some(w)) => {
                let wb = *w.get_ref();
                if wb != 16 && wb != 32 {
                    return Err(self.err(
                        w,
                        "target.word_bits",
                        format!("expected 16 or 32, got {wb}"),
                    ));
                }
                let flag = |f: &Option<S<bool>>| f.as_ref().is_some_and(|b| *b.get_ref());
                (
                    "generic".to_string(),
                    wb as u32,
                    flag(&t.mul_64),
                    flag(&t.hardware_divide),
                    flag(&t.fpu),
                )
            }
            (Some(_), Some(w)) => return Err(self.err(
                w,
                "target.word_bits",
                "`word_bits` conflicts with `profile` (the profile sets the word length); keep one",
            )),
            (None, None) => {
                return Err(self.err(
                    raw,
                    "target.profile",
                    format!(
                    "expected `profile = \"<name>\"` (one of {known}) or `word_bits = 16` or `32`"
                ),
                ))
            }
        };
        let table_bits = match &t.table_bits {
            Some(v) => {
                let tb = *v.get_ref();
                if !matches!(tb, 8 | 16 | 32) {
                    return Err(self.err(
                        v,
                        "target.table_bits",
                        format!("expected 8, 16 or 32, got {tb}"),
                    ));
                }
                if tb > word_bits as i64 {
                    return Err(self.err(
                        v,
                        "target.table_bits",
                        format!("table_bits = {tb} exceeds the target's word_bits = {word_bits}"),
                    ));
                }
                tb as u32
            }
            None => 16.min(word_bits),
        };
        let optimize = self.choice(
            &t.optimize,
            "target.optimize",
            &[("size", Optimize::Size), ("speed", Optimize::Speed)],
            Optimize::Size,
        )?;
        let table_bytes_max = match &t.table_bytes_max {
            Some(v) => {
                let b = *v.get_ref();
                if b <= 0 {
                    return Err(self.err(
                        v,
                        "target.table_bytes_max",
                        format!("expected a number of bytes > 0, got {b}"),
                    ));
                }
                Some(b as usize)
            }
            None => None,
        };
        let tables = self.choice(
            &t.tables,
            "target.tables",
            &[
                ("auto", TableForms::Auto),
                ("grid", TableForms::Grid),
                ("raw", TableForms::Raw),
            ],
            TableForms::Auto,
        )?;
        Ok(Target {
            name,
            word_bits,
            table_bits,
            mul_64,
            hardware_divide,
            fpu,
            optimize,
            table_bytes_max,
            tables,
        })
    }

    /// `[budget]`: each key > 0; the defaults scale with the declared ranges and the DC link.
    fn budget(&self, raw: Option<&RawBudget>, ranges: &Ranges, vdc: f64) -> Result<Budget> {
        let imax = ranges
            .id
            .lo
            .abs()
            .max(ranges.id.hi.abs())
            .max(ranges.iq.lo.abs())
            .max(ranges.iq.hi.abs());
        let tmax = ranges.torque.lo.abs().max(ranges.torque.hi.abs());
        let d = Budget::defaults(vdc / 3f64.sqrt(), imax, tmax);
        let Some(b) = raw else { return Ok(d) };
        let pos = |x: f64| x > 0.0;
        Ok(Budget {
            voltage_v: self.opt_num(
                &b.voltage_v,
                d.voltage_v,
                "budget.voltage_v",
                pos,
                "a voltage error in V, > 0",
            )?,
            torque_nm: self.opt_num(
                &b.torque_nm,
                d.torque_nm,
                "budget.torque_nm",
                pos,
                "a torque error in Nm, > 0",
            )?,
            current_a: self.opt_num(
                &b.current_a,
                d.current_a,
                "budget.current_a",
                pos,
                "a current error in A, > 0",
            )?,
            model_current_a: self.opt_num(
                &b.model_current_a,
                d.model_current_a,
                "budget.model_current_a",
                pos,
                "a current error in A per step, > 0",
            )?,
            tables: self.opt_num(
                &b.tables_percent,
                100.0 * d.tables,
                "budget.tables_percent",
                |x| x > 0.0 && x < 100.0,
                "a percentage of each table's largest |value|, > 0 and < 100",
            )? / 100.0,
        })
    }

    /// `[hls]`: the FPGA target of `--target hls`.
    /// `[sensors]`, checked against the declared ranges: the ADC must read the largest
    /// declared current, and the encoder's count difference per sample must stay below half
    /// a revolution at the largest declared speed (else the speed is ambiguous).
    fn sensors(
        &self,
        raw: &S<RawSensors>,
        ranges: &Ranges,
        pole_pairs: u32,
        ts: f64,
        vdc: f64,
    ) -> Result<Sensors> {
        let x = raw.get_ref();
        let int = |v: &S<i64>, key: &str, lo: i64, hi: i64, what: &str| -> Result<i64> {
            let n = *v.get_ref();
            if (lo..=hi).contains(&n) {
                Ok(n)
            } else {
                Err(self.err(
                    v,
                    key,
                    format!("expected {what} from {lo} to {hi}, got {n}"),
                ))
            }
        };
        let phases = match &x.current_phases {
            Some(v) => int(
                v,
                "sensors.current_phases",
                2,
                3,
                "a number of measured phases",
            )? as u32,
            None => 2,
        };
        let adc_bits = match &x.current_adc_bits {
            Some(v) => int(
                v,
                "sensors.current_adc_bits",
                8,
                16,
                "an ADC word length in bits",
            )? as u32,
            None => 12,
        };
        let adc_max = ((1u64 << adc_bits) - 1) as f64;
        let a_per_count = self.num(
            &x.current_a_per_count,
            "sensors.current_a_per_count",
            |g| g != 0.0 && g.abs() < 1e3,
            "A per ADC count, nonzero (negative for an inverting sensor), |gain| < 1000",
        )?;
        let offset_counts = self.opt_num(
            &x.current_offset_counts,
            (1u64 << (adc_bits - 1)) as f64,
            "sensors.current_offset_counts",
            |o| o > 0.0 && o < adc_max,
            &format!("the count that reads 0 A, strictly between 0 and {adc_max}"),
        )?;
        let encoder_counts = int(
            &x.encoder_counts,
            "sensors.encoder_counts",
            4,
            1 << 24,
            "encoder counts per mechanical revolution",
        )? as u32;
        let encoder_offset = match &x.encoder_offset_counts {
            Some(v) => int(
                v,
                "sensors.encoder_offset_counts",
                0,
                encoder_counts as i64 - 1,
                "the count where the electrical angle is 0",
            )? as u32,
            None => 0,
        };
        let speed_filter_s = self.num(
            &x.speed_filter_s,
            "sensors.speed_filter_s",
            |t| (0.0..=10.0).contains(&t),
            "a filter time constant in s, 0 (no filter) to 10",
        )?;
        let dc_link = match &x.dc_link_v_per_count {
            Some(g) => {
                let v_per_count = self.num(
                    g,
                    "sensors.dc_link_v_per_count",
                    |v| v > 0.0 && v < 1e3,
                    "V per DC-link ADC count, > 0 and < 1000",
                )?;
                let bits = match &x.dc_link_adc_bits {
                    Some(v) => int(
                        v,
                        "sensors.dc_link_adc_bits",
                        8,
                        16,
                        "an ADC word length in bits",
                    )? as u32,
                    None => adc_bits,
                };
                let max_v = v_per_count * ((1u64 << bits) - 1) as f64;
                if max_v < vdc {
                    return Err(self.err(
                        g,
                        "sensors.dc_link_v_per_count",
                        format!(
                            "the DC-link ADC reads at most {max_v:.4} V ({} counts of {v_per_count} V), below the nominal inverter.dc_link_v = {vdc} V; raise the gain",
                            (1u64 << bits) - 1
                        ),
                    ));
                }
                let min_v = self.opt_num(
                    &x.dc_link_min_v,
                    0.5 * vdc,
                    "sensors.dc_link_min_v",
                    |v| v > 0.0 && v < vdc,
                    &format!("the lowest bus voltage the controller works at, V, > 0 and below inverter.dc_link_v = {vdc}"),
                )?;
                if max_v / min_v > 64.0 {
                    return Err(self.err(
                        x.dc_link_min_v.as_ref().unwrap_or(g),
                        "sensors.dc_link_min_v",
                        format!("the bus may range from {min_v} V to the ADC's {max_v:.1} V, more than 64:1; raise dc_link_min_v"),
                    ));
                }
                Some(DcLinkSensor {
                    v_per_count,
                    adc_bits: bits,
                    min_v,
                    max_v,
                })
            }
            None => {
                let stray = [
                    (
                        "dc_link_adc_bits",
                        x.dc_link_adc_bits.as_ref().map(|v| v.span().start),
                    ),
                    (
                        "dc_link_min_v",
                        x.dc_link_min_v.as_ref().map(|v| v.span().start),
                    ),
                ];
                for (k, at) in stray {
                    if let Some(at) = at {
                        return Err(self.diag_at(
                            at,
                            &format!("sensors.{k}"),
                            "a DC-link measurement needs `dc_link_v_per_count` (without it the DC link is inverter.dc_link_v)".to_string(),
                        ));
                    }
                }
                None
            }
        };
        let s = Sensors {
            phases,
            adc_bits,
            a_per_count,
            offset_counts,
            encoder_counts,
            encoder_offset,
            speed_filter_s,
            dc_link,
        };
        let i_max = [ranges.id.lo, ranges.id.hi]
            .iter()
            .flat_map(|d| [ranges.iq.lo, ranges.iq.hi].map(|q| d.hypot(q)))
            .fold(0.0f64, f64::max);
        if s.full_scale_a() < i_max {
            return Err(self.err(
                &x.current_a_per_count,
                "sensors.current_a_per_count",
                format!(
                    "the ADC reads at most {:.4} A ({} counts of {} A from the offset {}), less than the {:.4} A phase current the declared ranges reach (ranges.id_a, ranges.iq_a); raise the gain or narrow the ranges",
                    s.full_scale_a(),
                    offset_counts.min(adc_max - offset_counts),
                    a_per_count.abs(),
                    offset_counts,
                    i_max
                ),
            ));
        }
        let w_max = ranges.omega.lo.abs().max(ranges.omega.hi.abs());
        let per_sample =
            w_max / pole_pairs as f64 * ts * encoder_counts as f64 / std::f64::consts::TAU;
        if per_sample >= encoder_counts as f64 / 4.0 {
            return Err(self.err(
                &x.encoder_counts,
                "sensors.encoder_counts",
                format!(
                    "at the largest declared speed the rotor moves {per_sample:.1} counts per sample, a quarter revolution or more: the speed from the count difference would be ambiguous (ranges.speed_rpm, sampling.period_s)"
                ),
            ));
        }
        Ok(s)
    }

    fn pwm(&self, p: &RawPwm) -> Result<Pwm> {
        let top = *p.timer_top.get_ref();
        if !(2..=1 << 20).contains(&top) {
            return Err(self.err(
                &p.timer_top,
                "pwm.timer_top",
                format!(
                    "expected the timer's auto-reload value from 2 to {}, got {top}",
                    1 << 20
                ),
            ));
        }
        let alignment = self.choice(
            &p.alignment,
            "pwm.alignment",
            &[("center", Alignment::Center), ("edge", Alignment::Edge)],
            Alignment::Center,
        )?;
        let modulation = self.choice(
            &p.modulation,
            "pwm.modulation",
            &[("svm", Modulation::Svm), ("sine", Modulation::Sine)],
            Modulation::Svm,
        )?;
        Ok(Pwm {
            timer_top: top as u32,
            alignment,
            modulation,
        })
    }

    fn hls(&self, h: &RawHls) -> Result<Hls> {
        let part = match &h.part {
            Some(v) => {
                let s = v.get_ref();
                let ok = !s.is_empty()
                    && s.len() <= 64
                    && s.chars()
                        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
                if !ok {
                    return Err(self.err(
                        v,
                        "hls.part",
                        "expected an FPGA part name of letters, digits, `-`, `_` and `.`, at most 64 characters (e.g. \"xczu7ev-ffvc1156-2-e\")",
                    ));
                }
                s.clone()
            }
            None => HLS_DEFAULT_PART.to_string(),
        };
        let clock_mhz = self.opt_num(
            &h.clock_mhz,
            100.0,
            "hls.clock_mhz",
            |x| x > 0.0 && x <= 1000.0,
            "a clock frequency in MHz, > 0 and <= 1000",
        )?;
        let setting = self.choice(
            &h.setting,
            "hls.setting",
            &[
                ("throughput", HlsSetting::Throughput),
                ("area", HlsSetting::Area),
            ],
            HlsSetting::Throughput,
        )?;
        let int = |v: &S<i64>, key: &str, max: i64, what: &str| -> Result<u32> {
            let x = *v.get_ref();
            if (1..=max).contains(&x) {
                Ok(x as u32)
            } else {
                Err(self.err(v, key, format!("expected {what} from 1 to {max}, got {x}")))
            }
        };
        let ii = match &h.ii {
            Some(v) => Some(int(
                v,
                "hls.ii",
                100_000,
                "an initiation interval in clock cycles",
            )?),
            None if setting == HlsSetting::Throughput => Some(1),
            None => None,
        };
        let multipliers_max = match (&h.multipliers_max, setting) {
            (Some(v), HlsSetting::Area) => Some(int(v, "hls.multipliers_max", 1024, "a number of multipliers")?),
            (Some(v), HlsSetting::Throughput) => {
                return Err(self.err(
                    v,
                    "hls.multipliers_max",
                    "`multipliers_max` limits the multipliers of setting = \"area\"; the throughput setting gives every product its own; set `setting = \"area\"` or remove the key",
                ))
            }
            (None, HlsSetting::Area) => Some(4),
            (None, HlsSetting::Throughput) => None,
        };
        Ok(Hls {
            part,
            clock_mhz,
            setting,
            ii,
            multipliers_max,
        })
    }

    /// `[model]`.
    fn model(&self, raw: Option<&RawModel>) -> Result<ModelSpec> {
        let d = ModelSpec::default();
        let Some(m) = raw else { return Ok(d) };
        Ok(ModelSpec {
            fit_tolerance: self.opt_num(
                &m.fit_tolerance_percent,
                100.0 * d.fit_tolerance,
                "model.fit_tolerance_percent",
                |x| (0.0..100.0).contains(&x),
                "a percentage of each quantity's largest |value|, >= 0 and < 100",
            )? / 100.0,
        })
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
