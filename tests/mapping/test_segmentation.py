"""Segmentation: breakpoints, end kinds (occlusion, silhouettes, object ends) and corners.

Silhouettes (GRAZING) are told from object ends with the fitted curve, so those tests go through
`fitting.end_kinds`."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from mapping_scenes import Scene, room_with_pillar, scan_of

from bsplam.geometry.se2 import Pose
from bsplam.mapping.fitting import end_kinds, fit_run
from bsplam.mapping.segmentation import (
    EndKind,
    SegmentationParams,
    _by_turn,
    _even_beams,
    _gap_sines,
    segment_scan,
)
from bsplam.scan import Scan
from bsplam.sim.params import LaserParams

ORIGIN = Pose(0.0, 0.0, 0.0)
# a wall across the view at x = 2.5 and, 0.7 m behind it, a back wall that its ends occlude
WALL = [2.5, -1.5, 2.5, 1.5]
BACK = [3.2, -3.0, 3.2, 3.0]


def _square(cx: float, cy: float, half: float) -> list[list[float]]:
    c = [
        (cx - half, cy - half),
        (cx + half, cy - half),
        (cx + half, cy + half),
        (cx - half, cy + half),
    ]
    return [[*c[i], *c[(i + 1) % 4]] for i in range(4)]


def _run_at(runs, scene: Scene, pose: Pose, which) -> list:  # noqa: ANN001
    """Runs whose points lie on the wall selected by `which` (a Scene of that wall alone)."""
    return [r for r in runs if np.median(which.distance(pose.transform_points(r.points))) < 0.05]


@pytest.mark.parametrize("rng", [None, np.random.default_rng(3)])
def test_round_pillar_occludes_the_wall_and_its_silhouette_is_a_cut(rng) -> None:  # noqa: ANN001
    scene = Scene(np.array([WALL, BACK]), np.array([[1.5, 0.0, 0.3]]))
    runs = segment_scan(scan_of(scene, ORIGIN, rng))
    pillar = _run_at(runs, scene, ORIGIN, Scene(circles=np.array([[1.5, 0.0, 0.3]])))
    wall = _run_at(runs, scene, ORIGIN, Scene(np.array([WALL])))
    assert len(pillar) == 1
    assert (pillar[0].start_kind, pillar[0].end_kind) == (EndKind.OBJECT_END, EndKind.OBJECT_END)
    assert end_kinds(pillar[0], fit_run(pillar[0])) == (EndKind.GRAZING, EndKind.GRAZING)
    assert not fit_run(pillar[0]).start_is_end and not fit_run(pillar[0]).end_is_end
    # the wall is cut in two by the pillar: occluded at the pillar, object ends at y = ±1.5
    assert len(wall) == 2
    lower, upper = sorted(wall, key=lambda r: r.first_beam)
    assert lower.end_kind == EndKind.OCCLUDED and upper.start_kind == EndKind.OCCLUDED
    assert lower.start_kind == EndKind.OBJECT_END and upper.end_kind == EndKind.OBJECT_END
    assert end_kinds(lower, fit_run(lower))[0] == EndKind.OBJECT_END
    assert end_kinds(upper, fit_run(upper))[1] == EndKind.OBJECT_END
    assert fit_run(lower).start_is_end and not fit_run(lower).end_is_end
    assert np.hypot(*(lower.points[0] - [2.5, -1.5])) < 0.08
    assert np.hypot(*(upper.points[-1] - [2.5, 1.5])) < 0.08
    # the back wall is occluded by the front wall's ends
    back = _run_at(runs, scene, ORIGIN, Scene(np.array([BACK])))
    assert back and all(EndKind.OCCLUDED in (r.start_kind, r.end_kind) for r in back)


def test_square_pillar_seen_face_on_has_real_ends() -> None:
    square = np.array(_square(1.5, 0.0, 0.25))
    scene = Scene(np.vstack([square, [WALL], [BACK]]))
    runs = segment_scan(scan_of(scene, ORIGIN))
    face = _run_at(runs, scene, ORIGIN, Scene(square))
    assert len(face) == 1
    assert end_kinds(face[0], fit_run(face[0])) == (EndKind.OBJECT_END, EndKind.OBJECT_END)
    assert np.hypot(*(face[0].points[0] - [1.25, -0.25])) < 0.02
    assert np.hypot(*(face[0].points[-1] - [1.25, 0.25])) < 0.02


@pytest.mark.parametrize("seed", [None, 5])
def test_room_corner_splits_into_two_runs_sharing_the_corner(seed) -> None:  # noqa: ANN001
    rng = None if seed is None else np.random.default_rng(seed)
    scene = room_with_pillar()
    pose = Pose(-1.0, -0.5, 0.3)  # sees the corner (-3, 2) at ~3 m
    runs = segment_scan(scan_of(scene, pose, rng))
    at_corner = [
        (r, end)
        for r in runs
        for end, kind in ((0, r.start_kind), (-1, r.end_kind))
        if kind == EndKind.CORNER
    ]
    assert len(at_corner) == 2
    (a, ea), (b, eb) = at_corner
    pa, pb = pose.transform_points(a.points[[ea]])[0], pose.transform_points(b.points[[eb]])[0]
    np.testing.assert_allclose(pa, pb)
    assert np.hypot(*(pa - [-3.0, 2.0])) < (0.01 if rng is None else 0.04)


def test_smooth_arc_is_not_split_into_corners() -> None:
    # a 0.6 m-radius half cylinder bulging towards the robot: a bend, never a corner
    ang = np.linspace(-math.pi / 2, math.pi / 2, 200)
    arc = np.column_stack([2.0 - 0.6 * np.cos(ang), 0.6 * np.sin(ang)])
    segs = np.column_stack([arc[:-1], arc[1:]])
    runs = segment_scan(scan_of(Scene(segs), ORIGIN, np.random.default_rng(0)))
    kinds = {k for r in runs for k in (r.start_kind, r.end_kind)}
    assert EndKind.CORNER not in kinds
    assert len(runs) == 1


def test_no_return_and_scan_edge_are_cuts_and_short_runs_are_dropped() -> None:
    # a long wall cut by a no-return gap and a 10 cm stub: two runs, cut ends, stub dropped
    ranges = np.full(100, 2.0)
    ranges[40:45] = 4.0  # no return (range_max)
    ranges[70:73] = 1.0  # 3 beams: too few to fit
    scan = Scan(ranges, -0.5, 0.01, 0.02, 4.0)
    runs = segment_scan(scan)
    assert [(r.first_beam, r.last_beam) for r in runs] == [(0, 39), (45, 69), (73, 99)]
    # the dropped stub is closer than the arc on both sides: it still occludes it
    assert [(r.start_kind, r.end_kind) for r in runs] == [
        (EndKind.SCAN_EDGE, EndKind.NO_RETURN),
        (EndKind.NO_RETURN, EndKind.OCCLUDED),
        (EndKind.OCCLUDED, EndKind.SCAN_EDGE),
    ]


def test_breakpoint_threshold_follows_range() -> None:
    # the same 8 cm step splits a wall at 1 m but not at 4 m, where noise and spacing are larger
    def pieces(r: float) -> int:
        ranges = np.full(200, r)
        ranges[100:] += 0.08
        return len(segment_scan(Scan(ranges, -0.5, 0.006, 0.02, 10.0)))

    assert pieces(1.0) == 2
    assert pieces(4.0) == 1


def test_laser_pose_moves_the_points() -> None:
    scene = room_with_pillar()
    mount = Pose(0.22, 0.0, 0.0)
    robot = Pose(-1.0, -0.5, 0.3)
    laser = robot.compose(mount)
    base = scan_of(scene, laser)
    mounted = Scan(
        base.ranges,
        base.angle_min,
        base.angle_increment,
        base.range_min,
        base.range_max,
        laser_pose=mount,
    )
    for a, b in zip(segment_scan(base), segment_scan(mounted)):
        np.testing.assert_allclose(mount.transform_points(a.points), b.points, atol=1e-12)


def test_corner_splitting_can_be_turned_off() -> None:
    scene = room_with_pillar()
    scan = scan_of(scene, Pose(-1.0, -0.5, 0.3))
    kinds = {
        k
        for r in segment_scan(scan, SegmentationParams(split_corners=False))
        for k in (r.start_kind, r.end_kind)
    }
    assert EndKind.CORNER not in kinds


def test_noise_model_follows_the_laser() -> None:
    # a laser 4× noisier: an 8 cm step at 1 m is then within the noise and no longer cuts
    ranges = np.full(200, 1.0)
    ranges[100:] += 0.08
    scan = Scan(ranges, -0.5, 0.006, 0.02, 10.0)
    noisy = SegmentationParams.from_laser(LaserParams(sigma_near=0.04, sigma_rel=0.04))
    assert (noisy.sigma_near, noisy.sigma_rel) == (0.04, 0.04)
    assert len(segment_scan(scan)) == 2
    assert len(segment_scan(scan, noisy)) == 1


def test_a_far_return_beside_a_wall_seen_along_the_beam_is_a_break() -> None:
    # the 4 m wall's points lie along the beams, so anything farther along them lines up with
    # it: a 12.6 m return in the next beam must still end the run (it drew a wall across rooms)
    # beams 331-345 of mit-csail's scan 418 (77° is beam 334), the rest a far wall
    a = np.radians(-90.0 + 0.5 * np.arange(361))
    r = np.full(361, 12.5)
    r[331:346] = [3.1, 1.33, 1.33, 3.69, 3.86, 4.08, 4.22, 12.61, 12.59, 1.34, 1.33, 12.56, 12.55,
                  12.55, 12.53]  # fmt: skip
    scan = Scan(r, float(a[0]), math.radians(0.5), 0.02, 80.0)
    for run in segment_scan(scan):
        beams = r[run.first_beam : run.last_beam + 1]
        assert not (beams.min() < 5.0 < beams.max()), (run.first_beam, run.last_beam, beams)


def test_a_range_spike_on_a_wall_does_not_split_it() -> None:
    # one beam 0.2 m long on a wall at 2.5 m (a breakpoint by Borges & Aldon's D_max, but the
    # sides line up): the wall stays one run
    a = np.radians(-30.0 + 0.5 * np.arange(121))
    r = 2.5 / np.cos(a)
    r[60] += 0.2
    runs = segment_scan(Scan(r, float(a[0]), math.radians(0.5), 0.02, 10.0))
    assert [(run.first_beam, run.last_beam) for run in runs] == [(0, 120)]


@pytest.mark.parametrize("distinct", [False, True])
def test_gap_sines_are_each_gaps_own(distinct: bool) -> None:
    """The breakpoint test's sines, computed once per distinct beam increment (a uniform scan's
    few) or where they occur (irregular angles, more than are kept): those of each gap itself."""
    rng = np.random.default_rng(5)
    a = np.sort(rng.uniform(-2.0, 2.0, 400)) if distinct else -2.0 + 0.006 * np.arange(683)
    lam = math.radians(10.0)
    gap, sin_gap, sin_rest = _gap_sines(a, lam)
    d = np.abs(np.diff(a))
    assert np.array_equal(gap, d)
    assert np.array_equal(sin_gap, [math.sin(x) for x in d])
    assert np.array_equal(sin_rest, [math.sin(lam - x) for x in d])


def test_kept_beam_angles_are_each_scans_own() -> None:
    """The beams' angles, cosines and sines are kept per laser: scans of three lasers in turn get
    their own, to the bit as numpy computes them, read-only."""
    lasers = [(-0.0, 0.01, 300), (0.0, 0.01, 300), (-1.5, 0.0061, 683)]
    for angle_min, step, n in lasers * 2:
        scan = Scan(np.full(n, 2.0), angle_min, step, 0.02, 10.0)
        a, cos_a, sin_a = _even_beams(scan)
        for kept, own in (
            (a, scan.angles),
            (cos_a, np.cos(scan.angles)),
            (sin_a, np.sin(scan.angles)),
        ):
            assert kept.tobytes() == own.tobytes() and not kept.flags.writeable


@numba.njit(cache=True)
def _argsort_of_minus(turn):  # noqa: ANN001,ANN202 - the corner search's order before _by_turn
    return np.argsort(-turn)


def _visited(order: np.ndarray, turn: np.ndarray) -> list[int]:
    """The candidates the corner search takes from `order`: up to the first turn <= 0."""
    out = []
    for i in order:
        if turn[i] <= 0.0:
            break
        out.append(int(i))
    return out


def test_corner_candidates_come_in_the_full_sorts_order() -> None:
    """_by_turn sorts the positive turns alone: the corner search visits the same candidates in
    the same order as with numba's argsort of all turns, ties and NaN included."""
    rng = np.random.default_rng(8)
    for case in range(300):
        turn = np.zeros(int(rng.integers(1, 400)))
        hot = rng.random(len(turn)) < rng.uniform(0.0, 0.3)
        turn[hot] = rng.uniform(0.7, 3.0, hot.sum())
        if case % 3 == 1 and hot.sum() > 1:  # equal turns
            turn[np.flatnonzero(hot)[1:]] = turn[np.flatnonzero(hot)[0]]
        if case % 7 == 2:
            turn[rng.integers(len(turn))] = np.nan
        expected = _visited(_argsort_of_minus(turn), turn)
        assert _visited(_by_turn(turn), turn) == expected
