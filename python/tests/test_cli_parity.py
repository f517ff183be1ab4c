"""The package and the CLI write the same files and figures for the same spec (both go
through pmsmc_sim::emit and pmsmc_sim::scenario)."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import pmsmc
from conftest import DRIVE, PM270


@pytest.mark.parametrize("target", ["c", "rust", "hls"])
def test_compile_writes_what_the_cli_writes(cli, tmp_path, target):
    spec = pmsmc.load(DRIVE if target == "c" else PM270)
    ours = spec.compile(target, out=tmp_path / "py")
    subprocess.run([cli, "compile", str(spec.path), "--target", target, "--out", str(tmp_path / "cli")], check=True, capture_output=True)
    theirs = sorted(p.name for p in (tmp_path / "cli").iterdir())
    assert sorted(p.name for p in ours) == theirs
    for name in theirs:
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name


def test_check_report_is_the_clis(cli, tmp_path, pm270):
    subprocess.run([cli, "check", str(PM270), "--report", str(tmp_path / "r.json")], check=True, capture_output=True)
    assert pm270.check() == json.loads((tmp_path / "r.json").read_text())


def test_simulate_gives_the_clis_metrics_and_the_traces(cli, tmp_path, pm270):
    r = pm270.simulate("step")
    subprocess.run([cli, "simulate", str(PM270), "--scenario", "step", "--out", str(tmp_path)], check=True, capture_output=True)
    theirs = json.loads((tmp_path / "metrics.json").read_text())
    assert r["metrics"] == theirs["scenarios"]["step"]
    assert r["setup"]["plant"] == theirs["plant"]
    assert r["traces"], "the step scenario records its runs"
    for name, cols in r["traces"].items():
        assert {"t_s", "iq_a", "iq_ref_a", "vd_v"} <= set(cols), name
        assert all(isinstance(c, np.ndarray) and c.shape == cols["t_s"].shape for c in cols.values())
        assert np.all(np.diff(cols["t_s"]) > 0)
    assert r["figures"] and all(f["kind"] in ("lines", "bars") for f in r["figures"].values())
    assert "|" in r["table"]
