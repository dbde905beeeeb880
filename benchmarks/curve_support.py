"""How much of a replayed curve map the laser supports: phantom walls from ill-conditioned fits.

Reads a `bsplam replay` (or `bsplam run`) output directory: its `curves.json` and the occupancy
grid `map.yaml`/`map.pgm` (built from every scan at the estimated poses). Each curve is sampled
every 0.05 m; a sample farther than `--far` from every occupied cell is unsupported: no laser
return lies there, so the curve is not a wall the robot saw (a fit that swung out between its
data, or a union of two walls). Reports the share of the map's length that is unsupported and
the curves that leave their data by more than 1 m, the worst first.

    PYTHONPATH=src .venv/bin/python benchmarks/curve_support.py /tmp/replay-mit-csail [--far 0.2]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import yaml
from PIL import Image
from scipy.interpolate import BSpline
from scipy.ndimage import distance_transform_edt

SPACING_M = 0.05  # [m] curve samples
WILD_M = 1.0  # [m] a curve with a sample this far from every return is listed


def samples(c: dict) -> np.ndarray:
    """(n, 2) points every ~SPACING_M along one curves.json entry."""
    b = BSpline(np.array(c["knots"]), np.array(c["control_points"]), c["degree"])
    u = np.linspace(b.t[b.k], b.t[-b.k - 1], 2000)
    p = b(u)
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
    return b(np.interp(np.arange(0.0, s[-1] + SPACING_M, SPACING_M), s, u))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--far", type=float, default=0.2, help="[m] unsupported beyond this")
    a = ap.parse_args()
    meta = yaml.safe_load((a.out_dir / "map.yaml").read_text())
    img = np.asarray(Image.open(a.out_dir / meta["image"]))[::-1]  # row 0 = lowest y
    res, (ox, oy) = meta["resolution"], meta["origin"][:2]
    dist = distance_transform_edt(img != 0) * res  # [m] to the nearest occupied cell
    curves = json.loads((a.out_dir / "curves.json").read_text())["curves"]
    total = unsupported = 0
    wild = []
    for k, c in enumerate(curves):
        p = samples(c)
        i = np.clip(((p[:, 1] - oy) / res).astype(int), 0, dist.shape[0] - 1)
        j = np.clip(((p[:, 0] - ox) / res).astype(int), 0, dist.shape[1] - 1)
        d = dist[i, j]
        total += len(p)
        unsupported += int(np.count_nonzero(d > a.far))
        if d.max() > WILD_M:
            wild.append((float(d.max()), k, len(p) * SPACING_M))
    print(
        f"{a.out_dir}: {len(curves)} curves, {total * SPACING_M:.0f} m; unsupported (> {a.far} m "
        f"from every return): {unsupported / max(total, 1):.3f} of the length; "
        f"{len(wild)} curves leave their data by > {WILD_M} m"
    )
    for d, k, length in sorted(wild, reverse=True)[:10]:
        print(f"  curve {k}: {length:.1f} m long, up to {d:.1f} m from any return")


if __name__ == "__main__":
    main()
