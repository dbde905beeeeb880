"""Duplicate curves in a curve map: pairs of curves that run along each other, i.e. one wall mapped
twice. A pair counts when more than `--overlap` metres of one curve (samples every 5 cm) lie within
`--distance` of the other, inside its ends (a perpendicular foot), nearly parallel to it. Curves
that only touch at a corner or abut end to end do not count.

    .venv/bin/python benchmarks/duplicates.py /tmp/map/intel/curves.json [more curves.json ...]

Prints one line per file: curves, duplicate pairs, duplicated length [m], total length [m].
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from bsplam.io.outputs import read_curves
from bsplam.mapping.association import MAP_SPACING_M, CurveSamples

MAX_ANGLE = math.radians(20.0)  # [rad] "parallel": a corner's two walls meet at ≥ 40°


def duplicate_pairs(
    curves: list, distance: float = 0.1, overlap: float = 0.3
) -> list[tuple[int, int, float]]:
    """(i, j, metres of i alongside j) for every pair (i < j) alongside by more than `overlap`."""
    samples = [CurveSamples.of(c) for c in curves]
    lo = np.array([s.points.min(axis=0) for s in samples])
    hi = np.array([s.points.max(axis=0) for s in samples])
    cos_max = math.cos(MAX_ANGLE)
    out = []
    for i, a in enumerate(samples):
        for j in range(i + 1, len(samples)):
            if np.any(lo[j] > hi[i] + distance) or np.any(lo[i] > hi[j] + distance):
                continue
            best = 0.0
            for x, y in ((a, samples[j]), (samples[j], a)):
                pr = y.project(x.points)
                dot = np.abs(np.einsum("ij,ij->i", x.tangents, pr.tangent))
                ok = (pr.distance < distance) & ~pr.clamped & (dot >= cos_max)
                best = max(best, float(np.count_nonzero(ok)) * MAP_SPACING_M)
            if best > overlap:
                out.append((i, j, best))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--distance", type=float, default=0.1, help="[m] alongside within this")
    ap.add_argument("--overlap", type=float, default=0.3, help="[m] for more than this")
    a = ap.parse_args()
    for f in a.files:
        curves = read_curves(f)
        pairs = duplicate_pairs(curves, a.distance, a.overlap)
        total = sum(c.length for c in curves)
        dup = sum(p[2] for p in pairs)
        print(
            f"{f}: curves {len(curves)}, duplicate pairs {len(pairs)}, "
            f"duplicated {dup:.1f} m of {total:.1f} m"
        )


if __name__ == "__main__":
    main()
