"""A spec from a dict: the same compile as from its file, and files the CLI can read."""

from __future__ import annotations

import tomllib

import numpy as np

import pmsmc
from conftest import BALDOR, PM270


def _without_provenance(report):
    return {k: v for k, v in report.items() if k not in ("controller",)}


def test_dict_with_the_maps_arrays_compiles_the_same_program(pm270):
    d = tomllib.loads(PM270.read_text())
    m = pm270.flux_map()
    assert m["psi_d"].shape == (6, 6, 36) and m["torque"].shape == (6, 6, 36)
    d["tables"] = {k: m[k] for k in ("id", "iq", "theta", "psi_d", "psi_q", "torque")}
    s = pmsmc.Spec.from_dict(d)
    assert s.path is None
    a, b = pm270.check(), s.check()
    assert a["table_bytes"] == b["table_bytes"] == 2154
    assert a["tables"] == b["tables"]
    assert a["results"] == b["results"]
    # the same program: same outputs bit for bit on a trace
    n = 2000
    x = {
        "id": np.linspace(-200, 0, n), "iq": np.linspace(0, 200, n), "theta": np.linspace(0, 60, n),
        "omega": 400.0, "torque_ref": np.linspace(-10, 400, n),
    }
    ra, rb = pm270.program().run(x, raw=False), s.program().run(x, raw=False)
    for k in ra:
        assert np.array_equal(ra[k], rb[k]), k
    assert any("the spec dict's tables" in n for n in s.notes)


def test_long_form_and_units(pm270):
    """The same map as rows (one per operating point and position), theta in degrees."""
    d = tomllib.loads(PM270.read_text())
    m = pm270.flux_map()
    ii, qq, tt = np.meshgrid(m["id"], m["iq"], np.degrees(m["theta"]), indexing="ij")
    d["tables"] = {
        "id": ii.ravel(), "iq": qq.ravel(), "theta": tt.ravel(),
        "psi_d": m["psi_d"].ravel() * 1e3, "psi_q": m["psi_q"].ravel() * 1e3, "torque": m["torque"].ravel(),
        "units": {"theta": "deg", "psi_d": "mVs", "psi_q": "mVs"},
    }
    s = pmsmc.Spec.from_dict(d)
    b = s.flux_map()
    assert np.allclose(b["psi_d"], m["psi_d"], rtol=0, atol=1e-12)
    assert s.check()["table_bytes"] == 2154


def test_folder_keeps_files_the_cli_reads(pm270, tmp_path):
    d = tomllib.loads(PM270.read_text())
    m = pm270.flux_map()
    d["tables"] = {k: m[k] for k in ("id", "iq", "theta", "psi_d", "psi_q", "torque")}
    s = pmsmc.Spec.from_dict(d, folder=tmp_path / "spec")
    assert s.path == tmp_path / "spec" / "pmsmc.toml"
    again = pmsmc.load(s.path)
    assert again.check()["results"] == pm270.check()["results"]


def test_dict_naming_a_table_file_relative_to_base():
    d = tomllib.loads(BALDOR.read_text())
    s = pmsmc.Spec.from_dict(d, base=BALDOR.parent)
    assert s.check()["results"] == pmsmc.load(BALDOR).check()["results"]
