"""The SRT loop driven step by step in simulated worlds, the true pose as the estimate (ground
truth: the world's free space, the bumper, the true trajectory)."""

import copy
import math
from dataclasses import replace

import numpy as np
import pytest
from srt_scenes import LASER, ROBOT, Sim, explore, polygon, sector_scan, three_rooms, world_of

from bsplam.exploration.srt import SRTExplorer, SRTParams
from bsplam.geometry.se2 import Pose

P = SRTParams()


@pytest.mark.parametrize("seed", [0, 1])
def test_three_rooms_are_explored_completely_and_safely(seed):
    world = three_rooms()
    run = explore(world, seed)
    ex = run.explorer
    assert run.decisions[-1].done and ex.complete
    assert run.coverage >= 0.9
    assert run.collisions == 0
    assert 5 <= len(ex.tree) <= 40
    assert not any(d.parent_unreachable for d in run.decisions)
    xy = np.array([[p.x, p.y] for p in run.true_poses])
    assert world.distance_to_walls(xy).min() > ROBOT.radius + 0.5 * P.safety_margin
    # done back at the root (the start: the map frame's origin)
    end = world.start.between(run.true_poses[-1])
    assert math.hypot(end.x, end.y) <= P.arrival_tol
    # every node was reported once, as it was made
    made = [d.new_node.id for d in run.decisions if d.new_node is not None]
    assert made == list(range(len(ex.tree)))


def _dead_end():
    """A 1.6 m x 7 m corridor closed at both ends; the robot starts at one end facing in."""
    return world_of(polygon([(0, 0), (7, 0), (7, 1.6), (0, 1.6)]), Pose(0.8, 0.8, 0.0))


def test_same_seed_same_exploration():
    a, b = explore(_dead_end(), 3), explore(_dead_end(), 3)
    assert [(d.v, d.w) for d in a.decisions] == [(d.v, d.w) for d in b.decisions]
    assert np.array_equal(a.explorer.tree.positions, b.explorer.tree.positions)


def test_dead_end_backtracks_to_the_parent_and_ends_at_the_root():
    run = explore(_dead_end(), 0)
    tree = run.explorer.tree
    assert run.explorer.complete
    assert len(tree) >= 2
    back = [d for d in run.decisions if d.backtracking]
    assert back
    # every backtracking target is an ancestor of the node the robot left
    positions = {tuple(np.round(p, 9)) for p in tree.positions}
    assert all(tuple(np.round(d.target, 9)) in positions for d in back)
    end = run.true_poses[-1]
    assert math.hypot(end.x - 0.8, end.y - 0.8) <= P.arrival_tol


def _until_backtracking(world, seed=0, max_steps=4000):
    sim = Sim(world, seed)
    ex = SRTExplorer(world.robot, P, np.random.default_rng(seed))
    for _ in range(max_steps):
        d = ex.step(sim.pose, sim.scan(), sim.bumped)
        if d.backtracking:
            return sim, ex, d
        sim.apply(d)
    raise AssertionError("never backtracked")


def test_blocked_backtracking_reports_parent_unreachable_and_reroots():
    sim, ex, d = _until_backtracking(_dead_end())
    left = ex.current
    n = len(ex.tree)
    pose, scan = sim.pose, sim.scan()
    events = [ex.step(pose, scan, bumper=True) for _ in range(P.bumper_steps)]
    assert [e.parent_unreachable for e in events] == [False] * (P.bumper_steps - 1) + [True]
    assert ex.tree.root == left  # the paper: the node son becomes the new root
    assert len(ex.tree) == n + 1  # and the robot goes on from a node where it stands
    assert events[-1].new_node is not None and events[-1].new_node.parent == left


@pytest.mark.parametrize("k", [1, 3])
def test_a_blocked_backtrack_leaves_no_open_node_behind(k):
    """Re-rooting at the node left behind keeps the branch back to the old root, whose nodes may
    still have frontier: the exploration goes back to them and covers the world all the same."""
    run = explore(three_rooms(), 0, block_backtrack=k)
    assert sum(d.parent_unreachable for d in run.decisions) == 1
    assert run.explorer.complete
    assert run.coverage >= 0.9
    assert run.collisions == 0


def test_arrival_that_does_not_match_the_stored_view_reports_parent_unreachable():
    sim, ex, d = _until_backtracking(_dead_end())
    goal = Pose(d.target[0], d.target[1], sim.pose.theta)
    # the robot arrives where it believes the parent is, but sees another place
    elsewhere = sector_scan(1.0, {(-60.0, 60.0): 2.5})
    e = ex.step(goal, elsewhere)
    assert e.parent_unreachable
    assert e.arrival_agreement is not None and e.arrival_agreement < P.agreement_min


def test_matching_arrival_agrees():
    sim, ex, d = _until_backtracking(_dead_end())
    while True:
        sim.apply(d)
        d = ex.step(sim.pose, sim.scan(), sim.bumped)
        if d.arrival_agreement is not None:
            break
    assert not d.parent_unreachable
    assert d.arrival_agreement > 0.9


def test_reset_starts_a_new_root_and_adopt_continues_on_a_given_tree():
    sim, ex, _ = _until_backtracking(_dead_end())
    old = ex.tree
    ex.reset()
    assert len(ex.tree) == 0
    d = ex.step(sim.pose, sim.scan())
    assert d.integrate_scan and d.v == 0.0 and d.w != 0.0  # the root's half-turn look
    # adopt the old tree: the robot first drives to the given node
    ex.adopt(old, 0, sim.pose)
    d = ex.step(sim.pose, sim.scan())
    root = old.node(0).pose
    assert d.target == pytest.approx((root.x, root.y))
    assert d.backtracking is False and d.new_node is None


def test_carried_by_a_rigid_motion_the_exploration_goes_on_unchanged():
    """`carry` (a loop closure moved the map): the tree, the move under way and the robot moved
    by one rigid motion change no decision of the next steps, a backtrack and what follows, and
    every target moves with them. Fails if the goal or the segment followed stays behind."""
    sim, ex, d = _until_backtracking(_dead_end())
    twin = copy.deepcopy(ex)
    T = Pose(0.7, -0.4, 0.5)
    tree = twin.tree
    twin.carry(
        tree.moved([T.compose(n.pose) for n in tree.nodes], T.transform_points(tree.abandoned)),
        T.compose,
    )
    checked = 0
    for _ in range(150):
        sim.apply(d)
        scan = sim.scan()
        d = ex.step(sim.pose, scan, sim.bumped)
        e = twin.step(T.compose(sim.pose), scan, sim.bumped)
        assert (e.v, e.w) == pytest.approx((d.v, d.w), abs=1e-9)
        if d.target is not None:
            assert e.target == pytest.approx(T.transform_points(np.array([d.target]))[0])
            checked += 1
    assert checked > 50


def test_a_laser_with_no_return_anywhere_still_ends():
    """An empty world: every beam is a no-return beam; exploration must still terminate."""
    world = world_of(polygon([(-5, -5), (5, -5), (5, 5), (-5, 5)]), Pose(0, 0, 0))
    assert LASER.range_max < 5  # the walls are out of range from the start
    run = explore(world, 0, max_steps=20000)
    assert run.explorer.complete and run.coverage > 0.9


def test_the_root_is_built_from_two_views_half_a_turn_apart():
    sim = Sim(_dead_end(), 0)
    ex = SRTExplorer(ROBOT, P, np.random.default_rng(0))
    turned = []
    for _ in range(60):
        d = ex.step(sim.pose, sim.scan())
        if d.new_node is not None:
            break
        assert d.v == 0.0 and d.w > 0.0
        turned.append(d.w * 0.1)
        sim.apply(d)
    assert sum(turned) == pytest.approx(math.pi, abs=1e-6)
    root = d.new_node
    assert root.parent is None and np.all(root.lsr.seen)  # 240° + 240° half a turn apart
    assert root.pose == Pose(0.0, 0.0, 0.0)  # where the robot started, in the map frame


SICK_180 = replace(LASER, n_beams=181, angle_min=-math.pi / 2, angle_increment=math.pi / 180)


def test_a_laser_narrower_than_240_degrees_spins_at_every_node():
    assert not SRTParams.for_laser(LASER).node_spin
    assert SRTParams.for_laser(SICK_180).node_spin


@pytest.mark.parametrize("seed", [0, 1])
def test_with_a_180_degree_laser_every_node_sees_all_round_and_the_rooms_are_explored(seed):
    world = replace(three_rooms(), laser=SICK_180)
    run = explore(world, seed, SRTParams.for_laser(SICK_180), max_steps=12000)
    ex = run.explorer
    assert run.decisions[-1].done and ex.complete
    assert all(np.all(ex.tree.node(i).lsr.seen) for i in range(len(ex.tree)))
    assert run.coverage >= 0.9
    assert run.collisions == 0


def test_at_an_adopted_node_with_nothing_left_the_nearest_open_node_comes_first():
    """A tree adopted mid-exploration (a merge) has open nodes off the branch back to its root.
    At one of its nodes with nothing left to do, the robot heads for the open node nearest along
    the tree before anything else. Fails on the rule this replaced (backtrack to the parent, look
    at the open nodes only back at the root: a lirmm run crossed the map for each of them)."""
    world = three_rooms()
    sim = Sim(world, 0)
    ex = SRTExplorer(world.robot, P, np.random.default_rng(0))
    while len(ex.tree) < 12:
        d = ex.step(sim.pose, sim.scan(), sim.bumped)
        assert not (d.done or d.stuck)
        sim.apply(d)
    tree = ex.tree
    idle = [ex._idle(n) for n in range(len(tree))]
    assert not all(idle)  # the exploration was cut short: open nodes remain
    cases = []
    for c in range(1, len(tree)):
        if not idle[c]:
            continue
        along = tree.path_lengths(c)
        nearest = min((n for n in range(len(tree)) if not idle[n]), key=lambda n: along[n])
        if nearest != tree.node(c).parent:  # where the old rule went first
            cases.append((c, nearest))
    assert cases
    c, nearest = cases[0]
    node = tree.node(c).pose
    sim.robot.teleport(world.start.compose(node))
    fresh = SRTExplorer(world.robot, P, np.random.default_rng(1))
    fresh.adopt(tree, c, sim.pose)
    d = fresh.step(sim.pose, sim.scan())  # at c, or a few steps from it: it arrives...
    for _ in range(50):
        if d.target != pytest.approx((node.x, node.y)):
            break
        sim.apply(d)
        d = fresh.step(sim.pose, sim.scan(), sim.bumped)
    # ...and its next goal is a node on the way to the nearest open one, not a backtrack
    way = [tree.node(n).pose for n in tree.path(c, nearest)]  # c excluded
    assert not d.backtracking
    assert any(d.target == pytest.approx((p.x, p.y)) for p in way)
