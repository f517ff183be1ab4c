"""Program.run against the emitted C on the golden vectors: 0 bits differ.

Two comparisons per spec, each able to fail: (1) Program.run, replaying every record from
its own state (random records) or carrying the state (a closed-loop trace), gives exactly
the file's outputs and next states; (2) the golden-vector file rewritten with Program.run's
outputs and next states passes the C harness of `pmsmc vectors` built against the C of
`Spec.compile("c")`, so the C and Program.run agree on every value directly; a file with one
bit flipped fails it.
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

import pmsmc
from conftest import BALDOR, DRIVE, PM270, build_check, read_vectors, write_vectors

CASES = [
    (PM270, 20_000, False),
    (PM270, 5_000, True),
    (DRIVE, 10_000, False),
    (DRIVE, 3_000, True),
    (BALDOR, 10_000, False),
]


@pytest.mark.parametrize("path,count,trace", CASES, ids=lambda x: getattr(x, "stem", str(x)))
def test_run_equals_the_c_build(tmp_path, cc, path, count, trace):
    spec = pmsmc.load(path)
    written = spec.vectors(tmp_path, count=count, trace=trace)
    written += spec.compile("c", out=tmp_path)
    prefix = spec.prefix
    file = tmp_path / f"{prefix}_{'trace' if trace else 'vectors'}.txt"
    assert file in written
    head, v = read_vectors(file)
    prog = spec.program()
    inputs = {name: v["inputs"][:, k] for k, name in enumerate(prog.inputs)}
    if trace:
        # from the reset state, carrying the state: the first record starts at reset
        assert np.array_equal(v["state"][0], list(prog.state.values()))
        out = prog.run(inputs, raw=True, states=True)
    else:
        starts = {name: v["state"][:, k] for k, name in enumerate(prog.states)}
        out = prog.run(inputs, raw=True, states=True, starts=starts)
    got = np.stack([out[n] for n in prog.outputs], axis=1)
    nxt = np.stack([out["state." + n] for n in prog.states], axis=1)
    assert int(np.sum(got != v["outputs"])) == 0
    assert int(np.sum(nxt != v["next"])) == 0
    assert prog.overflows == 0

    # the C harness against Program.run's own values
    exe = build_check(cc, tmp_path, prefix)
    ours = tmp_path / "ours.txt"
    write_vectors(ours, head, {**v, "outputs": got, "next": nxt})
    r = subprocess.run([str(exe), str(ours)], capture_output=True, text=True)
    assert r.returncode == 0 and "PASS" in r.stdout, r.stdout + r.stderr
    # and a harness that can fail: one bit of one output flipped
    bad = got.copy()
    bad[count // 2, 0] ^= 1
    wrong = tmp_path / "wrong.txt"
    write_vectors(wrong, head, {**v, "outputs": bad, "next": nxt})
    r = subprocess.run([str(exe), str(wrong)], capture_output=True, text=True)
    assert r.returncode != 0 and "FAIL" in r.stdout, r.stdout + r.stderr
