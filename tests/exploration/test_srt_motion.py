"""MOVE_TO over list_U: limits, convergence, turn-then-go, no overshoot, staying in the LSR."""

import math

import numpy as np
import pytest
from srt_scenes import LASER, ROBOT, polygon, world_of

from bsplam.exploration.lsr import build_lsr
from bsplam.exploration.motion import SegmentFollower, control_inputs, predict, sweep_clear
from bsplam.exploration.srt import SRTParams, candidate
from bsplam.exploration.tree import Tree
from bsplam.geometry.se2 import Pose, wrap_angle
from bsplam.sim.laser import Laser
from bsplam.sim.params import STEP_S
from bsplam.sim.robot import unicycle_step

U = control_inputs(ROBOT.v_max, ROBOT.w_max)
TOL = SRTParams().arrival_tol


def test_list_u_respects_the_limits_and_has_pure_rotations():
    assert np.all(np.abs(U[:, 0]) <= ROBOT.v_max + 1e-12)
    assert np.all(np.abs(U[:, 1]) <= ROBOT.w_max + 1e-12)
    rot = U[(U[:, 0] == 0.0) & (U[:, 1] != 0.0)]
    assert rot[:, 1].min() == -ROBOT.w_max and rot[:, 1].max() == ROBOT.w_max
    assert ((U[:, 0] == 0.0) & (U[:, 1] == 0.0)).sum() == 1  # the stop
    assert U[:, 0].max() == ROBOT.v_max and U[:, 0].min() == -ROBOT.v_max
    assert len(np.unique(U, axis=0)) == len(U)


def test_prediction_is_the_simulators_unicycle():
    pose = Pose(1.0, -2.0, 0.7)
    P = predict(pose, U, STEP_S)
    for (v, w), p in zip(U[::17], P[::17], strict=True):
        q = unicycle_step(pose, v, w, STEP_S)
        assert np.allclose(p[:2], [q.x, q.y], atol=1e-12)
        assert wrap_angle(p[2] - q.theta) == pytest.approx(0.0, abs=1e-12)


def _drive(f: SegmentFollower, pose: Pose, steps: int = 600):
    poses = [pose]
    cmds = []
    for _ in range(steps):
        if f.remaining(pose) <= TOL:
            break
        v, w, _ = f.command(pose)
        cmds.append((v, w))
        pose = unicycle_step(pose, v, w, STEP_S)
        poses.append(pose)
    return poses, cmds


STARTS = [
    ((0.0, 0.0, 0.0), (2.0, 0.0)),
    ((0.0, 0.0, 2.5), (2.0, 0.0)),  # facing away: turn first
    ((0.0, 0.0, -1.6), (0.0, 3.0)),  # target on the left, facing right
    ((1.0, 1.0, 0.3), (-1.5, -2.0)),
    ((0.0, 0.0, 0.0), (0.3, 0.05)),  # a short hop
    ((0.0, 0.0, 3.1), (0.0, -1.0)),
]


@pytest.mark.parametrize(("start", "goal"), STARTS)
def test_move_to_converges_turning_first_and_never_overshoots(start, goal):
    f = SegmentFollower(start[:2], goal, U, STEP_S)
    poses, cmds = _drive(f, Pose(*start))
    assert f.remaining(poses[-1]) <= TOL
    a, b = np.array(start[:2]), np.array(goal)
    t = (b - a) / np.linalg.norm(b - a)
    n = np.array([-t[1], t[0]])
    L = np.linalg.norm(b - a)
    heading = math.atan2(t[1], t[0])
    for p, (v, _w) in zip(poses, cmds, strict=False):
        rel = np.array([p.x, p.y]) - a
        assert rel @ t <= L + 0.01  # never past q_dest
        assert abs(rel @ n) <= 0.02  # on the segment
        assert v >= 0.0  # forward only
        if abs(wrap_angle(p.theta - heading)) > 0.2 and L - rel @ t > 0.3:
            assert v <= 0.05 * ROBOT.v_max  # turn, then go
    # and it took about the time a turn and a straight drive need
    turn = abs(wrap_angle(heading - start[2])) / ROBOT.w_max
    assert len(cmds) * STEP_S < turn + L / ROBOT.v_max + 2.0


def test_reverse_follower_backs_along_the_segment():
    f = SegmentFollower((0.0, 0.0), (-2.0, 0.3), U, STEP_S, reverse=True)
    poses, cmds = _drive(f, Pose(0.0, 0.0, 0.0))
    assert f.remaining(poses[-1]) <= TOL
    assert all(v <= 0.0 for v, _ in cmds)
    assert abs(wrap_angle(poses[-1].theta - math.atan2(-0.3, 2.0))) < 0.1  # its back led


def test_follower_stops_when_nothing_improves():
    f = SegmentFollower((0.0, 0.0), (1.0, 0.0), U, STEP_S)
    v, w, cost = f.command(Pose(1.0, 0.0, 0.0))
    assert (v, w) == (0.0, 0.0)
    assert cost == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_move_to_a_candidate_stays_inside_the_nodes_lsr(seed):
    """From a node in a cluttered room, to q_cand in random directions: every pose on the way is
    inside the node's LSR and clear of the walls."""
    rng = np.random.default_rng(seed)
    walls = polygon([(-4, -3), (5, -3), (5, 4), (-4, 4)])
    walls += polygon([(1.5, 0.8), (2.5, 0.8), (2.5, 1.3), (1.5, 1.3)])
    walls += polygon([(-2.0, -2.0), (-1.0, -2.0), (-1.0, -1.2), (-2.0, -1.2)])
    world = world_of(walls, Pose(0, 0, 0))
    node_pose = Pose(0.0, 0.0, float(rng.uniform(-math.pi, math.pi)))
    laser = Laser(world, LASER)
    p = SRTParams()
    views = [(Pose(0, 0, 0), laser.scan(node_pose, rng)),
             (Pose(0, 0, math.pi), laser.scan(node_pose.compose(Pose(0, 0, math.pi)), rng))]  # fmt: skip
    tree = Tree()
    node = tree.add(
        node_pose, build_lsr(views, ROBOT.radius + p.safety_margin, p.known_radius), None
    )
    for theta in rng.uniform(-math.pi, math.pi, 6):
        q = candidate(node, float(theta), p)
        f = SegmentFollower((0.0, 0.0), tuple(q), U, STEP_S)
        poses, _ = _drive(f, node_pose)
        assert f.remaining(poses[-1]) <= TOL
        xy = np.array([[q_.x, q_.y] for q_ in poses])
        local = node_pose.inverse_transform_points(xy)
        assert np.all(node.lsr.contains(local[1:], margin=-0.02))  # 2 cm: the path's wobble
        assert world.distance_to_walls(xy).min() > ROBOT.radius + 0.05


def test_laser_guard_stops_a_drive_into_a_return_not_a_drive_along_or_away() -> None:
    """`sweep_clear`: the robot-frame returns alone decide (no pose estimate in it)."""
    radius, ahead = ROBOT.radius + 0.02, (0.07, 0.0)
    wall_ahead = np.column_stack([np.full(21, 0.30), np.linspace(-0.5, 0.5, 21)])
    assert not sweep_clear(wall_ahead, ahead, radius)  # 0.30 - 0.07 < 0.27: would touch
    assert sweep_clear(wall_ahead + [0.5, 0.0], ahead, radius)
    wall_beside = np.column_stack([np.linspace(-1.0, 1.0, 41), np.full(41, 0.30)])
    assert sweep_clear(wall_beside, ahead, radius)  # along a wall 3 cm clear of the disc
    assert not sweep_clear(wall_beside - [0.0, 0.05], ahead, radius)  # touching the disc
    wall_behind = np.column_stack([np.full(21, -0.26), np.linspace(-0.5, 0.5, 21)])
    assert sweep_clear(wall_behind, ahead, radius)  # moving away from it
    assert sweep_clear(np.zeros((0, 2)), ahead, radius)
    # the same scene turned by any angle, the move turned with it: the same verdicts
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s], [s, c]])
    turned = (R @ np.array(ahead)).tolist()
    assert not sweep_clear(wall_ahead @ R.T, turned, radius)
    assert sweep_clear(wall_beside @ R.T, turned, radius)


def test_guarded_follower_stops_short_of_a_wall_its_pose_estimate_does_not_know() -> None:
    """A pose estimate 0.3 m short of the truth: the follower would drive the disc into the wall
    in front; with that wall's returns as obstacles it stops before touching it."""
    wall_x, dt = 2.0, 0.1
    follower = SegmentFollower((0.0, 0.0), (wall_x - 0.1, 0.0), control_inputs(0.4, 1.0), dt)
    truth, radius = Pose(0.0, 0.0, 0.0), ROBOT.radius
    wall = np.column_stack([np.full(81, wall_x), np.linspace(-2.0, 2.0, 81)])
    for _ in range(200):
        est = Pose(truth.x - 0.3, truth.y, truth.theta)
        v, w, _ = follower.command(est, truth.inverse_transform_points(wall), radius + 0.02, 0.05)
        truth = Pose(*predict(truth, np.array([[v, w]]), dt)[0])
        assert wall_x - truth.x > radius  # never touches
    assert wall_x - truth.x == pytest.approx(radius + 0.02, abs=0.08)  # and got near
