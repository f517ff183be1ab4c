"""A controller spec, compiled: load it from a file or build it from a dict of numpy arrays.

Owns: turning a dict into the spec file and table file the compiler reads (so a dict is
validated by exactly the rules of a file, docs/spec.md), and the Pythonic face of the
compiled spec: the check report, the back ends, the golden vectors, the scenarios, the
interpreter. Must not: validate what the compiler validates, or emit anything itself.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Union

import numpy as np

from . import _native
from ._errors import PmsmcError, spec_error
from ._program import Program

__all__ = ["Spec", "load"]

PathLike = Union[str, "os.PathLike[str]"]

#: The table columns a dict may give as arrays, with the unit assumed when ``units`` does
#: not name one (SI: A, Vs, Nm, H, rad).
COLUMN_UNITS = {
    "id": "A",
    "iq": "A",
    "i": "A",
    "beta": "rad",
    "theta": "rad",
    "psi_d": "Vs",
    "psi_q": "Vs",
    "torque": "Nm",
    "ld": "H",
    "lq": "H",
    "psi_m": "Vs",
}
_AXES = ("id", "iq", "i", "beta", "theta")
_SPEC_FILE = "pmsmc.toml"
_TABLE_FILE = "tables.json"


def load(spec_path: PathLike) -> "Spec":
    """Load and compile the spec at ``spec_path`` (a ``pmsmc.toml``): what ``pmsmc check``
    does. Raises :class:`pmsmc.SpecError` naming the file, line and key on bad input."""
    return Spec.load(spec_path)


class Spec:
    """A compiled controller spec: the spec, its tables, the behavior model and the
    quantized program, checked.

    Make one with :func:`pmsmc.load` (a spec file) or :meth:`Spec.from_dict` (a dict of the
    spec's sections, the tables as numpy arrays). Bad input raises :class:`SpecError` when
    the spec is made, so a ``Spec`` object is always a valid one.
    """

    def __init__(self, native: "_native.NativeSpec", path: Optional[Path]) -> None:
        self._n = native
        self._path = path
        # the temporary files of a dict spec, as its notes name them
        self._renames: Dict[str, str] = {}

    # -- making one ----------------------------------------------------------------------
    @classmethod
    def load(cls, spec_path: PathLike) -> "Spec":
        """See :func:`pmsmc.load`."""
        path = Path(spec_path)
        return cls(_native.NativeSpec.compile(str(path)), path)

    @classmethod
    def from_dict(
        cls,
        d: Mapping[str, Any],
        *,
        folder: Optional[PathLike] = None,
        base: Optional[PathLike] = None,
    ) -> "Spec":
        """A spec from a dict of its sections, as the TOML file has them (docs/spec.md).

        ``d["tables"]`` either names a table file (``"file"``, relative to ``base``, the
        current folder by default, with its ``format`` and ``columns``: a dict read from a
        spec file with ``tomllib`` works with ``base`` its folder) or holds the tables as
        arrays:

        - the axes ``"id"``, ``"iq"`` (or ``"i"``, ``"beta"``) and, optionally, ``"theta"``:
          1-D arrays;
        - the values ``"psi_d"``, ``"psi_q"`` and optionally ``"torque"`` (or ``"ld"``,
          ``"lq"``, ``"psi_m"``): arrays of shape ``(n_id, n_iq[, n_theta])`` (or
          ``(n_i, n_beta[, n_theta])``), or 1-D arrays of one value per row like the axes
          (the long form: one row per operating point and position, theta fastest);
        - ``"units"``: a dict of the columns' units where they are not SI (A, Vs, Nm, H,
          rad): ``{"theta": "deg"}``; ``"theta_frame"``: ``"electrical"`` (default) or
          ``"mechanical"``; ``"theta_offset_deg"``; with a ``beta`` array, the sign
          convention ``tables.beta`` is ``"beta_convention"`` (``"from-q"`` or ``"from-d"``);
        - any other key of ``[tables]`` (``beta = "from-q"``, ``resample``, ``repair``, ...).

        With ``folder`` the spec and table files are written there (``pmsmc.toml``,
        ``tables.json``; ``pmsmc check FOLDER/pmsmc.toml`` reads them) and errors name them;
        without it they go to a temporary folder that is removed once compiled, and an
        error names the dict's key (``file`` and ``line`` None; a table error keeps the row
        number in ``line``).
        """
        if not isinstance(d, Mapping):
            raise spec_error(f"expected a dict of the spec's sections, got {type(d).__name__}")
        spec = {k: v for k, v in d.items()}
        tables = spec.get("tables")
        payload: Optional[Dict[str, Any]] = None
        if isinstance(tables, Mapping) and "file" not in tables:
            spec["tables"], payload = _tables_section(tables)
        elif isinstance(tables, Mapping):
            t = dict(tables)
            t["file"] = str((Path(base) if base is not None else Path.cwd()) / Path(t["file"]))
            spec["tables"] = t
        text = _native.toml_text(spec)
        keep = folder is not None
        where = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="pmsmc-"))
        try:
            where.mkdir(parents=True, exist_ok=True)
            if payload is not None:
                (where / _TABLE_FILE).write_text(json.dumps(payload), encoding="utf-8")
            (where / _SPEC_FILE).write_text(
                "# written by pmsmc.Spec.from_dict\n" + text, encoding="utf-8"
            )
            try:
                native = _native.NativeSpec.compile(str(where / _SPEC_FILE))
            except PmsmcError as e:
                if keep:
                    raise
                raise _from_dict_error(e, where) from None
        finally:
            if not keep:
                shutil.rmtree(where, ignore_errors=True)
        spec_obj = cls(native, where / _SPEC_FILE if keep else None)
        if not keep:
            spec_obj._renames = {
                str(where / _TABLE_FILE): "the spec dict's tables",
                str(where / _SPEC_FILE): "the spec dict",
            }
        return spec_obj

    # -- what it is ----------------------------------------------------------------------
    @property
    def path(self) -> Optional[Path]:
        """The spec file, or None for a dict spec compiled from a temporary folder."""
        return self._path

    @property
    def name(self) -> str:
        """``controller.name``."""
        return self._n.name

    @property
    def prefix(self) -> str:
        """``controller.prefix``: the C symbol prefix and file name."""
        return self._n.prefix

    @property
    def machine(self) -> Dict[str, Any]:
        """Machine constants and sampling in SI units: ``pole_pairs``, ``resistance_ohm``,
        ``period_s``, ``delay_samples``, ``dc_link_v``, ``vmax_v`` (the voltage limit), and
        the controllers emitted (``torque_ripple``, ``current_controller``)."""
        return dict(self._n.machine())

    @property
    def notes(self) -> List[str]:
        """What the front end adjusted or assumed, one line each (``pmsmc check`` prints them)."""
        notes = list(self._n.notes())
        for path, what in self._renames.items():
            notes = [n.replace(path, what) for n in notes]
        return notes

    def __repr__(self) -> str:
        return f"<pmsmc.Spec {self.prefix!r}: {self.name}>"

    def summary(self) -> str:
        """The text ``pmsmc check`` prints: grid, ranges, formats, table bytes, bounds."""
        return self._n.summary()

    # -- the compiler's results ----------------------------------------------------------
    def check(self) -> Dict[str, Any]:
        """The check report (``pmsmc check --report FILE.json``): per table its
        representation, bytes and errors; per output and next state its format, proven
        range, error bound and budget. A fresh dict on every call."""
        return json.loads(self._n.check_json())

    def compile(self, target: str = "c", *, out: PathLike, numeric: str = "fixed") -> List[Path]:
        """Write the emitted code into the folder ``out`` (created if missing), as
        ``pmsmc compile SPEC --target TARGET --out OUT`` does, all files or none.

        Args:
            target: ``"c"`` (``<prefix>.h``, ``<prefix>.c``), ``"rust"`` (``<prefix>.rs``),
                ``"hls"`` (the Vitis HLS folder with its testbench), ``"verilog"`` (the RTL
                of both settings with its Verilator testbench, docs/rtl.md).
            out: the output folder.
            numeric: ``"fixed"`` (the fixed-point step) or ``"f32"`` (the same program in
                float, C only).

        Returns:
            The paths written.
        """
        return [Path(p) for p in self._n.emit(target, numeric, str(out))]

    def vectors(self, out: PathLike, *, count: int = 1000, trace: bool = False) -> List[Path]:
        """Write golden vectors and the C harnesses that check a C build against them, as
        ``pmsmc vectors SPEC --out OUT --count COUNT [--trace]``. Returns the paths."""
        return [Path(p) for p in self._n.vectors(str(out), int(count), bool(trace))]

    def program(self) -> Program:
        """A fresh :class:`Program` (from the reset state) for the exact interpreter."""
        return Program(self._n.program())

    def flux_map(self) -> Dict[str, Any]:
        """The tables as the front end read them (after unit conversion, snapping and
        resampling), before the behavior model: ``id``, ``iq`` (A) and ``theta``
        (electrical rad, increasing from the first position) as 1-D arrays; ``psi_d``,
        ``psi_q`` (Vs) and ``torque`` (Nm, or None when the table had none) of shape
        ``(n_id, n_iq, n_theta)``."""
        m = self._n.flux_map()
        dims = tuple(m["dims"])
        r: Dict[str, Any] = {k: np.array(m[k], dtype=np.float64) for k in ("id", "iq", "theta")}
        for k in ("psi_d", "psi_q", "torque"):
            r[k] = None if m[k] is None else np.array(m[k], dtype=np.float64).reshape(dims)
        return r

    def simulate(
        self,
        scenario: str = "ripple",
        *,
        traces: bool = True,
        plant_delay: Optional[int] = None,
        dead_time_s: Optional[float] = None,
        ideal_sensors: bool = False,
    ) -> Dict[str, Any]:
        """Run a closed-loop scenario on the independent plant, as ``pmsmc simulate SPEC
        --scenario NAME`` does: the compiled program (exact interpreter) and the f64
        reference, each against its own plant, with their baselines.

        Args:
            scenario: one of :func:`pmsmc.scenarios` (``"ripple"``, ``"harmonics"``,
                ``"step"``, ``"mismatch"``, ``"startup"``), or ``"all"``.
            traces: also return every run's time series.
            plant_delay, dead_time_s, ideal_sensors: the CLI's ``--plant-delay``,
                ``--dead-time-s`` and ``--ideal-sensors``.

        Returns:
            ``{"metrics": dict, "table": str (Markdown), "traces": {run: {column: array}},
            "figures": {name: chart dict}, "plant": str}``; for ``"all"`` a dict of those
            by scenario name (scenarios that need the torque-ripple controller are left
            out when the spec does not emit it).
        """
        if scenario == "all":
            emits_torque = self.machine["torque_ripple"]
            return {
                name: self.simulate(
                    name, traces=traces, plant_delay=plant_delay,
                    dead_time_s=dead_time_s, ideal_sensors=ideal_sensors,
                )
                for name, needs_torque in _native.scenarios()
                if emits_torque or not needs_torque
            }
        metrics, table, trace_csv, figures, plant = self._n.simulate(
            scenario, traces, plant_delay, dead_time_s, ideal_sensors
        )
        m = json.loads(metrics)
        return {
            "metrics": m["scenarios"][scenario],
            "table": table,
            "traces": {_stem(name): _csv_columns(text) for name, text in trace_csv},
            "figures": {_stem(name): _figure(f) for name, f in figures},
            "plant": plant,
            "setup": {k: v for k, v in m.items() if k != "scenarios"},
        }


def targets() -> List[str]:
    """The names :meth:`Spec.compile` takes."""
    return list(_native.targets())


def scenarios() -> List[str]:
    """The names :meth:`Spec.simulate` takes (besides ``"all"``)."""
    return [n for n, _ in _native.scenarios()]


# -- from_dict helpers ---------------------------------------------------------------------
def _tables_section(t: Mapping[str, Any]):
    """The ``[tables]`` section and the JSON table file of a dict's arrays."""
    t = dict(t)
    units = t.pop("units", {}) or {}
    if not isinstance(units, Mapping):
        raise spec_error("expected a dict of column units, e.g. {\"theta\": \"deg\"}", "tables.units")
    frame = t.pop("theta_frame", None)
    convention = t.pop("beta_convention", None)
    offset = t.pop("theta_offset_deg", None)
    arrays: Dict[str, np.ndarray] = {}
    for name in COLUMN_UNITS:
        if name not in t or (name == "beta" and isinstance(t[name], str)):
            continue
        a = np.asarray(t.pop(name))
        key = f"tables.{name}"
        if a.dtype.kind not in "iuf" or a.ndim == 0:
            raise spec_error(f"expected an array of numbers, got {a.dtype} of shape {a.shape}", key)
        a = a.astype(np.float64)
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            raise spec_error(f"element {tuple(int(i) for i in bad[0])} is {a[tuple(bad[0])]}; every value must be finite", key)
        arrays[name] = a
    unknown = [k for k in units if k not in arrays]
    if unknown:
        raise spec_error(f"units for {unknown}, which are not arrays of the tables", "tables.units")
    polar = "i" in arrays or "beta" in arrays
    axes = list(("i", "beta") if polar else ("id", "iq"))
    if "theta" in arrays:
        axes.append("theta")
    for ax in axes:
        if ax not in arrays:
            raise spec_error(f"missing the axis {ax!r} (a 1-D array)", f"tables.{ax}")
        if arrays[ax].ndim != 1:
            raise spec_error(f"an axis is a 1-D array, got shape {arrays[ax].shape}", f"tables.{ax}")
    values = [k for k in arrays if k not in _AXES]
    if not values:
        raise spec_error("no value arrays: give psi_d and psi_q (or ld, lq, psi_m)", "tables")
    gridded = any(arrays[k].ndim > 1 for k in values)
    if gridded:
        shape = tuple(len(arrays[a]) for a in axes)
        for k in values:
            if arrays[k].shape != shape:
                raise spec_error(
                    f"shape {arrays[k].shape}, expected {shape}: one value per ({', '.join(axes)})", f"tables.{k}"
                )
        t.setdefault("dims", list(axes))
    else:
        lengths = {k: len(v) for k, v in arrays.items()}
        if len(set(lengths.values())) > 1:
            raise spec_error(
                f"1-D arrays of different lengths {lengths}: the long form has one value per row in each, "
                f"the gridded form values of shape ({', '.join('n_' + a for a in axes)})",
                "tables",
            )
    columns: Dict[str, Any] = {}
    for k in arrays:
        c: Dict[str, Any] = {"name": k, "unit": str(units.get(k, COLUMN_UNITS[k]))}
        if k == "theta":
            if frame is not None:
                c["frame"] = frame
            if offset is not None:
                c["offset_deg"] = offset
        columns[k] = c
    if "ld" in arrays:
        t.setdefault("form", "inductance")
    if convention is not None:
        t["beta"] = convention
    t["file"] = _TABLE_FILE
    t["format"] = "json"
    t["columns"] = columns
    return t, {k: v.tolist() for k, v in arrays.items()}


def _from_dict_error(e: PmsmcError, folder: Path) -> PmsmcError:
    """An error about the temporary files of a dict spec, about the dict instead."""
    spec, tables = str(folder / _SPEC_FILE), str(folder / _TABLE_FILE)
    if e.file not in (spec, tables):
        return e
    where = "the spec dict" if e.file == spec else "the spec dict's tables"
    line = None if e.file == spec else e.line
    text = "error: " + where + (f", row {line}" if line is not None else "") + ": "
    text += (f"`{e.key}`: " if e.key else "") + e.message.replace(tables, "the tables").replace(spec, "the spec")
    cls = type(e)
    return cls(text, message=e.message, file=None, line=line, column=None, key=e.key, kind=e.kind)


def _stem(name: str) -> str:
    return name.rsplit(".", 1)[0]


def _csv_columns(text: str) -> Dict[str, np.ndarray]:
    """A scenario's trace CSV (header line, numbers) as columns."""
    lines = text.splitlines()
    header = lines[0].split(",")
    data = np.array([[float(x) for x in l.split(",")] for l in lines[1:] if l], dtype=np.float64)
    data = data.reshape(-1, len(header))
    cols = {h: data[:, k].copy() for k, h in enumerate(header)}
    if "k" in cols:
        cols["k"] = cols["k"].astype(np.int64)
    return cols


def _figure(f: Mapping[str, Any]) -> Dict[str, Any]:
    f = dict(f)
    if f["kind"] == "lines":
        f["lines"] = [
            {**l, "x": np.asarray(l["x"], dtype=np.float64), "y": np.asarray(l["y"], dtype=np.float64)}
            for l in f["lines"]
        ]
    else:
        f["groups"] = [{**g, "values": np.asarray(g["values"], dtype=np.float64)} for g in f["groups"]]
    return f
