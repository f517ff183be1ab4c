"""motulator's current-vector controller against pmsmc's compiled controller, on motulator's
model of the 5.6 kW ABB Baldor PM-SyRM (its measured flux map), in one figure.

    python python/examples/motulator_baldor.py [OUT.png]

Both controllers run in motulator's torque-control mode on the same drive model: motulator's
saturated synchronous machine from the measured flux map (examples/baldor/data/flux_map.csv,
the motulator project's ``baldor_400rpm_map.npz`` as CSV), a 540 V converter with one sample
of computation delay, the rotor held at 400 rpm (the speed the map was measured at). The torque reference steps 0 -> 20 Nm at
20 ms and 20 -> 10 Nm at 60 ms.

- motulator: ``CurrentVectorController`` (sensored), its flux-linkage-based PI current
  control and optimal reference generation on the same flux map, 100 us sampling;
- pmsmc: the program compiled from examples/baldor/pmsmc.toml (torque-ripple controller
  and inverse-model current controller) with four keys changed (``baldor_spec``: motulator's
  delay, a d current near motulator's MTPA, model tracking and a current rate limit), run
  bit-exact by the interpreter through ``pmsmc.motulator.VectorController``.
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path
from typing import Dict

import numpy as np

import pmsmc
import pmsmc.motulator

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "examples" / "baldor" / "pmsmc.toml"
MAP = ROOT / "examples" / "baldor" / "data" / "flux_map.csv"
RPM = 400.0
T_S = 100e-6


def torque_ref(t: float) -> float:
    return 20.0 * (0.02 <= t < 0.06) + 10.0 * (t >= 0.06)


def baldor_spec() -> "pmsmc.Spec":
    """The example spec with motulator's one sample of computation delay."""
    with open(SPEC, "rb") as f:
        d = tomllib.load(f)
    d["sampling"]["delay_samples"] = 1  # motulator's drive: one sample of computation delay
    d["sampling"]["period_s"] = T_S
    # id* near motulator's MTPA at these torques (-5.7 A at 20 Nm, -2.8 A at 10 Nm): on this
    # map's axes the reluctance torque needs negative d current
    d["torque_controller"]["id_ref_a"] = -4.0
    # the model takes the measured current back while the voltage is limited, and the
    # current commands move at most 0.3 A per sample (3 kA/s), as examples/pm270l8 does
    d["current_controller"]["model_tracking"] = 1.0
    d["ranges"]["current_step_a"] = 0.3
    return pmsmc.Spec.from_dict(d, base=SPEC.parent)


def drive_model():
    """motulator's drive: the machine from the measured flux map, constant speed."""
    from motulator.drive import model, utils

    rows = np.loadtxt(MAP, delimiter=",", skiprows=1)
    i_d, i_q = np.unique(rows[:, 0]), np.unique(rows[:, 1])
    # the rows as a (n_id, n_iq) grid, whatever their order in the file
    grid = np.full((i_d.size, i_q.size), np.nan + 0j)
    ia, ib = np.searchsorted(i_d, rows[:, 0]), np.searchsorted(i_q, rows[:, 1])
    grid[ia, ib] = rows[:, 2] + 1j * rows[:, 3]
    i_s = i_d[:, None] + 1j * i_q[None, :]
    flux_map = utils.MagneticModel(i_s_dq=i_s, psi_s_dq=grid, type="flux_map")
    par = model.SaturatedSynchronousMachinePars(n_p=2, R_s=0.63, i_s_dq_fcn=flux_map.invert())
    mechanics = model.ExternalRotorSpeed()
    mechanics.set_external_rotor_speed(RPM * 2 * np.pi / 60)
    mdl = model.Drive(
        model.SynchronousMachine(par), mechanics, model.VoltageSourceConverter(u_dc=540.0)
    )
    return mdl, flux_map


def run(t_stop: float = 0.1) -> Dict[str, Dict[str, np.ndarray]]:
    """Both controllers on fresh copies of the drive; their machine signals by name."""
    import motulator.drive.control.sm as control
    from motulator.drive import model

    results = {}
    spec = baldor_spec()
    for name in ("motulator", "pmsmc"):
        mdl, flux_map = drive_model()
        if name == "motulator":
            par = control.SaturatedSynchronousMachinePars(n_p=2, R_s=0.63, psi_s_dq_fcn=flux_map)
            cfg = control.CurrentVectorControllerCfg(i_s_max=20.0, sensorless=False, T_s=T_S)
            ctrl = control.VectorControlSystem(control.CurrentVectorController(par, cfg))
        else:
            ctrl = control.VectorControlSystem(pmsmc.motulator.VectorController(spec))
        ctrl.set_torque_ref(torque_ref)
        res = model.Simulation(mdl, ctrl, show_progress=False).simulate(t_stop=t_stop)
        m = res.mdl.machine
        results[name] = {
            "t": np.asarray(res.mdl.t),
            "tau_M": np.real(m.tau_M),
            "i_d": np.real(m.i_s_dq),
            "i_q": np.imag(m.i_s_dq),
            "t_ctrl": np.asarray(res.ctrl.t),
            "tau_ref": np.asarray(res.ctrl.ref.tau_M),
            "i_d_ref": np.real(res.ctrl.ref.i_s),
            "i_q_ref": np.imag(res.ctrl.ref.i_s),
        }
    return results


def plot(results: Dict[str, Dict[str, np.ndarray]], out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    style = {"motulator": dict(color="tab:blue"), "pmsmc": dict(color="tab:red")}
    label = {
        "motulator": "motulator CurrentVectorController",
        "pmsmc": "pmsmc (compiled, bit-exact interpreter)",
    }
    r0 = results["motulator"]
    ax[0].step(r0["t_ctrl"] * 1e3, r0["tau_ref"], "k--", where="post", lw=1, label="torque reference")
    for name, r in results.items():
        ax[0].plot(r["t"] * 1e3, r["tau_M"], lw=1.2, label=label[name], **style[name])
        ax[1].plot(r["t"] * 1e3, r["i_d"], lw=1.2, label=label[name], **style[name])
        ax[1].step(r["t_ctrl"] * 1e3, r["i_d_ref"], ls=":", where="post", lw=1, **style[name])
        ax[2].plot(r["t"] * 1e3, r["i_q"], lw=1.2, label=label[name], **style[name])
        ax[2].step(r["t_ctrl"] * 1e3, r["i_q_ref"], ls=":", where="post", lw=1, **style[name])
    ax[0].set_ylabel("torque (Nm)")
    ax[1].set_ylabel("i_d (A)")
    ax[2].set_ylabel("i_q (A)")
    ax[2].set_xlabel("time (ms)")
    ax[0].set_title(f"ABB Baldor 5.6 kW PM-SyRM (motulator's model, measured flux map), {RPM:.0f} rpm")
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[0].legend(loc="lower right", fontsize=8)
    ax[1].text(0.01, 0.05, "dotted: each controller's current command", transform=ax[1].transAxes, fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else Path("out/motulator_baldor.png")
    results = run()
    plot(results, out)
    for name, r in results.items():
        late = r["t"] > 0.05
        print(f"{name}: torque at 50-60 ms {np.mean(r['tau_M'][late & (r['t'] < 0.06)]):.2f} Nm (reference 20)")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
