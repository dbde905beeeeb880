"""Does the scan agree with the map curves it should see? Negative evidence for the kidnap detector.

A map curve sample in the laser's field of view and range, facing the beam, is *in view*: the beam
towards it either returns at its range (confirmed), returns sooner (occluded: no evidence), or goes
through it (contradicted: the map says wall where the laser saw free space). A long-range laser's
no-return is no evidence (NO_RETURN_FREE_RANGE); the range tolerance grows with the range. No map sample in view
means nothing to match against (open space, a new area); samples in view that the scan does not fit,
or that it contradicts, mean things to match that do not match.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from bsplam.geometry.se2 import Pose
from bsplam.localization.curve_index import CurveIndex
from bsplam.scan import Scan

AGREEMENT_TOLERANCE = 0.1  # [m] range agreement: 10 σ of the near laser noise, ≥ 2.5 σ at 4 m,
# plus a few cm of pose error before the correction ...
AGREEMENT_TOLERANCE_REL = 0.03  # [m/m] ... or 3 % of the range when more: a 0.01 rad heading
# error and the map's own error put a wall at 10 m ~0.1-0.3 m off in range
NO_RETURN_FREE_RANGE = 20.0  # [m] a no-return beam of a laser reaching at most this far says
# "free up to range_max" (a 4 m laser indoors: nothing within 4 m); a long-range one (a SICK's 80 m)
# indoors misses glass, black and steeply-seen surfaces far more often than it sees nothing in
# 80 m: its no-returns are no evidence
MIN_INCIDENCE_COS = 0.3  # a sample seen at more than ~72° from its normal is grazing: the nearest
# beam hits the same wall metres away in range, so it is not counted


class MapAgreement(NamedTuple):
    """Map samples (coarse spacing) in view — within range and field of view, facing the laser,
    whatever the beams show — and those the beams confirm or contradict (the rest are occluded)."""

    in_view: int
    confirmed: int
    contradicted: int

    @property
    def tested(self) -> int:
        return self.confirmed + self.contradicted

    @property
    def share(self) -> float:
        """Confirmed share of the tested samples; NaN when none could be tested."""
        return self.confirmed / self.tested if self.tested else math.nan


def _nearest_beam(scan: Scan, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the beam nearest to each laser-frame angle `phi` [rad], and whether it is within
    one beam spacing of it (inside the field of view)."""
    n = len(scan.ranges)
    if scan.angles_override is None:
        k = np.rint((phi - scan.angle_min) / scan.angle_increment).astype(np.int64)
        inside = (k >= 0) & (k < n)
        return np.clip(k, 0, n - 1), inside
    angles = scan.angles
    order = np.argsort(angles)
    a = angles[order]
    pos = np.clip(np.searchsorted(a, phi), 1, max(n - 1, 1))
    pos = np.where(
        np.abs(phi - a[pos - 1]) <= np.abs(a[np.minimum(pos, n - 1)] - phi), pos - 1, pos
    )
    beam = order[np.minimum(pos, n - 1)]
    step = float(np.median(np.diff(a))) if n > 1 else math.inf
    return beam, np.abs(angles[beam] - phi) <= step


def map_agreement(scan: Scan, pose: Pose, index: CurveIndex) -> MapAgreement:
    """Compare the map samples in view of the laser at robot `pose` (map frame) with the beams."""
    laser = pose.compose(scan.laser_pose)
    pts, n = index.within(np.array([laser.x, laser.y]), scan.range_max)
    if not len(pts):
        return MapAgreement(0, 0, 0)
    local = laser.inverse_transform_points(pts)
    rho = np.hypot(local[:, 0], local[:, 1])
    phi = np.arctan2(local[:, 1], local[:, 0])
    c, s = math.cos(laser.theta), math.sin(laser.theta)
    n_local = np.column_stack([c * n[:, 0] + s * n[:, 1], -s * n[:, 0] + c * n[:, 1]])
    facing = np.abs(np.sum(n_local * local, axis=1)) >= MIN_INCIDENCE_COS * np.maximum(rho, 1e-9)
    beam, in_fov = _nearest_beam(scan, phi)
    r = scan.ranges[beam]
    with np.errstate(invalid="ignore"):
        through = ~np.isfinite(r) & (r > 0) | (r >= scan.range_max)  # no return: free to range_max
        if scan.range_max > NO_RETURN_FREE_RANGE:
            through[:] = False
        known = scan.valid[beam] | through
    measured = np.where(through, scan.range_max, r)
    tol = np.maximum(AGREEMENT_TOLERANCE, AGREEMENT_TOLERANCE_REL * rho)
    in_view = in_fov & facing & (rho < scan.range_max - tol)
    considered = in_view & known
    confirmed = considered & (np.abs(measured - rho) <= tol)
    contradicted = considered & (measured > rho + tol)
    return MapAgreement(
        int(np.count_nonzero(in_view)),
        int(np.count_nonzero(confirmed)),
        int(np.count_nonzero(contradicted)),
    )
