"""Continuous localization against the B-spline curve map (the paper's "SPLAM approach", ref. [12]).

One verb, `Localizer.update(odom_delta, scan, curve_map, observed)`, and one piece of state, the
pose in the map frame. Each update:
1. predicts by composing the odometric increment (Δx, Δy, Δθ) onto the last pose (optionally
   with its distance scale calibrated online, `odometry_calibration`);
2. corrects it the paper's way: the observed curves, put in the map frame at the prediction, are
   associated with the map curves (`CurveMap.associate`); eq. 3 gives e_θ* and eq. 4–5 e_x*, e_y*
   over the matches' corresponding points (`align_graphs`, c_ij = segment length), repeated while
   it still moves the pose;
3. refines by Gauss–Newton on all laser-point-to-map-curve distances (robust, observable subspace);
4. reports the fit quality: what the kidnap detector needs to tell "nothing to match against"
   (no map, no scan, no map curve in view) from "things to match that do not match".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from enum import Enum
from functools import lru_cache
from typing import NamedTuple

import numba
import numpy as np

from bsplam.geometry.alignment import align_graphs
from bsplam.geometry.curve import Curve
from bsplam.geometry.point_grid import bounding_box
from bsplam.geometry.se2 import Pose
from bsplam.localization.curve_index import CurveIndex
from bsplam.localization.odometry_calibration import OdometryScale
from bsplam.localization.refine import (
    DEGENERATE_LEVER,
    DEGENERATE_RATIO,
    END_WEIGHT,
    ROTATION_SCALE,
    Refinement,
    RefineParams,
    eigen_analysis,
    point_normals,
    project_onto_observable,
    refine,
)
from bsplam.localization.visibility import MapAgreement, map_agreement
from bsplam.mapping.association import AssociationParams, Match
from bsplam.mapping.curvemap import CurveMap
from bsplam.scan import Scan

MIN_VALID_BEAMS = 3  # fewer returns than this: no correction (nothing to fit a pose to)
SENSOR_SIGMA = 0.01  # [m] floor of the residual std in the information matrix: the laser's noise
VISIBILITY_SPACING = 0.1  # [m] map samples tested for agreement: one per ~3 beams at 4 m
VISIBILITY_CELL = 0.5  # [m] their grid cell: a 4 m range disc spans ≤ 17 × 17 cells
MIN_IN_VIEW = 20  # map samples in view (every 0.1 m: 2 m of wall) below which a failed correction
# is "nothing to match against" rather than a mismatch
MIN_TESTED = 20  # map samples the beams confirm or contradict, below which agreement is not judged
MIN_INLIER_POINTS = 20  # a correction with fewer laser points within INLIER_DISTANCE is not trusted
MIN_AGREEMENT = 0.5  # a corrected pose whose view contradicts more than half of the map samples it
# should see is rejected as a mismatch (a wrong basin or a kidnap), the prediction is kept
MAX_ASSOCIATED = 5  # observed curves associated per scan, the longest: association costs ~0.15 ms
# per curve, and five walls or pieces of wall pin a pose as well as ten
MAX_GRAPH_POINTS = 16  # eq. 3-5 over a complete graph of ≤ 16 points (+ end pairs): 120 segments
# (cost ∝ N²); the refinement, not eq. 3-5, sets the final precision
MIN_GRAPH_EXTENT = 0.2  # [m] corresponding points spread less than this leave e_θ* to noise
COARSE_ITERATIONS = 1  # re-pair and re-align while a round moves the pose by > COARSE_CONVERGED
COARSE_CONVERGED = (0.03, 0.01)  # [m, rad] smaller moves barely change the nearest-point pairs
# (0.01 rad moves a point at 3 m by 3 cm); the refinement takes it from there
SEARCH_STARTS = tuple(
    [Pose(0.0, 0.0, th) for th in (-0.2, -0.1, -0.05, 0.05, 0.1, 0.2)]
    + [Pose(dx, dy, 0.0) for dx, dy in ((0.25, 0.0), (-0.25, 0.0), (0.0, 0.25), (0.0, -0.25))]
)  # robot-frame offsets [m, m, rad] of the prediction a refused correction is retried from (Intel:
# a turn's odometry can be 0.1 rad off, past the refinement's basin); a start's result is taken only
# with TRUSTED_INLIERS of its points on the map, the best share of them among the starts
# a correction beyond this is a wrong basin, not tracking (one step's odometry errs by millimetres):
MAX_CORRECTION = (0.6, 0.35)  # [m, rad] about twice the 0.3 m / 0.2 rad it must absorb ...
DRIFT_PER_METRE = (0.1, 0.05)  # [m/m, rad/m] ... plus what dead reckoning may drift over the
# distance travelled since the last accepted correction (real wheel odometry: a few % of the distance
# and a few degrees per metre), so that a pose left on odometry for a while can still be taken back
FAR_MOVE = (0.1, 0.05)  # [m, rad] a refinement that ends farther than this from the prediction ...
FAR_MIN_GAIN = 0.03  # ... is kept only if it puts this share of the laser points more on the map
# than a refinement at the tightest gate from the prediction itself, and its beams confirm at
# least as much of the map in view: where the points observe a direction weakly (office's
# doorways: one jamb), the wide first gates pair points with the wrong walls and drag the pose
# along it (0.39 m in one step, onto 295 inliers where the true pose had 296; 0.40 m onto the far
# face of a cabinet whose near face was not mapped yet, 418 against 401 inliers, but 0.70 of the
# map in view confirmed against 0.93), and a step of odometry errs by millimetres
TRUSTED_INLIERS = 0.5  # a correction with this share of its laser points on the map whose view
# agrees with the map at least as well as the prediction's is not refused for low agreement: the
# map disagrees there (a door open now, a wall mapped twice), not the pose; a kidnapped scan keeps
# fewer points on the map (the kidnap detector's REJECTED_MAX_INLIERS is the same 0.5)
# a far correction (FAR_MOVE) onto fewer than TRUSTED_INLIERS of the points whose view tests
# fewer than MIN_TESTED map samples is refused: nothing confirms it, and a minority of the points
# snapped onto a little of the map may as well be a look-alike wall (MIT CSAIL scan 325: odometry
# frozen for 3 scans then 0.86 m and 50° in one; 27 % inliers, 19 samples tested; the
# correction of 0.44 m and 0.22 rad taken there turned the map's west wing by ~30°)
_ASSOCIATION = AssociationParams()  # the defaults graph_correction reads
_SCALE2 = np.outer([1.0, 1.0, ROTATION_SCALE], [1.0, 1.0, ROTATION_SCALE])  # covariance units
EIGEN_FLOOR = 1e-9  # [equivalent points] eigenvalue floor when inverting the information


class LocalizationStatus(Enum):
    """Outcome of one correction."""

    CORRECTED = "corrected"  # the pose was corrected against the map
    NO_MAP = "no_map"  # the map has no curve: nothing to match against
    NO_SCAN = "no_scan"  # fewer than MIN_VALID_BEAMS returns: nothing to match with
    NO_OVERLAP = "no_overlap"  # no map curve in view of the prediction: nothing to match against
    MISMATCH = "mismatch"  # map curves in view, but the scan does not fit them: prediction kept


@dataclass(frozen=True, eq=False)
class FitQuality:
    """How well the corrected pose explains the scan, and how well the scan pins the pose.

    - `n_valid_beams`: returns in the scan; `n_observed_curves` / `n_matched_curves`: observed
      curves and those paired with a map curve for eq. 3-5.
    - `n_points_used`: laser points paired with a map curve in the last refinement round (within
      its gate, 0.08 m); `rms_residual_m`: their RMS point-to-curve distance [m].
    - `inlier_share`: fraction of all valid laser points within INLIER_DISTANCE (0.05 m) of a map
      curve.
    - `information` (3×3, in x [m], y [m], θ [rad]): JᵀWJ / σ², σ = max(rms, SENSOR_SIGMA);
      `covariance`: its inverse, eigenvalues floored, so unobservable directions get huge variance.
    - `eigenvalues` (3,, ascending): of JᵀWJ in (x, y, ROTATION_SCALE·θ), in equivalent points;
      `observable_dims` how many reach the degeneracy threshold; `degenerate_direction`: the unit
      eigenvector (same coordinates) of the weakest direction when it is unobservable (along a
      corridor ≈ (±1, 0, 0) rotated to the corridor), else None. The pose keeps the prediction
      along it.
    - `map_in_view`: map samples (every 0.1 m) in range and field of view of the returned pose,
      facing the laser; `map_tested`: those whose beam confirms (returns at their range) or
      contradicts them (goes through), the rest being occluded; `map_agreement`: the confirmed
      share of the tested (NaN when none). Low agreement = the scan sees through mapped walls.

    When the correction is refused (MISMATCH, NO_OVERLAP) the pose is the prediction, the map
    numbers are the prediction's and the fit numbers those of the refused attempt (zero if none).
    """

    status: LocalizationStatus
    n_valid_beams: int = 0
    n_observed_curves: int = 0
    n_matched_curves: int = 0
    n_points_used: int = 0
    rms_residual_m: float = math.nan
    inlier_share: float = 0.0
    information: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    covariance: np.ndarray = field(default_factory=lambda: np.diag([np.inf, np.inf, np.inf]))
    eigenvalues: np.ndarray = field(default_factory=lambda: np.zeros(3))
    observable_dims: int = 0
    degenerate_direction: np.ndarray | None = None
    map_in_view: int = 0
    map_tested: int = 0
    map_agreement: float = math.nan

    @property
    def corrected(self) -> bool:
        return self.status is LocalizationStatus.CORRECTED

    @property
    def nothing_to_match(self) -> bool:
        """True when there was nothing to compare (no map, no scan, no map in view): never a kidnap."""
        return self.status in (
            LocalizationStatus.NO_MAP,
            LocalizationStatus.NO_SCAN,
            LocalizationStatus.NO_OVERLAP,
        )

    @property
    def min_eigenvalue(self) -> float:
        return float(self.eigenvalues[0])


class LocalizationResult(NamedTuple):
    """The pose in the map frame after correction (= `predicted` when not corrected)."""

    pose: Pose
    predicted: Pose
    quality: FitQuality


@dataclass(frozen=True)
class LocalizerParams:
    """Tunables of the correction; defaults are the module constants."""

    refine: RefineParams = field(
        default_factory=lambda: RefineParams(degenerate_ratio=DEGENERATE_RATIO)
    )
    coarse_iterations: int = COARSE_ITERATIONS
    min_agreement: float = MIN_AGREEMENT
    search_on_mismatch: bool = False  # when the correction is refused with the map in view,
    # retry it from the starts of SEARCH_STARTS around the prediction (`bsplam replay`: real wheel
    # odometry can read a turn several degrees off; off in `bsplam run`, where a refusal is kidnap
    # evidence that a search would explain away)
    calibrate_odometry: bool = False  # rescale the odometry by its online-estimated distance
    # scale (`OdometryScale`); off by default: on, full `bsplam run`s took other paths, better in 6
    # of 9 runs but office seed 0 lost (ATE 0.016 -> 0.140 m, 3 collisions); see the drive test


class MapView:
    """The map curves prepared for queries: dense (refinement) and coarse (visibility) indices."""

    def __init__(self, curves: Sequence[Curve], previous: MapView | None = None) -> None:
        """`previous`: the view of an earlier version of the map, whose unchanged curves' samples
        are reused (a map update then costs its new curves plus one re-bucketing)."""
        self.curves = tuple(curves)
        self.dense = CurveIndex(self.curves, reuse=previous.dense if previous else None)
        self.coarse = CurveIndex(
            self.curves,
            VISIBILITY_SPACING,
            VISIBILITY_CELL,
            reuse=previous.coarse if previous else None,
        )

    def same_curves(self, curves: Sequence[Curve]) -> bool:
        """True when `curves` are the very objects indexed (curves are immutable values)."""
        return len(curves) == len(self.curves) and all(a is b for a, b in zip(curves, self.curves))


@lru_cache(maxsize=256)
def _spread(n: int) -> np.ndarray:
    """MAX_GRAPH_POINTS indices evenly spread over range(n), read-only (np.linspace costs ~10 µs)."""
    keep = np.linspace(0, n - 1, MAX_GRAPH_POINTS).round().astype(int)
    keep.flags.writeable = False
    return keep


class GraphPairs(NamedTuple):
    """Corresponding points of the matches (map frame): curve points `ref` ↔ `cur` with the map
    normals `normals` at `ref`, and associated real ends `end_ref` ↔ `end_cur`."""

    ref: np.ndarray
    cur: np.ndarray
    normals: np.ndarray
    end_ref: np.ndarray
    end_cur: np.ndarray

    @staticmethod
    def of(matches: Sequence[Match]) -> GraphPairs:
        """At most MAX_GRAPH_POINTS curve points, evenly spread, plus every end pair."""
        if not matches:
            z = np.zeros((0, 2))
            return GraphPairs(z, z, z, z, z)
        ref = np.concatenate([m.map_points for m in matches])
        cur = np.concatenate([m.observed_points for m in matches])
        nrm = np.concatenate([m.map_normals for m in matches])
        if len(ref) > MAX_GRAPH_POINTS:
            keep = _spread(len(ref))
            ref, cur, nrm = ref[keep], cur[keep], nrm[keep]
        ends = np.concatenate([m.end_pairs for m in matches]).reshape(-1, 2, 2)
        return GraphPairs(ref, cur, nrm, ends[:, 1], ends[:, 0])

    def information(self, pose: Pose) -> np.ndarray:
        """JᵀJ of the pairs at `pose`: point-to-line rows for curve points (a lone wall tells
        nothing along itself), both axes for end pairs, each end counting END_WEIGHT points."""
        J, Je = _pair_jacobians(self.cur, self.normals, self.end_cur, pose.x, pose.y)
        return J.T @ J + END_WEIGHT * (Je.T @ Je)


@numba.njit(cache=True)
def _pair_jacobians(cur, normals, end_cur, x, y):  # noqa: ANN001,ANN202
    """`GraphPairs.information`'s Jacobians at the position (x, y) [m]: the point-to-line rows
    [n_x, n_y, n_y d_x − n_x d_y] (d = cur − (x, y)), then per end e two rows [1, 0, −e_y], and
    [0, 1, e_x] after all of those (compiled: as numpy, a dozen calls)."""
    J = np.empty((len(cur), 3))
    for k in range(len(cur)):
        J[k, 0] = normals[k, 0]
        J[k, 1] = normals[k, 1]
        J[k, 2] = normals[k, 1] * (cur[k, 0] - x) - normals[k, 0] * (cur[k, 1] - y)
    m = len(end_cur)
    Je = np.zeros((2 * m, 3))
    for k in range(m):
        Je[k, 0] = 1.0
        Je[k, 2] = -(end_cur[k, 1] - y)
        Je[m + k, 1] = 1.0
        Je[m + k, 2] = end_cur[k, 0] - x
    return J, Je


def _far(predicted: Pose, pose: Pose) -> bool:
    """True when `pose` lies beyond FAR_MOVE of `predicted`."""
    d = predicted.between(pose)
    return math.hypot(d.x, d.y) > FAR_MOVE[0] or abs(d.theta) > FAR_MOVE[1]


def _clearly_better(
    far: Refinement, near: Refinement, n_valid: int, scan: Scan, view: MapView
) -> bool:
    """True when the far refinement puts FAR_MIN_GAIN of the `n_valid` points more on the map
    than the near one and its beams confirm at least as much of the map in view (untested: no
    say)."""
    if far.inliers < near.inliers + FAR_MIN_GAIN * n_valid:
        return False
    a_far = map_agreement(scan, far.pose, view.coarse)
    a_near = map_agreement(scan, near.pose, view.coarse)
    if min(a_far.tested, a_near.tested) < MIN_TESTED:
        return True
    return a_far.share >= a_near.share


def _extent(pts: np.ndarray) -> float:
    """The larger side [m] of the bounding box of (N ≥ 1, 2) points: np.ptp's arithmetic."""
    x0, y0, x1, y1 = bounding_box(pts)
    return max(x1 - x0, y1 - y0)


def graph_correction(
    predicted: Pose,
    observed: Sequence[Curve],
    curve_map: CurveMap,
    iterations: int,
    threshold: float,
    ratio: float = 0.0,
    lever: float = DEGENERATE_LEVER,
) -> tuple[Pose, int, tuple[np.ndarray, np.ndarray]]:
    """The paper's correction: the observed curves, in the map frame at the pose, are associated
    with the map curves (`CurveMap.associate`: overlap, lengths, end points); eq. 3 then eq. 4-5
    over the matches' corresponding points (curve points and real end points); again at the
    corrected pose while it still moves.

    Closest-point pairs carry no information along a wall, and eq. 4-5 can slide the pose along
    one anywhere: each correction is kept only along the directions the pairs observe (eigenvalue
    of their information ≥ `threshold` and ≥ `ratio` × the largest, that capped at `lever`, as in
    the refinement: `eigen_analysis`). Returns the pose, how many observed
    curves matched, and the associated real ends as anchors for the refinement (observed ends in
    the robot frame, map ends), all from the last association."""
    pose = predicted
    matched = 0
    anchors = (np.zeros((0, 2)), np.zeros((0, 2)))
    # a curve shorter than the association's minimum overlap can never match (its control polygon
    # is never shorter than the curve); of the others the longest MAX_ASSOCIATED carry the pose
    min_overlap = _ASSOCIATION.min_overlap_m
    lengths = [c.polygon_length for c in observed]
    ranked = sorted(range(len(observed)), key=lambda k: -lengths[k])[:MAX_ASSOCIATED]
    candidates = [observed[k] for k in ranked if lengths[k] >= min_overlap]
    for _ in range(iterations):
        matches = curve_map.associate([c.transformed(pose) for c in candidates])
        matched = len({m.observed for m in matches})
        pairs = GraphPairs.of(matches)
        anchors = (pose.inverse_transform_points(pairs.end_cur), pairs.end_ref)
        ref = np.concatenate([pairs.ref, pairs.end_ref])
        cur = np.concatenate([pairs.cur, pairs.end_cur])
        if len(ref) < 2 or min(_extent(ref), _extent(cur)) < MIN_GRAPH_EXTENT:
            break
        T = align_graphs(ref, cur)  # ref ≈ T(cur): eq. 3 (e_θ*), eq. 4-5 (e_x*, e_y*)
        _, V, obs = eigen_analysis(pairs.information(pose), threshold, ratio, lever)
        moved = project_onto_observable(pose, T.compose(pose), V, obs)
        step = pose.between(moved)
        pose = moved
        if (
            math.hypot(step.x, step.y) < COARSE_CONVERGED[0]
            and abs(step.theta) < COARSE_CONVERGED[1]
        ):
            break
    return pose, matched, anchors


def _quality(
    status: LocalizationStatus,
    ref: Refinement,
    n_valid: int,
    scan: Scan,
    view: MapView,
    curves: tuple[int, int],
) -> FitQuality:
    """Fit quality of the refined pose against the map (see FitQuality)."""
    lam, V, obs = ref.eigenvalues, ref.eigenvectors, ref.observable
    sigma = max(ref.rms, SENSOR_SIGMA)
    cov_s = (V / np.maximum(lam, EIGEN_FLOOR)) @ V.T * sigma**2
    agreement = map_agreement(scan, ref.pose, view.coarse)
    return FitQuality(
        status=status,
        n_valid_beams=n_valid,
        n_observed_curves=curves[0],
        n_matched_curves=curves[1],
        n_points_used=ref.used,
        rms_residual_m=ref.rms,
        inlier_share=ref.inliers / max(n_valid, 1),
        information=ref.hessian / sigma**2,
        covariance=cov_s / _SCALE2,
        eigenvalues=lam,
        observable_dims=int(np.count_nonzero(obs)),
        degenerate_direction=None if obs[0] else V[:, 0].copy(),
        **_view_fields(agreement),
    )


def _view_fields(a: MapAgreement) -> dict:
    """FitQuality's map-in-view fields from the beams' test of the map."""
    return {"map_in_view": a.in_view, "map_tested": a.tested, "map_agreement": a.share}


def correct(
    predicted: Pose,
    scan: Scan,
    observed: Sequence[Curve],
    curve_map: CurveMap,
    params: LocalizerParams | None = None,
    view: MapView | None = None,
    travelled: float = 0.0,
) -> LocalizationResult:
    """Correct `predicted` (map frame) with `scan` and its curves `observed` (robot frame)
    against `curve_map`; `view`: the map's curves indexed (`MapView(curve_map.curves)`, built
    here when None); `travelled` [m]: distance since the last accepted correction (widens the
    accepted jump, DRIFT_PER_METRE)."""
    p = params or LocalizerParams()
    if view is None:
        view = MapView(curve_map.curves)
    points = scan.points()
    n_valid = len(points)
    if not view.curves or len(view.dense) == 0:
        return LocalizationResult(
            predicted, predicted, FitQuality(LocalizationStatus.NO_MAP, n_valid, len(observed))
        )
    if n_valid < MIN_VALID_BEAMS:
        # nothing to fit, but the beams still test the map in view (for a short-range laser a
        # beam without return is free to range_max): a kidnap into open space shows here
        seen = map_agreement(scan, predicted, view.coarse)
        quality = FitQuality(
            LocalizationStatus.NO_SCAN, n_valid, len(observed), **_view_fields(seen)
        )
        return LocalizationResult(predicted, predicted, quality)
    start, matched, anchors = graph_correction(
        predicted,
        observed,
        curve_map,
        p.coarse_iterations,
        p.refine.degenerate_eigenvalue,
        p.refine.degenerate_ratio,
        p.refine.degenerate_lever,
    )
    normals = point_normals(points)
    ref = refine(points, start, predicted, view.dense, p.refine, anchors, normals)
    if ref is None and start != predicted:
        ref = refine(points, predicted, predicted, view.dense, p.refine, anchors, normals)
    if ref is not None and _far(predicted, ref.pose):
        tight = replace(p.refine, gates=p.refine.gates[-1:])
        near = refine(points, predicted, predicted, view.dense, tight, anchors, normals)
        if near is not None and not _clearly_better(ref, near, n_valid, scan, view):
            ref = near
    attempt = None
    if ref is not None:
        counts = (len(observed), matched)
        attempt = _quality(LocalizationStatus.CORRECTED, ref, n_valid, scan, view, counts)
        supported = attempt.inlier_share * n_valid >= MIN_INLIER_POINTS
        jump = predicted.between(ref.pose)
        bounded = (
            math.hypot(jump.x, jump.y) <= (MAX_CORRECTION[0] + DRIFT_PER_METRE[0] * travelled)
            and abs(jump.theta) <= MAX_CORRECTION[1] + DRIFT_PER_METRE[1] * travelled
        )
        if attempt.map_tested >= MIN_TESTED:
            contradicted = attempt.map_agreement < p.min_agreement
        else:  # the map cannot check the view: a far move onto a minority of points is refused
            contradicted = attempt.inlier_share < TRUSTED_INLIERS and _far(predicted, ref.pose)
        if contradicted and supported and bounded and attempt.inlier_share >= TRUSTED_INLIERS:
            seen = map_agreement(scan, predicted, view.coarse)
            contradicted = seen.tested >= MIN_TESTED and not attempt.map_agreement >= seen.share
        if supported and not contradicted and bounded:
            return LocalizationResult(ref.pose, predicted, attempt)
    # no acceptable correction: the prediction stands; what it should see decides the status
    seen = map_agreement(scan, predicted, view.coarse)
    status = (
        LocalizationStatus.MISMATCH
        if seen.in_view >= MIN_IN_VIEW
        else LocalizationStatus.NO_OVERLAP
    )
    if attempt is None:
        attempt = FitQuality(status, n_valid, len(observed), matched)
    quality = replace(attempt, status=status, **_view_fields(seen))
    return LocalizationResult(predicted, predicted, quality)


class Localizer:
    """Pose tracking in the map frame: `update` predicts by odometry and corrects on the map."""

    def __init__(self, params: LocalizerParams | None = None, pose: Pose | None = None) -> None:
        self.params = params or LocalizerParams()
        self.pose = Pose.identity() if pose is None else pose
        self._view: MapView | None = None  # memo of the indexed map curves, not state
        self.travelled = 0.0  # [m] odometric distance since the last accepted correction
        self.odometry_scale = OdometryScale()  # the odometry's distance scale, estimated online
        self._tracked: Pose | None = None  # the pose the last update left (None: set from outside)

    def update(
        self, odom_delta: Pose, scan: Scan, curve_map: CurveMap, observed: Sequence[Curve]
    ) -> LocalizationResult:
        """Predict by `odom_delta` (robot frame; with `params.calibrate_odometry` its translation
        rescaled by `odometry_scale`, which this update then refines), correct with `scan` and
        its curves `observed` (robot frame) against `curve_map` (map frame); the new pose becomes
        the state."""
        before = self.pose
        calibrate = self.params.calibrate_odometry
        predicted = before.compose(
            self.odometry_scale.apply(odom_delta) if calibrate else odom_delta
        )
        curves = curve_map.curves
        if self._view is None or not self._view.same_curves(curves):
            self._view = MapView(curves, self._view)
        self.travelled += math.hypot(odom_delta.x, odom_delta.y)
        result = correct(
            predicted, scan, observed, curve_map, self.params, self._view, self.travelled
        )
        if self.params.search_on_mismatch and result.quality.status is LocalizationStatus.MISMATCH:
            result = self._search(result, scan, observed, curve_map)
        if result.quality.corrected:
            self.travelled = 0.0
        if (
            calibrate
            and before is self._tracked
            and result.quality.status is not LocalizationStatus.NO_MAP
        ):
            self.odometry_scale.observe(odom_delta, before, result.pose, predicted)
        self.pose = self._tracked = result.pose
        return result

    def _search(
        self,
        refused: LocalizationResult,
        scan: Scan,
        observed: Sequence[Curve],
        curve_map: CurveMap,
    ) -> LocalizationResult:
        """The refused correction retried from each of SEARCH_STARTS around the prediction: the
        accepted one with the largest inlier share (at least TRUSTED_INLIERS), else `refused`."""
        predicted = refused.predicted
        best = None
        for offset in SEARCH_STARTS:
            r = correct(
                predicted.compose(offset),
                scan,
                observed,
                curve_map,
                self.params,
                self._view,
                self.travelled,
            )
            q = r.quality
            trusted = q.corrected and q.inlier_share >= TRUSTED_INLIERS
            if trusted and (best is None or q.inlier_share > best.quality.inlier_share):
                best = r
        if best is None:
            return refused
        return LocalizationResult(best.pose, predicted, best.quality)
