//! The `[hls]` section of the spec: its keys, defaults and errors (the file, the line and
//! column, the dotted key; exit 2 from the CLI).

use pmsmc::error::Kind;
use pmsmc::spec::{self, Hls, HlsSetting, HLS_DEFAULT_PART};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The example spec without its `[hls]` section, its table by absolute path, plus `hls`.
fn spec_with(hls: &str) -> String {
    let text = std::fs::read_to_string(root().join("examples/pm270l8/pmsmc.toml")).unwrap();
    let csv = root().join("examples/pm270l8/data/psidq_theta.csv");
    let text = text.replacen(
        "file = \"data/psidq_theta.csv\"",
        &format!("file = {:?}", csv.display().to_string()),
        1,
    );
    let base = match text.find("\n[hls]") {
        Some(k) => text[..k + 1].to_string(),
        None => text,
    };
    format!("{base}\n{hls}")
}

fn path_for(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pmsmc-hls-spec-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("pmsmc.toml")
}

fn parse(tag: &str, hls: &str) -> Result<Option<Hls>, pmsmc::error::Diagnostic> {
    let text = spec_with(hls);
    spec::parse(&text, &path_for(tag)).map(|s| s.hls)
}

#[test]
fn keys_and_defaults() {
    assert_eq!(parse("none", "").unwrap(), None);
    let d = parse("empty", "[hls]\n").unwrap().unwrap();
    assert_eq!(d, Hls::default());
    assert_eq!(d.part, HLS_DEFAULT_PART);
    assert_eq!(
        (d.clock_mhz, d.setting, d.ii, d.multipliers_max),
        (100.0, HlsSetting::Throughput, Some(1), None)
    );
    let a = parse(
        "area",
        "[hls]\npart = \"xc7z020clg400-1\"\nclock_mhz = 150\nsetting = \"area\"\nmultipliers_max = 2\nii = 40\n",
    )
    .unwrap()
    .unwrap();
    assert_eq!(a.part, "xc7z020clg400-1");
    assert_eq!(
        (a.clock_mhz, a.setting, a.ii, a.multipliers_max),
        (150.0, HlsSetting::Area, Some(40), Some(2))
    );
    let a = parse("area-default", "[hls]\nsetting = \"area\"\n")
        .unwrap()
        .unwrap();
    assert_eq!((a.ii, a.multipliers_max), (None, Some(4)));
    let t = parse("ii", "[hls]\nii = 3\n").unwrap().unwrap();
    assert_eq!(t.ii, Some(3));
    // the example's own section
    let ex = spec::load(&root().join("examples/pm270l8/pmsmc.toml")).unwrap();
    assert_eq!(ex.hls.map(|h| h.setting), Some(HlsSetting::Area));
}

#[test]
fn every_bad_key_is_located() {
    let cases: &[(&str, &str, &str, &str)] = &[
        (
            "part",
            "part = \"xc7z020; exec rm\"",
            "hls.part",
            "FPGA part name",
        ),
        ("part-empty", "part = \"\"", "hls.part", "FPGA part name"),
        (
            "clock-zero",
            "clock_mhz = 0.0",
            "hls.clock_mhz",
            "clock frequency in MHz",
        ),
        ("clock-high", "clock_mhz = 5000", "hls.clock_mhz", "<= 1000"),
        (
            "setting",
            "setting = \"fast\"",
            "hls.setting",
            "expected one of \"throughput\", \"area\"",
        ),
        ("ii-zero", "ii = 0", "hls.ii", "initiation interval"),
        (
            "mul-zero",
            "setting = \"area\"\nmultipliers_max = 0",
            "hls.multipliers_max",
            "number of multipliers",
        ),
        (
            "mul-throughput",
            "multipliers_max = 4",
            "hls.multipliers_max",
            "setting = \"area\"",
        ),
        (
            "unknown",
            "dsp_max = 4",
            "hls.dsp_max",
            "unknown key `dsp_max` in [hls]",
        ),
        ("type", "ii = \"one\"", "hls.ii", "wrong type"),
    ];
    for (tag, body, field, words) in cases {
        let text = spec_with(&format!("[hls]\n{body}\n"));
        let e = parse(tag, &format!("[hls]\n{body}\n")).expect_err(tag);
        assert_eq!(e.kind, Kind::Input, "{tag}");
        assert_eq!(e.field.as_deref(), Some(*field), "{tag}: {e}");
        let bad_line = body.lines().last().unwrap();
        let line = text.lines().position(|l| l == bad_line).unwrap() + 1;
        assert_eq!(e.line, Some(line), "{tag}: {e}");
        let msg = e.to_string();
        assert!(msg.contains(words), "{tag}: {msg}");
        assert!(
            msg.contains("pmsmc.toml:"),
            "{tag}: the message names the file: {msg}"
        );
        assert_eq!(e.exit_code(), 2);
    }
    let e = parse("array", "[[hls]]\npart = \"x\"\n").expect_err("array of tables");
    assert_eq!(e.field.as_deref(), Some("hls"));
    assert!(e.to_string().contains("write `[hls]`"), "{e}");
}

#[test]
fn the_cli_exits_2_on_a_bad_key() {
    let path = path_for("cli");
    std::fs::write(&path, spec_with("[hls]\nclock_mhz = -5\n")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_pmsmc"))
        .args([
            "compile",
            path.to_str().unwrap(),
            "--target",
            "hls",
            "--out",
        ])
        .arg(path.parent().unwrap().join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("hls.clock_mhz") && err.contains("pmsmc.toml:"),
        "{err}"
    );
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        !path.parent().unwrap().join("out").exists(),
        "nothing is written"
    );
}
