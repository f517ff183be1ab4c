"""pmsmc.femag against the real femagtools (PyPI) on real FEMAG files."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

import femagtools.bch as femagtools_bch

import pmsmc
import pmsmc.femag
from conftest import EXAMPLES, PM270_FEMAG

BATCH = EXAMPLES / "pm270l8" / "data" / "psidq-losses.BATCH"
LDQ = Path(__file__).resolve().parent / "data" / "ldq.BATCH"


def femag_spec_dict(tables):
    d = tomllib.loads(PM270_FEMAG.read_text())
    keep = {k: v for k, v in d["tables"].items() if k not in ("file", "format")}
    d["tables"] = {**keep, **tables}
    return d


@pytest.mark.parametrize("source", ["path", "reader"])
def test_from_bch_equals_pmsmcs_own_femag_reader(source):
    """femagtools' parse plus this module's dq transform against pmsmc's Rust FEMAG front
    end (two implementations): the same map to far below the file's printed precision
    (5 significant digits of phase flux, 1e-5 Vs)."""
    src = BATCH if source == "path" else femagtools_bch.read(str(BATCH))
    tables = pmsmc.femag.from_bch(src)
    assert pmsmc.femag.pole_pairs(src) == 4
    n = tables["id"].size
    assert n == 36 * 37 and all(tables[k].shape == (n,) for k in ("iq", "theta", "psi_d", "psi_q", "torque"))
    ours = pmsmc.Spec.from_dict(femag_spec_dict(tables))
    ref = pmsmc.load(PM270_FEMAG)
    a, b = ours.flux_map(), ref.flux_map()
    for k in ("id", "iq", "theta", "torque"):
        assert np.allclose(a[k], b[k], rtol=0, atol=1e-9), k
    for k in ("psi_d", "psi_q"):
        assert np.max(np.abs(a[k] - b[k])) < 1e-7, k
    assert ours.check()["table_bytes"] == ref.check()["table_bytes"]


def test_from_bch_against_femagtools_mean_tables():
    """The position means of the dq flux linkages against the psid/psiq tables femagtools
    reads from the file's own summary section (which FEMAG computed)."""
    bch = femagtools_bch.read(str(BATCH))
    t = pmsmc.femag.from_bch(bch)
    ids, iqs = np.array(bch.psidq["id"]), np.array(bch.psidq["iq"])
    psid, psiq = np.array(bch.psidq["psid"]), np.array(bch.psidq["psiq"])  # [iq][id]
    worst = 0.0
    for a, i_d in enumerate(ids):
        for b, i_q in enumerate(iqs):
            rows = (np.abs(t["id"] - i_d) < 0.05) & (np.abs(t["iq"] - i_q) < 0.05)
            assert rows.sum() in (37, 74), (i_d, i_q, rows.sum())
            # one period: the repeated last position left out of the mean
            sel = np.flatnonzero(rows)[:36]
            worst = max(worst, abs(t["psi_d"][sel].mean() - psid[b][a]), abs(t["psi_q"][sel].mean() - psiq[b][a]))
    assert worst < 2e-3, worst


def test_ld_lq_run_on_its_polar_grid():
    """An LD-LQ identification: rows over (I, beta, theta) on the file's grid; at every node
    the position means of torque and dq flux linkages give femagtools' own summary tables
    (FEMAG's) and the torque identity."""
    bch = femagtools_bch.read(str(LDQ))
    t = pmsmc.femag.from_bch(bch)
    assert t["beta_convention"] == "from-q"
    i1 = np.sqrt(2) * np.array(bch.ldq["i1"])
    beta = -np.array(bch.ldq["beta"])  # FEMAG's sign is the other
    assert np.array_equal(np.unique(t["i"]), np.unique(i1)) and np.array_equal(np.unique(t["beta"]), np.unique(beta))
    torque = np.array(bch.ldq["torque"])  # [beta][i1]
    for b_k, b in enumerate(beta):
        for i_k, amp in enumerate(i1):
            rows = np.flatnonzero((t["i"] == amp) & (t["beta"] == b))
            assert rows.size == 46  # 45 positions and the period-end repeat
            sel = rows[:45]
            mean_t = t["torque"][sel].mean()
            assert abs(mean_t - torque[b_k][i_k]) < 2e-3 * abs(torque[b_k][i_k]) + 0.01, (b, amp)
            th = np.radians(b)
            ident = 6 * (t["psi_d"][sel].mean() * amp * np.cos(th) + t["psi_q"][sel].mean() * amp * np.sin(th))
            assert abs(mean_t - ident) < 5e-3 * abs(mean_t) + 0.01, (b, amp)
    # and pmsmc resamples it onto (id, iq) inside the polar grid, with slopes along I that do
    # not overshoot between the coarse 3 x 4 grid's nodes: the resampled map passes the torque
    # identity at the default tolerance
    d = femag_spec_dict(t)
    d["tables"]["resample"] = {"id_a": [-60.0, 0.0], "iq_a": [120.0, 240.0], "nodes": [4, 4]}
    d["ranges"]["id_a"], d["ranges"]["iq_a"] = [-60.0, 0.0], [0.0, 240.0]
    d.setdefault("budget", {})["model_current_a"] = 1.0  # a 4 x 4 grid of 20 and 40 A steps
    s = pmsmc.Spec.from_dict(d)
    assert s.flux_map()["psi_d"].shape == (4, 4, 45)


def test_other_run_types_are_refused_clearly():
    r = femagtools_bch.Reader()
    r.type = "Fast cogging calculation"
    with pytest.raises(pmsmc.SpecError, match="Fast cogging") as e:
        pmsmc.femag.from_bch(r)
    assert e.value.key == "femag"
    with pytest.raises(pmsmc.SpecError, match="no such FEMAG result file"):
        pmsmc.femag.from_bch("/nonexistent.BATCH")
    empty = femagtools_bch.Reader()
    empty.type = "Fast Psid-Psiq-Identification"
    with pytest.raises(pmsmc.SpecError, match="pole pairs|windings"):
        pmsmc.femag.from_bch(empty)


def test_example_compiles_the_femag_spec(tmp_path):
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    import femag_pm270l8

    assert femag_pm270l8.main([str(tmp_path)]) == 0
    assert (tmp_path / "c" / "pm270.c").is_file() and (tmp_path / "flux_map.png").is_file()
    # the same tables as from pmsmc's own FEMAG reader (the maps agree within 1e-7 Vs)
    ours = femag_pm270l8.spec_from_femag().check()
    ref = pmsmc.load(PM270_FEMAG).check()
    assert ours["table_bytes"] == ref["table_bytes"]
    assert [t["representation"] for t in ours["tables"]] == [t["representation"] for t in ref["tables"]]
