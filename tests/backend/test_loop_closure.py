"""Loop closure over keyframes: registration, the graph, the corrected trajectory, on simulated
views of a built-in world whose true poses are known."""

from __future__ import annotations

import numpy as np
import pytest

from bsplam.backend.loop_closure import (
    Keyframe,
    carried,
    close_loops,
    corrected_trajectory,
    keyframe_graph,
    odometry_edge,
    rebuild_map,
    register,
)
from bsplam.geometry.se2 import Pose
from bsplam.io.worldfile import load_world
from bsplam.localization.curve_index import CurveIndex
from bsplam.localization.refine import point_normals
from bsplam.mapping.fitting import extract_curves
from bsplam.metrics import map_error
from bsplam.scan import Scan
from bsplam.sim.freespace import free_space
from bsplam.sim.laser import Laser


@pytest.fixture(scope="module")
def office():  # noqa: ANN201
    world = load_world("office")
    return world, Laser(world)


def _tour(world, rng: np.random.Generator, n: int) -> list[Pose]:  # noqa: ANN001
    """n random free poses (world frame) in nearest-neighbour order from the start."""
    space = free_space(world)
    left = [space.random_free_pose(rng, 0.45) for _ in range(n)]
    tour = [world.start]
    while left:
        k = min(range(len(left)), key=lambda i: tour[-1].distance_to(left[i]))
        tour.append(left.pop(k))
    return tour


def _keyframes(world, laser, truth, online, rng) -> list[Keyframe]:  # noqa: ANN001
    kfs = []
    for k, (t, o) in enumerate(zip(truth, online, strict=True)):
        scan = laser.noisy_scan(laser.true_ranges(t), rng)
        odom = world.start.between(t)  # odometry edges exact: the test is about the scans
        kfs.append(Keyframe(10 * k, o, odom, scan, 0, tuple(extract_curves(scan))))
    return kfs


def test_registration_recovers_a_known_relative_pose(office) -> None:  # noqa: ANN001
    world, laser = office
    a = world.start
    b = a.compose(Pose(0.5, 0.1, 0.3))
    curves = extract_curves(laser.scan(a))
    points = laser.scan(b).points()
    truth = a.between(b)
    guess = truth.compose(Pose(0.1, -0.05, 0.04))
    got = register(points, point_normals(np.ascontiguousarray(points)), CurveIndex(curves), guess)
    assert got is not None
    err = truth.between(got[0])
    assert np.hypot(err.x, err.y) < 0.01 and abs(err.theta) < 0.005
    info = got[1]
    assert np.allclose(info, info.T) and np.all(np.linalg.eigvalsh(info) > 0)
    # a guess beyond the allowed move is refused rather than taken
    assert register(points, point_normals(np.ascontiguousarray(points)), CurveIndex(curves),
                    guess, max_move=(0.02, 0.01)) is None  # fmt: skip


def test_a_sparse_view_registers_onto_a_rich_one_either_way_round(office) -> None:  # noqa: ANN001
    """A view that sees one sector only is registered on the full view's curves, whichever of
    the two came first; the full view on the sector's few curves does not hold."""
    world, laser = office
    a = world.start
    b = a.compose(Pose(0.4, 0.1, 0.25))
    full = laser.scan(a)
    seen = laser.scan(b)
    sector = np.abs(seen.angles) < 0.5  # 57° of the 240°
    ranges = np.where(sector, seen.ranges, seen.range_max)
    sparse = Scan(ranges, seen.angle_min, seen.angle_increment, seen.range_min, seen.range_max)
    truth = world.start.between(a), world.start.between(b)
    views = [(truth[0], full), (truth[1], sparse)]
    for order in (views, views[::-1]):
        kfs = [Keyframe(k, p, p, s, 0, tuple(extract_curves(s))) for k, (p, s) in enumerate(order)]
        graph = keyframe_graph(kfs)
        (edge,) = graph.edges[graph.odometry :]  # one registration: the sparse view's points
        assert kfs[edge.j].scan is sparse and kfs[edge.i].scan is full
        err = kfs[edge.i].pose.between(kfs[edge.j].pose).between(edge.z)
        assert np.hypot(err.x, err.y) < 0.01 and abs(err.theta) < 0.005


def test_drifted_keyframes_are_brought_back_to_the_truth(office) -> None:  # noqa: ANN001
    world, laser = office
    rng = np.random.default_rng(5)
    truth_w = _tour(world, rng, 60)
    truth = [world.start.between(p) for p in truth_w]  # start frame
    # the online estimate drifted as a frame (the map it tracks bent with it): 3 mm and 1 mrad
    # more per keyframe, so consecutive keyframes stay close in relative pose, as in a run
    online = [Pose(0.003 * k, -0.002 * k, 0.001 * k).compose(p) for k, p in enumerate(truth)]
    kfs = _keyframes(world, laser, truth_w, online, rng)
    closed = close_loops(kfs)
    T = np.array([p.as_array() for p in truth])
    before = np.array([p.as_array() for p in online])

    def rmse(X: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum((X[:, :2] - T[:, :2]) ** 2, axis=1))))

    assert closed.loop_edges > 0 and closed.sequential_edges > 0
    assert rmse(closed.poses) < 0.25 * rmse(before)
    assert rmse(closed.poses) < 0.05
    # the rebuilt map lies on the true walls
    rebuilt = rebuild_map(kfs, closed.poses)
    drifted = rebuild_map(kfs, before)
    assert map_error(rebuilt.curves, world.start, world) < 0.5 * map_error(
        drifted.curves, world.start, world
    )


def test_the_trajectory_follows_its_keyframes_corrections() -> None:
    rng = np.random.default_rng(2)
    est = np.cumsum(rng.normal(size=(50, 3)) * [0.05, 0.05, 0.02], axis=0)
    epochs = np.zeros(50, dtype=int)
    epochs[30:] = 1  # a new map was started at step 30
    kf_steps = [0, 10, 20, 35, 45]
    kfs = [
        Keyframe(s, Pose(*est[s]), Pose(*est[s]), None, int(epochs[s]), ())  # type: ignore[arg-type]
        for s in kf_steps
    ]
    g0, g1 = Pose(0.3, -0.2, 0.05), Pose(-1.0, 2.0, -0.4)
    moved = np.array([(g0 if k.epoch == 0 else g1).compose(k.pose).as_array() for k in kfs])
    out = corrected_trajectory(est, epochs, kfs, moved)
    for t in range(50):
        g = g0 if epochs[t] == 0 else g1
        expect = g.compose(Pose(*est[t])).as_array()
        assert np.allclose(out[t, :2], expect[:2], atol=1e-9)
        assert np.isclose(np.cos(out[t, 2] - expect[2]), 1.0)
    # an unmoved keyframe set leaves the trajectory as it was
    same = corrected_trajectory(est, epochs, kfs, np.array([k.pose.as_array() for k in kfs]))
    assert np.allclose(same, est)


def test_odometry_edges_trust_short_straight_moves_most() -> None:
    a = Pose(1.0, 2.0, 0.5)
    short = odometry_edge(0, 1, a, a.compose(Pose(0.2, 0.0, 0.0))).information
    long = odometry_edge(0, 1, a, a.compose(Pose(2.0, 0.0, 0.0))).information
    turn = odometry_edge(0, 1, a, a.compose(Pose(0.2, 0.0, 1.0))).information
    assert np.all(np.diag(short) > np.diag(long))
    assert turn[2, 2] < short[2, 2]
    z = odometry_edge(0, 1, a, a.compose(Pose(0.2, 0.1, 0.3))).z
    assert np.allclose(z, (0.2, 0.1, 0.3))


def test_carried_poses_keep_their_place_relative_to_the_nearest_keyframe() -> None:
    kfs = [
        Keyframe(0, Pose(0.0, 0.0, 0.0), Pose.identity(), None, 0, ()),  # type: ignore[arg-type]
        Keyframe(5, Pose(10.0, 0.0, 0.0), Pose.identity(), None, 0, ()),  # type: ignore[arg-type]
    ]
    corrected = np.array([[0.0, 0.0, 0.0], [10.0, 0.5, 0.1]])
    near_second = Pose(9.0, 1.0, 0.3)
    out = carried(np.array([[1.0, 1.0, 0.2], list(near_second)]), kfs, corrected)
    assert np.allclose(out[0], [1.0, 1.0, 0.2])  # the first keyframe did not move
    expect = Pose(*corrected[1]).compose(kfs[1].pose.between(near_second))
    assert np.allclose(out[1], expect)


def test_loop_edges_reach_every_earlier_visit_of_a_place() -> None:
    """A square circuit driven three times, each lap's online poses off to the side by its own
    drift (0.6 m, 0.1 m, 0): every keyframe of the last lap is paired with one of each earlier lap,
    not only with the nearest lap's keyframes. Fails on the nearest-few rule (lap 1 never
    paired: its drift would stay in the map)."""
    from bsplam.backend.loop_closure import _loop_candidates

    side, step = 8.0, 0.5
    lap = []
    for k in range(4):  # counter-clockwise round the square, facing the way driven
        theta = k * np.pi / 2
        c, s = np.cos(theta), np.sin(theta)
        x0, y0 = [(0, 0), (side, 0), (side, side), (0, side)][k]
        lap += [(x0 + c * d, y0 + s * d, theta) for d in np.arange(0.0, side, step)]
    lap = np.array(lap)
    inward = np.column_stack([-np.sin(lap[:, 2]), np.cos(lap[:, 2])])
    laps = [lap + np.column_stack([off * inward, np.zeros(len(lap))]) for off in (0.6, 0.1, 0.0)]
    poses = np.concatenate(laps)
    n = len(lap)
    pairs = _loop_candidates(poses)
    paired = {
        j: {i // n for i, jj in pairs if jj == j and j - i >= 20} for j in range(2 * n, 3 * n)
    }
    straight = [j for j in paired if 2.0 <= (j - 2 * n) % (side / step) * step <= side - 2.0]
    assert straight
    assert all(paired[j] >= {0, 1} for j in straight)
