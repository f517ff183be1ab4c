//! The `pmsmc` command line: exit codes, one-screen errors, no partial output.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn pmsmc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pmsmc"))
        .args(args)
        .output()
        .expect("run pmsmc")
}

fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pm270l8/pmsmc.toml")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pmsmc-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A copy of the example spec with one edit, next to a copy of its data.
fn broken_spec(dir: &Path, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(example()).unwrap();
    assert!(text.contains(from), "example spec lacks {from:?}");
    let data =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pm270l8/data/psidq_theta.csv");
    let text = text.replacen(from, to, 1).replace(
        "\"data/psidq_theta.csv\"",
        &format!("{:?}", data.display().to_string()),
    );
    let p = dir.join("pmsmc.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn check_prints_the_summary() {
    let o = pmsmc(&["check", example().to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for want in [
        "grid",
        "36 positions",
        "|err| <=",
        "bytes in 14 tables",
        "compiled in",
    ] {
        assert!(out.contains(want), "check output lacks {want:?}:\n{out}");
    }
}

/// `check --report FILE.json`: the tables with their bytes and errors, their total as the
/// summary prints it, and a bound for every output and next state.
#[test]
fn check_report_is_the_summary_as_json() {
    let d = tmp("report");
    let file = d.join("sub").join("check.json");
    std::fs::create_dir_all(file.parent().unwrap()).unwrap();
    let o = pmsmc(&[
        "check",
        example().to_str().unwrap(),
        "--report",
        file.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    let tables = v["tables"].as_array().unwrap();
    let sum: u64 = tables.iter().map(|t| t["bytes"].as_u64().unwrap()).sum();
    assert_eq!(v["table_bytes"].as_u64(), Some(sum));
    assert!(
        text.contains(&format!(
            "total            {sum} bytes in {} tables",
            tables.len()
        )),
        "the summary's total"
    );
    for t in tables {
        let pct = t["node_max_pct"].as_f64().unwrap();
        assert!(
            pct > 0.0 && pct <= 0.5,
            "{}: {pct} % (budget.tables_percent = 0.5)",
            t["name"]
        );
        assert!(t["representation"].as_str().unwrap().len() > 5);
        // Between the nodes, against the C1 spline: the cell midpoints are among the
        // lattice's points, so their worst is at most the lattice's.
        let between = t["between_max_pct"].as_f64().unwrap();
        let mid = t["midpoint_max_pct"].as_f64().unwrap();
        assert!(
            mid <= between && between > 0.0 && between.is_finite(),
            "{}",
            t["name"]
        );
    }
    // The summary prints the worst of both and names every table over the budget.
    let w = &v["table_error"];
    let worst_between = tables
        .iter()
        .map(|t| t["between_max_pct"].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert_eq!(w["between_max_pct"].as_f64(), Some(worst_between));
    assert_eq!(w["budget_percent"].as_f64(), Some(0.5));
    assert!(text.contains("  worst            at the nodes "), "{text}");
    for o in w["between_over_budget"].as_array().unwrap() {
        assert!(o["between_max_pct"].as_f64().unwrap() > 0.5);
        assert!(text.contains(o["table"].as_str().unwrap()));
    }
    if !w["between_over_budget"].as_array().unwrap().is_empty() {
        assert!(
            text.contains("exceed budget.tables_percent = 0.5 %"),
            "{text}"
        );
    }
    let results = v["results"].as_array().unwrap();
    let vd = results.iter().find(|r| r["name"] == "vd").unwrap();
    assert!(vd["bound"].as_f64().unwrap() > 0.0 && vd["bound"].as_f64() <= vd["budget"].as_f64());
    assert!(results.iter().any(|r| r["kind"] == "next state"));
    // a folder in place of the file: exit 2, nothing else written
    let o = pmsmc(&[
        "check",
        example().to_str().unwrap(),
        "--report",
        d.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn compile_writes_c_and_rust() {
    let d = tmp("ok");
    let spec = example();
    let o = pmsmc(&[
        "compile",
        spec.to_str().unwrap(),
        "--target",
        "c",
        "--out",
        d.join("c").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let c = std::fs::read_to_string(d.join("c/pm270.c")).unwrap();
    assert!(c.contains("void pm270_step(") && d.join("c/pm270.h").exists());
    let o = pmsmc(&[
        "compile",
        spec.to_str().unwrap(),
        "--target",
        "rust",
        "--out",
        d.join("rs").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rs = std::fs::read_to_string(d.join("rs/pm270.rs")).unwrap();
    assert!(rs.contains("pub fn step("));
    // No temporary files are left behind.
    for sub in ["c", "rs"] {
        for e in std::fs::read_dir(d.join(sub)).unwrap() {
            let n = e.unwrap().file_name().into_string().unwrap();
            assert!(!n.starts_with('.'), "left over: {n}");
        }
    }
}

/// Bad input: exit code 2, one short message with file and line, and nothing written.
fn assert_input_error(spec: &Path, out: &Path, want: &[&str]) {
    let o = pmsmc(&[
        "compile",
        spec.to_str().unwrap(),
        "--target",
        "c",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(err.lines().count() <= 5, "not one screen: {err}");
    for w in want {
        assert!(err.contains(w), "message lacks {w:?}: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        !out.exists() || std::fs::read_dir(out).unwrap().next().is_none(),
        "output was written"
    );
}

#[test]
fn unknown_key_exits_2_with_location() {
    let d = tmp("key");
    let spec = broken_spec(&d, "pole_pairs = 4", "pole_pairs = 4\npole_pair = 4");
    assert_input_error(&spec, &d.join("out"), &["pmsmc.toml:", "pole_pair"]);
}

#[test]
fn impossible_value_exits_2_with_location() {
    let d = tmp("value");
    let spec = broken_spec(&d, "period_s = 50e-6", "period_s = -50e-6");
    assert_input_error(&spec, &d.join("out"), &["pmsmc.toml:", "period_s"]);
}

#[test]
fn bad_table_value_exits_2_with_csv_location() {
    let d = tmp("nan");
    let data =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/pm270l8/data/psidq_theta.csv");
    let csv = std::fs::read_to_string(data).unwrap();
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    lines[9] = lines[9].replacen("0.16", "nan", 1);
    let bad = d.join("bad.csv");
    std::fs::write(&bad, lines.join("\n")).unwrap();
    let text = std::fs::read_to_string(example()).unwrap().replace(
        "\"data/psidq_theta.csv\"",
        &format!("{:?}", bad.display().to_string()),
    );
    let spec = d.join("pmsmc.toml");
    std::fs::write(&spec, text).unwrap();
    assert_input_error(&spec, &d.join("out"), &["bad.csv:10:"]);
}

#[test]
fn missing_spec_exits_2() {
    let d = tmp("missing");
    assert_input_error(&d.join("nope.toml"), &d.join("out"), &["nope.toml"]);
}

#[test]
fn unwritable_output_exits_1() {
    let d = tmp("unwritable");
    let file = d.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let o = pmsmc(&[
        "compile",
        example().to_str().unwrap(),
        "--target",
        "c",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn too_narrow_range_exits_2_with_location() {
    let d = tmp("narrow");
    let spec = broken_spec(
        &d,
        "speed_rpm = [-2500.0, 2500.0]",
        "speed_rpm = [1000.0, 1000.0000001]",
    );
    assert_input_error(
        &spec,
        &d.join("out"),
        &["pmsmc.toml:", "speed_rpm", "narrower"],
    );
}

#[test]
fn unstable_gain_is_refused_with_its_key_and_line() {
    let d = tmp("magnitude");
    let spec = broken_spec(&d, "kp_d_v_per_a = 3.0", "kp_d_v_per_a = 1e12");
    let line = std::fs::read_to_string(&spec)
        .unwrap()
        .lines()
        .position(|l| l.starts_with("kp_d_v_per_a"))
        .unwrap()
        + 1;
    assert_input_error(
        &spec,
        &d.join("out"),
        &[
            &format!("pmsmc.toml:{line}"),
            "current_controller.kp_d_v_per_a",
            "unstable",
            "deadbeat",
        ],
    );
    // ki in V/(A ms) by mistake: a thousand times too large is still refused.
    let spec = broken_spec(&d, "ki_a_per_nm_s = 20000.0", "ki_a_per_nm_s = 2e7");
    assert_input_error(
        &spec,
        &d.join("out"),
        &["torque_controller.ki_a_per_nm_s", "torque loop unstable"],
    );
}

/// The files of a folder (name, bytes), sorted.
fn folder(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap_or_default(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn sixteen_concurrent_compiles_into_one_folder_all_succeed() {
    let d = tmp("concurrent");
    let spec = example();
    let single = d.join("single");
    let o = pmsmc(&[
        "compile",
        spec.to_str().unwrap(),
        "--target",
        "c",
        "--out",
        single.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let shared = d.join("shared");
    let children: Vec<_> = (0..16)
        .map(|_| {
            Command::new(env!("CARGO_BIN_EXE_pmsmc"))
                .args(["compile", spec.to_str().unwrap(), "--target", "c", "--out"])
                .arg(&shared)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .expect("spawn pmsmc")
        })
        .collect();
    for c in children {
        let o = c.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    // The same two files as a single compile, and no temporary left.
    assert_eq!(folder(&shared), folder(&single));
}

#[cfg(unix)]
#[test]
fn planted_links_are_not_followed() {
    let d = tmp("links");
    let victim = d.join("victim.txt");
    std::fs::write(&victim, "keep").unwrap();
    let out = d.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // The old fixed temporary name, and the target itself, as links to a file outside out/.
    std::os::unix::fs::symlink(&victim, out.join(".pm270.h.pmsmc-tmp")).unwrap();
    std::os::unix::fs::symlink(&victim, out.join("pm270.c")).unwrap();
    let o = pmsmc(&[
        "compile",
        example().to_str().unwrap(),
        "--target",
        "c",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep");
    let c = std::fs::symlink_metadata(out.join("pm270.c")).unwrap();
    assert!(c.file_type().is_file(), "the link was replaced by the file");
    let names: Vec<String> = folder(&out).into_iter().map(|f| f.0).collect();
    assert_eq!(names, [".pm270.h.pmsmc-tmp", "pm270.c", "pm270.h"]);
}

#[test]
fn a_failed_rename_leaves_the_old_output_and_no_temporary() {
    let d = tmp("rename");
    let out = d.join("out");
    std::fs::create_dir_all(out.join("pm270.c")).unwrap(); // a folder where the source goes
    std::fs::write(out.join("pm270.h"), "old header").unwrap();
    let o = pmsmc(&[
        "compile",
        example().to_str().unwrap(),
        "--target",
        "c",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(out.join("pm270.h")).unwrap(),
        "old header"
    );
    let names: Vec<String> = folder(&out).into_iter().map(|f| f.0).collect();
    assert_eq!(names, ["pm270.c", "pm270.h"]);
}

#[test]
fn a_range_ending_at_the_grid_edge_where_the_operating_point_sits_is_warned() {
    let d = tmp("edge");
    let spec = broken_spec(&d, "id_a = [-250.0, 50.0]", "id_a = [-8.0, 0.0]");
    let o = pmsmc(&["check", spec.to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("warning: `ranges.id_a` = [-8, 0] A ends at the grid's upper edge id = 0 A")
            && out.contains("torque_controller.id_ref_a")
            && out.contains("widen the range"),
        "{out}"
    );
    // The example's ranges reach past the grid: no warning.
    let o = pmsmc(&["check", example().to_str().unwrap()]);
    assert!(!String::from_utf8_lossy(&o.stdout).contains("warning:"));
}

#[test]
fn check_prints_the_assumptions() {
    let o = pmsmc(&["check", example().to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    for want in [
        "assumed: currents and flux linkages are peak values in amplitude-invariant dq",
        "no-load |psi| 0.161837 Vs",
        "checked: the mean torque over the period matches 1.5 p (psi_d iq - psi_q id)",
    ] {
        assert!(out.contains(want), "lacks {want:?}:\n{out}");
    }
}

#[test]
fn grid_check_warn_turns_a_range_outside_the_grid_into_a_warning() {
    let d = tmp("gridwarn");
    let spec = broken_spec(
        &d,
        "torque_nm = [-20.0, 420.0]",
        "torque_nm = [-20.0, 420.0]\ngrid_check = \"warn\"",
    );
    let text = std::fs::read_to_string(&spec)
        .unwrap()
        .replace("id_a = [-250.0, 50.0]", "id_a = [10.0, 50.0]")
        .replace("id_ref_a = 0.0", "id_ref_a = 20.0");
    std::fs::write(&spec, text).unwrap();
    let o = pmsmc(&["check", spec.to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("warning: ranges.id_a = [10, 50] A lies entirely outside"),
        "{out}"
    );
    assert!(
        out.contains("assumed: rotor angle `theta_el_deg` in deg is electrical"),
        "{out}"
    );
}

#[test]
fn a_torque_range_beyond_the_map_is_a_warning_of_check_and_compile() {
    let d = tmp("reach");
    let spec = broken_spec(
        &d,
        "torque_nm = [-20.0, 420.0]",
        "torque_nm = [-20.0, 1000.0]",
    );
    let line = std::fs::read_to_string(&spec)
        .unwrap()
        .lines()
        .position(|l| l.starts_with("torque_nm = [-20.0, 1000.0]"))
        .unwrap()
        + 1;
    let want = format!("pmsmc.toml:{line}: warning: `ranges.torque_nm` = [-20, 1000] Nm");
    let o = pmsmc(&["check", spec.to_str().unwrap()]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.contains(&want), "check lacks {want:?}: {out}");
    let o = pmsmc(&[
        "compile",
        spec.to_str().unwrap(),
        "--target",
        "c",
        "--out",
        d.join("out").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains(&want), "compile lacks {want:?}: {err}");
    assert!(err.contains("above the largest torque of the map"), "{err}");
    // The example itself is within its map: no such warning.
    let o = pmsmc(&["check", example().to_str().unwrap()]);
    assert!(!String::from_utf8_lossy(&o.stdout).contains("`ranges.torque_nm`"));
}
