//! `pmsmc simulate`: the scenario outputs (SVG plots, metrics.json, summary.md, CSV traces)
//! and bad input (exit 2, located, nothing written).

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
    let d = std::env::temp_dir().join(format!("pmsmc-simulate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A copy of the example spec with one edit, next to the example's data.
fn edited_spec(dir: &Path, from: &str, to: &str) -> PathBuf {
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
fn simulate_step_writes_plots_metrics_and_traces() {
    let d = tmp("step");
    let out = d.join("out");
    let o = pmsmc(&[
        "simulate",
        example().to_str().unwrap(),
        "--scenario",
        "step",
        "--out",
        out.to_str().unwrap(),
        "--traces",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{}\n{}",
        stdout,
        String::from_utf8_lossy(&o.stderr)
    );
    for want in [
        "samples to 90 %",
        "time-optimal bound",
        "conventional PI",
        "wrote",
    ] {
        assert!(stdout.contains(want), "output lacks {want:?}:\n{stdout}");
    }
    let metrics = std::fs::read_to_string(out.join("metrics.json")).unwrap();
    for want in [
        "\"step\"",
        "\"samples_to_90\"",
        "\"plant\"",
        "\"conventional_pi\"",
        "\"f64\"",
    ] {
        assert!(metrics.contains(want), "metrics.json lacks {want}");
    }
    for rpm in [1000, 2000] {
        for what in ["iq", "id", "voltage"] {
            let svg =
                std::fs::read_to_string(out.join(format!("step_{rpm}rpm_{what}.svg"))).unwrap();
            assert!(svg.starts_with("<svg") && svg.contains("<text") && svg.contains("rpm"));
        }
        let csv = std::fs::read_to_string(out.join(format!("step_{rpm}rpm_bound.csv"))).unwrap();
        assert!(csv.starts_with("k,t_s,"));
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("## step"));
    // The PI's tuning: every candidate with its verdict, the baseline the step used.
    assert!(
        summary.contains("## The conventional PI baseline"),
        "{summary}"
    );
    assert!(summary.contains("limit cycle: dropped") && summary.contains("stable: the baseline"));
    assert!(metrics.contains("\"candidates\"") && metrics.contains("\"limit_cycle\": true"));
}

fn fails_located(o: &Output, field: &str) -> String {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "exit code; stderr: {err}");
    assert!(err.contains(field), "the error names {field}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn simulate_bad_input_is_exit_2_located_and_writes_nothing() {
    let d = tmp("bad");
    let out = d.join("out");
    let o = |spec: &Path, extra: &[&str]| {
        let mut a = vec![
            "simulate",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        a.extend_from_slice(extra);
        pmsmc(&a)
    };
    // No spec.
    let r = o(&d.join("missing.toml"), &["--scenario", "all"]);
    assert_eq!(r.status.code(), Some(2));
    // No current controller: no scenario runs.
    let s = edited_spec(
        &d,
        "emit = [\"torque-ripple\", \"current\", \"status\"]",
        "emit = [\"torque-ripple\"]",
    );
    let err = fails_located(&o(&s, &["--scenario", "harmonics"]), "controller.emit");
    assert!(err.contains("pmsmc.toml:"), "file and line: {err}");
    // Current controller only: the ripple scenario needs the torque-ripple controller.
    let s = edited_spec(
        &d,
        "emit = [\"torque-ripple\", \"current\", \"status\"]",
        "emit = [\"current\"]",
    );
    let err = fails_located(&o(&s, &["--scenario", "ripple"]), "controller.emit");
    assert!(err.contains("torque-ripple"), "{err}");
    // Flags out of range, unknown scenarios.
    fails_located(
        &o(&example(), &["--scenario", "step", "--dead-time-s", "1"]),
        "--dead-time-s",
    );
    assert_eq!(
        o(&example(), &["--scenario", "bogus"]).status.code(),
        Some(2)
    );
    assert_eq!(
        o(&example(), &["--scenario", "step", "--plant-delay", "9"])
            .status
            .code(),
        Some(2)
    );
    assert!(!out.exists(), "a failed simulate wrote its output folder");
}
