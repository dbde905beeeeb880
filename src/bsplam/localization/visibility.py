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

import numba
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


@numba.njit(cache=True)
def _nearest_beam(phi, n, regular, angle_min, angle_increment, angles, order, sorted_angles, step):  # noqa: ANN001,ANN202,E501
    """Index of the beam (of n) nearest to the laser-frame angle `phi` [rad], and whether it is
    within one beam spacing of it (inside the field of view): from the regular grid of angles, or
    else (`regular` False) from the explicit `angles`, `sorted_angles` = angles[order], spacing
    `step`."""
    if regular:
        k = np.int64(np.rint((phi - angle_min) / angle_increment))
        return min(max(k, 0), n - 1), 0 <= k < n
    pos = min(max(np.searchsorted(sorted_angles, phi), 1), max(n - 1, 1))
    if abs(phi - sorted_angles[pos - 1]) <= abs(sorted_angles[min(pos, n - 1)] - phi):
        pos -= 1
    beam = order[min(pos, n - 1)]
    return beam, abs(angles[beam] - phi) <= step


@numba.njit(cache=True)
def _agreement_counts(local, nrm, c, s, ranges, range_min, no_return_free, range_max, beams):  # noqa: ANN001,ANN202,E501
    """(in view, confirmed, contradicted) of the map samples `local` (laser frame) with their
    map-frame unit normals `nrm`, the laser's heading being (cos, sin) = (c, s); `beams`: the
    arguments of `_nearest_beam` after the angle. A beam is valid as in `Scan.valid`, tested
    here for the beams the samples fall on (the mask of all of them cost ~10 µs a call)."""
    in_view = 0
    confirmed = 0
    contradicted = 0
    for k in range(local.shape[0]):
        lx = local[k, 0]
        ly = local[k, 1]
        rho = math.hypot(lx, ly)
        nlx = c * nrm[k, 0] + s * nrm[k, 1]
        nly = -s * nrm[k, 0] + c * nrm[k, 1]
        facing = abs(nlx * lx + nly * ly) >= MIN_INCIDENCE_COS * max(rho, 1e-9)
        beam, in_fov = _nearest_beam(math.atan2(ly, lx), *beams)
        tol = max(AGREEMENT_TOLERANCE, AGREEMENT_TOLERANCE_REL * rho)
        if not (in_fov and facing and rho < range_max - tol):
            continue
        in_view += 1
        r = ranges[beam]
        # no return: free up to range_max
        through = no_return_free and ((not math.isfinite(r) and r > 0) or r >= range_max)
        valid = math.isfinite(r) and range_min <= r < range_max
        if not (valid or through):
            continue
        measured = range_max if through else r
        if abs(measured - rho) <= tol:
            confirmed += 1
        if measured > rho + tol:
            contradicted += 1
    return in_view, confirmed, contradicted


def map_agreement(scan: Scan, pose: Pose, index: CurveIndex) -> MapAgreement:
    """Compare the map samples in view of the laser at robot `pose` (map frame) with the beams.
    The per-sample tests run compiled (a Python pass cost ~25 numpy calls, ~0.15 ms a scan)."""
    laser = pose.compose(scan.laser_pose)
    pts, n = index.within(np.array([laser.x, laser.y]), scan.range_max)
    if not len(pts):
        return MapAgreement(0, 0, 0)
    local = laser.inverse_transform_points(pts)
    regular = scan.angles_override is None
    if regular:  # the beam follows from the angle: no table
        angles, order, step = np.zeros(0), np.zeros(0, np.int64), math.inf
        sorted_angles = angles
    else:
        angles = np.ascontiguousarray(scan.angles, dtype=float)
        order = np.argsort(angles)
        sorted_angles = angles[order]
        step = float(np.median(np.diff(sorted_angles))) if len(angles) > 1 else math.inf
    beams = (
        len(scan.ranges),
        regular,
        float(scan.angle_min),
        float(scan.angle_increment),
        angles,
        order,
        sorted_angles,
        step,
    )
    return MapAgreement(
        *_agreement_counts(
            np.ascontiguousarray(local),
            np.ascontiguousarray(n),
            math.cos(laser.theta),
            math.sin(laser.theta),
            np.ascontiguousarray(scan.ranges, dtype=float),
            float(scan.range_min),
            scan.range_max <= NO_RETURN_FREE_RANGE,
            float(scan.range_max),
            beams,
        )
    )
