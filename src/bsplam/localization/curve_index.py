"""Nearest map-curve queries for point-to-curve residuals: dense curve samples with unit normals.

The refinement needs, for each laser point, the closest map curve point and the curve's normal there
(the point-to-tangent-line residual). Every curve is sampled densely; the samples are bucketed in a
uniform grid (`point_grid`) and a compiled loop scans the cells around the query, nearest ring
first. Between samples the tangent line stays within κ·Δs²/8 of the curve (< 0.1 mm for Δs = 2 cm,
κ ≤ 2 1/m), so the residual is the point-to-curve distance to that precision.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from bsplam.geometry.curve import Curve
from bsplam.geometry.point_grid import PointGrid, Window

SAMPLE_SPACING = 0.02  # [m] arc length between samples: half the laser's beam spacing at 4 m range
CELL = 0.1  # [m] grid cell: 5 samples per cell along a wall; a 0.1 m gate scans 3 × 3 cells


def sample_with_normals(curve: Curve, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """(K, 2) points every ~`spacing` [m] along `curve` and their unit normals (tangent turned +90°)."""
    n = max(1, math.ceil(curve.length / spacing))
    u = curve.u_at_length(np.linspace(0.0, curve.length, n + 1))
    pts = np.atleast_2d(curve.evaluate(u))
    t = np.atleast_2d(curve.tangent(u))
    return pts, np.column_stack([-t[:, 1], t[:, 0]])


@numba.njit(cache=True)
def _disc_members(pts, start, ny, i0, i1, j0, j1, cx, cy, r2):  # noqa: ANN001,ANN202
    """Indices, in bucket order, of the samples of cells [i0, i1] × [j0, j1] within squared
    distance r2 of (cx, cy)."""
    out = np.empty(start[i1 * ny + j1 + 1] - start[i0 * ny + j0], dtype=np.int64)
    m = 0
    for i in range(i0, i1 + 1):
        for k in range(start[i * ny + j0], start[i * ny + j1 + 1]):
            dx = pts[k, 0] - cx
            dy = pts[k, 1] - cy
            if dx * dx + dy * dy <= r2:
                out[m] = k
                m += 1
    return out[:m]


class CurveIndex:
    """Dense samples of a fixed set of curves for nearest queries (immutable once built).

    Per sample: `points` and unit `normals`; the residual of a laser point is its distance to the
    tangent line of its nearest sample, also beyond a curve's end: the map's end flags are not
    trusted to stop a wall there (a short map curve flagged real at a cut would hold the pose
    back); along a wall, associated real ends pin the pose instead (refinement anchors).
    `reuse`: an index of an earlier version of the map whose samples of the very same curve
    objects are taken over instead of recomputed. `whole`: the samples bucketed once over their
    own extent (`PointGrid`'s), for a few curves queried from afar (a keyframe's).

    The samples are bucketed in a grid over a window around where the queries are (`grid`,
    `point_grid.PointGrid`), not over the whole map.
    """

    def __init__(
        self,
        curves: Sequence[Curve],
        spacing: float = SAMPLE_SPACING,
        cell: float = CELL,
        reuse: CurveIndex | None = None,
        whole: bool = False,
    ) -> None:
        self.curves = tuple(curves)
        old = reuse._per_curve if reuse is not None and reuse._spacing == spacing else {}
        self._spacing = spacing
        self._per_curve: dict[int, tuple[Curve, np.ndarray, np.ndarray]] = {}
        for c in self.curves:  # keyed by identity: curves are immutable values; the entry holds
            hit = old.get(id(c))  # the curve, so its id cannot be recycled while cached
            self._per_curve[id(c)] = (
                hit if hit is not None and hit[0] is c else (c, *sample_with_normals(c, spacing))
            )
        parts = [self._per_curve[id(c)] for c in self.curves]
        if parts:
            self.points = np.concatenate([q[1] for q in parts])
            self.normals = np.concatenate([q[2] for q in parts])
        else:
            self.points, self.normals = np.zeros((0, 2)), np.zeros((0, 2))
        self._grid = PointGrid(self.points, cell, whole)
        self._sorted: tuple[Window, np.ndarray] | None = None  # a window and its normals

    def __len__(self) -> int:
        return len(self.points)

    def grid(self, center: np.ndarray, radius: float) -> tuple:
        """(normals, points, cell offsets, origin x, origin y, cell, nx, ny) of the samples
        bucketed over a window holding the disc (`center` (2,), `radius` [m]): the arguments of
        the refinement's compiled loop, points onwards those of `grid_nearest_one` after the
        query point."""
        w = self._grid.window(center, radius)
        if self._sorted is None or self._sorted[0] is not w:
            self._sorted = (w, np.ascontiguousarray(self.normals[w.order]))
        return (self._sorted[1], w.points, w.start, w.ox, w.oy, w.cell, w.n, w.n)

    def within(self, center: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """Points (K, 2) and unit normals (K, 2) of the samples within `radius` [m] of `center`."""
        nrm, pts, start, ox, oy, cell, nx, ny = self.grid(center, radius)
        i0 = max(int((center[0] - radius - ox) // cell), 0)
        i1 = min(int((center[0] + radius - ox) // cell), nx - 1)
        j0 = max(int((center[1] - radius - oy) // cell), 0)
        j1 = min(int((center[1] + radius - oy) // cell), ny - 1)
        if i0 > i1 or j0 > j1:
            return np.zeros((0, 2)), np.zeros((0, 2))
        idx = _disc_members(
            pts, start, ny, i0, i1, j0, j1, float(center[0]), float(center[1]), radius * radius
        )
        return pts[idx], nrm[idx]
