"""The `Scan` value: one planar laser scan in the sensor's polar frame, simulated or recorded."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from bsplam.geometry.se2 import Pose


@dataclass(frozen=True, eq=False)
class Scan:
    """Ranges [m] at angles angle_min + i * angle_increment [rad] in the laser frame.

    A beam with no return reads `range_max` or more (or NaN/inf in a damaged log); `valid` excludes
    those. `laser_pose` is the laser in the robot frame (the Freiburg clinic laser sits 0.22 m ahead).
    """

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    laser_pose: Pose = Pose(0.0, 0.0, 0.0)
    angles_override: np.ndarray | None = None  # explicit per-beam angles (interlaced logs)

    @property
    def angles(self) -> np.ndarray:
        if self.angles_override is not None:
            return self.angles_override
        return self.angle_min + self.angle_increment * np.arange(len(self.ranges))

    @property
    def valid(self) -> np.ndarray:
        """Mask of beams that returned an obstacle echo within [range_min, range_max)."""
        r = self.ranges
        compiled = (  # where numpy too compares in float64
            isinstance(r, np.ndarray)
            and r.dtype == np.float64
            and r.ndim == 1
            and isinstance(self.range_min, (float, int))
            and isinstance(self.range_max, (float, int))
        )
        if compiled:
            return _returned(r, float(self.range_min), float(self.range_max))
        with np.errstate(invalid="ignore"):
            return np.isfinite(r) & (r >= self.range_min) & (r < self.range_max)

    def points(self, mask: np.ndarray | None = None) -> np.ndarray:
        """(K, 2) end points of the valid beams (or of `mask`) in the robot frame [m]."""
        m = self.valid if mask is None else mask
        a = self.angles[m]
        r = self.ranges[m]
        local = np.column_stack([r * np.cos(a), r * np.sin(a)])
        if self.laser_pose == Pose(0.0, 0.0, 0.0):
            return local
        return self.laser_pose.transform_points(local)

    def to_json_dict(self) -> dict:
        """The `bsplam scan` JSON object (CONTRACT §4)."""
        return {
            "angle_min": self.angle_min,
            "angle_increment": self.angle_increment,
            "range_min": self.range_min,
            "range_max": self.range_max,
            "ranges": [float(x) for x in self.ranges],
        }


@numba.njit(cache=True)
def _returned(r, range_min, range_max):  # noqa: ANN001,ANN202 - compiled arrays
    """`Scan.valid` of float64 ranges: the same three tests per beam, without numpy's five calls
    and the errstate (~10 µs a scan)."""
    out = np.empty(len(r), dtype=np.bool_)
    for i in range(len(r)):
        out[i] = math.isfinite(r[i]) and r[i] >= range_min and r[i] < range_max
    return out
