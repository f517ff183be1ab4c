//! The spec loader: the example spec loads and converts units; every kind of bad spec gives a
//! Diagnostic with the spec file, the line (and column) of the offending key or value, and the
//! dotted key. Variants of the example are written to a temporary folder; their table file
//! is the example CSV by absolute path.

use pmsmc::error::{Diagnostic, Kind};
use pmsmc::spec::{self, AngleFrame, DuplicateRule, FeedForward, Spec};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn example_path() -> PathBuf {
    root().join("examples/pm270l8/pmsmc.toml")
}

/// The example spec text with the table file given by absolute path.
fn base() -> String {
    let text = std::fs::read_to_string(example_path()).expect("example spec");
    let csv = root().join("examples/pm270l8/data/psidq_theta.csv");
    let csv = csv.to_string_lossy().replace('\\', "/");
    let out = text.replacen(
        "file = \"data/psidq_theta.csv\"",
        &format!("file = \"{csv}\""),
        1,
    );
    assert_ne!(out, text, "the example spec names data/psidq_theta.csv");
    out
}

fn write_spec(tag: &str, text: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "pmsmc-spec-{}-{}-{tag}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("pmsmc.toml");
    std::fs::write(&path, text).expect("write spec");
    path
}

fn load(tag: &str, text: &str) -> Result<Spec, Diagnostic> {
    let path = write_spec(tag, text);
    let out = spec::load(&path);
    remove_temp(&path);
    out
}

/// Remove the folder `write_spec` made (best effort).
fn remove_temp(file: &Path) {
    if let Some(dir) = file.parent() {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// 1-based line of the first line containing `needle`.
fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .map(|i| i + 1)
        .unwrap_or_else(|| panic!("`{needle}` not in the spec"))
}

/// 1-based column of `needle` in its first line.
fn col_of(text: &str, needle: &str) -> usize {
    let l = text.lines().find(|l| l.contains(needle)).expect("needle");
    l[..l.find(needle).expect("needle")].chars().count() + 1
}

/// Replace the whole line containing `needle` by `with` (may be empty or several lines).
fn replace_line(text: &str, needle: &str, with: &str) -> String {
    let mut found = false;
    let mut out = String::new();
    for l in text.lines() {
        if !found && l.contains(needle) {
            found = true;
            if !with.is_empty() {
                out.push_str(with);
                out.push('\n');
            }
        } else {
            out.push_str(l);
            out.push('\n');
        }
    }
    assert!(found, "`{needle}` not in the spec");
    out
}

/// Remove a whole section: its header line up to the next header.
fn remove_section(text: &str, header: &str) -> String {
    let mut out = String::new();
    let mut skipping = false;
    for l in text.lines() {
        if l.trim_start().starts_with('[') {
            skipping = l.trim_start().starts_with(header);
        }
        if !skipping {
            out.push_str(l);
            out.push('\n');
        }
    }
    out
}

/// Load `text`, expect an input error at `line` with `field`; return it for more checks.
fn expect(tag: &str, text: &str, line: usize, field: &str) -> Diagnostic {
    let path = write_spec(tag, text);
    let out = spec::load(&path);
    remove_temp(&path);
    match out {
        Ok(_) => panic!("{tag}: expected an error"),
        Err(d) => {
            assert_eq!(d.kind, Kind::Input, "{tag}: {d}");
            assert_eq!(d.file.as_deref(), Some(path.as_path()), "{tag}: {d}");
            assert_eq!(d.line, Some(line), "{tag}: {d}");
            assert_eq!(d.field.as_deref(), Some(field), "{tag}: {d}");
            assert!(d.column.is_some(), "{tag}: {d}");
            assert!(!d.message.contains('\n'), "{tag}: one-line message: {d}");
            d
        }
    }
}

#[test]
fn example_loads_in_si() {
    let s = spec::load(&example_path()).unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(s.prefix, "pm270");
    assert!(s.emit.torque_ripple && s.emit.current);
    assert_eq!(s.pole_pairs, 4);
    assert_eq!(s.ts, 50e-6);
    assert_eq!(s.vdc, 800.0);
    assert!((s.vmax() - 800.0 / 3f64.sqrt()).abs() < 1e-12);
    let w = 2500.0 * 4.0 * 2.0 * PI / 60.0;
    assert!((s.ranges.omega.hi - w).abs() < 1e-9 && (s.ranges.omega.lo + w).abs() < 1e-9);
    assert_eq!((s.ranges.id.lo, s.ranges.id.hi), (-250.0, 50.0));
    assert_eq!(
        s.tables.file,
        example_path()
            .parent()
            .expect("dir")
            .join("data/psidq_theta.csv")
    );
    assert_eq!(s.tables.point_column.as_deref(), Some("point"));
    assert_eq!(s.tables.duplicates, DuplicateRule::Last);
    assert!((s.tables.snap_angle - 0.05f64.to_radians()).abs() < 1e-15);
    assert_eq!(s.tables.snap_current, 0.05);
    assert_eq!(s.tables.periodicity_tolerance, 0.02);
    let c = &s.tables.columns;
    assert_eq!(c.id.name, "id_A");
    assert_eq!(c.id.to_si, 1.0);
    let text = std::fs::read_to_string(example_path()).expect("read");
    assert_eq!(c.id.spec_line, line_of(&text, "id = { name"));
    assert_eq!(c.theta.as_ref().map(|t| t.to_si), Some(PI / 180.0));
    assert_eq!(c.theta_frame, AngleFrame::Electrical);
    assert_eq!(c.theta_offset, 0.0);
    let cc = s.current_controller.expect("current controller");
    assert_eq!(cc.feedforward, FeedForward::FluxMap);
    assert!(cc.compensation);
    let tc = s.torque_controller.expect("torque controller");
    assert_eq!((tc.kp, tc.ki, tc.id_ref), (0.3, 20000.0, 0.0));
    let t = &s.target;
    // table_bits as written in the example (it is tuned there, not fixed here).
    let table_bits: u32 = text
        .lines()
        .find(|l| l.trim_start().starts_with("table_bits"))
        .and_then(|l| l.split('=').nth(1))
        .and_then(|v| v.split('#').next())
        .and_then(|v| v.trim().parse().ok())
        .expect("table_bits in the example");
    assert_eq!(
        (t.name.as_str(), t.word_bits, t.table_bits),
        ("cortex-m4", 32, table_bits)
    );
    assert!(t.mul_64 && t.hardware_divide && t.fpu);
    assert_eq!(s.inputs().len(), 2);
}

#[test]
fn defaults_units_and_generic_target() {
    let mut t = base();
    for key in [
        "format =",
        "point_column",
        "snap_tolerance_a",
        "snap_tolerance_deg",
        "duplicates",
        "periodicity_tolerance",
        "limit =",
        "feedforward",
        "compensation",
        "id_ref_a",
    ] {
        t = replace_line(&t, key, "");
    }
    t = replace_line(
        &t,
        "psi_d = {",
        "psi_d = { name = \"psi_d_Vs\", unit = \"mWb\" }",
    );
    t = replace_line(&t, "theta = {", "theta = { name = \"theta_mech_deg\", unit = \"rad\", frame = \"mechanical\", offset_deg = 150 }");
    t = replace_line(&t, "torque = {", "");
    t = replace_line(&t, "profile =", "word_bits = 16");
    t = replace_line(&t, "table_bits", "");
    let s = load("defaults", &t).unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(s.tables.point_column, None);
    assert_eq!(s.tables.snap_current, 0.05);
    assert_eq!(s.tables.duplicates, DuplicateRule::Error);
    assert_eq!(s.tables.periodicity_tolerance, 0.02);
    assert_eq!(s.tables.columns.psi_d.to_si, 1e-3);
    assert_eq!(s.tables.columns.torque, None);
    assert_eq!(s.tables.columns.theta_frame, AngleFrame::Mechanical);
    assert!((s.tables.columns.theta_offset - 150f64.to_radians()).abs() < 1e-15);
    assert_eq!(s.torque_controller.map(|t| t.id_ref), Some(0.0));
    let cc = s.current_controller.expect("cc");
    assert!(cc.compensation && cc.feedforward == FeedForward::FluxMap);
    let tg = &s.target;
    assert_eq!(
        (tg.name.as_str(), tg.word_bits, tg.table_bits),
        ("generic", 16, 16)
    );
    assert!(!tg.mul_64 && !tg.hardware_divide && !tg.fpu);
    // Emitting only the current controller needs no [torque_controller].
    let t2 = replace_line(
        &remove_section(&base(), "[torque_controller]"),
        "emit =",
        "emit = [\"current\"]",
    );
    let s = load("only-current", &t2).unwrap_or_else(|d| panic!("{d}"));
    assert!(!s.emit.torque_ripple && s.emit.current && s.torque_controller.is_none());
}

#[test]
fn profiles() {
    for (name, mul, div) in [
        ("cortex-m0", false, false),
        ("cortex-m4", true, true),
        ("host", true, true),
    ] {
        let t = replace_line(&base(), "profile =", &format!("profile = \"{name}\""));
        let s = load(name, &t).unwrap_or_else(|d| panic!("{d}"));
        assert_eq!(s.target.name, name);
        assert_eq!((s.target.mul_64, s.target.hardware_divide), (mul, div));
    }
    assert_eq!(
        spec::target_profile_names(),
        vec!["cortex-m0", "cortex-m4", "host"]
    );
}

#[test]
fn unknown_key() {
    let t = base().replacen(
        "[current_controller]\n",
        "[current_controller]\nkp_x = 1.0\n",
        1,
    );
    let d = expect(
        "unknown",
        &t,
        line_of(&t, "kp_x"),
        "current_controller.kp_x",
    );
    assert_eq!(d.column, Some(1));
    assert!(
        d.message.contains("unknown key `kp_x`") && d.message.contains("kp_d_v_per_a"),
        "{d}"
    );
    // In an inline table.
    let t = replace_line(
        &base(),
        "iq = {",
        "iq = { name = \"iq_A\", unit = \"A\", scale = 2 }",
    );
    let d = expect(
        "unknown-inline",
        &t,
        line_of(&t, "scale"),
        "tables.columns.iq.scale",
    );
    assert_eq!(d.column, Some(col_of(&t, "scale")));
    // frame is only for theta.
    let t = replace_line(
        &base(),
        "id = {",
        "id = { name = \"id_A\", unit = \"A\", frame = \"electrical\" }",
    );
    expect(
        "frame-on-id",
        &t,
        line_of(&t, "id = {"),
        "tables.columns.id.frame",
    );
    // An unknown section.
    let t = format!("{}\n[motor]\nx = 1\n", base());
    expect("unknown-section", &t, line_of(&t, "[motor]"), "motor");
}

#[test]
fn missing_key() {
    let t = replace_line(&base(), "kp_d_v_per_a", "");
    let d = expect(
        "missing",
        &t,
        line_of(&t, "[current_controller]"),
        "current_controller.kp_d_v_per_a",
    );
    assert!(
        d.message.contains("missing required key `kp_d_v_per_a`"),
        "{d}"
    );
    let t = replace_line(&base(), "iq = {", "iq = { name = \"iq_A\" }");
    expect(
        "missing-inline",
        &t,
        line_of(&t, "iq = {"),
        "tables.columns.iq.unit",
    );
    let t = replace_line(&base(), "psi_q = {", "");
    expect(
        "missing-column",
        &t,
        line_of(&t, "[tables.columns]"),
        "tables.columns.psi_q",
    );
    let t = remove_section(&base(), "[sampling]");
    let d = expect("missing-section", &t, 1, "sampling");
    assert!(d.message.contains("missing section [sampling]"), "{d}");
}

#[test]
fn wrong_type() {
    let t = replace_line(&base(), "period_s", "period_s = \"fast\"");
    let d = expect("type", &t, line_of(&t, "period_s"), "sampling.period_s");
    assert_eq!(d.column, Some(col_of(&t, "\"fast\"")));
    assert!(
        d.message.contains("wrong type") && d.message.contains("expected a number"),
        "{d}"
    );
    let t = replace_line(&base(), "pole_pairs", "pole_pairs = 4.5");
    let d = expect(
        "type-int",
        &t,
        line_of(&t, "pole_pairs"),
        "machine.pole_pairs",
    );
    assert!(d.message.contains("expected an integer"), "{d}");
    let t = replace_line(&base(), "iq = {", "iq = { name = \"iq_A\", unit = 3 }");
    expect(
        "type-inline",
        &t,
        line_of(&t, "iq = {"),
        "tables.columns.iq.unit",
    );
    let t = replace_line(&base(), "compensation", "compensation = \"yes\"");
    expect(
        "type-bool",
        &t,
        line_of(&t, "compensation"),
        "current_controller.compensation",
    );
    let t = replace_line(&base(), "id_a =", "id_a = [-250.0, \"50\"]");
    expect("type-array", &t, line_of(&t, "id_a ="), "ranges.id_a");
}

#[test]
fn impossible_values() {
    // (line to replace, replacement, field, part of the message, where the column points)
    let cases: &[(&str, &str, &str, &str, &str)] = &[
        (
            "period_s",
            "period_s = -50e-6",
            "sampling.period_s",
            "> 0 and < 1",
            "-50e-6",
        ),
        (
            "period_s",
            "period_s = 1.5",
            "sampling.period_s",
            "< 1",
            "1.5",
        ),
        (
            "pole_pairs",
            "pole_pairs = 0",
            "machine.pole_pairs",
            "from 1",
            "0",
        ),
        (
            "resistance_ohm",
            "resistance_ohm = -0.1",
            "machine.resistance_ohm",
            ">= 0",
            "-0.1",
        ),
        (
            "dc_link_v",
            "dc_link_v = 0.0",
            "inverter.dc_link_v",
            "> 0",
            "0.0",
        ),
        (
            "limit =",
            "limit = \"hexagon\"",
            "inverter.limit",
            "\"circle\"",
            "\"hexagon\"",
        ),
        (
            "id_a =",
            "id_a = [50.0, -250.0]",
            "ranges.id_a",
            "lo < hi",
            "[",
        ),
        (
            "speed_rpm",
            "speed_rpm = [100.0, 100.0]",
            "ranges.speed_rpm",
            "lo < hi",
            "[",
        ),
        (
            "torque_nm",
            "torque_nm = [1.0]",
            "ranges.torque_nm",
            "[lo, hi]",
            "[",
        ),
        (
            "psi_d = {",
            "psi_d = { name = \"psi_d_Vs\", unit = \"V\" }",
            "tables.columns.psi_d.unit",
            "\"Vs\", \"mVs\", \"Wb\", \"mWb\"",
            "\"V\"",
        ),
        (
            "theta = {",
            "theta = { name = \"theta_el_deg\", unit = \"grad\" }",
            "tables.columns.theta.unit",
            "\"deg\", \"rad\"",
            "\"grad\"",
        ),
        (
            "theta = {",
            "theta = { name = \"theta_el_deg\", unit = \"deg\", frame = \"magnetic\" }",
            "tables.columns.theta.frame",
            "\"electrical\", \"mechanical\"",
            "\"magnetic\"",
        ),
        (
            "id = {",
            "id = { name = \"\", unit = \"A\" }",
            "tables.columns.id.name",
            "non-empty",
            "\"\"",
        ),
        (
            "duplicates",
            "duplicates = \"maybe\"",
            "tables.duplicates",
            "\"first\", \"last\", \"mean\", \"agreeing\", \"error\"",
            "\"maybe\"",
        ),
        (
            "format =",
            "format = \"xlsx\"",
            "tables.format",
            "\"csv\"",
            "\"xlsx\"",
        ),
        (
            "snap_tolerance_a",
            "snap_tolerance_a = 0.0",
            "tables.snap_tolerance_a",
            "> 0",
            "0.0",
        ),
        (
            "periodicity_tolerance",
            "periodicity_tolerance = 2.0",
            "tables.periodicity_tolerance",
            "from 0 to 1",
            "2.0",
        ),
        (
            "table_bits",
            "table_bits = 12",
            "target.table_bits",
            "8, 16 or 32",
            "12",
        ),
        (
            "prefix",
            "prefix = \"int\"",
            "controller.prefix",
            "C/C++ keyword",
            "\"int\"",
        ),
        (
            "prefix",
            "prefix = \"fn\"",
            "controller.prefix",
            "Rust keyword",
            "\"fn\"",
        ),
        (
            "prefix",
            "prefix = \"9lives\"",
            "controller.prefix",
            "not a C identifier",
            "\"9lives\"",
        ),
        (
            "prefix",
            "prefix = \"pm-270\"",
            "controller.prefix",
            "not a C identifier",
            "\"pm-270\"",
        ),
        (
            "prefix",
            "prefix = \"__pm\"",
            "controller.prefix",
            "reserved",
            "\"__pm\"",
        ),
        (
            "name =",
            "name = \"\"",
            "controller.name",
            "non-empty",
            "\"\"",
        ),
        (
            "name =",
            "name = \"motor */ evil\"",
            "controller.name",
            "`*/`",
            "\"motor",
        ),
        (
            "emit =",
            "emit = []",
            "controller.emit",
            "at least one",
            "[]",
        ),
        (
            "emit =",
            "emit = [\"torque-ripple\", \"speed\"]",
            "controller.emit",
            "unknown controller \"speed\"",
            "\"speed\"",
        ),
        (
            "emit =",
            "emit = [\"current\", \"torque-ripple\", \"current\"]",
            "controller.emit",
            "twice",
            "\"current\"]",
        ),
        (
            "kp_a_per_nm",
            "kp_a_per_nm = -1.0",
            "torque_controller.kp_a_per_nm",
            ">= 0",
            "-1.0",
        ),
        (
            "ki_q_v_per_a_s",
            "ki_q_v_per_a_s = nan",
            "current_controller.ki_q_v_per_a_s",
            "got NaN",
            "nan",
        ),
        (
            "id_ref_a",
            "id_ref_a = 100.0",
            "torque_controller.id_ref_a",
            "inside ranges.id_a",
            "100.0",
        ),
    ];
    for (k, &(needle, with, field, msg, at)) in cases.iter().enumerate() {
        let t = replace_line(&base(), needle, with);
        let d = expect(&format!("impossible-{k}"), &t, line_of(&t, with), field);
        assert!(d.message.contains(msg), "case {with}: `{msg}` not in: {d}");
        let line = t.lines().find(|l| *l == with).expect("replaced line");
        let col = line[..line.find(at).expect("column needle")]
            .chars()
            .count()
            + 1;
        assert_eq!(d.column, Some(col), "case {with}: {d}");
    }
}

#[test]
fn cross_section_checks() {
    // torque-ripple emitted without [torque_controller]: points at the emit entry.
    let t = remove_section(&base(), "[torque_controller]");
    let d = expect("no-tc", &t, line_of(&t, "emit ="), "controller.emit");
    assert_eq!(d.column, Some(col_of(&t, "\"torque-ripple\"")));
    assert!(
        d.message.contains("[torque_controller] section is missing"),
        "{d}"
    );
    let t = remove_section(&base(), "[current_controller]");
    let d = expect("no-cc", &t, line_of(&t, "emit ="), "controller.emit");
    assert_eq!(d.column, Some(col_of(&t, "\"current\"")));
    // table_bits larger than word_bits.
    let t = replace_line(
        &replace_line(&base(), "profile =", "word_bits = 16"),
        "table_bits",
        "table_bits = 32",
    );
    let d = expect("bits", &t, line_of(&t, "table_bits"), "target.table_bits");
    assert!(d.message.contains("exceeds"), "{d}");
    // Default id_ref 0 outside the declared id range.
    let t = replace_line(
        &replace_line(&base(), "id_ref_a", ""),
        "id_a =",
        "id_a = [-250.0, -10.0]",
    );
    expect("idref-default", &t, line_of(&t, "id_a ="), "ranges.id_a");
    // profile and word_bits together; neither.
    let t = base().replacen("[target]\n", "[target]\nword_bits = 32\n", 1);
    expect("both", &t, line_of(&t, "word_bits"), "target.word_bits");
    let t = replace_line(&base(), "profile =", "");
    expect("neither", &t, line_of(&t, "[target]"), "target.profile");
    let t = base().replacen("[target]\n", "[target]\nmul_64 = false\n", 1);
    expect(
        "flag-with-profile",
        &t,
        line_of(&t, "mul_64"),
        "target.mul_64",
    );
    let t = replace_line(&base(), "profile =", "word_bits = 24");
    expect(
        "word-bits",
        &t,
        line_of(&t, "word_bits"),
        "target.word_bits",
    );
}

#[test]
fn unknown_profile() {
    let t = replace_line(&base(), "profile =", "profile = \"z80\"");
    let d = expect("profile", &t, line_of(&t, "profile ="), "target.profile");
    assert_eq!(d.column, Some(col_of(&t, "\"z80\"")));
    assert!(
        d.message.contains("z80") && d.message.contains("cortex-m0, cortex-m4, host"),
        "{d}"
    );
}

#[test]
fn missing_table_file() {
    let t = replace_line(&base(), "file =", "file = \"data/nope.csv\"");
    let d = expect("nofile", &t, line_of(&t, "file ="), "tables.file");
    assert_eq!(d.column, Some(col_of(&t, "\"data/nope.csv\"")));
    assert!(
        d.message.contains("not found") && d.message.contains("nope.csv"),
        "{d}"
    );
    // Relative paths resolve against the spec's folder: the temp folder has no data/.
    let text = std::fs::read_to_string(example_path()).expect("read");
    let d = load("relative", &text).expect_err("relative to the temp folder");
    assert_eq!(d.field.as_deref(), Some("tables.file"));
}

#[test]
fn syntax_error_and_unreadable_file() {
    let t = replace_line(&base(), "period_s", "period_s = = 1");
    let path = write_spec("syntax", &t);
    let d = spec::load(&path).expect_err("syntax");
    remove_temp(&path);
    assert_eq!(d.line, Some(line_of(&t, "period_s")), "{d}");
    assert!(d.message.starts_with("invalid TOML"), "{d}");
    assert!(!d.message.contains('\n'));
    let d = spec::load(Path::new("/nonexistent/pmsmc.toml")).expect_err("no file");
    assert_eq!(d.kind, Kind::Input);
    assert_eq!(
        d.file.as_deref(),
        Some(Path::new("/nonexistent/pmsmc.toml"))
    );
}

/// `examples/pm270l8/mtpa.toml`, the example at the minimum-current reference, with its
/// table file's path made absolute.
fn base_mtpa() -> String {
    let text =
        std::fs::read_to_string(root().join("examples/pm270l8/mtpa.toml")).expect("example spec");
    let csv = root().join("examples/pm270l8/data/psidq_theta.csv");
    text.replacen(
        "file = \"data/psidq_theta.csv\"",
        &format!("file = \"{}\"", csv.to_string_lossy().replace('\\', "/")),
        1,
    )
}

/// The keys of the minimum-current reference: each refused where it does not apply or out
/// of its range, located at its line.
#[test]
fn current_reference_keys() {
    let m = base_mtpa();
    let t = replace_line(&m, "current_max_a", "current_max_a = 250.0\nid_ref_a = 0.0");
    let d = expect(
        "mtpa-idref",
        &t,
        line_of(&t, "id_ref_a"),
        "torque_controller.id_ref_a",
    );
    assert!(d.message.contains("remove it"), "{d}");
    let t = replace_line(&m, "current_max_a", "current_max_a = 300.0");
    let d = expect(
        "mtpa-imax",
        &t,
        line_of(&t, "current_max_a"),
        "torque_controller.current_max_a",
    );
    assert!(d.message.contains("250"), "{d}");
    let t = replace_line(&m, "voltage_margin_pct", "voltage_margin_pct = 60.0");
    expect(
        "mtpa-margin",
        &t,
        line_of(&t, "voltage_margin_pct"),
        "torque_controller.voltage_margin_pct",
    );
    let t = replace_line(&m, "current_reference =", "current_reference = \"mtpv\"");
    expect(
        "mtpa-kind",
        &t,
        line_of(&t, "current_reference"),
        "torque_controller.current_reference",
    );
    // a key of "mtpa" with the constant reference
    let t = replace_line(&m, "current_reference =", "id_ref_a = 0.0");
    let d = expect(
        "constant-imax",
        &t,
        line_of(&t, "current_max_a"),
        "torque_controller.current_max_a",
    );
    assert!(d.message.contains("mtpa"), "{d}");
}

/// Every `key = value` of the example, inline-table entries and array elements included, is
/// in the spec's spans at the line and column the text has it (found here by reading the
/// lines, independently of the TOML parser).
#[test]
fn every_key_of_the_example_is_located() {
    let text = std::fs::read_to_string(example_path()).expect("read");
    let s = spec::load(&example_path()).unwrap_or_else(|d| panic!("{d}"));
    let at = |path: &str| {
        let p = s
            .spans
            .at(path)
            .unwrap_or_else(|| panic!("{path} not in the spans"));
        (p.line, p.column)
    };
    let mut section = String::new();
    let mut checked = 0;
    for (k, l) in text.lines().enumerate() {
        let line = k + 1;
        if l.starts_with('[') {
            section = l[1..l.find(']').expect("header")].to_string();
            assert_eq!(at(&section), (line, 1), "[{section}]");
            continue;
        }
        if l.starts_with('#') || !l.contains(" = ") {
            continue;
        }
        let eq = l.find(" = ").expect("key = value");
        let path = format!("{section}.{}", &l[..eq]);
        // Columns are 1-based; the value starts after " = ".
        assert_eq!(at(&path), (line, eq + 4), "{path}");
        checked += 1;
        let value = &l[eq + 3..];
        if value.starts_with('{') {
            // `{ name = "id_A", unit = "A" }`: each entry's value.
            let inner = &value[1..value.find('}').expect("inline table")];
            let mut from = eq + 4;
            for part in inner.split(',') {
                let (sub, _) = part.split_once(" = ").expect("entry");
                let sub = sub.trim();
                let col =
                    l[from..].find(&format!("{sub} = ")).expect("entry") + from + sub.len() + 4;
                assert_eq!(at(&format!("{path}.{sub}")), (line, col), "{path}.{sub}");
                from = col;
                checked += 1;
            }
        } else if value.starts_with('[') && value.contains('"') {
            // `["torque-ripple", "current", ...]`: each element.
            let list = &value[..value.find(']').expect("array") + 1];
            for (e, m) in list.match_indices('"').step_by(2).enumerate() {
                assert_eq!(
                    at(&format!("{path}[{e}]")),
                    (line, eq + 4 + m.0),
                    "{path}[{e}]"
                );
                checked += 1;
            }
        }
    }
    assert!(checked > 60, "only {checked} keys checked");
    // Keys the spec does not set have no place; a spec built in code has no spans.
    assert_eq!(s.spans.at("inverter.dead_time_band_a"), None);
    let d = s.diagnostic("sampling.period_s", "x");
    let (line, col) = at("sampling.period_s");
    assert_eq!((d.line, d.column), (Some(line), Some(col)));
    assert_eq!(d.field.as_deref(), Some("sampling.period_s"));
    assert_eq!(d.file.as_deref(), Some(example_path().as_path()));
}
