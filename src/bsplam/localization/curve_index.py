"""Nearest map-curve queries for point-to-curve residuals: dense curve samples with unit normals.

The refinement needs, for each laser point, the closest map curve point and the curve's normal there
(the point-to-tangent-line residual). Every curve is sampled densely; the samples are bucketed in a
uniform grid (compressed rows: one offset per cell) and a compiled loop scans the cells around the
query, nearest ring first. Between samples the tangent line stays within κ·Δs²/8 of the curve (< 0.1 mm for Δs = 2 cm,
κ ≤ 2 1/m), so the residual is the point-to-curve distance to that precision.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from bsplam.geometry.curve import Curve

SAMPLE_SPACING = 0.02  # [m] arc length between samples: half the laser's beam spacing at 4 m range
CELL = 0.1  # [m] grid cell: 5 samples per cell along a wall; a 0.1 m gate scans 3 × 3 cells
BORDER_SLACK = 1e-9  # [m] a sample may sit this far on the wrong side of its cell's border (the
# bucketing's floor division rounds; coordinates of 1 km err by ~1e-13 m)
WINDOW_MARGIN = 4.0  # [m] the bucketed window reaches this beyond the queried disc, so a robot
# moving at 0.4 m/s re-buckets every ~10 s, not every scan


def sample_with_normals(curve: Curve, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """(K, 2) points every ~`spacing` [m] along `curve` and their unit normals (tangent turned +90°)."""
    n = max(1, math.ceil(curve.length / spacing))
    u = curve.u_at_length(np.linspace(0.0, curve.length, n + 1))
    pts = np.atleast_2d(curve.evaluate(u))
    t = np.atleast_2d(curve.tangent(u))
    return pts, np.column_stack([-t[:, 1], t[:, 0]])


@numba.njit(cache=True)
def _scan_cell(qx, qy, qnx, qny, min_cos, pts, nrm, start, c, best, bi):  # noqa: ANN001,ANN202
    """The nearer of (best, bi) and the samples of cell c (squared distance, index), among those
    whose normal is within acos(min_cos) of ±(qnx, qny); `min_cos` ≤ 0 takes every sample."""
    for m in range(start[c], start[c + 1]):
        if min_cos > 0.0 and abs(nrm[m, 0] * qnx + nrm[m, 1] * qny) < min_cos:
            continue
        dx = pts[m, 0] - qx
        dy = pts[m, 1] - qy
        d2 = dx * dx + dy * dy
        if d2 < best:
            best = d2
            bi = m
    return best, bi


@numba.njit(cache=True)
def _ring_search(qx, qy, qnx, qny, min_cos, nrm, pts, start, ox, oy, cell, nx, ny, gate):  # noqa: ANN001,ANN202,E501
    """Cells visited ring by ring around the query's cell; the search stops once the next ring
    cannot hold anything nearer: ring R+1 lies beyond the (2R+1)² block around the query's cell,
    R cells plus the query's distance to its own cell's border away (less BORDER_SLACK for the
    rounding of the bucketing), and a sample only replaces a strictly nearer one. A point on a
    wall costs 1 to 9 cells whatever the gate."""
    reach = int(math.ceil(gate / cell))
    cx = int(math.floor((qx - ox) / cell))
    cy = int(math.floor((qy - oy) / cell))
    cx0 = ox + cx * cell
    cy0 = oy + cy * cell
    inner = min(qx - cx0, cx0 + cell - qx, qy - cy0, cy0 + cell - qy) - BORDER_SLACK
    best = gate * gate
    bi = -1
    for ring in range(reach + 1):
        x0, x1, y0, y1 = cx - ring, cx + ring, cy - ring, cy + ring
        for ix in range(max(x0, 0), min(x1, nx - 1) + 1):
            # the column's distance to the query, less the slack: a cell at least as far as the
            # best so far cannot hold a strictly nearer sample and is skipped
            gx = max(ox + ix * cell - qx, qx - (ox + (ix + 1) * cell), 0.0) - BORDER_SLACK
            gx2 = gx * gx if gx > 0.0 else 0.0
            if ix in (x0, x1):  # the ring's two full columns
                lo, hi, step = max(y0, 0), min(y1, ny - 1), 1
            else:  # top and bottom cells only
                lo, hi, step = y0, y1, y1 - y0
            for iy in range(lo, hi + 1, step):
                if iy < 0 or iy >= ny:
                    continue
                gy = max(oy + iy * cell - qy, qy - (oy + (iy + 1) * cell), 0.0) - BORDER_SLACK
                if gx2 + (gy * gy if gy > 0.0 else 0.0) >= best:
                    continue
                best, bi = _scan_cell(
                    qx, qy, qnx, qny, min_cos, pts, nrm, start, ix * ny + iy, best, bi
                )
        if bi >= 0:
            if best <= (ring * cell) ** 2:
                break
            bound = ring * cell + inner  # nearest reach of ring + 1
            if bound > 0.0 and best < bound * bound:
                break
    return bi, best


@numba.njit(cache=True)
def grid_nearest_facing(qx, qy, qnx, qny, min_cos, nrm, pts, start, ox, oy, cell, nx, ny, gate):  # noqa: ANN001,ANN201,E501
    """`grid_nearest_one` among the samples whose normal agrees with the query's unit normal
    (qnx, qny) up to sign (|cos| ≥ `min_cos`); a zero query normal (unknown) accepts every sample.
    A laser point on one wall then never pairs with the end of a wall meeting it at right angles
    (a T-junction seen from the other side), which would tell the pose along the first wall."""
    if qnx == 0.0 and qny == 0.0:
        min_cos = 0.0
    return _ring_search(qx, qy, qnx, qny, min_cos, nrm, pts, start, ox, oy, cell, nx, ny, gate)


@numba.njit(cache=True)
def grid_nearest_one(qx, qy, pts, start, ox, oy, cell, nx, ny, gate):  # noqa: ANN001,ANN201
    """Index of the nearest bucketed sample within `gate` of (qx, qy) and its squared distance
    (-1 when none). Compiled; the refinement calls it from its own loop."""
    return _ring_search(qx, qy, 0.0, 0.0, 0.0, pts, pts, start, ox, oy, cell, nx, ny, gate)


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
    objects are taken over instead of recomputed.

    The samples are bucketed in a grid over a window around where the queries are (`grid`), not
    over the whole map: a 500 m building at 0.1 m cells would take 25 M cells. The window is
    rebuilt when the queried disc leaves it.
    """

    def __init__(
        self,
        curves: Sequence[Curve],
        spacing: float = SAMPLE_SPACING,
        cell: float = CELL,
        reuse: CurveIndex | None = None,
    ) -> None:
        self.curves = tuple(curves)
        self._cell = cell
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
        self._window: tuple[np.ndarray, float, tuple] | None = None  # (centre, half size, grid)

    def __len__(self) -> int:
        return len(self.points)

    def grid(self, center: np.ndarray, radius: float) -> tuple:
        """(normals, points, cell offsets, origin x, origin y, cell, nx, ny) of the samples
        bucketed over a window holding the disc (`center` (2,), `radius` [m]): the arguments of
        the refinement's compiled loop, points onwards those of `grid_nearest_one` after the
        query point."""
        w = self._window
        if w is None or np.max(np.abs(center - w[0])) + radius > w[1]:
            half = radius + WINDOW_MARGIN
            self._window = (np.array(center, float), half, self._bucket(center, half))
        return self._window[2]

    def _bucket(self, center: np.ndarray, half: float) -> tuple:
        lo = np.asarray(center, float) - half
        keep = np.all(np.abs(self.points - center) <= half, axis=1)
        pts = self.points[keep]
        n = int(2 * half // self._cell) + 1
        ij = ((pts - lo) // self._cell).astype(np.int64)
        key = ij[:, 0] * n + ij[:, 1]
        order = np.argsort(key, kind="stable")
        start = np.zeros(n * n + 1, dtype=np.int64)
        np.cumsum(np.bincount(key, minlength=n * n), out=start[1:])
        return (
            np.ascontiguousarray(self.normals[keep][order]),
            np.ascontiguousarray(pts[order]),
            start,
            float(lo[0]),
            float(lo[1]),
            self._cell,
            n,
            n,
        )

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
