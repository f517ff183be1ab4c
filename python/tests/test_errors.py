"""Bad input raises pmsmc.SpecError with the diagnostic's fields, never a crash."""

from __future__ import annotations

import pickle
import shutil
import tomllib

import numpy as np
import pytest

import pmsmc
from conftest import PM270


def spec_copy(tmp_path, edit=None):
    """The PM270L8 spec and its table in tmp_path, with the spec text edited."""
    (tmp_path / "data").mkdir()
    shutil.copy(PM270.parent / "data" / "psidq_theta.csv", tmp_path / "data")
    text = PM270.read_text()
    new = text if edit is None else edit(text)
    assert edit is None or new != text
    p = tmp_path / "pmsmc.toml"
    p.write_text(new)
    return p, new


def test_bad_spec_value_names_file_line_and_key(tmp_path):
    p, text = spec_copy(tmp_path, lambda t: t.replace("period_s = 50e-6", "period_s = -50e-6", 1))
    with pytest.raises(pmsmc.SpecError) as e:
        pmsmc.load(p)
    err = e.value
    assert err.key == "sampling.period_s"
    assert err.file == str(p)
    line = next(k for k, l in enumerate(text.splitlines(), 1) if l.startswith("period_s"))
    assert err.line == line
    assert err.column is not None
    assert "sampling period" in err.message
    assert err.kind == "input"
    assert str(err) == f"error: {p}:{line}:{err.column}: `sampling.period_s`: {err.message}"
    assert isinstance(err, ValueError) and isinstance(err, pmsmc.PmsmcError)


def test_unknown_key(tmp_path):
    p, _ = spec_copy(tmp_path, lambda t: t.replace("[machine]\n", "[machine]\npole_pair = 4\n", 1))
    with pytest.raises(pmsmc.SpecError) as e:
        pmsmc.load(p)
    assert "pole_pair" in str(e.value) and e.value.line is not None


def test_bad_table_row_names_the_csv_line(tmp_path):
    p, _ = spec_copy(tmp_path)
    csv = tmp_path / "data" / "psidq_theta.csv"
    lines = csv.read_text().splitlines()
    cells = lines[100].split(",")
    cells[11] = "nan"  # psi_d_Vs
    lines[100] = ",".join(cells)
    csv.write_text("\n".join(lines) + "\n")
    with pytest.raises(pmsmc.SpecError) as e:
        pmsmc.load(p)
    assert e.value.file == str(csv)
    assert e.value.line == 101
    assert e.value.key == "psi_d_Vs"


def test_missing_file():
    with pytest.raises(pmsmc.SpecError) as e:
        pmsmc.load("/nonexistent/pmsmc.toml")
    assert e.value.file == "/nonexistent/pmsmc.toml"


def test_dict_errors_name_the_key_not_a_temporary_file(pm270):
    d = tomllib.loads(PM270.read_text())
    m = pm270.flux_map()
    d["tables"] = {k: m[k] for k in ("id", "iq", "theta", "psi_d", "psi_q", "torque")}
    d["ranges"]["id_a"] = [10.0, -10.0]
    with pytest.raises(pmsmc.SpecError) as e:
        pmsmc.Spec.from_dict(d)
    assert e.value.key == "ranges.id_a" and e.value.file is None and e.value.line is None
    assert str(e.value).startswith("error: the spec dict: `ranges.id_a`: ")
    d["ranges"]["id_a"] = [-250.0, 50.0]
    # a flux map in mVs declared as Vs: the magnitude check, with the row of the worst node
    d["tables"]["psi_d"] = m["psi_d"] * 1000
    with pytest.raises(pmsmc.SpecError) as e:
        pmsmc.Spec.from_dict(d)
    assert e.value.key == "tables.flux_range_vs" and e.value.file is None and e.value.line > 0
    d["tables"]["psi_d"] = m["psi_d"][:, :, :5]
    with pytest.raises(pmsmc.SpecError, match=r"shape \(6, 6, 5\), expected \(6, 6, 36\)") as e:
        pmsmc.Spec.from_dict(d)
    assert e.value.key == "tables.psi_d"
    bad = m["psi_d"].copy()
    bad[1, 2, 3] = np.nan
    d["tables"]["psi_d"] = bad
    with pytest.raises(pmsmc.SpecError, match=r"element \(1, 2, 3\) is nan"):
        pmsmc.Spec.from_dict(d)
    d["tables"]["psi_d"] = m["psi_d"]
    d["machine"]["pole_pairs"] = None
    with pytest.raises(pmsmc.SpecError, match="None") as e:
        pmsmc.Spec.from_dict(d)
    assert e.value.key == "machine.pole_pairs"


def test_targets_and_arguments(pm270, tmp_path):
    assert pmsmc.targets() == ["c", "rust", "hls", "verilog"]
    written = pm270.compile("verilog", out=tmp_path / "rtl")
    assert sorted(p.name for p in written) == [
        "pm270.v", "pm270_fpga.v", "pm270_schedule.txt", "pm270_tb.v",
        "pm270_trace.txt", "pm270_vectors.txt", "tb_pm270.cpp",
    ]
    assert "module pm270_area (" in (tmp_path / "rtl" / "pm270.v").read_text()
    with pytest.raises(pmsmc.SpecError, match="unknown target") as e:
        pm270.compile("vhdl", out=tmp_path / "v")
    with pytest.raises(pmsmc.SpecError, match="f32 is a C output"):
        pm270.compile("rust", out=tmp_path / "v", numeric="f32")
    with pytest.raises(pmsmc.SpecError, match="--count 0"):
        pm270.vectors(tmp_path / "v", count=0)
    with pytest.raises(pmsmc.SpecError, match="unknown scenario"):
        pm270.simulate("warp")


def test_program_input_errors(pm270):
    p = pm270.program()
    with pytest.raises(pmsmc.SpecError, match="missing 'torque_ref'"):
        p.step({"id": 0, "iq": 0, "theta": 0, "omega": 0})
    with pytest.raises(pmsmc.SpecError, match="unknown inputs"):
        p.step({"id": 0, "iq": 0, "theta": 0, "omega": 0, "torque_ref": 0, "iD": 1})
    with pytest.raises(pmsmc.SpecError, match="different lengths"):
        p.run({"id": np.zeros(3), "iq": np.zeros(4), "theta": 0, "omega": 0, "torque_ref": 0})
    with pytest.raises(pmsmc.SpecError, match="raw values are integers"):
        p.run({"id": [0.5], "iq": [0], "theta": [0], "omega": [0], "torque_ref": [0]}, raw=True)


def test_errors_pickle_with_their_fields(tmp_path):
    p, _ = spec_copy(tmp_path, lambda t: t.replace("period_s = 50e-6", "period_s = -50e-6", 1))
    with pytest.raises(pmsmc.SpecError) as e:
        pmsmc.load(p)
    back = pickle.loads(pickle.dumps(e.value))
    assert type(back) is pmsmc.SpecError
    assert (back.key, back.line, back.file, str(back)) == (e.value.key, e.value.line, e.value.file, str(e.value))
