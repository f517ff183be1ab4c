"""Program: steps and traces, raw and engineering units, the state."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pmsmc


def test_ports(pm270):
    p = pm270.program()
    assert p.inputs == ("id", "iq", "theta", "omega", "torque_ref")
    assert p.outputs[:2] == ("vd", "vq") and "status" in p.outputs
    port = dict(zip(p.inputs, p.input_ports))
    assert port["theta"].kind == "angle" and port["theta"].ctype == "uint32_t"
    assert port["id"].lsb == 2.0 ** -port["id"].frac
    assert p.status_bits[:3] == ("id", "iq", "omega")


def trace(n=3000):
    t = np.arange(n)
    return {
        "id": -20 * np.sin(t / 300), "iq": 100 + 50 * np.sin(t / 200), "theta": t * 0.05,
        "omega": 1000.0, "torque_ref": 150 + 100 * np.sign(np.sin(t / 500)),
    }


def test_step_by_step_equals_one_run(pm270):
    x = trace(300)
    whole = pm270.program().run(x, states=True)
    p = pm270.program()
    for k in range(300):
        out = p.step({name: (v[k] if np.ndim(v) else v) for name, v in x.items()})
        for name in p.outputs:
            assert out[name] == whole[name][k], (k, name)
    assert p.state_si == pytest.approx({n: whole["state." + n][-1] for n in p.states}, abs=0)


def test_run_continues_from_the_state_and_reset(pm270):
    x = trace(1000)
    a = pm270.program().run(x)
    p = pm270.program()
    first = p.run({k: (v[:400] if np.ndim(v) else v) for k, v in x.items()})
    rest = p.run({k: (v[400:] if np.ndim(v) else v) for k, v in x.items()})
    assert np.array_equal(np.concatenate([first["vd"], rest["vd"]]), a["vd"])
    saved = p.state
    p.reset()
    assert p.state != saved
    p.state = saved
    assert p.state == saved


def test_si_is_the_raw_run_of_the_rounded_inputs(pm270):
    p = pm270.program()
    x = trace(2000)
    si = pm270.program().run(x, states=True)
    lsb = {q.name: q.lsb for q in p.input_ports}
    raw_in = {
        "id": np.round(x["id"] / lsb["id"]).astype(np.int64),
        "iq": np.round(x["iq"] / lsb["iq"]).astype(np.int64),
        "theta": np.round((x["theta"] % (2 * math.pi)) / (2 * math.pi) * 2**32).astype(np.int64) % 2**32,
        "omega": round(x["omega"] / lsb["omega"]),
        "torque_ref": np.round(x["torque_ref"] / lsb["torque_ref"]).astype(np.int64),
    }
    raw = p.run(raw_in, raw=True, states=True)
    for q in p.output_ports:
        expect = raw[q.name] * (1 if q.kind == "integer" else q.lsb)
        assert np.array_equal(si[q.name], expect), q.name
        assert raw[q.name].dtype == np.int64


def test_conversions_round_ties_away_and_saturate(pm270):
    """The from_si rules, observed through the status bits and a raw run's outputs."""
    p = pm270.program()
    port = dict(zip(p.inputs, p.input_ports))
    lsb = port["id"].lsb
    base = {"id": 0.0, "iq": 0.0, "theta": 0.0, "omega": 0.0, "torque_ref": 0.0}
    raw0 = {"id": 0, "iq": 0, "theta": 0, "omega": 0, "torque_ref": 0}

    def same(si_id, raw_id):
        a = pm270.program().step({**base, "id": si_id})
        b = pm270.program().step({**raw0, "id": raw_id}, raw=True)
        return all(a[k] == (b[k] * (1 if q.kind == "integer" else q.lsb)) for k, q in zip(p.outputs, p.output_ports))

    assert same(2.5 * lsb, 3) and same(-2.5 * lsb, -3) and same(2.4 * lsb, 2)
    assert same(1e9, 2**31 - 1) and same(-1e9, -(2**31)) and same(float("nan"), -(2**31))
    # raw values beyond the field saturate like <prefix>_in_id_from_raw
    a = pm270.program().step({**raw0, "id": 2**40}, raw=True)
    b = pm270.program().step({**raw0, "id": 2**31 - 1}, raw=True)
    assert a == b and a["status"] & 1
    # angles wrap
    a = pm270.program().step({**base, "theta": 0.3})
    b = pm270.program().step({**base, "theta": 0.3 + 4 * math.pi})
    assert a == b


def test_run_100k_steps_is_fast_enough_to_use(pm270):
    """Not a benchmark (python/bench/run_100k.py is): a run of 100,000 steps finishes."""
    n = 100_000
    x = {"id": np.zeros(n), "iq": np.linspace(0, 100, n), "theta": np.linspace(0, 600, n), "omega": 400.0, "torque_ref": 100.0}
    out = pm270.program().run(x)
    assert out["vd"].shape == (n,) and np.all(np.isfinite(out["vd"]))
