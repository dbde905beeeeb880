"""Final check of a relocalization on curves, against a world's true walls and simulated LSRs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from kidnap_helpers import tree_through, world_curves

from bsplam.exploration.tree import Tree
from bsplam.geometry.se2 import Pose
from bsplam.io.worldfile import load_world
from bsplam.kidnap.merge import CurveView, final_check, merge_maps, sample_curves
from bsplam.mapping.curvemap import CurveMap
from bsplam.mapping.fitting import extract_curves
from bsplam.sim.laser import Laser

WORLD = load_world("twin-wings")
CURVES = world_curves(WORLD)
OLD_VIEW = CurveView(CURVES)  # the old map: the true walls, in the world frame


OLD_TREE = tree_through(  # old SRT nodes along the west wing corridor and inside room R2
    WORLD, [(3, 7), (5, 7), (7, 7), (9, 7), (11, 7), (12, 7), (12, 5), (11, 4.5), (10, 2)]
)


def _new_map(T: Pose) -> list:
    """The walls around room R2 and the corridor beside it, as a new map whose frame T maps to
    the world: the part of the old map the robot re-explores after the kidnap."""
    return [c.transformed(T.inverse()) for c in _near()]


def _near() -> list:
    """The true walls around room R2 and the corridor beside it (world frame)."""
    return [
        c for c in CURVES if np.all(np.abs(c.sample(0.5) - [11.0, 4.0]) <= [3.2, 4.2], axis=1).any()
    ]


def _err(a: Pose, b: Pose) -> tuple[float, float]:
    at = np.array([[11.0, 4.0]])
    d = float(np.hypot(*(a.transform_points(at) - b.transform_points(at))[0]))
    return d, abs(math.remainder(a.theta - b.theta, 2 * math.pi))


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (0.12, -0.08, 0.05), (-0.2, 0.1, -0.08)])
def test_a_right_transform_is_refined_and_confirmed(offset) -> None:
    T = Pose(-6.0, 3.0, 0.9)  # new map → world
    new = _new_map(T)
    c = Pose(11.0, 4.0, 0.0)  # the landmark estimate, a little off around the zone (world frame)
    start = c.compose(Pose(*offset)).compose(c.inverse()).compose(T)
    fit = final_check(new, OLD_VIEW, start, OLD_TREE)
    assert fit.confirmed
    dxy, dth = _err(fit.transform, T)
    assert dxy <= 0.01 and dth <= 0.005
    assert fit.overlap_m >= 10.0 and fit.contradiction_m <= 0.5
    assert fit.mean_distance_m <= 0.01


def test_a_right_transform_between_drifted_maps_is_confirmed() -> None:
    # the new map's east part displaced by (0.12, 0.12) m, as two online maps drift apart: no
    # rigid transform fits both parts, and the displaced walls are no contradiction (counted as
    # one they gave 3.6 m of it, agreement 0.93 < 0.95)
    T = Pose(-6.0, 3.0, 0.9)
    drift = Pose(0.12, 0.12, 0.0)
    new = [c.transformed(drift) if c.sample(0.5).mean(axis=0)[0] > 13.0 else c for c in _near()]
    fit = final_check([c.transformed(T.inverse()) for c in new], OLD_VIEW, T, OLD_TREE)
    assert fit.confirmed and fit.contradiction_m <= 0.5
    dxy, dth = _err(fit.transform, T)
    assert dxy <= 0.1 and dth <= 0.02


def test_a_look_alike_shift_along_the_corridor_is_contradicted() -> None:
    # the corridor walls still overlap one metre further along, but room R2's wall, pillar and
    # closet then stand where the old robot saw free space
    T = Pose(-6.0, 3.0, 0.9)
    wrong = Pose(1.0, 0.0, 0.0).compose(T)
    fit = final_check(_new_map(T), OLD_VIEW, wrong, OLD_TREE)
    assert not fit.confirmed
    assert fit.contradiction_m > 1.0 or _err(fit.transform, wrong)[0] > 0.3


def test_an_unrelated_place_is_not_confirmed() -> None:
    T = Pose(-6.0, 3.0, 0.9)
    far = Pose(0.0, 20.0, 0.0).compose(T)  # off the old map altogether
    fit = final_check(_new_map(T), OLD_VIEW, far, OLD_TREE)
    assert not fit.confirmed and fit.overlap_m < 1.0


def test_without_the_old_tree_overlap_alone_decides() -> None:
    T = Pose(2.0, -1.0, -0.4)
    fit = final_check(_new_map(T), OLD_VIEW, T)
    assert fit.confirmed and fit.contradiction_m == 0.0


# -- merging two halves of a mapped world ------------------------------------------------------
ROUTE = [(x, 7.0) for x in np.arange(1.0, 33.01, 0.25)]  # west wing corridor → link → east wing


def _mapped(frame: Pose, xs: tuple[float, float]) -> tuple[CurveMap, Tree]:
    """The map (curves from noiseless scans at the true poses) and tree of the route's stretch
    `xs`, built in the frame `frame` maps to the world."""
    laser = Laser(WORLD)
    cmap = CurveMap()
    for x, y in ROUTE:
        if xs[0] <= x <= xs[1]:
            pose = Pose(x, y, 0.0 if x < 17 else math.pi)
            cmap.integrate(extract_curves(laser.scan(pose), frame.inverse().compose(pose)))
    nodes = [(x, y) for x, y in ROUTE if xs[0] <= x <= xs[1] and abs(x - round(x)) < 1e-9]
    return cmap, tree_through(WORLD, nodes).transformed(frame.inverse())


def _length(curves) -> float:
    return float(sum(c.length for c in curves))


def test_merging_two_halves_split_at_a_known_transform_gives_back_one_map() -> None:
    T = Pose(-14.0, 6.0, 2.4)  # frame of the second half → world
    whole, whole_tree = _mapped(Pose(0.0, 0.0, 0.0), (0.0, 34.0))
    west, west_tree = _mapped(Pose(0.0, 0.0, 0.0), (0.0, 18.0))
    east, east_tree = _mapped(T, (14.0, 34.0))  # overlaps the west half over 4 m
    merged = merge_maps(west, west_tree, east.curves, east_tree, T)
    # one map: as long as the map of the whole route (no wall twice), as many curves, as close to
    # the true walls, covering what it covers
    assert abs(_length(west.curves) - _length(whole.curves)) <= 0.03 * _length(whole.curves)
    assert abs(len(west) - len(whole)) <= 0.1 * len(whole)
    err, err_whole = (WORLD.distance_to_walls(sample_curves(m.curves)) for m in (west, whole))
    assert np.mean(err) <= np.mean(err_whole) + 0.005
    assert np.percentile(err, 99) <= np.percentile(err_whole, 99) + 0.01
    ref = sample_curves(whole.curves)
    assert np.mean(CurveView(west.curves).distance(ref) <= 0.03) >= 0.98
    # the tree: the repeated nodes of the overlap are dropped, every other node kept, in place
    n_overlap = sum(1 for x, _ in ROUTE if 14.0 <= x <= 18.0 and abs(x - round(x)) < 1e-9)
    assert len(merged.tree) == len(west_tree) + len(east_tree) - n_overlap
    np.testing.assert_allclose(
        np.sort(merged.tree.positions, axis=0), np.sort(whole_tree.positions, axis=0), atol=1e-9
    )
    for new_id, merged_id in merged.node_map.items():
        p = T.transform_points(east_tree.positions[new_id][None])[0]
        assert np.hypot(*(merged.tree.positions[merged_id] - p)) < 0.5
    assert merged.tree.root == west_tree.root
