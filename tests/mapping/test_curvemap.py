"""The curve map: one wall stays one curve, end flags follow what was seen, fast nearest queries."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from mapping_scenes import Scene, room_with_pillar, scan_of

from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose
from bsplam.mapping.association import (
    AssociationParams,
    CurveSamples,
    ObservedSamples,
    Projection,
    evaluate_overlap,
)
from bsplam.mapping.curvemap import CurveMap, MapParams, union_fit
from bsplam.mapping.fitting import extract_curves, fit_points

WALL = np.array([[-1.0, 0.0, 7.0, 0.0]])  # a long wall y = 0 ...
BACKDROP = np.array([[-3.0, -1.2, 9.0, -1.2]])  # ... with something behind its ends


def _line(x0: float, x1: float, y: float = 0.0, real: tuple[bool, bool] = (False, False)):  # noqa: ANN202
    pts = np.column_stack([np.linspace(x0, x1, 150), np.full(150, y)])
    return fit_points(pts, 0.01, *real)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), x_a=st.floats(0.0, 1.5), x_b=st.floats(4.5, 6.0))
def test_a_wall_seen_from_two_poses_is_one_curve(seed: int, x_a: float, x_b: float) -> None:
    rng = np.random.default_rng(seed)
    scene = Scene(np.vstack([WALL, BACKDROP]))
    cmap = CurveMap()
    for x in (x_a, x_b):
        pose = Pose(x, 1.0, -math.pi / 2)
        on_wall = [
            c
            for c in extract_curves(scan_of(scene, pose, rng), pose)
            if Scene(WALL).distance(c.sample(0.1)).mean() < 0.05
        ]
        cmap.integrate(on_wall)
    assert len(cmap) == 1
    (wall,) = cmap.curves
    ends = wall.endpoints[np.argsort(wall.endpoints[:, 0])]
    # the union: from the left view's left end to the right view's right end (4 m range, 1 m away)
    reach = math.sqrt(4.0**2 - 1.0)
    np.testing.assert_allclose(
        ends[:, 0], [max(-1.0, x_a - reach), min(7.0, x_b + reach)], atol=0.1
    )
    assert Scene(WALL).distance(wall.sample(0.05)).mean() < 0.01


def test_wall_ends_become_real_when_seen_and_stay_after_extension() -> None:
    scene = Scene(np.vstack([WALL, BACKDROP]))
    cmap = CurveMap()
    # first the middle of the wall only: both ends are range cuts
    mid = Pose(3.0, 1.0, -math.pi / 2)
    cmap.integrate(
        [c for c in extract_curves(scan_of(scene, mid), mid) if abs(c.endpoints[0, 1]) < 0.05]
    )
    (c0,) = cmap.curves
    assert not c0.start_is_end and not c0.end_is_end
    # then each end, seen against the backdrop: object ends
    for x in (0.0, 6.0):
        pose = Pose(x, 1.0, -math.pi / 2)
        cmap.integrate(
            [c for c in extract_curves(scan_of(scene, pose), pose) if abs(c.endpoints[0, 1]) < 0.05]
        )
    assert len(cmap) == 1
    (wall,) = cmap.curves
    assert wall.start_is_end and wall.end_is_end
    ends = wall.endpoints[np.argsort(wall.endpoints[:, 0])]
    np.testing.assert_allclose(ends, [[-1.0, 0.0], [7.0, 0.0]], atol=0.03)
    # seeing the middle again (cut ends inside the known wall) keeps them real
    cmap.integrate(
        [c for c in extract_curves(scan_of(scene, mid), mid) if abs(c.endpoints[0, 1]) < 0.05]
    )
    (wall,) = cmap.curves
    assert wall.start_is_end and wall.end_is_end


def test_an_observation_bridging_two_pieces_merges_them() -> None:
    cmap = CurveMap()
    ids = cmap.integrate([_line(0.0, 2.0, real=(True, False)), _line(3.0, 5.0, real=(False, True))])
    assert len(set(ids)) == 2 and len(cmap) == 2
    (into,) = set(cmap.integrate([_line(1.4, 3.6)]))  # overlapping both
    assert len(cmap) == 1 and cmap.ids == (into,)
    (wall,) = cmap.curves
    ends = wall.endpoints[np.argsort(wall.endpoints[:, 0])]
    np.testing.assert_allclose(ends, [[0.0, 0.0], [5.0, 0.0]], atol=0.01)
    assert wall.start_is_end and wall.end_is_end
    assert np.abs(wall.sample(0.05)[:, 1]).max() < 1e-3


def test_the_two_faces_of_a_wall_are_two_curves() -> None:
    """The same line seen from its other side (opposite direction: the laser on its right) ends
    elsewhere (a room's corner on one face, the corridor running on along the other): a second
    curve, each keeping its own ends."""
    cmap = CurveMap()
    (room,) = cmap.integrate([_line(0.0, 2.0, real=(True, True))])
    (corridor,) = cmap.integrate([_line(5.0, -1.0)])
    assert corridor != room and len(cmap) == 2
    a, b = cmap.curve(room), cmap.curve(corridor)
    assert a.start_is_end and a.end_is_end and not (b.start_is_end or b.end_is_end)
    np.testing.assert_allclose(np.sort(a.endpoints[:, 0]), [0.0, 2.0], atol=0.01)
    np.testing.assert_allclose(np.sort(b.endpoints[:, 0]), [-1.0, 5.0], atol=0.01)
    # each face seen again from its own side extends that face only
    cmap.integrate([_line(4.0, -0.5)])
    assert len(cmap) == 2 and cmap.curve(room).endpoints[:, 0].max() < 2.05


def test_a_false_real_end_is_overruled_by_a_wall_seen_running_on() -> None:
    # a distant view flagged x = 2 a wall end; the wall is seen running on straight to x = 4
    for first, then in (
        (_line(0.0, 2.0, real=(True, True)), _line(1.0, 4.0)),
        (_line(1.0, 4.0), _line(0.0, 2.0, real=(True, True))),
    ):
        cmap = CurveMap()
        cmap.integrate([first])
        cmap.integrate([then])
        (wall,) = cmap.curves
        ends = wall.endpoints[np.argsort(wall.endpoints[:, 0])]
        np.testing.assert_allclose(ends, [[0.0, 0.0], [4.0, 0.0]], atol=0.01)
        assert wall.endpoints[0, 0] < 0.5 and wall.start_is_end and not wall.end_is_end


def test_a_real_end_cuts_back_a_short_overshoot() -> None:
    # a closer view ends the wall at x = 2.0; the map's 0.2 m past it is rounding, not wall
    cmap = CurveMap()
    cmap.integrate([_line(0.0, 2.2)])
    cmap.integrate([_line(0.5, 2.0, real=(False, True))])
    (wall,) = cmap.curves
    assert abs(wall.endpoints[:, 0].max() - 2.0) <= 0.11 and wall.end_is_end  # end_merge_tol_m


def test_a_doorway_gap_keeps_two_curves() -> None:
    cmap = CurveMap()
    cmap.integrate([_line(0.0, 2.0, real=(False, True)), _line(2.9, 5.0, real=(True, False))])
    cmap.integrate([_line(0.5, 1.95), _line(2.95, 4.0)])
    assert len(cmap) == 2


def test_the_two_faces_of_a_thick_wall_stay_apart() -> None:
    cmap = CurveMap()
    cmap.integrate([_line(0.0, 4.0, 0.0)])
    cmap.integrate([_line(0.5, 3.5, 0.12)])
    cmap.integrate([_line(0.2, 3.0, 0.01), _line(1.0, 4.0, 0.115)])
    assert len(cmap) == 2
    ys = sorted(float(np.mean(c.sample(0.1)[:, 1])) for c in cmap.curves)
    np.testing.assert_allclose(ys, [0.005, 0.118], atol=0.01)


def test_untouched_curves_are_the_same_objects() -> None:
    cmap = CurveMap()
    cmap.integrate([_line(0.0, 3.0), _line(0.0, 3.0, 2.0)])
    before = cmap.curves
    cmap.integrate([_line(1.0, 4.0, 2.0)])
    after = cmap.curves
    assert after[0] is before[0] and after[1] is not before[1]
    assert cmap.curves is after  # the tuple is cached until the map changes


def test_room_built_from_views_has_one_curve_per_wall() -> None:
    scene = room_with_pillar()
    rng = np.random.default_rng(7)
    cmap = CurveMap()
    views = [
        Pose(-2.0, -1.0, 0.0),
        Pose(-1.0, -0.5, 0.3),
        Pose(0.0, 0.0, 1.0),
        Pose(1.0, -1.2, 2.0),
    ]
    views += [Pose(2.2, 1.2, -2.5), Pose(-2.3, 1.4, -1.0), Pose(0.5, 1.5, 3.0), Pose(2.0, 1.3, 0.6)]
    for pose in views:
        cmap.integrate(extract_curves(scan_of(scene, pose, rng), pose))
    walls = [c for c in cmap.curves if c.length > 2.0]
    assert len(walls) == 4
    corners = np.array([[-3.0, -2.0], [3.0, -2.0], [3.0, 2.0], [-3.0, 2.0]])
    for c in walls:  # each wall whole, ending at its two corners, seen as real ends
        assert c.start_is_end and c.end_is_end
        gap = np.hypot(*(c.endpoints[:, None, :] - corners[None]).transpose(2, 0, 1)).min(axis=1)
        assert gap.max() < 0.03
    err = np.concatenate([scene.distance(c.sample(0.05)) for c in cmap.curves])
    assert err.mean() < 0.006


def test_associate_is_evaluate_overlap_per_curve_and_nearest_map_curve() -> None:
    """The compiled loop of `associate` against its Python form: per observed curve, per map
    curve (slot) ascending that some of its samples are nearest to, `evaluate_overlap`."""
    scene = room_with_pillar()
    rng = np.random.default_rng(3)
    cmap = CurveMap()
    for pose in (Pose(-2.0, -1.0, 0.0), Pose(0.0, 0.0, 1.0), Pose(2.2, 1.2, -2.5)):
        cmap.integrate(extract_curves(scan_of(scene, pose, rng), pose))
    p = AssociationParams()
    for pose in (Pose(-1.0, -0.5, 0.3), Pose(0.5, 1.5, 3.0), Pose(2.0, 1.3, 0.6)):
        observed = extract_curves(
            scan_of(scene, pose, rng), Pose(pose.x + 0.05, pose.y, pose.theta)
        )
        index = cmap._get_index()
        expect = []
        for i, c in enumerate(observed):
            obs = ObservedSamples.of(c, p.spacing_m)
            pr = index.project(obs.points, p.gate_m)
            for slot in sorted(set(pr.slot.tolist()) - {-1}):
                cid = int(index.ids[slot])
                target = cmap._entries[cid].samples
                m = evaluate_overlap(obs, Projection(*pr), pr.slot == slot, target, i, cid, p)
                expect += [] if m is None else [m]
        got = cmap.associate(observed)
        assert len(got) == len(expect) > 0
        for a, b in zip(got, expect):
            for u, v in zip(a, b):
                assert np.array_equal(u, v) if isinstance(u, np.ndarray) else u == v


def test_nearest_gives_foot_distance_and_normal() -> None:
    cmap = CurveMap()
    (cid,) = cmap.integrate([_line(0.0, 4.0)])
    pts = np.array([[1.0, 0.3], [2.5, -0.2], [5.0, 0.0], [2.0, 3.0]])
    near = cmap.nearest(pts, max_distance=1.5)
    assert near.curve_id.tolist() == [cid, cid, cid, -1]
    np.testing.assert_allclose(near.distance[:3], [0.3, 0.2, 1.0], atol=1e-6)
    np.testing.assert_allclose(near.foot[:3], [[1.0, 0.0], [2.5, 0.0], [4.0, 0.0]], atol=1e-6)
    np.testing.assert_allclose(np.abs(near.normal[:2, 1]), 1.0, atol=1e-9)
    assert math.isinf(near.distance[3])
    # curved: a circle arc of radius 1, distances from its centre's side
    a = np.linspace(0.0, math.pi, 200)
    arc = CurveMap()
    arc.integrate([fit_points(np.column_stack([np.cos(a), np.sin(a)]), 0.001)])
    q = np.array([[0.0, 0.5], [1.2, 0.9], [-0.5, 0.5]])
    d = arc.nearest(q).distance
    np.testing.assert_allclose(d, np.abs(np.hypot(*q.T) - 1.0), atol=2e-3)


def test_a_pillar_seen_from_two_sides_stays_on_its_circle() -> None:
    # arcs of a 0.3 m pillar from opposite sides overlap at both ends (no open curve is both)
    def arc(a0: float, span: float) -> Curve:
        a = np.linspace(a0, a0 + math.radians(span), 120)
        return fit_points(np.column_stack([0.3 * np.cos(a), 0.3 * np.sin(a)]), 0.005)

    for span in (200.0, 270.0):
        cmap = CurveMap()
        cmap.integrate([arc(0.0, span)])
        cmap.integrate([arc(math.pi, span)])
        for c in cmap.curves:
            assert np.abs(np.hypot(*c.sample(0.02).T) - 0.3).max() < 0.025


def test_a_union_that_misses_its_samples_is_refused() -> None:
    # two faces of a thick wall over the same stretch: no one curve passes near both
    wall = CurveSamples.of(_line(0.0, 2.0))
    other_face = CurveSamples.of(_line(0.0, 2.0, 0.15))
    assert union_fit(wall, 1.0, other_face, 1.0, MapParams()) is None
    near = CurveSamples.of(_line(1.0, 3.0, 0.01))
    joined = union_fit(wall, 1.0, near, 1.0, MapParams())
    assert joined is not None and abs(joined.length - 3.0) < 0.01


def _arc(radius: float, a0: float, a1: float, bump: float = 0.0) -> Curve:
    """An arc of `radius` [m] about the origin from angle a0 to a1 [rad], its last 0.3 m pushed
    out by `bump` [m] (rising linearly: a hooked cut end)."""
    a = np.linspace(a0, a1, 200)
    past = np.clip((a - (a1 - 0.3 / radius)) * radius / 0.3, 0.0, None)
    r = radius + bump * past
    return fit_points(np.column_stack([r * np.cos(a), r * np.sin(a)]), 0.005)


def test_an_extension_past_a_cut_end_redraws_it_not_the_wall() -> None:
    # a curved wall seen many times (weight 20) whose cut end hooks out by 4 cm, then one view
    # running on past that end: the union follows the view there, and keeps the wall before it
    base = CurveSamples.of(_arc(6.0, 0.0, 0.5, bump=0.04))
    view = CurveSamples.of(_arc(6.0, 0.35, 0.75))
    joined = union_fit(base, 20.0, view, 1.0, MapParams())
    assert joined is not None
    r = np.hypot(*joined.sample(0.02).T)
    assert np.abs(r - 6.0).max() < 0.01
    assert abs(joined.length - 6.0 * 0.75) < 0.05


def _seen_askew(
    pts: np.ndarray, viewpoint: tuple[float, float], heading_error: float
) -> np.ndarray:
    """Points as a view from `viewpoint` with `heading_error` [rad] puts them: turned about it."""
    v = Pose(*viewpoint, 0.0)
    return v.compose(Pose(0.0, 0.0, heading_error)).compose(v.inverse()).transform_points(pts)


NEAR_WALL = np.column_stack([np.linspace(0.0, 4.0, 150), np.zeros(150)])  # WALL's x 0..4 m
FAR = (-20.0, 15.0)  # 25-28 m from NEAR_WALL: 10 mrad of heading error shift it 0.22-0.26 m across


def test_a_far_view_of_a_mapped_wall_askew_folds_into_it() -> None:
    askew = fit_points(_seen_askew(NEAR_WALL, FAR, 0.01), 0.01)
    behind = fit_points(NEAR_WALL + [0.0, -1.0], 0.01)  # a real second wall 1 m behind
    drawn = {}
    for viewpoint in (None, FAR):
        cmap = CurveMap()
        (cid,) = cmap.integrate([fit_points(NEAR_WALL, 0.01)])
        ids = cmap.integrate([askew, behind], viewpoint)
        drawn[viewpoint] = (len(cmap), ids[0] == cid)
        if viewpoint is not None:  # the askew view weighs (6 m / 27 m)² of the near one
            error = Scene(WALL).distance(cmap.curve(cid).sample(0.05))
            assert error.mean() < 0.015 and error.max() < 0.04
    assert drawn == {None: (3, False), FAR: (2, True)}


def test_a_closer_view_redraws_a_wall_drawn_from_far() -> None:
    askew = fit_points(_seen_askew(NEAR_WALL, FAR, 0.01), 0.01)
    near = fit_points(NEAR_WALL, 0.01)
    counts = []
    for viewpoints in ((None, None), (FAR, (2.0, 3.0))):
        cmap = CurveMap()
        cmap.integrate([askew], viewpoints[0])
        cmap.integrate([near], viewpoints[1])
        counts.append(len(cmap))
    assert counts == [2, 1]
    # where the near view saw it (past its end, the far view's 0.15 m overhang stays askew)
    pts = cmap.curves[0].sample(0.05)
    error = Scene(WALL).distance(pts[pts[:, 0] <= 4.0])
    assert error.mean() < 0.015 and error.max() < 0.04


def test_the_gate_for_a_view_beside_a_mapped_wall_widens_with_range() -> None:
    beside = fit_points(NEAR_WALL + [0.0, 0.3], 0.01)  # 0.3 m off: beyond the 0.2 m gate
    counts = []
    for viewpoint in ((2.0, 3.0), FAR):  # 3.6 m, within FAR_VIEW_M; 27 m
        cmap = CurveMap()
        cmap.integrate([fit_points(NEAR_WALL, 0.01)])
        cmap.integrate([beside], viewpoint)
        counts.append(len(cmap))
    assert counts == [2, 1]
