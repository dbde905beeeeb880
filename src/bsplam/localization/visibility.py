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
from typing import TYPE_CHECKING, NamedTuple

import numba
import numpy as np

from bsplam.geometry.se2 import Pose
from bsplam.localization.curve_index import CurveIndex
from bsplam.scan import Scan

if TYPE_CHECKING:
    from bsplam.mapping.curvemap import CurveMap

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

SEEN_THROUGH_M = 1.0  # [m] a map curve the beams go through along this much of it ...
SEEN_THROUGH_SHARE = 0.6  # ... and along this share of what they test is not there
# (`seen_through`): the clinic log's corridor walls mapped 0.3-0.6 m apart from poses that drifted
# along it, a fan the next scans saw through (scan 172: 300 of 535 map samples in view
# contradicted, no correction; 0.69 confirmed once four such copies were removed)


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


OUT_OF_VIEW, UNTESTED, CONFIRMED, CONTRADICTED = 0, 1, 2, 3  # a map sample's verdict: in view
# or not, and then occluded or without a valid return (UNTESTED), confirmed or contradicted


@numba.njit(cache=True)
def _verdicts(local, nrm, c, s, ranges, range_min, no_return_free, range_max, beams):  # noqa: ANN001,ANN202,E501
    """Verdict of each map sample `local` (laser frame) with its map-frame unit normal `nrm`, the
    laser's heading being (cos, sin) = (c, s): OUT_OF_VIEW, UNTESTED, CONFIRMED or CONTRADICTED.
    `beams`: the arguments of `_nearest_beam` after the angle. A beam is valid as in `Scan.valid`,
    tested here for the beams the samples fall on (the mask of all of them cost ~10 µs a call)."""
    out = np.full(local.shape[0], OUT_OF_VIEW, np.int8)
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
        out[k] = UNTESTED
        r = ranges[beam]
        # no return: free up to range_max
        through = no_return_free and ((not math.isfinite(r) and r > 0) or r >= range_max)
        valid = math.isfinite(r) and range_min <= r < range_max
        if not (valid or through):
            continue
        measured = range_max if through else r
        if abs(measured - rho) <= tol:
            out[k] = CONFIRMED
        elif measured > rho + tol:
            out[k] = CONTRADICTED
    return out


def sample_verdicts(scan: Scan, pose: Pose, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(K,) int8 verdicts (OUT_OF_VIEW, UNTESTED, CONFIRMED, CONTRADICTED) of map samples
    `points` (K, 2) with unit `normals` (K, 2), map frame, seen by `scan` from robot `pose`.
    Compiled: a Python pass cost ~25 numpy calls, ~0.15 ms a scan."""
    if not len(points):
        return np.zeros(0, np.int8)
    laser = pose.compose(scan.laser_pose)
    local = laser.inverse_transform_points(points)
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
    return _verdicts(
        np.ascontiguousarray(local),
        np.ascontiguousarray(normals),
        math.cos(laser.theta),
        math.sin(laser.theta),
        np.ascontiguousarray(scan.ranges, dtype=float),
        float(scan.range_min),
        scan.range_max <= NO_RETURN_FREE_RANGE,
        float(scan.range_max),
        beams,
    )


def map_agreement(scan: Scan, pose: Pose, index: CurveIndex) -> MapAgreement:
    """Compare the map samples in view of the laser at robot `pose` (map frame) with the beams."""
    laser = pose.compose(scan.laser_pose)
    pts, n = index.within(np.array([laser.x, laser.y]), scan.range_max)
    counts = np.bincount(sample_verdicts(scan, pose, pts, n), minlength=4)
    in_view = int(counts[UNTESTED:].sum())
    return MapAgreement(in_view, int(counts[CONFIRMED]), int(counts[CONTRADICTED]))


def seen_through(scan: Scan, pose: Pose, curve_map: CurveMap) -> list[int]:
    """Ids of the map curves `scan` sees through from robot `pose`: at least SEEN_THROUGH_M of
    each contradicted, and SEEN_THROUGH_SHARE of what its beams test. A copy of a wall mapped from
    a pose that was off, or a door since opened: the laser returns from beyond it."""
    laser = pose.compose(scan.laser_pose)
    ids, pts, normals, spacing = curve_map.samples_within((laser.x, laser.y), scan.range_max)
    if not len(ids):
        return []
    verdict = sample_verdicts(scan, pose, pts, normals)
    keys, slot = np.unique(ids, return_inverse=True)
    contradicted = np.bincount(slot, verdict == CONTRADICTED, len(keys))
    tested = contradicted + np.bincount(slot, verdict == CONFIRMED, len(keys))
    gone = (contradicted * spacing >= SEEN_THROUGH_M) & (
        contradicted >= SEEN_THROUGH_SHARE * tested
    )
    return [int(k) for k in keys[gone]]
