"""Correction against the curve map: known offsets recovered, corridors, invariance, statuses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from localization_helpers import map_from_scan, moved_world
from scene_helpers import world_of

from bsplam.geometry.se2 import Pose, wrap_angle
from bsplam.localization.localizer import (
    MIN_TESTED,
    TRUSTED_INLIERS,
    LocalizationStatus,
    Localizer,
    LocalizerParams,
    correct,
)
from bsplam.mapping.association import AssociationParams
from bsplam.mapping.curvemap import CurveMap
from bsplam.mapping.fitting import extract_curves
from bsplam.scan import Scan
from bsplam.sim.laser import Laser

# lirmm views with structure in every direction (corners, jambs, pillars within the 4 m range)
STRUCTURED = [
    Pose(3.6, 10.4, 0.0),  # the start, in the lobby
    Pose(5.0, 14.0, 1.0),  # lobby, library door
    Pose(18.0, 14.1, 0.0),  # north corridor at the C1 crossing
    Pose(18.0, 6.5, 1.57),  # south corridor at the C1 crossing
    Pose(8.5, 3.0, 1.2),  # office O1
    Pose(13.7, 3.5, 0.5),  # office O2 and its pillar
    Pose(23.0, 12.8, -1.57),  # lift recess
    Pose(40.0, 10.0, 0.5),  # server room
]

ROOM = world_of(
    [
        [0, 0, 6, 0],
        [6, 0, 6, 4],
        [6, 4, 0, 4],
        [0, 4, 0, 0],
        [2, 1, 2.5, 1],
        [2.5, 1, 2.5, 1.6],
        [2.5, 1.6, 2, 1.6],
        [2, 1.6, 2, 1],
        [4, 3, 5, 2.5],
    ],
    [[4.5, 1.0, 0.3, 0.0, 2 * math.pi]],
)


def offsets(rng: np.random.Generator, n: int) -> list[Pose]:
    """Prediction errors up to 0.3 m and 0.2 rad, the extremes included."""
    out = [Pose(0.3, 0.0, 0.2), Pose(0.0, -0.3, -0.2), Pose(-0.212, 0.212, 0.2)]
    while len(out) < n:
        d = rng.uniform(-1.0, 1.0, 3) * [0.3, 0.3, 0.2]
        r = math.hypot(d[0], d[1])
        if r > 0.3:
            d[:2] *= 0.3 / r
        out.append(Pose(*d))
    return out


def pose_error(a: Pose, b: Pose) -> tuple[float, float]:
    return a.distance_to(b), abs(float(wrap_angle(a.theta - b.theta)))


@pytest.mark.parametrize("true", STRUCTURED)
def test_recovers_a_known_offset_on_noiseless_scans(lirmm_laser: Laser, true: Pose) -> None:
    scan = lirmm_laser.scan(true)
    view = map_from_scan(lirmm_laser, true)
    observed = extract_curves(scan)
    for off in offsets(np.random.default_rng(11), 12):
        res = correct(true.compose(off), scan, observed, view)
        dxy, dth = pose_error(res.pose, true)
        assert res.quality.corrected
        assert dxy <= 0.01 and dth <= 0.005, (off, res.pose)
        assert res.quality.inlier_share > 0.95
        assert res.quality.observable_dims == 3


def test_noiseless_fit_at_the_truth_stays_there(lirmm_laser: Laser) -> None:
    true = STRUCTURED[0]
    scan = lirmm_laser.scan(true)
    observed = extract_curves(scan)
    res = correct(true, scan, observed, map_from_scan(lirmm_laser, true))
    q = res.quality
    assert pose_error(res.pose, true)[0] < 0.002  # the cubic fits' own error, sub-millimetre
    assert q.inlier_share > 0.98 and q.rms_residual_m < 0.005
    long = sum(c.length >= AssociationParams().min_overlap_m for c in observed)
    assert q.n_observed_curves == len(observed) and q.n_matched_curves >= max(1, long // 2)
    assert q.map_agreement > 0.95
    assert np.allclose(q.covariance, q.covariance.T) and np.all(
        np.linalg.eigvalsh(q.covariance) > 0
    )
    assert q.degenerate_direction is None


def _corridor(g: Pose) -> tuple[Laser, Pose]:
    """A 40 m straight corridor (2.2 m wide, no feature within the laser's reach) moved by g."""
    w = moved_world(world_of([[-20, -1.0, 20, -1.0], [-20, 1.2, 20, 1.2]]), g)
    return Laser(w), g


@pytest.mark.parametrize("angle", [0.0, 0.7, 2.5])
@pytest.mark.parametrize("noisy", [False, True])
def test_corridor_keeps_the_prediction_along_and_corrects_across(angle: float, noisy: bool) -> None:
    laser, g = _corridor(Pose(5.0, -3.0, angle))
    true_c = Pose(0.3, 0.1, 0.15)  # corridor frame
    true = g.compose(true_c)
    view = map_from_scan(laser, true)
    scan = laser.scan(true, np.random.default_rng(3) if noisy else None)
    observed = extract_curves(scan)
    for along, across, turn in [(0.25, -0.2, 0.1), (-0.3, 0.15, -0.15), (0.1, 0.0, 0.0)]:
        pred_c = Pose(true_c.x + along, true_c.y + across, true_c.theta + turn)
        res = correct(g.compose(pred_c), scan, observed, view)
        est_c = g.inverse().compose(res.pose)
        assert res.quality.corrected
        assert est_c.x == pytest.approx(pred_c.x, abs=1e-6)  # along: the prediction, untouched
        tol = (0.01, 0.005) if noisy else (1e-6, 1e-6)
        assert abs(est_c.y - true_c.y) <= tol[0]
        assert abs(wrap_angle(est_c.theta - true_c.theta)) <= tol[1]
        q = res.quality
        assert q.observable_dims == 2
        d = q.degenerate_direction
        assert d is not None
        assert abs(d[0] * math.cos(angle) + d[1] * math.sin(angle)) > 0.999  # along the corridor
        assert q.covariance[0, 0] * math.cos(angle) ** 2 > 1.0  # huge variance along it


def test_single_straight_wall_is_unobservable_along_it() -> None:
    laser = Laser(world_of([[-10.0, 2.0, 10.0, 2.0]]))
    true = Pose(0.5, 0.4, 0.3)
    view = map_from_scan(laser, true)
    scan = laser.scan(true)
    pred = Pose(0.7, 0.2, 0.2)
    res = correct(pred, scan, extract_curves(scan), view)
    assert res.pose.x == pytest.approx(pred.x, abs=1e-6)
    assert res.pose.y == pytest.approx(true.y, abs=1e-6)
    assert res.pose.theta == pytest.approx(true.theta, abs=1e-6)
    assert res.quality.observable_dims == 2


@settings(max_examples=12, deadline=None)
@given(
    gx=st.floats(-50, 50),
    gy=st.floats(-50, 50),
    gth=st.floats(-math.pi, math.pi),
    ox=st.floats(-0.2, 0.2),
    oy=st.floats(-0.2, 0.2),
    oth=st.floats(-0.15, 0.15),
)
def test_correction_is_invariant_to_moving_the_whole_world(
    gx: float, gy: float, gth: float, ox: float, oy: float, oth: float
) -> None:
    g = Pose(gx, gy, gth)
    true = Pose(3.4, 2.2, 0.4)
    pred = true.compose(Pose(ox, oy, oth))
    base = Laser(ROOM)
    moved = Laser(moved_world(ROOM, g))
    scan_a = base.scan(true)
    scan_b = moved.scan(g.compose(true))
    res_a = correct(pred, scan_a, extract_curves(scan_a), map_from_scan(base, true))
    res_b = correct(
        g.compose(pred), scan_b, extract_curves(scan_b), map_from_scan(moved, g.compose(true))
    )
    rel_a = pred.between(res_a.pose)  # the correction in the prediction's frame
    rel_b = g.compose(pred).between(res_b.pose)
    assert rel_b.x == pytest.approx(rel_a.x, abs=1e-6)
    assert rel_b.y == pytest.approx(rel_a.y, abs=1e-6)
    assert rel_b.theta == pytest.approx(rel_a.theta, abs=1e-7)
    assert pose_error(res_a.pose, true)[0] < 0.01


def test_empty_map_returns_the_prediction_as_nothing_to_match(lirmm_laser: Laser) -> None:
    scan = lirmm_laser.scan(STRUCTURED[0])
    pred = Pose(1.0, 2.0, 0.3)
    res = correct(pred, scan, extract_curves(scan), CurveMap())
    assert res.pose == pred
    assert res.quality.status is LocalizationStatus.NO_MAP
    assert res.quality.nothing_to_match and not res.quality.corrected


@pytest.mark.parametrize("n_valid", [0, 2])
def test_too_few_beams_return_the_prediction(lirmm_laser: Laser, n_valid: int) -> None:
    true = STRUCTURED[0]
    view = map_from_scan(lirmm_laser, true)
    full = lirmm_laser.scan(true)
    r = np.full_like(full.ranges, full.range_max)  # open space: no return at all
    r[300 : 300 + n_valid] = 1.5
    scan = Scan(r, full.angle_min, full.angle_increment, full.range_min, full.range_max)
    res = correct(true, scan, extract_curves(scan), view)
    assert res.pose == true
    assert res.quality.status is LocalizationStatus.NO_SCAN and res.quality.nothing_to_match
    # the map mapped from here is in view, and the beams go through it: the detector's evidence
    assert res.quality.map_tested >= 40 and res.quality.map_agreement < 0.05


def test_no_map_curve_in_view_is_nothing_to_match(lirmm: object, lirmm_laser: Laser) -> None:
    mapped = Pose(40.0, 10.0, 0.5)  # the server room, far from the lobby
    view = map_from_scan(lirmm_laser, mapped)
    true = STRUCTURED[0]
    scan = lirmm_laser.scan(true)
    res = correct(true, scan, extract_curves(scan), view)
    assert res.pose == true
    assert res.quality.status is LocalizationStatus.NO_OVERLAP
    assert res.quality.nothing_to_match


@pytest.mark.parametrize(
    "elsewhere", [Pose(12.0, 6.5, 0.3), Pose(30.0, 14.0, -0.5), Pose(3.0, 9.0, 0.5)]
)
def test_a_view_from_elsewhere_is_a_mismatch(lirmm_laser: Laser, elsewhere: Pose) -> None:
    believed = STRUCTURED[0]  # the robot believes it is here (and mapped it) but was carried away
    view = map_from_scan(lirmm_laser, believed)
    scan = lirmm_laser.scan(elsewhere)
    res = correct(believed, scan, extract_curves(scan), view)
    q = res.quality
    assert not q.nothing_to_match
    assert q.status is LocalizationStatus.MISMATCH and res.pose == believed
    assert q.inlier_share < 0.1


def test_localizer_composes_odometry_onto_its_pose_and_corrects(lirmm_laser: Laser) -> None:
    true0 = STRUCTURED[0]
    curve_map = map_from_scan(lirmm_laser, true0)
    loc = Localizer(pose=true0)
    step = Pose(0.1, 0.0, 0.05)
    drift = Pose(0.02, -0.01, 0.01)  # what the odometry gets wrong per step
    true = true0
    for _ in range(5):
        true = true.compose(step)
        scan = lirmm_laser.scan(true)
        expected = loc.pose.compose(loc.odometry_scale.apply(step.compose(drift)))
        res = loc.update(step.compose(drift), scan, curve_map, extract_curves(scan))
        assert res.predicted == expected  # the odometry, rescaled by its estimated scale
        assert loc.pose == res.pose
        assert pose_error(res.pose, true)[0] < 0.01
    empty = Localizer(pose=Pose(1.0, 1.0, 0.0))
    res = empty.update(step, lirmm_laser.scan(true), CurveMap(), [])
    assert res.pose == Pose(1.0, 1.0, 0.0).compose(step)


@pytest.mark.parametrize("calibrate", [False, True])
def test_odometry_scale_is_estimated_only_when_asked(lirmm_laser: Laser, calibrate: bool) -> None:
    true0 = STRUCTURED[0]
    curve_map = map_from_scan(lirmm_laser, true0)
    loc = Localizer(LocalizerParams(calibrate_odometry=calibrate), pose=true0)
    step = Pose(0.1, 0.0, 0.05)
    true = true0
    for _ in range(5):  # the odometry reads 10 % long
        true = true.compose(step)
        scan = lirmm_laser.scan(true)
        loc.update(Pose(0.11, 0.0, 0.05), scan, curve_map, extract_curves(scan))
        assert pose_error(loc.pose, true)[0] < 0.01
    if calibrate:  # 4 tracked updates (the first starts from a pose set from outside)
        assert loc.odometry_scale.read == pytest.approx(0.44)
        assert loc.odometry_scale.moved == pytest.approx(0.4, abs=0.01)
        assert loc.odometry_scale.scale < 0.99
    else:
        assert loc.odometry_scale.scale == 1.0


@pytest.mark.parametrize("along", [-0.25, 0.1, 0.25])
def test_a_wall_meeting_the_corridor_from_behind_does_not_pin_the_pose_along_it(
    along: float,
) -> None:
    """A corridor wall mapped 4 cm off (map error) beside the end of a wall that meets it from
    the other side (a T-junction seen from the corridor): laser points on the corridor wall must
    not pair with that end, whose normal runs along the corridor; the pose stays the prediction
    along the corridor (lirmm's full run lost 1.9 m there)."""
    from bsplam.mapping.fitting import fit_points

    laser = Laser(world_of([[-10.0, 1.0, 10.0, 1.0], [-10.0, -1.0, 10.0, -1.0]]))
    xs = np.linspace(-10.0, 10.0, 801)
    north = fit_points(np.column_stack([xs, np.full_like(xs, 1.04)]))
    south = fit_points(np.column_stack([xs, np.full_like(xs, -1.0)]))
    ys = np.linspace(1.0, 5.0, 161)
    behind = fit_points(np.column_stack([np.zeros_like(ys), ys]), start_is_end=True)
    curve_map = CurveMap()
    curve_map.integrate([north, south, behind])
    true = Pose(0.1, 0.0, 0.0)
    scan = laser.scan(true)
    pred = Pose(true.x + along, 0.02, 0.01)
    res = correct(pred, scan, extract_curves(scan), curve_map)
    assert res.quality.corrected
    assert res.pose.x == pytest.approx(pred.x, abs=1e-6)
    assert res.quality.observable_dims == 2


@pytest.mark.parametrize("true", STRUCTURED[:3])
@pytest.mark.parametrize("heading_error", [0.45, -0.45])
def test_search_on_mismatch_recovers_a_turn_the_odometry_misread(
    lirmm_laser: Laser, true: Pose, heading_error: float
) -> None:
    # the prediction is 0.45 rad off, beyond the accepted jump (MAX_CORRECTION): the plain
    # correction is refused, the retries from SEARCH_STARTS bring it back to the truth
    curve_map = map_from_scan(lirmm_laser, true)
    scan = lirmm_laser.scan(true)
    observed = extract_curves(scan)
    misread = Pose(0.0, 0.0, heading_error)
    plain = Localizer(pose=true).update(misread, scan, curve_map, observed)
    assert plain.quality.status is LocalizationStatus.MISMATCH
    searching = Localizer(LocalizerParams(search_on_mismatch=True), pose=true)
    res = searching.update(misread, scan, curve_map, observed)
    assert res.quality.corrected and res.predicted == plain.predicted
    dxy, dth = pose_error(res.pose, true)
    assert dxy <= 0.01 and dth <= 0.005


def test_search_on_mismatch_keeps_refusing_a_view_from_elsewhere(lirmm_laser: Laser) -> None:
    believed = STRUCTURED[0]  # a kidnap-like view: no start around the prediction explains it
    curve_map = map_from_scan(lirmm_laser, believed)
    scan = lirmm_laser.scan(Pose(30.0, 14.0, -0.5))
    loc = Localizer(LocalizerParams(search_on_mismatch=True), pose=believed)
    res = loc.update(Pose(0.0, 0.0, 0.0), scan, curve_map, extract_curves(scan))
    assert res.quality.status is LocalizationStatus.MISMATCH and res.pose == believed


@pytest.mark.parametrize("scene", ["office_doorway_4266", "office_cabinet_4427"])
def test_a_weakly_observed_direction_does_not_jump_onto_no_better_fit(scene: str) -> None:
    """Recorded states (the map, the scan, the prediction, the simulator's true pose) of office
    seed 0 after a kidnap at step 2172 and its merge; in both the points observe one direction
    weakly, and the wide first gates paired some with the wrong walls:
    - step 4266, a doorway: the pose slid 0.39 m along the door's wall onto a fit as good as the
      truth's (295 against 296 inliers), then tracked there 0.4 m off;
    - step 4427 (with the inlier rule alone): 0.40 m onto the far face of a cabinet whose near
      face was not mapped yet, 418 against 401 inliers, but with 27 map samples in view
      contradicted by the beams against 4.
    A far move is kept only with clearly more points on the map (FAR_MIN_GAIN) and no less of
    the map in view confirmed."""
    import json
    from pathlib import Path

    from bsplam.geometry.curve import Curve
    from bsplam.io.worldfile import load_world
    from bsplam.mapping.segmentation import SegmentationParams

    data = json.loads((Path(__file__).parents[1] / f"data/scenes/{scene}.json").read_text())
    curves = [
        Curve(
            c["degree"],
            np.asarray(c["knots"], float),
            np.asarray(c["control_points"], float),
            *c["real_ends"],
        )
        for c in data["curves"]["curves"]
    ]
    s = data["scan"]
    scan = Scan(
        np.asarray(s["ranges"], float),
        s["angle_min"],
        s["angle_increment"],
        s["range_min"],
        s["range_max"],
    )
    segmentation = SegmentationParams.from_laser(load_world(data["world"]).laser)
    observed = extract_curves(scan, segmentation=segmentation)
    predicted, true = Pose(*data["predicted"]), Pose(*data["true"])
    r = correct(predicted, scan, observed, CurveMap.of(curves), LocalizerParams())
    assert r.quality.corrected
    assert r.pose.distance_to(true) < 0.03
    assert abs(wrap_angle(r.pose.theta - true.theta)) < 0.01


def _short_wall(y: float) -> CurveMap:
    """A map of one 1.5 m wall along x at `y` [m] (15 samples at VISIBILITY_SPACING: fewer than
    MIN_TESTED, so no view can test it)."""
    from bsplam.mapping.fitting import fit_points

    xs = np.linspace(0.5, 2.0, 61)
    wall = fit_points(
        np.column_stack([xs, np.full_like(xs, y)]), start_is_end=True, end_is_end=True
    )
    curve_map = CurveMap()
    curve_map.integrate([wall])
    return curve_map


@pytest.mark.parametrize("seed", [None, 1])
def test_a_far_snap_of_a_minority_of_points_onto_an_untestable_map_is_refused(
    seed: int | None,
) -> None:
    """The robot sees a short wall 0.3 m beyond the map's only wall (a look-alike) and two
    unmapped walls: the refinement pulls the pose 0.3 m to put that fifth of the points on the
    map, and the map is too small to test the view; the prediction (here the truth) is kept."""
    laser = Laser(world_of([[0.5, 1.3, 2.0, 1.3], [3.0, -3.0, 3.0, 3.0], [-3.0, -2.0, 3.0, -2.0]]))
    true = Pose(0.0, 0.0, 0.0)
    scan = laser.scan(true, None if seed is None else np.random.default_rng(seed))
    res = correct(true, scan, extract_curves(scan), _short_wall(1.0))
    assert not res.quality.corrected
    assert res.quality.map_tested < MIN_TESTED and res.quality.inlier_share < TRUSTED_INLIERS
    assert res.pose == true


@pytest.mark.parametrize("seed", [None, 1])
def test_the_same_far_move_onto_most_of_the_points_is_taken(seed: int | None) -> None:
    """The converse: the scan sees only the mapped wall, from a prediction 0.3 m and 0.1 rad off;
    the same untestable map, but every point lands on it, and the correction is taken."""
    laser = Laser(world_of([[0.5, 1.3, 2.0, 1.3]]))
    true = Pose(0.0, 0.0, 0.0)
    scan = laser.scan(true, None if seed is None else np.random.default_rng(seed))
    pred = Pose(0.0, 0.3, 0.1)
    res = correct(pred, scan, extract_curves(scan), _short_wall(1.3))
    assert res.quality.corrected
    assert res.quality.map_tested < MIN_TESTED and res.quality.inlier_share >= TRUSTED_INLIERS
    assert abs(res.pose.y - true.y) <= 0.01
    assert abs(wrap_angle(res.pose.theta - true.theta)) <= 0.005
