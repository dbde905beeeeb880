"""The `Curve` value: a planar B-spline C(u) = sum_i N_{i,p}(u) P_i (the paper's eq. 1-2).

Curves are immutable; anything derived (the scipy spline, an arc-length table, a dense polyline for
closest-point queries) is computed once on first use. B-splines are affine invariant, so a rigid
transform of a curve is the same transform of its control points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np
from scipy.interpolate import BSpline

from bsplam.geometry.se2 import Pose

ARC_SAMPLES_PER_SPAN = 16  # points per knot span for the arc-length table and the dense polyline
NEWTON_ITERATIONS = 3  # closest-point refinement after the polyline projection
_GEOMETRY_CACHE = ("spline", "endpoints", "_arc_table", "polygon_length")  # cached properties


@dataclass(frozen=True, eq=False)
class Curve:
    """A B-spline curve in some frame [m].

    `start_is_end` / `end_is_end` flag each end point as a real object end (a corner or a wall end)
    rather than a cut (occlusion, range limit, edge of the field of view).
    """

    degree: int
    knots: np.ndarray  # (n + degree + 1,)
    control_points: np.ndarray  # (n, 2)
    start_is_end: bool = False
    end_is_end: bool = False

    # -- construction -------------------------------------------------------------------------
    @cached_property
    def spline(self) -> BSpline:
        return BSpline(
            np.asarray(self.knots, float), np.asarray(self.control_points, float), self.degree
        )

    @classmethod
    def fitted(
        cls,
        degree: int,
        knots: np.ndarray,
        control_points: np.ndarray,
        polygon_length: float,
        start_is_end: bool = False,
        end_is_end: bool = False,
    ) -> Curve:
        """A new curve whose fitting measured its control polygon already: `polygon_length` [m]
        must be the property's value, float(polygon_sides(control_points).sum())."""
        curve = cls(degree, knots, control_points, start_is_end, end_is_end)
        curve.__dict__["polygon_length"] = polygon_length
        return curve

    @property
    def domain(self) -> tuple[float, float]:
        return float(self.knots[self.degree]), float(self.knots[-self.degree - 1])

    # -- evaluation ---------------------------------------------------------------------------
    def evaluate(self, u: np.ndarray | float) -> np.ndarray:
        """Points C(u): (K, 2) for an array, (2,) for a scalar."""
        u0, u1 = self.domain
        return self.spline(np.clip(u, u0, u1))

    def derivative(self, u: np.ndarray | float, order: int = 1) -> np.ndarray:
        u0, u1 = self.domain
        return self.spline(np.clip(u, u0, u1), nu=order)

    def tangent(self, u: np.ndarray | float) -> np.ndarray:
        """Unit tangent(s) at u."""
        d = np.atleast_2d(self.derivative(u))
        t = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
        return t if np.ndim(u) else t[0]

    def curvature(self, u: np.ndarray | float) -> np.ndarray:
        """Signed curvature [1/m] at u (positive turning counter-clockwise)."""
        d1 = np.atleast_2d(self.derivative(u, 1))
        d2 = np.atleast_2d(self.derivative(u, 2)) if self.degree >= 2 else np.zeros_like(d1)
        num = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        den = np.maximum(np.linalg.norm(d1, axis=1) ** 3, 1e-12)
        k = num / den
        return k if np.ndim(u) else k[0]

    @cached_property
    def endpoints(self) -> np.ndarray:
        """(2, 2): C(u_start), C(u_end) (read-only: computed once, the association reads a map
        curve's ends for every match)."""
        u0, u1 = self.domain
        ends = self.spline(np.array([u0, u1]))
        ends.flags.writeable = False
        return ends

    # -- arc length ---------------------------------------------------------------------------
    @cached_property
    def _arc_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(u, points, cumulative length) on a dense parameter grid."""
        u0, u1 = self.domain
        breaks = np.unique(np.clip(self.knots, u0, u1))
        if len(breaks) < 2:
            breaks = np.array([u0, u1])
        u = np.unique(
            np.concatenate(
                [
                    np.linspace(a, b, ARC_SAMPLES_PER_SPAN + 1)
                    for a, b in zip(breaks[:-1], breaks[1:])
                ]
            )
        )
        pts = self.spline(u)
        seg = np.hypot(*np.diff(pts, axis=0).T)
        return u, pts, np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def length(self) -> float:
        """Arc length [m]."""
        return float(self._arc_table[2][-1])

    @cached_property
    def polygon_length(self) -> float:
        """Length [m] of the control polygon: an upper bound of the arc length (within ~1 % for
        a fitted run), without the arc-length table."""
        return float(polygon_sides(np.ascontiguousarray(self.control_points, dtype=float)).sum())

    def u_at_length(self, s: np.ndarray | float) -> np.ndarray:
        """Parameter(s) at arc length s [m] from the start (clipped to the curve)."""
        u, _, cum = self._arc_table
        return np.interp(s, cum, u)

    def sample(self, spacing: float) -> np.ndarray:
        """(K, 2) points every ~`spacing` [m] of arc length, both end points included."""
        n = max(1, math.ceil(self.length / spacing))
        return self.evaluate(self.u_at_length(np.linspace(0.0, self.length, n + 1)))

    # -- closest points -----------------------------------------------------------------------
    def closest(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest curve point to each (K, 2) point: (u, foot points (K, 2), distances (K,))."""
        P = np.atleast_2d(np.asarray(points, float))
        u_tab, pts, _ = self._arc_table
        a = pts[:-1]
        d = pts[1:] - a
        L2 = np.maximum(np.sum(d * d, axis=1), 1e-300)
        w = P[:, None, :] - a[None]
        t = np.clip(np.einsum("kij,ij->ki", w, d) / L2, 0.0, 1.0)
        q = w - t[..., None] * d[None]
        dist2 = np.sum(q * q, axis=2)
        j = np.argmin(dist2, axis=1)
        tj = t[np.arange(len(P)), j]
        u = u_tab[j] + tj * (u_tab[j + 1] - u_tab[j])
        u0, u1 = self.domain
        for _ in range(NEWTON_ITERATIONS):  # minimise |C(u) - p|² in u
            c = self.spline(u)
            c1 = self.spline(u, nu=1)
            c2 = self.spline(u, nu=2) if self.degree >= 2 else np.zeros_like(c1)
            r = c - P
            g = np.sum(r * c1, axis=1)
            h = np.sum(c1 * c1, axis=1) + np.sum(r * c2, axis=1)
            step = np.where(h > 1e-12, g / np.where(h > 1e-12, h, 1.0), 0.0)
            u = np.clip(u - step, u0, u1)
        foot = self.spline(u)
        return u, foot, np.hypot(*(foot - P).T)

    # -- transforms ---------------------------------------------------------------------------
    def transformed(self, pose: Pose) -> Curve:
        """The curve moved rigidly by `pose` (points in pose's frame → parent frame); its
        `polygon_length`, once known, comes along (a rigid motion keeps lengths)."""
        out = Curve(
            self.degree,
            self.knots,
            pose.transform_points(self.control_points),
            self.start_is_end,
            self.end_is_end,
        )
        return self._share_cache(out, ("polygon_length",))

    def with_ends(self, start_is_end: bool, end_is_end: bool) -> Curve:
        """The same curve with other end flags, sharing what it has computed of its geometry."""
        out = Curve(self.degree, self.knots, self.control_points, start_is_end, end_is_end)
        return self._share_cache(out, _GEOMETRY_CACHE)

    def _share_cache(self, out: Curve, names: tuple[str, ...]) -> Curve:
        """`out` given the cached properties `names` this curve has computed already."""
        for name in names:
            if name in self.__dict__:
                out.__dict__[name] = self.__dict__[name]
        return out

    def reversed(self) -> Curve:
        """The same curve traversed from its end to its start (same domain)."""
        u0, u1 = self.domain
        return Curve(
            self.degree,
            (u0 + u1) - self.knots[::-1],
            self.control_points[::-1].copy(),
            self.end_is_end,
            self.start_is_end,
        )

    def to_json_dict(self) -> dict:
        """The curves.json entry (CONTRACT §5)."""
        return {
            "degree": int(self.degree),
            "knots": [float(k) for k in self.knots],
            "control_points": [[float(x), float(y)] for x, y in self.control_points],
        }


@numba.njit(cache=True)
def polygon_sides(P):  # noqa: ANN001,ANN201 - compiled arrays
    """|P_i+1 − P_i| [m] of the (n, 2) polygon's n − 1 sides: np.hypot(*np.diff(P, axis=0).T)
    without its ~15 µs of call overhead (both are libm's hypot)."""
    out = np.empty(max(P.shape[0] - 1, 0))
    for i in range(len(out)):
        out[i] = math.hypot(P[i + 1, 0] - P[i, 0], P[i + 1, 1] - P[i, 1])
    return out
