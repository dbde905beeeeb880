"""The SE(2) pose graph: Jacobians, exact recovery, a closed loop, robustness, gauge, invariance."""

from __future__ import annotations

import numpy as np
import pytest

from bsplam.backend.pose_graph import Edge, _residuals, component_anchors, optimize
from bsplam.geometry.se2 import Pose


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a[:, :2] - b[:, :2]) ** 2, axis=1))))


def _square_loop(laps: int = 1) -> np.ndarray:
    """True poses (N, 3) 0.5 m apart round a 5 m square, `laps` times, back at the start."""
    poses = [Pose.identity()]
    for k in range(1, 40 * laps + 1):
        turn = np.pi / 2 if k % 10 == 0 else 0.0
        poses.append(poses[-1].compose(Pose(0.5, 0.0, turn)))
    return np.array([p.as_array() for p in poses])


def test_jacobians_match_finite_differences() -> None:
    rng = np.random.default_rng(3)
    X = rng.normal(size=(2, 3))
    Z = rng.normal(size=(1, 3))
    src, dst = np.array([0]), np.array([1])
    e, A = _residuals(X, src, dst, Z)
    h = 1e-7
    for k in range(6):
        X2 = X.copy()
        X2[k // 3, k % 3] += h
        e2, _ = _residuals(X2, src, dst, Z)
        assert np.allclose((e2[0] - e[0]) / h, A[0, :, k], atol=1e-5)


def test_consistent_edges_are_recovered_exactly_from_a_perturbed_start() -> None:
    rng = np.random.default_rng(1)
    T = np.cumsum(rng.normal(size=(30, 3)) * [1.0, 1.0, 0.3], axis=0)
    T[0] = 0.0
    edges = [
        Edge(i, j, Pose(*T[i]).between(Pose(*T[j])), np.eye(3))
        for i in range(30)
        for j in range(i + 1, min(30, i + 4))
    ]
    X0 = T + rng.normal(size=T.shape) * 0.1
    X0[0] = T[0]
    sol = optimize(X0, edges)
    assert np.abs(sol.poses - T).max() < 1e-9


def test_a_loop_closure_spreads_the_drift_of_a_noisy_chain() -> None:
    rng = np.random.default_rng(7)
    truth = _square_loop(laps=2)
    n = len(truth)
    info = np.diag([1 / 0.02**2, 1 / 0.02**2, 1 / 0.01**2])
    chain, edges = [Pose(*truth[0])], []
    for k in range(1, n):
        t = Pose(*truth[k - 1]).between(Pose(*truth[k]))
        z = Pose(
            t.x + rng.normal(0, 0.02), t.y + rng.normal(0, 0.02), t.theta + rng.normal(0, 0.01)
        )
        edges.append(Edge(k - 1, k, z, info))
        chain.append(chain[-1].compose(z))
    X0 = np.array([p.as_array() for p in chain])
    # the robot recognises where it was a lap (40 poses) earlier, to 1 cm
    loops = [
        Edge(k - 40, k, Pose(*truth[k - 40]).between(Pose(*truth[k])), info * 4, robust=True)
        for k in range(40, n, 5)
    ]
    sol = optimize(X0, edges + loops)
    assert _rmse(sol.poses, truth) < 0.5 * _rmse(X0, truth)
    assert np.hypot(*(sol.poses[-1, :2] - truth[-1, :2])) < 0.1


def test_a_wrong_loop_edge_is_down_weighted_and_does_not_bend_the_graph() -> None:
    truth = _square_loop()
    n = len(truth)
    info = np.eye(3) * 1e4
    edges = [
        Edge(k - 1, k, Pose(*truth[k - 1]).between(Pose(*truth[k])), info) for k in range(1, n)
    ]
    edges.append(Edge(0, 20, Pose(*truth[0]).between(Pose(*truth[20])), info, robust=True))
    wrong = Pose(*truth[5]).between(Pose(*truth[25])).compose(Pose(0.8, 0.0, 0.3))
    edges.append(Edge(5, 25, wrong, info, robust=True))
    X0 = truth + 0.01
    X0[0] = truth[0]
    sol = optimize(X0, edges, fixed=[0])
    assert sol.weights[-1] < 0.01 < 0.5 < sol.weights[-2]
    assert _rmse(sol.poses, truth) < 0.01


def test_a_component_without_a_fixed_pose_is_refused() -> None:
    edges = [Edge(0, 1, Pose(1.0, 0.0, 0.0), np.eye(3)), Edge(2, 3, Pose(1.0, 0.0, 0.0), np.eye(3))]
    with pytest.raises(ValueError, match="no fixed pose"):
        optimize(np.zeros((4, 3)), edges, fixed=[0])
    assert component_anchors(5, edges) == [0, 2, 4]
    sol = optimize(np.zeros((4, 3)), edges, fixed=component_anchors(4, edges))
    assert np.allclose(sol.poses[[1, 3], 0], 1.0)


def test_the_solution_moves_rigidly_with_the_problem() -> None:
    rng = np.random.default_rng(11)
    truth = _square_loop()
    n = len(truth)
    info = np.diag([2500.0, 2500.0, 1e4])
    edges = []
    for k in range(1, n):
        t = Pose(*truth[k - 1]).between(Pose(*truth[k]))
        edges.append(Edge(k - 1, k, Pose(t.x + rng.normal(0, 0.02), t.y, t.theta + 0.01), info))
    edges.append(Edge(0, n - 1, Pose.identity(), info * 10, robust=True))
    X0 = truth + rng.normal(size=truth.shape) * 0.05
    X0[0] = truth[0]
    g = Pose(3.0, -2.0, 0.7)
    moved = np.array([g.compose(Pose(*p)).as_array() for p in X0])
    a = optimize(X0, edges).poses
    b = optimize(moved, edges).poses
    expect = np.array([g.compose(Pose(*p)).as_array() for p in a])
    assert np.allclose(b[:, :2], expect[:, :2], atol=1e-6)
    assert np.allclose(np.cos(b[:, 2] - expect[:, 2]), 1.0, atol=1e-9)
