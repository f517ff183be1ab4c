//! CSV ingest against the real PM270L8 FEA file (examples/pm270l8/data/psidq_theta.csv) and
//! against broken copies of it, written to a temporary folder.
//!
//! Column numbers of the file (1-based): point 1, id_A 2, iq_A 3, theta_mech_deg 4,
//! theta_el_deg 5, ..., psi_d_Vs 12, psi_q_Vs 13, torque_Nm 14. Data line L is row L-1;
//! operating point P occupies lines 2 + 37 P ..= 38 + 37 P.

use pmsmc::error::{Diagnostic, Kind, Note};
use pmsmc::ingest::{fnv1a64, load_flux_map};
use pmsmc::model::FluxMap;
use pmsmc::spec::{AngleFrame, Column, DuplicateRule, TableSource};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn real_csv_path() -> PathBuf {
    root().join("examples/pm270l8/data/psidq_theta.csv")
}

fn real_csv() -> String {
    std::fs::read_to_string(real_csv_path()).expect("the example CSV is readable")
}

/// The table source of the example spec (so the test follows the shipped mapping).
fn example_source() -> TableSource {
    let spec = pmsmc::spec::load(&root().join("examples/pm270l8/pmsmc.toml"))
        .unwrap_or_else(|d| panic!("example spec: {d}"));
    spec.tables
}

/// A unique temporary file with `text`.
fn temp_file(tag: &str, text: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "pmsmc-ingest-{}-{}-{tag}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("table.csv");
    std::fs::write(&path, text).expect("write temp csv");
    path
}

fn load_real() -> (FluxMap, Vec<Note>) {
    load_flux_map(&example_source(), 4).unwrap_or_else(|d| panic!("real file: {d}"))
}

/// Load `text` with the example mapping, adjusted by `edit`.
fn load_text(
    tag: &str,
    text: &str,
    edit: impl FnOnce(&mut TableSource),
) -> Result<(FluxMap, Vec<Note>), Diagnostic> {
    let mut src = example_source();
    src.file = temp_file(tag, text);
    edit(&mut src);
    let out = load_flux_map(&src, 4);
    remove_temp(&src.file);
    out
}

/// Remove the folder `temp_file` made (best effort).
fn remove_temp(file: &Path) {
    if let Some(dir) = file.parent() {
        let _ = std::fs::remove_dir_all(dir);
    }
}

fn expect_err(tag: &str, text: &str, edit: impl FnOnce(&mut TableSource)) -> (Diagnostic, PathBuf) {
    let mut src = example_source();
    src.file = temp_file(tag, text);
    let file = src.file.clone();
    edit(&mut src);
    let out = load_flux_map(&src, 4);
    remove_temp(&file);
    match out {
        Ok(_) => panic!("{tag}: expected an error"),
        Err(d) => {
            assert_eq!(d.kind, Kind::Input, "{tag}: {d}");
            assert_eq!(d.file.as_deref(), Some(file.as_path()), "{tag}: {d}");
            (d, file)
        }
    }
}

/// The file's lines, to edit by 1-based line number.
fn lines(text: &str) -> Vec<String> {
    text.lines().map(str::to_string).collect()
}

fn join(lines: &[String]) -> String {
    let mut s = lines.join("\n");
    s.push('\n');
    s
}

/// Replace field `col` (1-based) of 1-based line `line`.
fn set_field(text: &str, line: usize, col: usize, value: &str) -> String {
    let mut ls = lines(text);
    let mut fields: Vec<String> = ls[line - 1].split(',').map(str::to_string).collect();
    fields[col - 1] = value.to_string();
    ls[line - 1] = fields.join(",");
    join(&ls)
}

fn field(text: &str, line: usize, col: usize) -> f64 {
    lines(text)[line - 1]
        .split(',')
        .nth(col - 1)
        .and_then(|s| s.parse().ok())
        .expect("numeric field")
}

/// Amplitude of electrical harmonic `h` of a series sampled uniformly over one period.
fn harmonic(xs: &[f64], h: usize) -> f64 {
    let n = xs.len() as f64;
    let (mut re, mut im) = (0.0, 0.0);
    for (k, x) in xs.iter().enumerate() {
        let a = 2.0 * PI * (h * k) as f64 / n;
        re += x * a.cos();
        im -= x * a.sin();
    }
    2.0 * (re * re + im * im).sqrt() / n
}

fn torque_series(map: &FluxMap, a: usize, b: usize) -> Vec<f64> {
    let t = map.torque.as_ref().expect("torque column");
    (0..map.theta.len).map(|c| t.at(a, b, c)).collect()
}

#[test]
fn real_file_grid() {
    let (map, _) = load_real();
    assert_eq!((map.id.len, map.iq.len, map.theta.len), (6, 6, 36));
    // Snapped exactly to the nominal grid of the README.
    assert_eq!(
        (map.id.start, map.id.step, map.id.end()),
        (-200.0, 40.0, 0.0)
    );
    assert_eq!(
        (map.iq.start, map.iq.step, map.iq.end()),
        (0.0, 40.0, 200.0)
    );
    // Exactly +0 (not -0 from rounding -0.009), so reports print "0".
    assert!(map.iq.start.is_sign_positive() && map.id.end().is_sign_positive());
    assert!(map.theta.offset.is_sign_positive());
    assert_eq!(map.id.unit, "A");
    assert_eq!(map.id.name, "id");
    assert_eq!(map.iq.name, "iq");
    // theta_el starts at 149.998 and wraps; the smallest wrapped node, 359.998 ~ 360, is 0.
    assert_eq!(map.theta.offset, 0.0);
    assert_eq!(map.psi_d.dims, [6, 6, 36]);
    assert_eq!(map.psi_d.data.len(), 6 * 6 * 36);
    assert_eq!(map.source.rows, 1369);
    let bytes = std::fs::read(real_csv_path()).expect("read");
    assert_eq!(map.source.fnv64, fnv1a64(&bytes));
    assert_eq!(map.source.file, example_source().file);
}

#[test]
fn real_file_values_land_on_their_nodes() {
    let (map, _) = load_real();
    let text = real_csv();
    // Line 50: point 1 (id = -200, iq = 0), theta_el 259.998 -> node 26 (260 deg).
    assert_eq!(map.psi_d.at(0, 0, 26), field(&text, 50, 12));
    assert_eq!(map.psi_q.at(0, 0, 26), field(&text, 50, 13));
    // Line 224: point 6 (id = -200, iq = 200), first row, 149.998 deg -> node 15.
    let t = map.torque.as_ref().expect("torque");
    assert_eq!(t.at(0, 5, 15), field(&text, 224, 14));
    // Wrapped rows: line 224 + 22 is 9.998 deg -> node 1.
    assert_eq!(t.at(0, 5, 1), field(&text, 246, 14));
    assert_eq!(t.at(0, 5, 0), field(&text, 245, 14));
}

/// README: mean torque = 1.5 p (psi_d iq - psi_q id) holds within 0.6 % against the FEA torque.
/// Near zero torque (iq = 0, where the mean is only the cogging residue and the identity gives
/// about 0) a relative bound is meaningless, so the bound has an absolute floor of 1 % of the
/// largest torque in the map.
#[test]
fn real_file_mean_torque_identity() {
    let (map, _) = load_real();
    let t = map.torque.as_ref().expect("torque");
    let t_max = t.max_abs();
    let n = map.theta.len as f64;
    let mut worst_rel: f64 = 0.0;
    for a in 0..map.id.len {
        for b in 0..map.iq.len {
            let (id, iq) = (map.id.node(a), map.iq.node(b));
            let mean = |f: &dyn Fn(usize) -> f64| (0..map.theta.len).map(f).sum::<f64>() / n;
            let t_mean = mean(&|c| t.at(a, b, c));
            let pd = mean(&|c| map.psi_d.at(a, b, c));
            let pq = mean(&|c| map.psi_q.at(a, b, c));
            let ident = 1.5 * 4.0 * (pd * iq - pq * id);
            let err = (t_mean - ident).abs();
            let bound = (0.006 * t_mean.abs()).max(0.01 * t_max);
            assert!(
                err <= bound,
                "id = {id}, iq = {iq}: mean torque {t_mean:.3} Nm vs identity {ident:.3} Nm"
            );
            if t_mean.abs() > 0.01 * t_max {
                worst_rel = worst_rel.max(err / t_mean.abs());
            }
        }
    }
    assert!(worst_rel <= 0.006, "worst relative error {worst_rel}");
}

#[test]
fn real_file_readme_figures() {
    let (map, _) = load_real();
    // id = -200 (node 0), iq = 200 (node 5).
    let ts = torque_series(&map, 0, 5);
    let mean = ts.iter().sum::<f64>() / ts.len() as f64;
    assert!((mean - 403.0).abs() < 2.0, "mean torque {mean}");
    let h12 = harmonic(&ts, 12);
    assert!((h12 - 28.0).abs() < 0.5, "12th harmonic {h12}");
    let h6 = harmonic(&ts, 6);
    assert!((h6 - 11.7).abs() < 0.5, "6th harmonic {h6}");
    // id = 0 (node 5), iq = 200: about 176 Nm, 4.3 Nm (6th), 13.4 Nm (12th).
    let ts = torque_series(&map, 5, 5);
    let mean = ts.iter().sum::<f64>() / ts.len() as f64;
    assert!((mean - 176.0).abs() < 1.5, "mean torque {mean}");
    assert!((harmonic(&ts, 6) - 4.3).abs() < 0.3);
    assert!((harmonic(&ts, 12) - 13.4).abs() < 0.4);
    // No load (the grid run kept by duplicates = "last"): cogging about 0.64 Nm at the 12th.
    let h = harmonic(&torque_series(&map, 5, 0), 12);
    assert!((h - 0.64).abs() < 0.1, "cogging {h}");
}

#[test]
fn real_file_notes() {
    let (_, notes) = load_real();
    let text: Vec<String> = notes.iter().map(|n| n.to_string()).collect();
    let all = text.join("\n");
    let dup = notes
        .iter()
        .find(|n| n.message.contains("appears twice"))
        .unwrap_or_else(|| panic!("no duplicate note in:\n{all}"));
    assert!(dup.message.contains("id = 0 A, iq = 0 A"), "{all}");
    assert!(dup.message.contains("point 0 (lines 2-38)"), "{all}");
    assert!(dup.message.contains("point 31 (lines 1149-1185)"), "{all}");
    assert!(
        dup.message.contains("psi_d") && dup.message.contains("torque"),
        "{all}"
    );
    assert!(dup.message.contains("kept the last"), "{all}");
    assert_eq!(dup.line, Some(1149));
    let rep = notes
        .iter()
        .find(|n| n.message.contains("dropped the repeated last position"))
        .unwrap_or_else(|| panic!("no periodicity note in:\n{all}"));
    assert!(rep.message.contains("of 37 operating points"), "{all}");
    assert_eq!(rep.line, Some(38));
    assert!(
        notes
            .iter()
            .any(|n| n.message.contains("snapped") && n.message.contains("id")),
        "{all}"
    );
    assert!(notes
        .iter()
        .all(|n| n.file.as_deref() == Some(real_csv_path().as_path())));
}

#[test]
fn duplicate_rules_first_last_mean() {
    let text = real_csv();
    // (id, iq) = (0, 0) is node (5, 0); 149.998 deg is node 15.
    let t0 = field(&text, 2, 14); // point 0
    let t31 = field(&text, 1149, 14); // point 31
    assert_ne!(t0, t31);
    let get = |rule| {
        let (m, notes) = load_text("rules", &text, |s| s.duplicates = rule).expect("loads");
        assert!(notes.iter().any(|n| n.message.contains("appears twice")));
        m.torque.expect("torque").at(5, 0, 15)
    };
    assert_eq!(get(DuplicateRule::First), t0);
    assert_eq!(get(DuplicateRule::Last), t31);
    assert!((get(DuplicateRule::Mean) - 0.5 * (t0 + t31)).abs() < 1e-12);
}

#[test]
fn mechanical_frame_gives_the_same_map() {
    let (elec, _) = load_real();
    let mut src = example_source();
    src.columns.theta = Some(Column {
        name: "theta_mech_deg".into(),
        unit: "deg".into(),
        to_si: PI / 180.0,
        spec_line: 0,
    });
    src.columns.theta_frame = AngleFrame::Mechanical;
    src.columns.theta_offset = 150f64.to_radians();
    let (mech, _) = load_flux_map(&src, 4).unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(mech.theta, elec.theta);
    assert_eq!(mech.psi_d, elec.psi_d);
    assert_eq!(mech.torque, elec.torque);
}

#[test]
fn two_d_map_without_theta() {
    // One row per operating point: the theta_mech = 0 row of points 1..=36.
    let text = real_csv();
    let ls = lines(&text);
    let mut kept = vec![ls[0].clone()];
    for p in 1..=36 {
        kept.push(ls[1 + 37 * p].clone());
    }
    // One position's torque is not the mean over the period: without a torque column the
    // torque is derived (the torque identity holds only for the mean).
    let src_edit = |s: &mut TableSource| {
        s.columns.theta = None;
        s.point_column = None;
        s.columns.torque = None;
    };
    let (map, _) = load_text("twod", &join(&kept), src_edit).unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(map.theta.len, 1);
    assert_eq!(map.theta.offset, 0.0);
    assert_eq!(map.psi_d.dims, [6, 6, 1]);
    // Point 6 (id = -200, iq = 200) is node (0, 5).
    assert_eq!(map.psi_q.at(0, 5, 0), field(&text, 2 + 37 * 6, 13));
    assert_eq!(map.source.rows, 36);
}

#[test]
fn units_are_converted() {
    // The flux columns written in mVs and declared so give the same map as in Vs.
    let (base, _) = load_real();
    let text = real_csv();
    let mut ls = lines(&text);
    for l in ls.iter_mut().skip(1) {
        let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
        for k in [11, 12] {
            let v: f64 = f[k].parse().expect("number");
            f[k] = format!("{}", v * 1e3);
        }
        *l = f.join(",");
    }
    let (milli, _) = load_text("units", &join(&ls), |s| {
        s.columns.psi_d.to_si = 1e-3;
        s.columns.psi_d.unit = "mVs".into();
        s.columns.psi_q.to_si = 1e-3;
        s.columns.psi_q.unit = "mVs".into();
    })
    .unwrap_or_else(|d| panic!("{d}"));
    let (x, y) = (base.psi_d.at(2, 3, 4), milli.psi_d.at(2, 3, 4));
    assert!((y - x).abs() < 1e-15, "{x} {y}");
    // Declared mVs while the file is in Vs: the torque identity is off by 1000 at every node.
    let (d, _) = expect_err("units-wrong", &text, |s| {
        s.columns.psi_d.to_si = 1e-3;
        s.columns.psi_q.to_si = 1e-3;
    });
    assert!(
        d.message.contains("times the identity at every node"),
        "{d}"
    );
}

// ----- bad input -----

#[test]
fn nan_value() {
    let text = set_field(&real_csv(), 100, 13, "NaN");
    let (d, _) = expect_err("nan", &text, |_| {});
    assert_eq!((d.line, d.column), (Some(100), Some(13)), "{d}");
    assert_eq!(d.field.as_deref(), Some("psi_q_Vs"));
    assert!(d.message.contains("NaN"), "{d}");
}

#[test]
fn infinite_value() {
    let text = set_field(&real_csv(), 101, 12, "-inf");
    let (d, _) = expect_err("inf", &text, |_| {});
    assert_eq!((d.line, d.column), (Some(101), Some(12)), "{d}");
    assert!(d.message.contains("infinite"), "{d}");
}

#[test]
fn unparsable_value() {
    let text = set_field(&real_csv(), 200, 14, "12.3x");
    let (d, _) = expect_err("parse", &text, |_| {});
    assert_eq!((d.line, d.column), (Some(200), Some(14)), "{d}");
    assert_eq!(d.field.as_deref(), Some("torque_Nm"));
    assert!(d.message.contains("12.3x"), "{d}");
}

#[test]
fn wrong_field_count() {
    let mut ls = lines(&real_csv());
    ls[300 - 1].push_str(",1.0");
    let (d, _) = expect_err("fields", &join(&ls), |_| {});
    assert_eq!(d.line, Some(300), "{d}");
    assert!(
        d.message.contains("15 fields") && d.message.contains("14"),
        "{d}"
    );
}

#[test]
fn missing_grid_node() {
    // Delete line 50 (point 1: id = -200, iq = 0, theta_el 259.998). The next row moves up to
    // line 50, where the missing node was expected.
    let mut ls = lines(&real_csv());
    ls.remove(50 - 1);
    let (d, _) = expect_err("missing", &join(&ls), |_| {});
    assert_eq!((d.line, d.column), (Some(50), Some(5)), "{d}");
    assert!(d.message.contains("missing grid node"), "{d}");
    assert!(
        d.message.contains("id = -200 A, iq = 0 A, theta = 260 deg"),
        "{d}"
    );
}

#[test]
fn missing_operating_point() {
    // Remove point 8 (id = -160, iq = 40) entirely: lines 298..=334.
    let ls = lines(&real_csv());
    let kept: Vec<String> = ls
        .iter()
        .enumerate()
        .filter(|(i, _)| !(297..=333).contains(i))
        .map(|(_, l)| l.clone())
        .collect();
    let (d, _) = expect_err("nopoint", &join(&kept), |_| {});
    assert!(
        d.message
            .contains("missing grid node id = -160 A, iq = 40 A"),
        "{d}"
    );
}

#[test]
fn non_monotonic_angle() {
    // Swap lines 4 and 5 (169.998 and 179.998 deg of point 0).
    let mut ls = lines(&real_csv());
    ls.swap(3, 4);
    let (d, _) = expect_err("swap", &join(&ls), |_| {});
    assert_eq!((d.line, d.column), (Some(5), Some(5)), "{d}");
    assert_eq!(d.field.as_deref(), Some("theta_el_deg"));
    assert!(d.message.contains("non-monotonic angle"), "{d}");
}

#[test]
fn more_than_one_period() {
    // Point 1 continues for a second period: its rows 2..=37 again, angles + 360.
    let ls = lines(&real_csv());
    let mut out: Vec<String> = ls[..76 - 1].to_vec(); // through line 75 (end of point 1)
    for l in &ls[40 - 1..75] {
        let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
        let th: f64 = f[4].parse().expect("angle");
        f[4] = format!("{:.3}", th + 360.0);
        out.push(f.join(","));
    }
    out.extend_from_slice(&ls[75..]);
    let (d, _) = expect_err("twoperiods", &join(&out), |_| {});
    assert_eq!(d.line, Some(76), "{d}");
    assert!(d.message.contains("more than one electrical period"), "{d}");
}

#[test]
fn unknown_column() {
    let (d, file) = expect_err("column", &real_csv(), |s| {
        s.columns.psi_d.name = "psi_dd_Vs".into()
    });
    assert_eq!(d.file.as_deref(), Some(file.as_path()));
    assert_eq!(d.line, Some(1), "{d}");
    assert_eq!(d.field.as_deref(), Some("tables.columns.psi_d"));
    assert!(d.message.contains("\"psi_dd_Vs\""), "{d}");
    assert!(
        d.message
            .contains("point, id_A, iq_A, theta_mech_deg, theta_el_deg"),
        "{d}"
    );
}

#[test]
fn unknown_point_column() {
    let (d, _) = expect_err("pointcol", &real_csv(), |s| {
        s.point_column = Some("run".into())
    });
    assert_eq!(d.line, Some(1), "{d}");
    assert_eq!(d.field.as_deref(), Some("tables.point_column"));
}

#[test]
fn empty_file() {
    let (d, _) = expect_err("empty", "", |_| {});
    assert_eq!(d.line, Some(1), "{d}");
    assert!(d.message.contains("empty"), "{d}");
}

#[test]
fn header_only() {
    let text = format!("{}\n", lines(&real_csv())[0]);
    let (d, _) = expect_err("header", &text, |_| {});
    assert_eq!(d.line, Some(1), "{d}");
    assert!(d.message.contains("no data rows"), "{d}");
}

#[test]
fn non_uniform_axis() {
    // Move the id = -160 A points (7..=12, lines 261..=482) to -150 A.
    let ls = lines(&real_csv());
    let out: Vec<String> = ls
        .iter()
        .map(|l| {
            let mut f: Vec<String> = l.split(',').map(str::to_string).collect();
            if f.len() > 1 && f[1].starts_with("-160.") {
                f[1] = f[1].replacen("-160.", "-150.", 1);
            }
            f.join(",")
        })
        .collect();
    let (d, _) = expect_err("uniform", &join(&out), |_| {});
    assert_eq!((d.line, d.column), (Some(2 + 37 * 7), Some(2)), "{d}");
    assert_eq!(d.field.as_deref(), Some("id_A"));
    assert!(d.message.contains("axis id is not uniform"), "{d}");
    assert!(d.message.contains("-150"), "{d}");
}

#[test]
fn value_outside_snap_tolerance() {
    // One row of point 2 (id = -200, iq = 40) with iq = 40.08 A: it clusters with the other
    // iq = 40 values (within twice the tolerance of 39.991) but is 0.08 A from the node 40.
    let text = set_field(&real_csv(), 80, 3, "40.08");
    let (d, _) = expect_err("snap", &text, |_| {});
    assert_eq!((d.line, d.column), (Some(80), Some(3)), "{d}");
    assert!(d.message.contains("snap tolerance"), "{d}");
}

#[test]
fn duplicate_with_rule_error() {
    let (d, _) = expect_err("dup", &real_csv(), |s| s.duplicates = DuplicateRule::Error);
    assert_eq!(d.line, Some(1149), "{d}");
    assert_eq!(d.field.as_deref(), Some("tables.duplicates"));
    assert!(
        d.message.contains("id = 0 A, iq = 0 A appears twice"),
        "{d}"
    );
    assert!(
        d.message.contains("lines 2-38") && d.message.contains("lines 1149-1185"),
        "{d}"
    );
}

#[test]
fn periodicity_mismatch() {
    // The repeated last row of point 6 (line 260) gets 50 Nm more torque (> 2 % of ~420 Nm).
    let text = real_csv();
    let t = field(&text, 260, 14);
    let text = set_field(&text, 260, 14, &format!("{}", t + 50.0));
    let (d, _) = expect_err("period", &text, |_| {});
    assert_eq!((d.line, d.column), (Some(260), Some(14)), "{d}");
    assert_eq!(d.field.as_deref(), Some("torque_Nm"));
    assert!(d.message.contains("periodicity mismatch"), "{d}");
    assert!(d.message.contains("line 224"), "{d}");
    // Within tolerance it loads and the row is dropped.
    let text = set_field(&real_csv(), 260, 14, &format!("{}", t + 5.0));
    assert!(load_text("period-ok", &text, |_| {}).is_ok());
}

#[test]
fn missing_file_is_an_input_error() {
    let mut src = example_source();
    src.file = std::env::temp_dir().join("pmsmc-ingest-no-such-file.csv");
    let d = load_flux_map(&src, 4).expect_err("missing file");
    assert_eq!(d.kind, Kind::Input);
    assert_eq!(d.file.as_deref(), Some(src.file.as_path()));
}

#[test]
fn angle_off_the_grid() {
    // Line 10 (point 0, 229.998 deg) moved to 231.5 deg: still increasing, but off the grid.
    let text = set_field(&real_csv(), 10, 5, "231.5");
    let (d, _) = expect_err("offgrid", &text, |_| {});
    assert_eq!((d.line, d.column), (Some(10), Some(5)), "{d}");
    assert!(
        d.message.contains("231.5 deg is not on the angle grid"),
        "{d}"
    );
    assert!(d.message.contains("36 positions, step 10 deg"), "{d}");
}

/// Odd small files never panic: each gives a result or a located input error.
#[test]
fn odd_inputs_do_not_panic() {
    let header = lines(&real_csv())[0].clone();
    let row = |p: &str, id: &str, iq: &str, th: &str, v: &str| {
        format!("{p},{id},{iq},0,{th},0,0,0,0,0,0,{v},{v},{v}")
    };
    let cases = [
        vec![row("0", "0", "0", "0", "1")],
        vec![
            row("0", "0", "0", "0", "1"),
            row("1", "1e300", "-1e300", "1e300", "1e300"),
        ],
        vec![
            row("0", "-1e308", "0", "0", "1"),
            row("1", "1e308", "0", "0", "1"),
        ],
        vec![
            row("0", "0", "0", "1e25", "1"),
            row("0", "0", "0", "1e25", "1"),
            row("1", "40", "40", "-1e25", "1"),
        ],
        vec![
            row("0", "0", "0", "0", "1"),
            row("0", "40", "0", "10", "1"),
            row("0", "0", "40", "20", "1"),
            row("0", "40", "40", "30", "1"),
        ],
        vec![
            row("0", "0", "0", "0", "1"),
            row("0", "0", "0", "180", "1"),
            row("1", "40", "0", "0", "1"),
            row("1", "40", "0", "180", "1"),
            row("2", "0", "40", "0", "1"),
            row("2", "0", "40", "180", "1"),
            row("3", "40", "40", "0", "1"),
            row("3", "40", "40", "180", "1"),
        ],
    ];
    for (k, rows) in cases.iter().enumerate() {
        let mut text = header.clone();
        for r in rows {
            text.push('\n');
            text.push_str(r);
        }
        match load_text(&format!("odd{k}"), &text, |s| {
            s.duplicates = DuplicateRule::Mean
        }) {
            Ok((m, _)) => assert!(m.psi_d.data.iter().all(|v| v.is_finite())),
            Err(d) => assert_eq!(d.kind, Kind::Input, "case {k}: {d}"),
        }
    }
    // A valid 2 x 2 x 2 map: the layout of the last case, with the values of a linear motor
    // (psi_d = 0.1 + 1e-3 id, psi_q = 2e-3 iq, torque from the identity with p = 4).
    let lin = |p: &str, id: f64, iq: f64, th: &str| {
        let (pd, pq) = (0.1 + 1e-3 * id, 2e-3 * iq);
        let t = 6.0 * (pd * iq - pq * id);
        format!("{p},{id},{iq},0,{th},0,0,0,0,0,0,{pd},{pq},{t}")
    };
    let mut text = header.clone();
    for (p, id, iq) in [
        ("0", 0.0, 0.0),
        ("1", 40.0, 0.0),
        ("2", 0.0, 40.0),
        ("3", 40.0, 40.0),
    ] {
        for th in ["0", "180"] {
            text.push('\n');
            text.push_str(&lin(p, id, iq, th));
        }
    }
    let (m, _) = load_text("odd-valid", &text, |_| {}).unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(m.psi_d.dims, [2, 2, 2]);
    assert_eq!((m.theta.offset, m.theta.len), (0.0, 2));
}

/// The catalog's case `name` (compiler/tests/fixtures/bad/), compiled as the CLI would: its
/// refusal.
fn catalog_refusal(name: &str) -> Diagnostic {
    let spec = root()
        .join("compiler/tests/fixtures/bad")
        .join(name)
        .join("pmsmc.toml");
    match pmsmc::compile(&spec) {
        Ok(_) => panic!("{name}: compiled"),
        Err(d) => d,
    }
}

/// A sign or a factor at every node is a convention or a unit, not noise at a few points: the
/// refusal says so first, then names the worst point and at most four others, with how many
/// more fail.
#[test]
fn the_unit_hint_leads_the_torque_identity_refusal() {
    for (case, hint) in [
        (
            "39-flux-declared-mvs",
            "times the identity at every node, close to 1000: check the torque and flux units",
        ),
        (
            "73-pole-pairs-mismatch",
            "times the identity at every node, close to 4/3: machine.pole_pairs = 4, not 3",
        ),
        ("41-torque-times-3", "3 times the identity at every node"),
        (
            "42-torque-negated",
            "the negative of the identity at every node",
        ),
    ] {
        let d = catalog_refusal(case);
        let m = &d.message;
        let lead = m
            .find(hint)
            .unwrap_or_else(|| panic!("{case}: no hint in {m}"));
        let worst = m.find("the worst is").expect("the worst point");
        assert!(
            m.starts_with("the torque column is ") && lead < worst,
            "{case}: the hint does not lead: {m}"
        );
        // "at N of M operating points" ... "; also at a, b, c, d and K more."
        let n: usize = m
            .split_once(" the flux linkages at ")
            .and_then(|(_, r)| r.split_once(" of "))
            .and_then(|(n, _)| n.parse().ok())
            .unwrap_or_else(|| panic!("{case}: no count in {m}"));
        let also = m.split_once("; also at ").map_or("", |(_, r)| r);
        let listed = also.matches("id = ").count();
        assert_eq!(listed, (n - 1).min(4), "{case}: {m}");
        if n > 5 {
            assert!(
                also.contains(&format!(" and {} more.", n - 5)),
                "{case}: {m}"
            );
        }
    }
    // Without a pattern there is no hint, and the list is short too.
    let d = catalog_refusal("43-torque-one-value-x1000");
    assert!(
        d.message.starts_with("the torque column does not match"),
        "{d}"
    );
    // The inductance check: what relaxes it comes before the nodes.
    let d = catalog_refusal("45-not-positive-definite");
    let m = &d.message;
    let (hint, nodes) = (
        m.find("set tables.repair").expect("hint"),
        m.find("it is not at").expect("nodes"),
    );
    assert!(hint < nodes, "{m}");
}
