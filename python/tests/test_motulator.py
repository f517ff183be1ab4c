"""pmsmc.motulator against the real motulator (PyPI): the example runs and draws both
controllers, and the adapter's steps are the program's, bit for bit."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import pmsmc
import pmsmc.motulator

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
import motulator_baldor  # noqa: E402


def test_example_draws_both_controllers(tmp_path):
    results = motulator_baldor.run(t_stop=0.1)
    out = motulator_baldor.plot(results, tmp_path / "motulator_baldor.png")
    assert out.is_file() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for name in ("motulator", "pmsmc"):
        r = results[name]
        # both hold the torque reference in steady state: 20 Nm at 50-60 ms, 10 Nm at 90-100 ms
        for lo, hi, ref in ((0.05, 0.06, 20.0), (0.09, 0.1, 10.0)):
            w = (r["t"] >= lo) & (r["t"] < hi)
            assert abs(np.mean(r["tau_M"][w]) - ref) < 0.02 * ref, (name, lo, np.mean(r["tau_M"][w]))
    # pmsmc's controller after the 20 Nm step: within 10 % overshoot
    r = results["pmsmc"]
    assert np.max(r["tau_M"][r["t"] > 0.02]) < 22.0


def test_adapter_runs_the_program_bit_exact():
    """The adapter's outputs at each sample are what a fresh Program.run gives for the same
    inputs from the reset state (the adapter adds nothing to the step)."""
    import motulator.drive.control.sm as control
    from motulator.drive import model

    spec = motulator_baldor.baldor_spec()
    vc = pmsmc.motulator.VectorController(spec)
    assert vc.k_comp == 1.5 and vc.T_s == 100e-6 and vc.n_p == 2
    mdl, _ = motulator_baldor.drive_model()
    ctrl = control.VectorControlSystem(vc)
    ctrl.set_torque_ref(motulator_baldor.torque_ref)
    res = model.Simulation(mdl, ctrl, show_progress=False).simulate(t_stop=0.03)
    fbk, ref = res.ctrl.fbk, res.ctrl.ref
    x = {"id": np.real(fbk.i_s), "iq": np.imag(fbk.i_s), "omega": fbk.w_m, "torque_ref": ref.tau_M}
    again = spec.program().run(x)
    assert np.array_equal(again["vd"] + 1j * again["vq"], ref.u_s)
    assert np.array_equal(again["iq_ref"], np.imag(ref.i_s))
    assert np.all(ref.status == 0)
