"""The compiled controller inside a motulator drive simulation (``pip install motulator``).

:class:`VectorController` is a vector controller in the sense of motulator's
``motulator.drive.control.sm.VectorControlSystem`` (the protocol its current-vector and
flux-vector controllers follow): at every sampling instant it runs one step of the compiled
pmsmc program, bit for bit what the emitted C computes, from motulator's measured phase
currents, rotor angle and speed, and returns the dq voltage reference. motulator's control
system modulates it and its machine model (e.g. a saturated synchronous machine from a
measured flux map) answers::

    import motulator.drive.control.sm as control
    import pmsmc, pmsmc.motulator
    spec = pmsmc.load("baldor.toml")                         # sampling.delay_samples = 1
    ctrl = control.VectorControlSystem(pmsmc.motulator.VectorController(spec))
    ctrl.set_torque_ref(lambda t: 20.0 * (t > 0.02))         # Nm, a torque-ripple spec
    res = motulator.drive.model.Simulation(mdl, ctrl).simulate(t_stop=0.1)

Owns: the mapping between motulator's signals (complex space vectors, peak-value scaling,
mechanical angle and speed) and the program's inputs and outputs (dq in the tables' frame,
electrical angle and speed). Must not: compute any part of the control law (the program
does), or reach into motulator beyond the protocol its control systems call.

The delays: motulator's drive model applies the duty ratios computed at a sampling instant
over the next sampling period (one sample of computation delay, ``Drive(delay=1)``), and its
control system rotates the voltage reference by ``k_comp T_s w_c`` before the modulation.
A pmsmc program made for ``sampling.delay_samples = d`` computes its voltage in the rotor
frame for the interval ``[k + d, k + d + 1]``, so the adapter sets ``k_comp = d + 1/2``, the
middle of that interval (1.5 for ``d = 1``, motulator's own value).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Sequence

from ._errors import spec_error
from ._program import Program

__all__ = ["VectorController", "Feedback", "References", "controller"]


@dataclass
class Feedback:
    """The feedback signals of one sampling instant, with the fields motulator's control
    systems set (``u_s``, ``u_dc``) and its plots read (``i_s``, ``w_m``, ``theta_c``...)."""

    u_dc: float = 0.0  #: DC-bus voltage (V)
    i_s: complex = 0j  #: measured stator current, controller (rotor) coordinates (A)
    u_s: complex = 0j  #: realized voltage, controller coordinates (set by the control system)
    u_s_zoh: complex = 0j  #: realized voltage of the ongoing period (not used)
    w_m: float = 0.0  #: electrical rotor speed (rad/s)
    w_M: float = 0.0  #: mechanical rotor speed (rad/s)
    w_c: float = 0.0  #: angular speed of the controller coordinates (rad/s)
    theta_c: float = 0.0  #: angle of the controller coordinates: the electrical rotor angle
    theta_m: float = 0.0  #: electrical rotor angle (rad)
    tau_M: float = 0.0  #: the program's torque estimate (Nm)
    i_s_model: complex = 0j  #: the program's behavior-model current (A)


@dataclass
class References:
    """The references of one sampling instant, with the fields motulator's control systems
    set (``d_abc``, ``u_s_lim``, ``w_M``, ``enabled``)."""

    T_s: float = 0.0  #: sampling period of the next control step (s)
    tau_M: float = 0.0  #: torque reference (Nm)
    psi_s: float = 0.0  #: not used by pmsmc's controllers
    i_s: complex = 0j  #: the program's current command (A)
    u_s: complex = 0j  #: the program's (limited) voltage command (V)
    u_s_lim: complex = 0j
    w_M: Optional[float] = None
    d_abc: Sequence[float] = (0.0, 0.0, 0.0)
    enabled: bool = True
    status: int = 0  #: the program's status word (inputs clamped at their declared range)
    outputs: dict = field(default_factory=dict)  #: every output of the step (engineering units)


class VectorController:
    """A compiled pmsmc controller as a motulator vector controller.

    Args:
        spec: the compiled spec (:class:`pmsmc.Spec`); its program runs bit-exact.
        current_ref: for a program without the torque-ripple controller (inputs ``id_ref``,
            ``iq_ref``), the current command (complex, A) as a function of motulator's
            torque reference; not used when the program takes ``torque_ref``.
        theta_offset: the electrical angle of the tables' d axis in motulator's rotor
            coordinates (rad), 0 when both put d on the magnet.

    The program's spec must match the drive: its ``sampling.period_s`` is the sampling
    period, its ``machine.pole_pairs`` converts motulator's mechanical angle and speed.
    """

    sensorless = False

    def __init__(
        self,
        spec: Any,
        *,
        current_ref: Optional[Callable[[float], complex]] = None,
        theta_offset: float = 0.0,
    ) -> None:
        m = spec.machine
        self.program: Program = spec.program()
        self.n_p = int(m["pole_pairs"])
        self.T_s = float(m["period_s"])
        self.k_comp = float(m["delay_samples"]) + 0.5
        self.theta_offset = float(theta_offset)
        self.current_ref = current_ref
        names = set(self.program.inputs)
        if "torque_ref" in names:
            self._mode = "torque"
        elif {"id_ref", "iq_ref"} <= names:
            if current_ref is None:
                raise spec_error(
                    "the program takes current commands (id_ref, iq_ref): give current_ref, "
                    "the current command as a function of the torque reference",
                    "current_ref",
                )
            self._mode = "current"
        else:
            raise spec_error(f"the program's inputs {sorted(names)} take neither torque_ref nor id_ref, iq_ref", "inputs")
        # a map without rotor position (2-D) makes a program without the input theta
        self._theta = "theta" in names
        for need in ("id", "iq", "omega"):
            if need not in names:
                raise spec_error(
                    f"the program has no input {need!r} (a spec with [sensors] takes counts: "
                    "drive it with Program.step yourself)",
                    "inputs",
                )
        for need in ("vd", "vq"):
            if need not in self.program.outputs:
                raise spec_error("the program has no voltage outputs vd, vq (emit the current controller)", "outputs")

    # -- motulator's vector-controller protocol -------------------------------------------
    def get_feedback(
        self,
        u_s_ab: Optional[complex],
        i_s_ab: complex,
        w_M_meas: Optional[float],
        theta_M_meas: Optional[float],
    ) -> Feedback:
        """The feedback from motulator's measurements (sensored: angle and speed)."""
        if w_M_meas is None or theta_M_meas is None:
            raise ValueError("pmsmc's controllers need the measured rotor angle and speed (sensored mode)")
        theta = self.n_p * theta_M_meas + self.theta_offset
        theta = math.remainder(theta, 2 * math.pi)
        w = self.n_p * w_M_meas
        i_s = cmath.exp(-1j * theta) * i_s_ab
        u = 0j if u_s_ab is None else cmath.exp(-1j * theta) * u_s_ab
        return Feedback(i_s=i_s, u_s_zoh=u, w_m=w, w_M=w_M_meas, w_c=w, theta_c=theta, theta_m=theta)

    def compute_output(self, tau_M_ref: float, fbk: Feedback) -> References:
        """One step of the program: the voltage reference in rotor coordinates."""
        x = {"id": fbk.i_s.real, "iq": fbk.i_s.imag, "omega": fbk.w_m}
        if self._theta:
            x["theta"] = fbk.theta_m
        if self._mode == "torque":
            x["torque_ref"] = tau_M_ref
        else:
            i_ref = complex(self.current_ref(tau_M_ref))  # type: ignore[misc]
            x["id_ref"], x["iq_ref"] = i_ref.real, i_ref.imag
        out = self.program.step(x)
        fbk.tau_M = float(out.get("torque_est", 0.0))
        fbk.i_s_model = complex(out.get("id_model", 0.0), out.get("iq_model", 0.0))
        return References(
            T_s=self.T_s,
            tau_M=tau_M_ref,
            i_s=complex(out.get("id_ref", 0.0), out.get("iq_ref", 0.0)),
            u_s=complex(out["vd"], out["vq"]),
            status=int(out.get("status", 0)),
            outputs=out,
        )

    def update(self, ref: References, fbk: Feedback) -> None:
        """Nothing to do: the program's state advanced in :meth:`compute_output`."""

    def post_process(self, ts: Any) -> None:
        """Nothing to transform: the time series are in rotor coordinates."""


def controller(spec: Any, **kw: Any):
    """``VectorControlSystem(VectorController(spec, **kw))``: a motulator control system in
    torque-control mode (set its reference with ``set_torque_ref``)."""
    import motulator.drive.control.sm as control

    return control.VectorControlSystem(VectorController(spec, **kw))

