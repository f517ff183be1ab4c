"""Shared fixtures of the pmsmc Python tests: the example specs, a C compiler, the CLI."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path
from typing import Dict, List, Tuple

import numpy as np
import pytest

import pmsmc

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
PM270 = EXAMPLES / "pm270l8" / "pmsmc.toml"
PM270_FEMAG = EXAMPLES / "pm270l8" / "pmsmc-femag.toml"
DRIVE = EXAMPLES / "pm270l8" / "drive.toml"
BALDOR = EXAMPLES / "baldor" / "pmsmc.toml"


@pytest.fixture(scope="session")
def pm270() -> pmsmc.Spec:
    return pmsmc.load(PM270)


@pytest.fixture(scope="session")
def cc() -> str:
    """A C compiler (scripts/test.sh installs gcc and clang)."""
    for c in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if c and shutil.which(c):
            return c
    pytest.fail("no C compiler: the golden-vector tests build the emitted C")


@pytest.fixture(scope="session")
def cli() -> str:
    """The pmsmc CLI, to compare the package's output with it: PMSMC_CLI or the release build
    in the workspace's target folder (scripts/test.sh builds it first)."""
    env = os.environ.get("PMSMC_CLI")
    candidates = [env] if env else []
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    candidates += [str(target / "release" / "pmsmc"), str(ROOT / "target" / "release" / "pmsmc")]
    for c in candidates:
        if c and Path(c).is_file():
            return c
    pytest.fail("the pmsmc CLI is not built: cargo build --release -p pmsmc-cli (or set PMSMC_CLI)")


def read_vectors(path: Path) -> Tuple[List[str], Dict[str, np.ndarray]]:
    """A golden-vector file (format 1: `pmsmc vectors`): its comment lines and the state,
    inputs, outputs and next-state columns, as (records x fields) int64 arrays."""
    comments, header, rows = [], None, []
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            comments.append(line)
        elif header is None:
            header = line.split()
        elif line.strip():
            rows.append([int(x) for x in line.split()])
    assert header[:2] == ["pmsmc-vectors", "1"], header
    s, i, o, n = (int(x) for x in header[3:7])
    a = np.array(rows, dtype=np.int64).reshape(n, 2 * s + i + o)
    return comments + [" ".join(header)], {
        "state": a[:, :s],
        "inputs": a[:, s : s + i],
        "outputs": a[:, s + i : s + i + o],
        "next": a[:, s + i + o :],
    }


def write_vectors(path: Path, head: List[str], v: Dict[str, np.ndarray]) -> None:
    """A golden-vector file with the same header and the given columns."""
    a = np.concatenate([v["state"], v["inputs"], v["outputs"], v["next"]], axis=1)
    body = "\n".join(" ".join(str(int(x)) for x in row) for row in a)
    path.write_text("\n".join(head) + "\n" + body + "\n")


def build_check(cc: str, folder: Path, prefix: str) -> Path:
    """The file harness of `pmsmc vectors` built against the emitted C in `folder`."""
    exe = folder / "check"
    subprocess.run(
        [cc, "-std=c99", "-O1", f"-I{folder}", str(folder / f"{prefix}_check_file.c"), str(folder / f"{prefix}.c"), "-o", str(exe)],
        check=True,
    )
    return exe
