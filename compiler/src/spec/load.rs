//! Reading `pmsmc.toml`: TOML into raw serde structs (every key spanned), then checks and unit
//! conversion into [`Spec`]. Every error is a [`Diagnostic`] with the spec file, the 1-based
//! line and column of the offending key or value, and the dotted key.

use super::locate::{key_path_at, line_col};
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
    columns: RawColumns,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawColumns {
    id: S<RawColumn>,
    iq: S<RawColumn>,
    theta: Option<S<RawThetaColumn>>,
    psi_d: S<RawColumn>,
    psi_q: S<RawColumn>,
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
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInverter {
    dc_link_v: S<f64>,
    limit: Option<S<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRanges {
    id_a: S<Vec<f64>>,
    iq_a: S<Vec<f64>>,
    speed_rpm: S<Vec<f64>>,
    torque_nm: S<Vec<f64>>,
    current_step_a: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTorque {
    kp_a_per_nm: S<f64>,
    ki_a_per_nm_s: S<f64>,
    id_ref_a: Option<S<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCurrent {
    feedforward: Option<S<String>>,
    compensation: Option<S<bool>>,
    model_voltage: Option<S<String>>,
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
}

/// Read and check the spec file at `path`. Relative table paths are resolved against the
/// spec file's folder.
pub fn load(path: &Path) -> Result<Spec> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Diagnostic::input(format!("cannot read the spec file: {e}")).file(path))?;
    parse(&text, path)
}

/// Check the spec text `text` as if it had been read from `path` (used for error locations and
/// to resolve the table file; the spec file itself is not read).
pub fn parse(text: &str, path: &Path) -> Result<Spec> {
    let cx = Cx { src: text, path };
    // Syntax first, so that a deserialization error below is always about the schema.
    if let Err(e) = toml::from_str::<toml::Table>(text) {
        return Err(cx.syntax_error(&e));
    }
    let raw: RawSpec = toml::from_str(text).map_err(|e| cx.schema_error(&e))?;
    cx.check(raw)
}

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
    None
}

/// Units accepted per quantity, with the factor to SI.
const CURRENT_UNITS: &[(&str, f64)] = &[("A", 1.0), ("mA", 1e-3), ("kA", 1e3)];
const FLUX_UNITS: &[(&str, f64)] = &[("Vs", 1.0), ("mVs", 1e-3), ("Wb", 1.0), ("mWb", 1e-3)];
const TORQUE_UNITS: &[(&str, f64)] = &[("Nm", 1.0), ("kNm", 1e3)];
const ANGLE_UNITS: &[(&str, f64)] = &[("deg", PI / 180.0), ("rad", 1.0)];

fn list(items: &[&str]) -> String {
    items
        .iter()
        .map(|s| format!("\"{s}\""))
        .collect::<Vec<_>>()
        .join(", ")
}

impl Cx<'_> {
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

    fn check(&self, raw: RawSpec) -> Result<Spec> {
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
        };
        let mut torque_item: Option<&S<String>> = None;
        let mut current_item: Option<&S<String>> = None;
        for item in c.emit.get_ref() {
            let slot = match item.get_ref().as_str() {
                "torque-ripple" => (&mut emit.torque_ripple, &mut torque_item),
                "current" => (&mut emit.current, &mut current_item),
                other => {
                    return Err(self.err(
                        item,
                        "controller.emit",
                        format!(
                            "unknown controller \"{other}\"; expected \"torque-ripple\" and/or \"current\""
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
            &[("csv", TableFormat::Csv)],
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
        let cols = &t.columns;
        let id = self.column(&cols.id, "id", CURRENT_UNITS, "a current")?;
        let iq = self.column(&cols.iq, "iq", CURRENT_UNITS, "a current")?;
        let psi_d = self.column(&cols.psi_d, "psi_d", FLUX_UNITS, "a flux linkage")?;
        let psi_q = self.column(&cols.psi_q, "psi_q", FLUX_UNITS, "a flux linkage")?;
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
        let tables = TableSource {
            file,
            format,
            point_column,
            columns: Columns {
                id,
                iq,
                theta,
                theta_frame,
                theta_offset,
                psi_d,
                psi_q,
                torque,
            },
            snap_current,
            snap_angle: snap_deg.to_radians(),
            duplicates,
            periodicity_tolerance,
        };

        // [sampling], [inverter]
        let ts = self.num(
            &raw.sampling.period_s,
            "sampling.period_s",
            |x| x > 0.0 && x < 1.0,
            "a sampling period in seconds, > 0 and < 1 (e.g. 50e-6)",
        )?;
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

        // [ranges]
        let r = &raw.ranges;
        let id_range = self.range(&r.id_a, "ranges.id_a", "A")?;
        let iq_range = self.range(&r.iq_a, "ranges.iq_a", "A")?;
        let rpm = self.range(&r.speed_rpm, "ranges.speed_rpm", "mechanical rpm")?;
        let torque_range = self.range(&r.torque_nm, "ranges.torque_nm", "Nm")?;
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
                let id_ref = match &tc.id_ref_a {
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
                Some(TorqueController { kp, ki, id_ref })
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

        Ok(Spec {
            path: self.path.to_path_buf(),
            name,
            prefix,
            emit,
            tables,
            pole_pairs,
            resistance,
            ts,
            vdc,
            limit,
            ranges,
            torque_controller,
            current_controller,
            target,
            budget,
            model,
        })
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
        Ok(Target {
            name,
            word_bits,
            table_bits,
            mul_64,
            hardware_divide,
            fpu,
            optimize,
            table_bytes_max,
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
            voltage_v: self.opt_num(&b.voltage_v, d.voltage_v, "budget.voltage_v", pos, "a voltage error in V, > 0")?,
            torque_nm: self.opt_num(&b.torque_nm, d.torque_nm, "budget.torque_nm", pos, "a torque error in Nm, > 0")?,
            current_a: self.opt_num(&b.current_a, d.current_a, "budget.current_a", pos, "a current error in A, > 0")?,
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
