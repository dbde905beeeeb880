"""Whether a replayed map's parts keep one pair of wall directions: rotated halls in a rectilinear building.

Reads the `curves.json` of `bsplam replay` (or `bsplam run`) output directories. Each curve is cut
into chords of `--chord` metres; a chord's direction is taken modulo 90° (a wall and the walls
square to it count alike). The map's axis is the direction that holds the most chord length
within ±3° of it (the mean direction of the chords there); the same is found in every tile of
`--tile` metres holding at least 50 m of curves. In a building whose walls are square to each
other, a tile whose axis is several degrees off the map's is a part of the map turned against the
rest (the Freiburg clinic's northern halls). Reports, per directory: the map's axis, the share of
the length within ±3° of it, the median and largest tile deviation, and the tiles more than 5° off.

    python benchmarks/map_axes.py runs/fr-clinic [runs/intel ...] [--tile 60]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from bsplam.io.outputs import read_curves

WINDOW_DEG = 3.0  # [°] a chord this close to an axis counts for it
MIN_TILE_LENGTH_M = 50.0  # [m] tiles with less curve length are not judged
LISTED_DEG = 5.0  # [°] tiles farther off the map's axis than this are listed
_CANDIDATES = np.radians(np.arange(0.0, 90.0, 0.25))


def chords(curves: list, length: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Direction mod 90° [rad], length [m] and midpoint (K, 2) of every chord of the curves."""
    ang, w, mid = [], [], []
    for c in curves:
        p = c.sample(length)
        if len(p) < 2:
            continue
        d = np.diff(p, axis=0)
        ang.append(np.arctan2(d[:, 1], d[:, 0]) % (math.pi / 2))
        w.append(np.hypot(d[:, 0], d[:, 1]))
        mid.append(0.5 * (p[1:] + p[:-1]))
    if not ang:
        return np.zeros(0), np.zeros(0), np.zeros((0, 2))
    return np.concatenate(ang), np.concatenate(w), np.concatenate(mid)


def _offsets(ang: np.ndarray, phi: np.ndarray | float) -> np.ndarray:
    """Signed angle [rad] of each direction from phi, modulo 90°, in [−45°, 45°)."""
    return (ang - np.asarray(phi)[..., None] + math.pi / 4) % (math.pi / 2) - math.pi / 4


def axis(ang: np.ndarray, w: np.ndarray) -> tuple[float, float]:
    """The direction mod 90° [°] holding the most length within ±WINDOW_DEG, and that share.

    The best of the candidates 0.25° apart, then the length-weighted mean direction of the chords
    in its window (every candidate within 3° of a clean wall holds it all: the first of them
    would be 3° off)."""
    window = math.radians(WINDOW_DEG)
    held = (w * (np.abs(_offsets(ang, _CANDIDATES)) <= window)).sum(axis=1)
    phi = float(_CANDIDATES[int(np.argmax(held))])
    for _ in range(2):
        off = _offsets(ang, phi)
        inside = np.abs(off) <= window
        phi = (phi + float(np.average(off[inside], weights=w[inside]))) % (math.pi / 2)
    inside = np.abs(_offsets(ang, phi)) <= window
    return math.degrees(phi), float(w[inside].sum() / w.sum())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dirs", type=Path, nargs="+")
    ap.add_argument("--tile", type=float, default=60.0, help="[m] tile side")
    ap.add_argument("--chord", type=float, default=0.5, help="[m] chord length")
    a = ap.parse_args()
    for d in a.out_dirs:
        ang, w, mid = chords(read_curves(d / "curves.json"), a.chord)
        if w.sum() == 0:
            print(f"{d}: no curves")
            continue
        phi, share = axis(ang, w)
        cells = np.floor(mid / a.tile).astype(int)
        dev = {}
        for cell in {tuple(c) for c in cells}:
            m = (cells == cell).all(axis=1)
            if w[m].sum() >= MIN_TILE_LENGTH_M:
                tile_phi = math.radians(axis(ang[m], w[m])[0])
                dev[cell] = math.degrees(_offsets(tile_phi, math.radians(phi)).item())
        off = np.abs(list(dev.values())) if dev else np.zeros(1)
        print(
            f"{d}: {w.sum():.0f} m of curves, axis {phi:.2f}°, {share:.3f} of the length within "
            f"±{WINDOW_DEG:g}°; {len(dev)} tiles of {a.tile:g} m, deviation median "
            f"{np.median(off):.2f}°, largest {off.max():.2f}°"
        )
        for cell, v in sorted(dev.items(), key=lambda kv: -abs(kv[1])):
            if abs(v) > LISTED_DEG:
                x, y = (np.array(cell) * a.tile).tolist()
                print(
                    f"  tile x {x:.0f}..{x + a.tile:.0f} m, y {y:.0f}..{y + a.tile:.0f} m: {v:+.2f}°"
                )


if __name__ == "__main__":
    main()
