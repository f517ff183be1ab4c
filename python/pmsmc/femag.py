"""Tables from FEMAG results read by femagtools (``pip install femagtools``).

femagtools' ``femagtools.bch.Reader`` reads FEMAG's BCH/BATCH result files; this module
turns the per-position tables of a "Fast Psid-Psiq-Identification" or "Fast LD-LQ-Identification"
run (the phase flux linkages, phase currents and torque at every rotor position of every
operating point) into
the ``tables`` section of :meth:`pmsmc.Spec.from_dict`, in dq, with the rotor position::

    import femagtools.bch, pmsmc, pmsmc.femag
    bch = femagtools.bch.read("psidq-losses.BATCH")
    spec = pmsmc.Spec.from_dict({..., "machine": {"pole_pairs": pmsmc.femag.pole_pairs(bch), ...},
                                 "tables": pmsmc.femag.from_bch(bch)})

Owns: the dq transform of femagtools' phase quantities: the electrical angle
``theta_el = p theta_mech + offset``, with the offset that puts the no-load flux linkage's
fundamental on +d (from the run whose currents are all zero), and the amplitude-invariant
Park transform of the currents and flux linkages at it (windings 1, 2, 3 are phases a, b, c).
Must not: snap, resample or check the tables (pmsmc's front end does, with the same rules
as for every format), or read the file itself (femagtools does).
"""

from __future__ import annotations

import math
import os
from typing import Any, Dict, Union

import numpy as np

from ._errors import spec_error

__all__ = ["from_bch", "pole_pairs"]

_PSIDQ = "Fast Psid-Psiq-Identification"
_LDLQ = "Fast LD-LQ-Identification"


def _reader(source: Any):
    if hasattr(source, "flux") and hasattr(source, "torque"):
        return source
    try:
        import femagtools.bch
    except ImportError as e:  # pragma: no cover - the message is what matters
        raise ImportError("pmsmc.femag needs femagtools: pip install femagtools") from e
    path = os.fspath(source)
    if not os.path.isfile(path):
        raise spec_error(f"{path}: no such FEMAG result file", "femag")
    return femagtools.bch.read(path)


def pole_pairs(source: Union[str, "os.PathLike[str]", Any]) -> int:
    """The pole pairs of a FEMAG result (``machine.pole_pairs`` of the spec)."""
    r = _reader(source)
    try:
        return int(r.machine["p"])
    except (KeyError, TypeError, ValueError):
        raise spec_error("the FEMAG result names no number of pole pairs", "femag") from None


def from_bch(source: Union[str, "os.PathLike[str]", Any]) -> Dict[str, Any]:
    """The ``tables`` section of :meth:`pmsmc.Spec.from_dict` from a FEMAG result.

    Args:
        source: a BCH/BATCH file path (read with ``femagtools.bch.read``) or a
            ``femagtools.bch.Reader`` that has read one.

    Returns:
        For a psid-psiq run, the long form, one row per operating point and rotor position
        (position fastest):
        ``id``, ``iq`` (A, peak), ``theta`` (electrical deg, wrapped to [0, 360)),
        ``psi_d``, ``psi_q`` (Vs, peak) and ``torque`` (Nm) as 1-D arrays, with ``units``.
        The no-load run is left out when another run also has zero current (the identification
        grid's own (0, 0) point), so no operating point appears twice. The last position
        repeating the first one period later stays: pmsmc checks it against
        ``tables.periodicity_tolerance`` and drops it.

        For an LD-LQ run (operating points on a grid of current amplitude and phase), the
        same rows over ``i`` (A, peak), ``beta`` (deg, pmsmc's ``"from-q"``: FEMAG's beta
        negated, so ``beta_convention`` is set) and ``theta``; the spec must add
        ``resample`` (the (id, iq) grid inside the polar one, docs/spec.md).

    Raises:
        SpecError: a run type other than a psid-psiq identification, missing phases or
            positions, or no zero-current run to find the d axis from.
    """
    r = _reader(source)
    kind = getattr(r, "type", None) or ""
    if not (kind.startswith(_PSIDQ) or kind.startswith(_LDLQ)):
        raise spec_error(
            f"a {kind or 'FEMAG'!r} result: from_bch reads the per-position tables of a "
            f"{_PSIDQ!r} or {_LDLQ!r} run",
            "femag",
        )
    p = pole_pairs(r)
    flux = r.flux
    if not all(k in flux for k in ("1", "2", "3")):
        raise spec_error(f"expected the flux tables of windings 1, 2, 3, found {sorted(flux)}", "femag")
    n = len(flux["1"])
    if len(flux["2"]) != n or len(flux["3"]) != n or len(r.torque) != n:
        raise spec_error(
            f"windings 1, 2, 3 have {len(flux['1'])}, {len(flux['2'])}, {len(flux['3'])} flux "
            f"tables and there are {len(r.torque)} torque tables; expected one of each per run",
            "femag",
        )
    runs = []
    for k in range(n):
        w = [flux[key][k] for key in ("1", "2", "3")]
        theta_m = np.asarray(w[0]["displ"], dtype=np.float64)
        cur = np.array([x["current_k"] for x in w], dtype=np.float64)
        psi = np.array([x["flux_k"] for x in w], dtype=np.float64)
        tq = np.asarray(r.torque[k]["torque"], dtype=np.float64)
        angle = np.asarray(r.torque[k]["angle"], dtype=np.float64)
        if cur.shape != (3, theta_m.size) or psi.shape != (3, theta_m.size) or tq.size != theta_m.size:
            raise spec_error(f"run {k}: the phases and the torque have different numbers of positions", "femag")
        if not np.allclose(angle, theta_m, atol=1e-6):
            raise spec_error(f"run {k}: the torque table's angles are not the flux tables' positions", "femag")
        runs.append((theta_m, cur, psi, tq))
    # the no-load run: the d axis is where phase a's no-load flux linkage peaks
    peak = [float(np.max(np.abs(c))) for _, c, _, _ in runs]
    scale = max(peak) if peak else 0.0
    zero = [k for k, m in enumerate(peak) if m <= 1e-9 * max(scale, 1.0)]
    if not zero:
        raise spec_error("no run with all currents zero: the d axis cannot be found from the no-load flux", "femag")
    theta_m, _, psi0, _ = runs[zero[0]]
    offset = _d_axis_offset(p * np.radians(theta_m), psi0[0])
    dq = []
    for theta_m, cur, psi, tq in runs:
        th = p * np.radians(theta_m) + offset
        dq.append((th, *_park(cur, th), *_park(psi, th), tq))
    if kind.startswith(_LDLQ):
        return _polar(r, dq, zero[0])
    keep = [k for k in range(n) if not (k == zero[0] and len(zero) > 1)]
    cols: Dict[str, list] = {c: [] for c in ("id", "iq", "theta", "psi_d", "psi_q", "torque")}
    for k in keep:
        th, i_d, i_q, p_d, p_q, tq = dq[k]
        for c, v in zip(("theta", "id", "iq", "psi_d", "psi_q", "torque"), (np.degrees(th) % 360.0, i_d, i_q, p_d, p_q, tq)):
            cols[c].append(v)
    out: Dict[str, Any] = {c: np.concatenate(v) for c, v in cols.items()}
    out["units"] = {"theta": "deg"}
    return out


def _polar(r: Any, dq: list, no_load: int) -> Dict[str, Any]:
    """The rows of an LD-LQ identification: operating points on a grid of current amplitude
    and phase, in the file's order after the no-load run: the phases in turn, each with its
    amplitudes from zero up (femagtools' ``ldq["i1"]`` amplitudes, rms, and ``ldq["beta"]``).
    The phase of a zero-current point is that of its group. ``beta`` is pmsmc's ``"from-q"``
    (``id = -I sin(beta)``, ``iq = I cos(beta)``; FEMAG's beta has the other sign)."""
    ldq = getattr(r, "ldq", None) or {}
    if "i1" not in ldq or "beta" not in ldq:
        raise spec_error("an LD-LQ result without its current and beta grid (ldq i1, beta)", "femag")
    n_i, n_b = len(ldq["i1"]), len(ldq["beta"])
    runs = [k for k in range(len(dq)) if k != no_load]
    if len(runs) != n_i * n_b:
        raise spec_error(
            f"{len(runs)} operating points besides the no-load run, for a grid of {n_i} currents "
            f"x {n_b} phases", "femag",
        )
    i_peak = np.sqrt(2.0) * np.asarray(ldq["i1"], dtype=np.float64)
    cols: Dict[str, list] = {c: [] for c in ("i", "beta", "theta", "psi_d", "psi_q", "torque")}
    for g in range(n_b):
        group = runs[g * n_i : (g + 1) * n_i]
        amps = [float(np.mean(np.hypot(dq[k][1], dq[k][2]))) for k in group]
        phases = [math.degrees(math.atan2(-np.mean(dq[k][1]), np.mean(dq[k][2]))) for k, a in zip(group, amps) if a > 1e-6]
        if not phases or not np.allclose(amps, i_peak, rtol=2e-3, atol=1e-3) or np.ptp(phases) > 0.5:
            raise spec_error(
                f"operating points {group[0]}..{group[-1]}: currents {np.round(amps, 3).tolist()} A at "
                f"phases {np.round(phases, 2).tolist()} deg, not one phase with the amplitudes "
                f"{np.round(i_peak, 3).tolist()} A (peak): the run order is not the grid's",
                "femag",
            )
        # the file's own grid value, which the currents must confirm
        grid = [-float(b) for b in ldq["beta"]]
        beta = min(grid, key=lambda b: abs(b - float(np.mean(phases))))
        if abs(beta - float(np.mean(phases))) > 0.5:
            raise spec_error(
                f"operating points {group[0]}..{group[-1]}: phase {np.mean(phases):.2f} deg (from-q) is "
                f"none of the file's betas {grid}", "femag",
            )
        for k, amp in zip(group, i_peak):
            th, _, _, p_d, p_q, tq = dq[k]
            m = th.size
            for c, v in zip(
                ("i", "beta", "theta", "psi_d", "psi_q", "torque"),
                (np.full(m, amp), np.full(m, beta), np.degrees(th) % 360.0, p_d, p_q, tq),
            ):
                cols[c].append(v)
    out: Dict[str, Any] = {c: np.concatenate(v) for c, v in cols.items()}
    out["units"] = {"beta": "deg", "theta": "deg"}
    out["beta_convention"] = "from-q"
    return out


def _d_axis_offset(theta_el: np.ndarray, psi_a: np.ndarray) -> float:
    """The offset (rad) that puts the fundamental of ``psi_a(theta_el)`` on +d: with
    ``theta = theta_el + offset``, ``psi_a ~ |c| cos(theta)``. A repeated period-end
    sample is left out of the fit."""
    th, x = theta_el, psi_a
    if th.size > 1 and math.isclose(th[-1] - th[0], 2 * math.pi, abs_tol=1e-6):
        th, x = th[:-1], x[:-1]
    c = np.sum(x * np.exp(-1j * th))
    return float(np.angle(c))


def _park(abc: np.ndarray, theta: np.ndarray):
    """The amplitude-invariant Park transform of phase values ``abc`` (3 x n) at ``theta``."""
    a = 2 * math.pi / 3
    d = (2 / 3) * (abc[0] * np.cos(theta) + abc[1] * np.cos(theta - a) + abc[2] * np.cos(theta + a))
    q = -(2 / 3) * (abc[0] * np.sin(theta) + abc[1] * np.sin(theta - a) + abc[2] * np.sin(theta + a))
    return d, q
