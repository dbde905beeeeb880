"""Nearest-point queries on fixed planar points: a uniform grid of cells, a compiled ring search.

The points are bucketed over a square window around where the queries are (compressed rows: one
offset per cell), not over all of them: a 500 m building at 0.1 m cells would take 25 M cells; the
window is rebuilt when a queried disc leaves it. A query scans the cells around its own, nearest
ring first, and stops once the next ring cannot hold anything nearer: the exact nearest point
within the gate, whatever the cell size.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

BORDER_SLACK = 1e-9  # [m] a sample may sit this far on the wrong side of its cell's border (the
# bucketing's floor division rounds; coordinates of 1 km err by ~1e-13 m)
WINDOW_MARGIN = 4.0  # [m] the bucketed window reaches this beyond the queried disc, so a robot
# moving at 0.4 m/s re-buckets every ~10 s, not every scan
HINT_SLACK = 1.0 + 1e-9  # a hinted sample's squared distance is bounded this much above itself,
# so that the search finds it again (strictly nearer than the bound) unless something is nearer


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


@numba.njit(cache=True, inline="always")
def _scan_cell_if_near(
    qx, qy, qnx, qny, min_cos, pts, nrm, start, oy, cell, ny, ix, iy, gx2, best, bi
):  # noqa: ANN001,ANN202,E501
    """`_scan_cell` of cell (ix, iy), skipped when it lies at least as far as `best` (squared):
    its column's squared distance `gx2` plus its row's, less the slack, cannot hold a strictly
    nearer sample."""
    gy = max(oy + iy * cell - qy, qy - (oy + (iy + 1) * cell), 0.0) - BORDER_SLACK
    if gx2 + (gy * gy if gy > 0.0 else 0.0) >= best:
        return best, bi
    return _scan_cell(qx, qy, qnx, qny, min_cos, pts, nrm, start, ix * ny + iy, best, bi)


@numba.njit(cache=True)
def _ring_search(qx, qy, qnx, qny, min_cos, nrm, pts, start, ox, oy, cell, nx, ny, gate, bound2):  # noqa: ANN001,ANN202,E501
    """Cells visited ring by ring around the query's cell for the first sample strictly nearer
    than √`bound2` (≤ `gate`) and nearest of all, in visiting order; the search stops once the
    next ring cannot hold anything nearer: ring R+1 lies beyond the (2R+1)² block around the
    query's cell, R cells plus the query's distance to its own cell's border away (less
    BORDER_SLACK for the rounding of the bucketing), and a sample only replaces a strictly nearer
    one. A point on a wall costs 1 to 9 cells whatever the gate. Within a ring, columns in
    ascending x, each column's cells in ascending y (the ring's two full columns, then the top and
    bottom cells of the others); a column as far as the best so far is skipped whole."""
    reach = int(math.ceil(gate / cell))
    cx = int(math.floor((qx - ox) / cell))
    cy = int(math.floor((qy - oy) / cell))
    cx0 = ox + cx * cell
    cy0 = oy + cy * cell
    inner = min(qx - cx0, cx0 + cell - qx, qy - cy0, cy0 + cell - qy) - BORDER_SLACK
    best = bound2
    bi = -1
    for ring in range(reach + 1):
        x0, x1, y0, y1 = cx - ring, cx + ring, cy - ring, cy + ring
        lo, hi = max(y0, 0), min(y1, ny - 1)
        for ix in range(max(x0, 0), min(x1, nx - 1) + 1):
            # the column's distance to the query, less the slack
            gx = max(ox + ix * cell - qx, qx - (ox + (ix + 1) * cell), 0.0) - BORDER_SLACK
            gx2 = gx * gx if gx > 0.0 else 0.0
            if gx2 >= best:
                continue
            if ix in (x0, x1):
                for iy in range(lo, hi + 1):
                    best, bi = _scan_cell_if_near(
                        qx, qy, qnx, qny, min_cos, pts, nrm, start, oy, cell, ny, ix, iy, gx2,
                        best, bi,
                    )  # fmt: skip
            else:
                for iy in (y0, y1):
                    if 0 <= iy < ny:
                        best, bi = _scan_cell_if_near(
                            qx, qy, qnx, qny, min_cos, pts, nrm, start, oy, cell, ny, ix, iy,
                            gx2, best, bi,
                        )  # fmt: skip
        if bi >= 0:
            if best <= (ring * cell) ** 2:
                break
            bound = ring * cell + inner  # nearest reach of ring + 1
            if bound > 0.0 and best < bound * bound:
                break
    return bi, best


@numba.njit(cache=True)
def grid_nearest_facing(
    qx, qy, qnx, qny, min_cos, nrm, pts, start, ox, oy, cell, nx, ny, gate, hint
):  # noqa: ANN001,ANN201,E501
    """`grid_nearest_one` among the samples whose normal agrees with the query's unit normal
    (qnx, qny) up to sign (|cos| ≥ `min_cos`); a zero query normal (unknown) accepts every sample.
    A laser point on one wall then never pairs with the end of a wall meeting it at right angles
    (a T-junction seen from the other side), which would tell the pose along the first wall.

    `hint`: a sample likely to be the answer (the refinement's last pairing of the point), or -1.
    When it qualifies, a bound just beyond its distance prunes the search from the first ring;
    the answer stays the same sample (the first nearest in visiting order, which the hint can
    only tie, never beat)."""
    if qnx == 0.0 and qny == 0.0:
        min_cos = 0.0
    bound2 = gate * gate
    # the hint's test and distance are `_scan_cell`'s own arithmetic (kept inline there: a shared
    # helper cost the refinement ~7 %); + 1e-300: a hint at the query's very spot stays below
    if hint >= 0 and (min_cos <= 0.0 or abs(nrm[hint, 0] * qnx + nrm[hint, 1] * qny) >= min_cos):
        dx = pts[hint, 0] - qx
        dy = pts[hint, 1] - qy
        bound2 = min(bound2, (dx * dx + dy * dy) * HINT_SLACK + 1e-300)
    return _ring_search(
        qx, qy, qnx, qny, min_cos, nrm, pts, start, ox, oy, cell, nx, ny, gate, bound2
    )


@numba.njit(cache=True)
def grid_nearest_one(qx, qy, pts, start, ox, oy, cell, nx, ny, gate):  # noqa: ANN001,ANN201
    """Index of the nearest bucketed sample within `gate` of (qx, qy) and its squared distance
    (-1 when none). Compiled; the refinement calls it from its own loop."""
    return _ring_search(
        qx, qy, 0.0, 0.0, 0.0, pts, pts, start, ox, oy, cell, nx, ny, gate, gate * gate
    )


@numba.njit(cache=True)
def bounding_box(P):  # noqa: ANN001,ANN201
    """(x_min, y_min, x_max, y_max) [m] of the points P (K ≥ 1, 2); compiled (numpy: four calls)."""
    x0, y0 = P[0, 0], P[0, 1]
    x1, y1 = x0, y0
    for k in range(1, P.shape[0]):
        x0, x1 = min(x0, P[k, 0]), max(x1, P[k, 0])
        y0, y1 = min(y0, P[k, 1]), max(y1, P[k, 1])
    return x0, y0, x1, y1


@numba.njit(cache=True)
def _nearest_each(P, order, pts, start, ox, oy, cell, n, gate):  # noqa: ANN001,ANN202
    """`grid_nearest_one` of every query point P (K, 2), as indices into the bucketed input
    (`order`), -1 where none."""
    out = np.empty(P.shape[0], dtype=np.int64)
    for k in range(P.shape[0]):
        j, _ = grid_nearest_one(P[k, 0], P[k, 1], pts, start, ox, oy, cell, n, n, gate)
        out[k] = order[j] if j >= 0 else -1
    return out


class Window(NamedTuple):
    """The points within a square window, bucketed: `order` (M,) their indices in the input, in
    bucket order; `points` (M, 2) = input[order]; `start` (n² + 1,) offsets of the cells' rows
    (cell (i, j) is row i·n + j); origin (ox, oy) [m], `cell` [m], n cells a side."""

    order: np.ndarray
    points: np.ndarray
    start: np.ndarray
    ox: float
    oy: float
    cell: float
    n: int


def bucket(points: np.ndarray, center: np.ndarray, half: float, cell: float) -> Window:
    """The points (K, 2) within `half` [m] (each axis) of `center` (2,), bucketed in `cell` cells."""
    lo = np.asarray(center, float) - half
    keep = np.flatnonzero(np.all(np.abs(points - center) <= half, axis=1))
    pts = points[keep]
    n = int(2 * half // cell) + 1
    ij = ((pts - lo) // cell).astype(np.int64)
    key = ij[:, 0] * n + ij[:, 1]
    order = np.argsort(key, kind="stable")
    start = np.zeros(n * n + 1, dtype=np.int64)
    np.cumsum(np.bincount(key, minlength=n * n), out=start[1:])
    idx = keep[order]
    return Window(
        idx, np.ascontiguousarray(points[idx]), start, float(lo[0]), float(lo[1]), cell, n
    )


class PointGrid:
    """Fixed points (K, 2) for nearest queries, bucketed over a window around the last queries;
    `whole`: over one window holding all of them, for any query (a few points, say one scan's,
    queried from afar: a window sized by a long-range query disc would be mostly empty cells,
    ~9 MB for a 50 m disc at 0.1 m cells)."""

    def __init__(self, points: np.ndarray, cell: float, whole: bool = False) -> None:
        self.points = points
        self.cell = cell
        self.whole = whole
        self._window: tuple[np.ndarray, float, Window] | None = None  # (centre, half size, ...)

    def window(self, center: np.ndarray, radius: float) -> Window:
        """The bucketed window holding the disc (`center` (2,), `radius` [m]); the last one while
        it does, else one reaching WINDOW_MARGIN beyond the disc (`whole`: every point's, once)."""
        w = self._window
        if w is None or max(abs(center[0] - w[0][0]), abs(center[1] - w[0][1])) + radius > w[1]:
            if self.whole and len(self.points):
                x0, y0, x1, y1 = bounding_box(self.points)
                c = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
                half = 0.5 * max(x1 - x0, y1 - y0) + self.cell
                self._window = (c, math.inf, bucket(self.points, c, half, self.cell))
            else:
                half = radius + WINDOW_MARGIN
                c = np.array(center, float)
                self._window = (c, half, bucket(self.points, c, half, self.cell))
        return self._window[2]

    def nearest(self, P: np.ndarray, gate: float) -> np.ndarray:
        """Index (K,) of each query point's (P (K, 2)) nearest point strictly within `gate` [m]
        (finite), -1 where none."""
        Q = np.ascontiguousarray(P, dtype=float)
        if not len(Q):
            return np.zeros(0, dtype=np.int64)
        x0, y0, x1, y1 = bounding_box(Q)
        half = 0.5 * max(x1 - x0, y1 - y0)
        w = self.window(np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)]), half + gate)
        return _nearest_each(Q, w.order, w.points, w.start, w.ox, w.oy, w.cell, w.n, gate)
