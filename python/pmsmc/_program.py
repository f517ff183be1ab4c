"""A compiled controller run by pmsmc's exact interpreter, one step or a whole trace.

Owns: the mapping between named inputs/outputs/states and the interpreter's raw arrays,
and the numpy views of them. Must not: compute a step (the interpreter in the extension
does, the oracle every back end is bit-identical to), or convert units another way than
the extension does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Mapping, Optional, Tuple, Union

import numpy as np

from . import _native
from ._errors import spec_error

__all__ = ["Program", "Port"]

Number = Union[int, float]


@dataclass(frozen=True)
class Port:
    """One input, output or state variable of the step.

    Attributes:
        name: the field name (as in ``<prefix>_inputs_t`` of the C header).
        unit: engineering unit (``"A"``, ``"V"``, ``"rad"``, ``"counts"``, ...).
        kind: ``"fixed"`` (a fixed-point number), ``"angle"`` (a binary angle, ``uint32``,
            2**32 per electrical revolution) or ``"integer"`` (counts, the status word).
        ctype: the C field's type, ``"int16_t"``, ``"int32_t"`` or ``"uint32_t"``.
        width: word length of the format, bits.
        frac: fraction bits (``value = raw * 2**-frac``).
        lsb: the engineering value of one raw count.
        lo, hi: the declared range (inputs, states) or the proven range (outputs).
        doc: what it is.
    """

    name: str
    unit: str
    kind: str
    ctype: str
    width: int
    frac: int
    lsb: float
    lo: float
    hi: float
    doc: str


def _ports(items) -> Tuple[Port, ...]:
    fields = Port.__dataclass_fields__
    return tuple(Port(**{k: d[k] for k in fields}) for d in items)


class Program:
    """The quantized program of a spec, run by the exact interpreter.

    Every value equals, bit for bit, what the emitted C, Rust and HLS C++ compute from the
    same raw inputs and state. Make one with :meth:`pmsmc.Spec.program`; it starts from the
    reset state, and :meth:`step` and :meth:`run` carry the state forward like the
    controller in firmware.

    Inputs and outputs are in engineering units by default (A, V, rad, rad/s, Nm; floats):
    an input is rounded to its format's nearest value (ties away from zero) and saturated,
    NaN to its minimum, as ``<prefix>_in_<field>_from_si`` does but from double precision;
    an angle in rad wraps to the nearest binary angle. With ``raw=True`` they are the raw
    integers of the C API (an input beyond its field saturates, as
    ``<prefix>_in_<field>_from_raw``; an angle's low 32 bits). Integer fields (counts, the
    status word) are integers either way.
    """

    def __init__(self, native: "_native.NativeProgram") -> None:
        self._p = native
        self.input_ports: Tuple[Port, ...] = _ports(native.inputs())
        self.output_ports: Tuple[Port, ...] = _ports(native.outputs())
        self.state_ports: Tuple[Port, ...] = _ports(native.states())
        self._state = list(native.reset_state())
        self._out_lsb = np.array(native.lsbs(False), dtype=np.float64)
        self._state_lsb = np.array(native.lsbs(True), dtype=np.float64)

    # -- description ---------------------------------------------------------------------
    @property
    def prefix(self) -> str:
        """The C symbol prefix (and Rust module name) of the program."""
        return self._p.prefix

    @property
    def inputs(self) -> Tuple[str, ...]:
        """Input names, in the order of the C struct."""
        return tuple(p.name for p in self.input_ports)

    @property
    def outputs(self) -> Tuple[str, ...]:
        """Output names, in order."""
        return tuple(p.name for p in self.output_ports)

    @property
    def states(self) -> Tuple[str, ...]:
        """State variable names, in order."""
        return tuple(p.name for p in self.state_ports)

    @property
    def status_bits(self) -> Tuple[str, ...]:
        """The inputs whose clamp sets bit k of ``status`` (k = 0 first); empty without it."""
        return tuple(self._p.status_bits())

    @property
    def overflows(self) -> int:
        """Interpreter results that left their format, over all runs (the proof says 0)."""
        return self._p.overflows

    def __repr__(self) -> str:
        return f"<pmsmc.Program {self.prefix}: inputs {list(self.inputs)}, outputs {list(self.outputs)}>"

    # -- state ---------------------------------------------------------------------------
    def reset(self) -> None:
        """Go back to the reset state (what ``<prefix>_reset`` sets)."""
        self._state = list(self._p.reset_state())

    @property
    def state(self) -> Dict[str, int]:
        """The raw state the next step starts from (assignable, a dict of every variable)."""
        return dict(zip(self.states, self._state))

    @state.setter
    def state(self, value: Mapping[str, int]) -> None:
        self._state = self._state_vector(value)

    @property
    def state_si(self) -> Dict[str, float]:
        """The state the next step starts from, in engineering units."""
        return {n: float(v) * float(l) for n, v, l in zip(self.states, self._state, self._state_lsb)}

    def _state_vector(self, value: Mapping[str, int]) -> list:
        missing = [n for n in self.states if n not in value]
        extra = [k for k in value if k not in self.states]
        if missing or extra:
            raise spec_error(
                f"a state gives every variable {list(self.states)} as a raw integer"
                + (f"; missing {missing}" if missing else "")
                + (f"; unknown {extra}" if extra else ""),
                "state",
            )
        return [int(value[n]) for n in self.states]

    # -- running -------------------------------------------------------------------------
    def step(self, inputs: Mapping[str, Number], *, raw: bool = False) -> Dict[str, Number]:
        """One step from the current state; returns the outputs by name.

        ``inputs`` gives every input by name (see :attr:`inputs`), in engineering units, or
        raw integers with ``raw=True``.
        """
        out = self.run({k: [v] for k, v in inputs.items()}, raw=raw)
        return {k: v[0].item() for k, v in out.items()}

    def run(
        self,
        inputs: Mapping[str, "np.typing.ArrayLike"],
        *,
        raw: bool = False,
        states: bool = False,
        starts: Optional[Mapping[str, "np.typing.ArrayLike"]] = None,
    ) -> Dict[str, np.ndarray]:
        """Run a trace: one step per element of the input arrays.

        Args:
            inputs: every input by name: 1-D arrays of one length (the steps), or scalars
                held over the whole trace. Engineering units, or raw integers with ``raw``.
            raw: raw integers in and out (int64 arrays), instead of engineering units.
            states: also return the state after every step, as ``"state.<name>"`` (raw
                with ``raw``, else engineering units).
            starts: raw states to start each step from (a dict of every state variable,
                arrays of the trace's length), as the records of ``pmsmc vectors`` give them;
                without it each step starts from the state the previous one left.

        Returns:
            The outputs by name (float64 in engineering units; int64 when raw, and for
            integer fields), and with ``states`` the states after each step. Without
            ``starts`` the program's state is left after the last step.
        """
        x, n = self._input_matrix(inputs, raw)
        native = self._p
        if starts is not None:
            s = np.stack([self._column(starts, name, n, True, "starts") for name in self.states], axis=1)
            starts_b: Optional[bytes] = np.ascontiguousarray(s, dtype="<i8").tobytes()
        else:
            starts_b = None
        out_b, st_b, last = native.run(x, n, self._state, starts_b, states)
        if starts is None:
            self._state = list(last)
        out = np.frombuffer(out_b, dtype="<i8").reshape(n, len(self.output_ports))
        result: Dict[str, np.ndarray] = {}
        for k, p in enumerate(self.output_ports):
            result[p.name] = self._view(out[:, k], p, raw, self._out_lsb[k])
        if states and st_b is not None:
            st = np.frombuffer(st_b, dtype="<i8").reshape(n, len(self.state_ports))
            for k, p in enumerate(self.state_ports):
                result["state." + p.name] = self._view(st[:, k], p, raw, self._state_lsb[k])
        return result

    @staticmethod
    def _view(col: np.ndarray, p: Port, raw: bool, lsb: float) -> np.ndarray:
        if raw or p.kind == "integer":
            return np.array(col, dtype=np.int64)
        return col.astype(np.float64) * lsb

    def _column(self, m: Mapping, name: str, n: Optional[int], integer: bool, what: str) -> np.ndarray:
        if name not in m:
            raise spec_error(f"missing {name!r}; {what} are {list(self.states if what == 'starts' else self.inputs)}", what)
        a = np.asarray(m[name])
        if a.ndim == 0:
            a = np.full(1 if n is None else n, a)
        if a.ndim != 1:
            raise spec_error(f"{name!r}: expected a 1-D array or a scalar, got shape {a.shape}", what)
        if n is not None and a.shape[0] != n:
            raise spec_error(f"{name!r} has {a.shape[0]} steps, the others {n}", what)
        if integer:
            if a.dtype.kind == "f":
                if not np.all(np.isfinite(a)) or np.any(a != np.round(a)):
                    raise spec_error(f"{name!r}: raw values are integers", what)
            elif a.dtype.kind not in "iub":
                raise spec_error(f"{name!r}: raw values are integers, got {a.dtype}", what)
            if a.dtype.kind == "u" and a.size and int(a.max()) > np.iinfo(np.int64).max:
                raise spec_error(f"{name!r}: a raw value beyond int64", what)
            return a.astype(np.int64)
        if a.dtype.kind not in "iufb":
            raise spec_error(f"{name!r}: expected numbers, got {a.dtype}", what)
        return a.astype(np.float64)

    def _input_matrix(self, inputs: Mapping, raw: bool) -> Tuple[bytes, int]:
        extra = [k for k in inputs if k not in self.inputs]
        if extra:
            raise spec_error(f"unknown inputs {extra}; the inputs are {list(self.inputs)}", "inputs")
        lengths = {np.asarray(v).shape[0] for v in inputs.values() if np.ndim(v) == 1}
        if len(lengths) > 1:
            raise spec_error(f"the input arrays have different lengths {sorted(lengths)}", "inputs")
        n = lengths.pop() if lengths else 1
        cols = [self._column(inputs, p.name, n, raw, "inputs") for p in self.input_ports]
        if raw:
            # saturated to the fields by the extension, as <prefix>_in_<field>_from_raw does
            return np.stack(cols, axis=1).astype("<i8").tobytes(), n
        m = np.stack(cols, axis=1).astype("<f8")
        return self._p.inputs_from_si(m.tobytes(), n), n
