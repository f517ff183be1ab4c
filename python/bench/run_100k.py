"""Program.run over 100,000 steps of the PM270L8 program (the exact interpreter): wall and
CPU time, median of 5, against Program.step called once per step in the same run (the
baseline: what a Python loop over the interpreter costs).

    python python/bench/run_100k.py [SPEC]

Not a test: the figure depends on the machine and its load (the load average is printed).
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import pmsmc

ROOT = Path(__file__).resolve().parents[2]


def trace(n: int):
    t = np.arange(n) * 50e-6
    return {
        "id": -20.0 * np.sin(40 * t), "iq": 100.0 + 50.0 * np.sin(30 * t), "theta": 419.0 * t,
        "omega": 419.0, "torque_ref": 150.0 + 100.0 * np.sign(np.sin(20 * t)),
    }


def main() -> int:
    spec = pmsmc.load(sys.argv[1] if len(sys.argv) > 1 else ROOT / "examples" / "pm270l8" / "pmsmc.toml")
    n = 100_000
    x = trace(n)
    walls, cpus = [], []
    for _ in range(5):
        prog = spec.program()
        w, c = time.perf_counter(), time.process_time()
        out = prog.run(x)
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    assert out["vd"].shape == (n,)
    m = 2_000
    prog = spec.program()
    rows = [{k: (v[k2] if np.ndim(v) else v) for k, v in x.items()} for k2 in range(m)]
    w = time.perf_counter()
    for r in rows:
        prog.step(r)
    per_step = (time.perf_counter() - w) / m
    wall, cpu = statistics.median(walls), statistics.median(cpus)
    print(f"Program.run, {n} steps of {spec.prefix}: {wall:.3f} s wall, {cpu:.3f} s CPU (median of 5; "
          f"{wall / n * 1e6:.2f} us per step)")
    print(f"Program.step in a Python loop: {per_step * 1e6:.1f} us per step, {per_step * n:.1f} s for {n}: "
          f"run is {per_step * n / wall:.0f}x faster")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
