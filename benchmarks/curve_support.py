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
from pathlib import Path

import numpy as np
from scipy.ndimage import distance_transform_edt

from bsplam.io.outputs import read_curves, read_occupancy_map
from bsplam.mapping.occupancy import OCCUPIED

SPACING_M = 0.05  # [m] curve samples
WILD_M = 1.0  # [m] a curve with a sample this far from every return is listed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir", type=Path)
    ap.add_argument("--far", type=float, default=0.2, help="[m] unsupported beyond this")
    a = ap.parse_args()
    grid = read_occupancy_map(a.out_dir / "map.yaml")
    res, (ox, oy) = grid.resolution, grid.origin
    dist = distance_transform_edt(grid.classes() != OCCUPIED) * res  # [m] to an occupied cell
    curves = read_curves(a.out_dir / "curves.json")
    total = unsupported = 0
    wild = []
    for k, c in enumerate(curves):
        p = c.sample(SPACING_M)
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
