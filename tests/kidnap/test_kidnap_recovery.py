"""Searching the old map from the new one: perfect maps of twin-wings, known transforms."""

from __future__ import annotations

import math

import numpy as np
from kidnap_helpers import arc_points, fit_curve, polyline_points, tree_through, world_curves

from bsplam.geometry.se2 import Pose
from bsplam.io.worldfile import load_world
from bsplam.kidnap.landmarks import extract_landmarks
from bsplam.kidnap.matching import Candidate
from bsplam.kidnap.recovery import OldMap, RecoveryStatus, zone_signature

WORLD = load_world("twin-wings")
CURVES = world_curves(WORLD)
WEST_NODES = [(1, 3), (1, 10), (3, 7), (5, 7), (7, 7), (9, 7), (11, 7), (13, 7), (11, 4.5), (5, 4)]
WEST_NODES += [(4, 10.5), (10, 11), (12, 10), (16, 7)]
EAST_NODES = [(34 - x, y) for x, y in WEST_NODES]


def _inside(curve, lo, hi) -> bool:
    return bool(np.all((curve.sample(0.5) >= lo) & (curve.sample(0.5) <= hi), axis=1).any())


def _region(lo, hi) -> list:
    return [c for c in CURVES if _inside(c, np.asarray(lo), np.asarray(hi))]


def _err(a: Pose, b: Pose, at) -> tuple[float, float]:
    p = np.asarray(at, float)[None]
    d = float(np.hypot(*(a.transform_points(p) - b.transform_points(p))[0]))
    return d, abs(math.remainder(a.theta - b.theta, 2 * math.pi))


def _new_tree(world_xy: np.ndarray, T: Pose):
    """The new SRT: nodes at world positions, expressed in the new map frame (T: new → world)."""
    tree = tree_through(WORLD, world_xy)
    return tree.transformed(T.inverse())


OLD_BOTH = OldMap(CURVES, tree_through(WORLD, WEST_NODES + EAST_NODES))
OLD_WEST = OldMap(_region((-0.1, -0.1), (17.0, 14.1)), tree_through(WORLD, WEST_NODES))


def test_a_revisited_room_is_found_and_confirmed() -> None:
    T = Pose(-9.0, 4.0, 2.2)  # new map → old map (the world frame here)
    new = [c.transformed(T.inverse()) for c in _region((7.9, -0.1), (14.1, 8.1))]  # room R2
    at = np.array([[11.0, 4.5], [11.0, 7.0], [13.0, 7.0], [9.0, 7.0]])
    r = OLD_BOTH.relocalize(new, T.inverse_transform_points(at), _new_tree(at, T))
    assert r.status is RecoveryStatus.RECOVERED
    dxy, dth = _err(r.transform, T, (11.0, 4.5))
    assert dxy <= 0.01 and dth <= 0.005
    assert r.fit.confirmed and len(r.match.stored) >= 4


def test_the_mirror_wing_is_never_merged_into_the_other() -> None:
    """Only the west wing is known; the robot wakes in the east wing's room R2 (the mirror image of
    the west one): the distances repeat, but no rigid transform may be confirmed."""
    T = Pose(3.0, -2.0, 0.7)
    new = [c.transformed(T.inverse()) for c in _region((19.9, -0.1), (26.1, 8.1))]
    at = np.array([[23.0, 4.5], [23.0, 7.0], [21.0, 7.0], [25.0, 7.0]])
    r = OLD_WEST.relocalize(new, T.inverse_transform_points(at), _new_tree(at, T))
    assert r.status is not RecoveryStatus.RECOVERED


def test_no_zone_until_the_new_map_shows_landmarks() -> None:
    wall = fit_curve(polyline_points([[0, 0], [3, 0]], 0.02))  # one cut wall: no landmark
    r = OLD_BOTH.relocalize([wall], np.array([[1.0, 1.0]]))
    assert r.status is RecoveryStatus.NO_ZONE


def test_an_old_map_without_landmarks_is_unresolvable() -> None:
    corridor = [
        fit_curve(polyline_points([[0, 0], [10, 0]], 0.02)),
        fit_curve(polyline_points([[0, 2], [10, 2]], 0.02)),
    ]
    old = OldMap(corridor, tree_through(WORLD, [(3, 7)]))
    assert not old.resolvable


def test_zone_signature_takes_the_nearest_landmarks_in_reach() -> None:
    P = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [9.0, 9.0]])
    sig = zone_signature(P, np.array([0.2, 0.2]))
    assert sig is not None and sig.n == 3
    assert zone_signature(P[:2], np.array([0.0, 0.0])) is None


def _candidate(old: OldMap, lo, hi) -> Candidate:
    """A match whose old landmarks are those of `old` inside the box lo-hi."""
    L = old.landmarks
    S = L[np.all((lo <= L) & (hi >= L), axis=1)]
    return Candidate(Pose.identity(), S, S, 0.0, 1.0, (0,), True)


def test_a_room_with_a_rigid_copy_elsewhere_has_a_twin() -> None:
    """Room R2 and the same room turned by 90° 20 m away: a match in either is a look-alike."""
    room = _region((7.9, -0.1), (14.1, 8.1))
    copy = Pose(40.0, 0.0, math.pi / 2)
    old = OldMap(room + [c.transformed(copy) for c in room], tree_through(WORLD, [(11.0, 4.5)]))
    cand = _candidate(old, (7.9, -0.1), (14.1, 8.1))
    assert len(cand.stored) >= 4
    assert old.has_twin(cand)
    assert not OLD_WEST.has_twin(_candidate(OLD_WEST, (7.9, -0.1), (14.1, 8.1)))


CURVES_WORLD = load_world("curves")
APSE = [  # the west of the curves world, every end a cut (seen at grazing incidence)
    fit_curve(arc_points([6, 6], 6.0, math.pi / 2, 3 * math.pi / 2, 0.02)),  # the apse
    fit_curve(arc_points([6, 6], 3.2, 2.3, 3.98, 0.02)),  # the curved screen
    fit_curve(polyline_points([[6, 12], [11, 12]], 0.02)),  # the north wall
    fit_curve(polyline_points([[6, 0], [9, -0.25]], 0.02)),  # the start of the wavy south wall
]
PILLARS = [fit_curve(arc_points(c, 0.3, 0.0, 2 * math.pi, 0.01)) for c in ([8.5, 3], [8.5, 9])]


def test_a_new_map_too_poor_for_a_zone_is_found_from_an_anchor_and_its_curves() -> None:
    """The new map holds fewer landmarks than a zone code needs (arcs too wide to give centres,
    cut ends), yet the curve fit pinned on an anchor (a curve end) finds the old map."""
    T = Pose(2.5, -1.0, -0.9)  # new map → old map
    nodes = [(7, 6), (4.5, 2.5), (4.5, 9.5), (10, 9), (10, 3)]
    old = OldMap(APSE + PILLARS, tree_through(CURVES_WORLD, nodes))
    new = [c.transformed(T.inverse()) for c in APSE]
    at = np.array([[4.5, 2.5], [7.0, 6.0], [4.5, 9.5]])
    assert len(extract_landmarks(new)) < 3
    r = old.relocalize(new, T.inverse_transform_points(at), _new_tree_in(CURVES_WORLD, at, T))
    assert r.status is RecoveryStatus.RECOVERED
    dxy, dth = _err(r.transform, T, (6.0, 6.0))
    assert dxy <= 0.02 and dth <= 0.005
    assert len(r.match.stored) < 3  # found from anchors, not from a zone code


def _new_tree_in(world, world_xy: np.ndarray, T: Pose):
    """The new SRT through world positions, in the new map frame (T: new → world)."""
    return tree_through(world, world_xy).transformed(T.inverse())


def test_a_map_that_failed_the_tracking_is_merged_where_the_robot_was_lost() -> None:
    """A detection without a kidnap (the tracking failed on a drifted old map): the new map is the
    old place, but contradicts the old map there (here 12 m of walls inside room R2 where the old
    laser saw free space: agreement 0.92, under the 0.95 a transform found anywhere needs). Near
    the pose where the tracking was lost it is merged; from 2 m away, or not knowing where, it is
    not."""
    T = Pose(-9.0, 4.0, 2.2)
    inside = (
        [[9, 1.5], [13, 1.5]],
        [[9, 4.5], [13, 4.5]],
        [[9.5, 2], [9.5, 4]],
        [[12.5, 2], [12.5, 4]],
    )
    walls = [fit_curve(polyline_points(np.array(v, float), 0.02)) for v in inside]
    new = [c.transformed(T.inverse()) for c in _region((7.9, -0.1), (14.1, 8.1)) + walls]
    at = np.array([[11.0, 4.5], [11.0, 7.0], [13.0, 7.0], [9.0, 7.0]])
    west = _region((-0.1, -0.1), (17.0, 14.1))
    tree = tree_through(WORLD, WEST_NODES)
    for lost_at, merged in (
        (None, False),
        (T, True),
        (T.compose(Pose(0.3, 0.2, 0.05)), True),
        (T.compose(Pose(2.0, 0.0, 0.0)), False),
    ):
        old = OldMap(west, tree, lost_at=lost_at)
        r = old.relocalize(new, T.inverse_transform_points(at), _new_tree(at, T))
        assert 0.7 < r.candidates[0][1].agreement < 0.95
        assert (r.status is RecoveryStatus.RECOVERED) is merged, lost_at
        if merged:
            dxy, dth = _err(r.transform, T, (11.0, 4.5))
            assert dxy <= 0.01 and dth <= 0.005
