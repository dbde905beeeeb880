"""The SRT data structure: queries, rigid transforms (kidnap merging), re-rooting, merging."""

import math

import numpy as np
import pytest
from srt_scenes import ROBOT, sector_scan

from bsplam.exploration.lsr import build_lsr
from bsplam.exploration.srt import SRTParams
from bsplam.exploration.tree import Tree
from bsplam.geometry.se2 import Pose

P = SRTParams()
CLEARANCE = ROBOT.radius + P.safety_margin


def _room_lsr(radius: float = 2.0):
    ring = sector_scan(radius, {})
    return build_lsr(
        [(Pose(0, 0, 0), ring), (Pose(0, 0, math.pi), ring)], CLEARANCE, P.known_radius
    )


def _chain(poses) -> Tree:
    tree = Tree()
    for i, pose in enumerate(poses):
        tree.add(pose, _room_lsr(), None if i == 0 else i - 1)
    return tree


def test_structure_queries():
    tree = _chain([Pose(0, 0, 0), Pose(2, 0, 0), Pose(4, 0, 0)])
    tree.add(Pose(2, 2, 0), _room_lsr(), 1)
    assert len(tree) == 4 and tree.root == 0
    assert tree.children(1) == (2, 3)
    assert tree.ancestors(2) == [1, 0]
    assert tree.edges().shape == (3, 4)
    assert tree.containing((2.5, 0.0)) == [1, 2]  # radius 1.65 m around nodes at x = 2 and 4
    assert tree.nearest((3.9, 0.2))[0] == 2
    with pytest.raises(ValueError):
        tree.add(Pose(9, 9, 0), _room_lsr(), None)


def test_seen_and_resolved():
    tree = _chain([Pose(0, 0, 0)])
    pts = np.array([[1.0, 0.0], [1.9, 0.0], [2.1, 0.0], [2.3, 0.0]])
    assert tree.seen(pts, margin=0.05).tolist() == [True, True, False, False]
    # a point at most `depth` behind a seen wall is resolved: the wall is there
    assert tree.resolved(pts, 0.05, 0.15).tolist() == [True, True, True, False]


@pytest.mark.parametrize("seed", range(3))
def test_transformed_tree_answers_the_same_for_transformed_points(seed):
    rng = np.random.default_rng(seed)
    tree = _chain([Pose(*rng.uniform(-3, 3, 2), rng.uniform(-3, 3)) for _ in range(5)])
    T = Pose(*rng.uniform(-5, 5, 2), rng.uniform(-math.pi, math.pi))
    moved = tree.transformed(T)
    pts = rng.uniform(-6, 6, (500, 2))
    assert np.array_equal(tree.lsr_contains(pts), moved.lsr_contains(T.transform_points(pts)))
    assert np.array_equal(tree.seen(pts), moved.seen(T.transform_points(pts)))
    assert np.allclose(moved.positions, T.transform_points(tree.positions))
    tree.abandon(np.array([1.0, 2.0]))
    assert np.allclose(tree.transformed(T).abandoned, T.transform_points([[1.0, 2.0]]))
    assert [n.parent for n in moved.nodes] == [n.parent for n in tree.nodes]


def test_rerooted_reverses_the_path_and_keeps_the_edges():
    tree = _chain([Pose(0, 0, 0), Pose(2, 0, 0), Pose(4, 0, 0), Pose(6, 0, 0)])
    tree.add(Pose(2, 2, 0), _room_lsr(), 1)
    r = tree.rerooted(2)
    assert r.root == 2
    assert [n.parent for n in r.nodes] == [1, 2, None, 2, 1]
    assert r.ancestors(0) == [1, 2]
    undirected = {frozenset((n.id, n.parent)) for n in tree.nodes if n.parent is not None}
    assert undirected == {frozenset((n.id, n.parent)) for n in r.nodes if n.parent is not None}


def test_merged_discards_repeats_and_adopts_nodes_inside_old_lsrs():
    old = _chain([Pose(0, 0, 0), Pose(2, 0, 0)])
    # the new tree, built in its own frame (origin where the robot was kidnapped to)
    T = Pose(3.0, 1.0, 0.5)  # new frame → old frame
    inv = T.inverse()
    new_poses = [
        Pose(2.05, 0.0, 0.0),
        Pose(3.0, 0.5, 0.0),
        Pose(6.0, 0.5, 0.0),
        Pose(8.5, 0.5, 0.0),
    ]
    new = _chain([inv.compose(p) for p in new_poses])
    merged, id_map = old.merged(new, T, discard_within=0.3)
    assert id_map[0] == 1  # a repeat of old node 1: dropped
    assert merged.node(id_map[1]).parent == 1  # inside old node 1's LSR: its child
    assert merged.node(id_map[2]).parent == id_map[1]  # outside: keeps its own parent
    assert merged.node(id_map[3]).parent == id_map[2]
    assert len(merged) == 5 and merged.root == 0
    assert np.allclose(merged.positions[2:], [[3.0, 0.5], [6.0, 0.5], [8.5, 0.5]])
    assert len(old) == 2  # inputs untouched
    new.abandon(np.array([0.0, 0.0]))
    pooled, _ = old.merged(new, T, discard_within=0.3)
    assert np.allclose(pooled.abandoned, [[T.x, T.y]])


def test_path_goes_up_to_the_common_ancestor_then_down():
    #        0
    #       / \
    #      1   3
    #      |   |
    #      2   4
    tree = Tree()
    for i, parent in enumerate([None, 0, 1, 0, 3]):
        tree.add(Pose(float(i), 0.0, 0.0), _room_lsr(), parent)
    assert tree.path(2, 4) == [1, 0, 3, 4]
    assert tree.path(4, 2) == [3, 0, 1, 2]
    assert tree.path(2, 0) == [1, 0]
    assert tree.path(0, 2) == [1, 2]
    assert tree.path(1, 2) == [2]
    assert tree.path(3, 3) == []


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_path_lengths_sum_the_edges_of_the_path(seed):
    rng = np.random.default_rng(seed)
    tree = Tree()
    for i in range(12):
        parent = None if i == 0 else int(rng.integers(i))
        tree.add(Pose(*rng.uniform(-5, 5, 2), 0.0), _room_lsr(), parent)
    xy = tree.positions
    for a in range(len(tree)):
        along = tree.path_lengths(a)
        for b in range(len(tree)):
            hops = [a, *tree.path(a, b)]
            assert along[b] == pytest.approx(
                sum(np.hypot(*(xy[j] - xy[i])) for i, j in zip(hops, hops[1:]))
            )


def test_merged_links_the_new_tree_where_the_maps_overlap_not_at_its_root():
    old = _chain([Pose(0, 0, 0), Pose(2, 0, 0)])
    T = Pose(-1.0, 2.0, 0.3)
    inv = T.inverse()
    # dropped far from the old tree (its root: 5 m away), back in old node 1's LSR two nodes later
    new = _chain([inv.compose(Pose(x, 0.0, 0.0)) for x in (7.0, 5.5, 3.2)])
    merged, id_map = old.merged(new, T, discard_within=0.3)
    assert merged.node(id_map[2]).parent == 1  # the overlap: a segment inside old node 1's LSR
    assert merged.node(id_map[1]).parent == id_map[2]  # the new tree re-rooted there
    assert merged.node(id_map[0]).parent == id_map[1]
    assert merged.root == 0 and len(merged) == 5
    # no overlap at all: the new root hangs on the nearest node
    far = _chain([inv.compose(Pose(x, 0.0, 0.0)) for x in (9.0, 7.0)])
    apart, ids = old.merged(far, T, discard_within=0.3)
    assert apart.node(ids[0]).parent == 1 and apart.node(ids[1]).parent == ids[0]


def test_moved_tree_keeps_its_structure_at_the_new_poses():
    tree = _chain([Pose(0.0, 0.0, 0.0), Pose(1.0, 0.0, 0.5)])
    a, b = tree.nodes
    tree.abandon(np.array([2.0, 1.0]))
    poses = [Pose(0.1, 0.0, 0.0), Pose(1.2, 0.1, 0.45)]
    moved = tree.moved(poses, np.array([[2.1, 1.0]]))
    assert [n.pose for n in moved.nodes] == poses
    assert moved.children(a.id) == (b.id,) and moved.node(b.id).parent == a.id
    assert np.allclose(moved.abandoned, [[2.1, 1.0]])
    with pytest.raises(ValueError):
        tree.moved(poses[:1], np.zeros((1, 2)))
