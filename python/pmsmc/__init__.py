"""pmsmc from Python: compile a PMSM's finite-element behavior model and a controller spec
into bit-exact fixed-point controllers (C, Rust, HLS C++), run them with the exact
interpreter over numpy arrays, and simulate them in closed loop.

    >>> import pmsmc
    >>> spec = pmsmc.load("examples/pm270l8/pmsmc.toml")
    >>> report = spec.check()                       # the check report as a dict
    >>> spec.compile("c", out="out/c")              # pm270.h, pm270.c
    >>> prog = spec.program()                       # the exact interpreter
    >>> out = prog.run({"id": id_a, "iq": iq_a, "theta": theta, "omega": w, "torque_ref": t})

The adapters :mod:`pmsmc.femag` (tables from femagtools' BCH/BATCH reader) and
:mod:`pmsmc.motulator` (the compiled controller inside a motulator drive simulation) import
their packages only when used. The extension module needs nothing but numpy.
"""

from ._errors import PmsmcError, SpecError
from ._native import __version__
from ._program import Port, Program
from ._spec import Spec, load, scenarios, targets

__all__ = [
    "PmsmcError",
    "Port",
    "Program",
    "Spec",
    "SpecError",
    "__version__",
    "load",
    "scenarios",
    "targets",
]
