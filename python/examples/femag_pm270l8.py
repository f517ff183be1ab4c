"""A controller from a FEMAG result through femagtools: read the PM270L8's psid-psiq
identification with ``femagtools.bch``, turn it into pmsmc tables with
``pmsmc.femag.from_bch``, compile the spec, write the C, and draw the flux linkage over the
rotor position at a few operating points (the harmonics the torque-ripple controller is for).

    python python/examples/femag_pm270l8.py [OUT_DIR]

The spec's other sections are examples/pm270l8/pmsmc-femag.toml's (which reads the same
file with pmsmc's own FEMAG reader).
"""

from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import femagtools.bch
import numpy as np

import pmsmc
import pmsmc.femag

ROOT = Path(__file__).resolve().parents[2]
BATCH = ROOT / "examples" / "pm270l8" / "data" / "psidq-losses.BATCH"
SPEC = ROOT / "examples" / "pm270l8" / "pmsmc-femag.toml"


def spec_from_femag() -> pmsmc.Spec:
    bch = femagtools.bch.read(str(BATCH))
    with open(SPEC, "rb") as f:
        d = tomllib.load(f)
    # the same [tables] keys (snapping, periodicity, duplicates) with femagtools' data
    d["tables"] = {k: v for k, v in d["tables"].items() if k not in ("file", "format")}
    d["tables"].update(pmsmc.femag.from_bch(bch))
    d["machine"]["pole_pairs"] = pmsmc.femag.pole_pairs(bch)
    return pmsmc.Spec.from_dict(d)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = Path(argv[0]) if argv else Path("out/femag")
    spec = spec_from_femag()
    report = spec.check()
    print(f"{spec.name}: {report['table_bytes']} bytes of tables")
    for r in report["results"]:
        if r["kind"] == "output" and r["budget"] is not None:
            print(f"  {r['name']:>10}: bound {r['bound']:.3g} {r['unit']} (budget {r['budget']:.3g})")
    for p in spec.compile("c", out=out / "c"):
        print(f"wrote {p}")
    m = spec.flux_map()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    theta = np.degrees(m["theta"])
    for a, b in ((5, 0), (5, 3), (2, 5), (0, 5)):
        lab = f"id = {m['id'][a]:.0f} A, iq = {m['iq'][b]:.0f} A"
        ax[0].plot(theta, m["psi_d"][a, b], label=lab)
        ax[1].plot(theta, m["torque"][a, b], label=lab)
    ax[0].set_ylabel("psi_d (Vs)")
    ax[1].set_ylabel("torque (Nm)")
    for a in ax:
        a.set_xlabel("electrical angle (deg)")
        a.grid(True, alpha=0.3)
    ax[1].legend(fontsize=8)
    fig.suptitle("PM270L8 from FEMAG via femagtools: flux linkage and torque over the rotor position")
    fig.tight_layout()
    fig.savefig(out / "flux_map.png", dpi=100)
    print(f"wrote {out / 'flux_map.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
