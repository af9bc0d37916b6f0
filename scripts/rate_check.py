"""Quasi-static check: compare two flexion runs of the same model at different ramp rates.

    finger-sim run params/finger.yaml --protocol flexion --out out/full
    finger-sim run params/finger.yaml --protocol flexion --out out/half --set drive.ramp.rate=2.5
    python scripts/rate_check.py out/full out/half [--to-pip 90]

Prints, for PIP and DIP flexion, the median and largest difference between the runs over
their common excursion range (from 1 mm of pull; angles interpolated on excursion) and
where the largest one is; --to-pip ends the range where the first run reaches that PIP
angle (the pull past full flexion crushes the plates and is not quasi-static). A
quasi-static pull moves every angle by < 1 deg when the rate is halved.
"""
from __future__ import annotations

import sys

import numpy as np

from finger_sim.io import read_csv


def _pulled(data):
    """{column: array} of the samples where the excursion grew (the settling at the start
    has no pull)."""
    e = data["excursion_mm"]
    keep = np.r_[True, np.diff(e) > 1e-9]
    return {k: v[keep] for k, v in data.items()}


def compare(run_a, run_b, start_mm=1.0, n=400, to_pip=None):
    """{column: (median deg, max deg, excursion of the max mm)} over the common range."""
    a, b = (_pulled(read_csv(f"{r}/timeseries.csv")) for r in (run_a, run_b))
    end = min(a["excursion_mm"].max(), b["excursion_mm"].max())
    if to_pip is not None and np.any(a["pip_flexion_deg"] >= to_pip):
        end = min(end, float(a["excursion_mm"][np.argmax(a["pip_flexion_deg"] >= to_pip)]))
    ex = np.linspace(start_mm, end, n)
    out = {}
    for col in ("pip_flexion_deg", "dip_flexion_deg"):
        d = np.abs(np.interp(ex, a["excursion_mm"], a[col]) - np.interp(ex, b["excursion_mm"], b[col]))
        i = int(np.argmax(d))
        out[col] = (float(np.median(d)), float(d[i]), float(ex[i]))
    return out


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    to_pip = None
    if "--to-pip" in argv:
        k = argv.index("--to-pip")
        to_pip = float(argv[k + 1])
        del argv[k:k + 2]
    if len(argv) != 2:
        print(__doc__)
        return 2
    for col, (med, mx, at) in compare(*argv, to_pip=to_pip).items():
        print(f"{col:16s} median {med:5.2f} deg, max {mx:5.2f} deg at {at:5.2f} mm of excursion")
    return 0


if __name__ == "__main__":
    sys.exit(main())
