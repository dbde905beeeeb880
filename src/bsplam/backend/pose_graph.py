"""Pose-graph optimisation on SE(2) (Lu & Milios 1997): poses from relative-pose constraints.

An edge (i, j, z, Ω) says pose j seen from pose i is z, with information Ω (3 × 3, in z's frame:
x, y [m], θ [rad]). Its residual is the difference between the estimated relative pose
x_i⁻¹ ∘ x_j = (t, φ) and z, expressed in z's frame:
    e = [R(θ_z)ᵀ (t − t_z); wrap(φ − θ_z)],    t = R(θ_i)ᵀ (t_j − t_i),  φ = θ_j − θ_i,
and the cost is Σ ρ(eᵀ Ω e). Gauss–Newton on the sparse normal equations; edges flagged `robust`
(loop closures, which can be wrong) get Cauchy weights (IRLS), the others are plain least
squares. `fixed` poses do not move: one per connected component fixes the gauge.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import spsolve

from bsplam.geometry.se2 import Pose, wrap_angle

MAX_ITERATIONS = 30
CONVERGED_STEP = 1e-7  # [m | rad] stop when no pose moves more than this in an iteration
ROBUST_CHI2 = 9.0  # Cauchy scale on eᵀΩe of robust edges: a 3σ residual weighs one half


@dataclass(frozen=True)
class Edge:
    """Pose j seen from pose i is `z`, with information `information` (3 × 3, z's frame)."""

    i: int
    j: int
    z: Pose
    information: np.ndarray
    robust: bool = False


@dataclass(frozen=True)
class GraphSolution:
    """Optimised poses (N, 3), the iterations taken, the final cost, and each edge's IRLS weight."""

    poses: np.ndarray
    iterations: int
    cost: float
    weights: np.ndarray


def _residuals(X: np.ndarray, src: np.ndarray, dst: np.ndarray, Z: np.ndarray):  # noqa: ANN202
    """Residuals (M, 3) and Jacobians (M, 3, 6) w.r.t. [x_i, y_i, θ_i, x_j, y_j, θ_j]."""
    d = X[dst, :2] - X[src, :2]
    ci, si = np.cos(X[src, 2]), np.sin(X[src, 2])
    a0 = ci * d[:, 0] + si * d[:, 1]  # t = R(θ_i)ᵀ d
    a1 = -si * d[:, 0] + ci * d[:, 1]
    cz, sz = np.cos(Z[:, 2]), np.sin(Z[:, 2])
    b0, b1 = a0 - Z[:, 0], a1 - Z[:, 1]
    e = np.column_stack(
        [cz * b0 + sz * b1, -sz * b0 + cz * b1, wrap_angle(X[dst, 2] - X[src, 2] - Z[:, 2])]
    )
    c, s = np.cos(X[src, 2] + Z[:, 2]), np.sin(X[src, 2] + Z[:, 2])  # M = R(θ_i + θ_z)ᵀ
    A = np.zeros((len(src), 3, 6))
    A[:, 0, 0], A[:, 0, 1] = -c, -s
    A[:, 1, 0], A[:, 1, 1] = s, -c
    A[:, 0, 2] = cz * a1 - sz * a0  # R(θ_z)ᵀ ∂t/∂θ_i, ∂t/∂θ_i = (a1, −a0)
    A[:, 1, 2] = -sz * a1 - cz * a0
    A[:, :2, 3:5] = -A[:, :2, 0:2]
    A[:, 2, 2], A[:, 2, 5] = -1.0, 1.0
    return e, A


def optimize(
    poses: np.ndarray,
    edges: Sequence[Edge],
    fixed: Iterable[int] = (0,),
    max_iterations: int = MAX_ITERATIONS,
) -> GraphSolution:
    """Gauss–Newton from `poses` (N, 3); the poses in `fixed` stay. Raises ValueError when a
    connected component of the graph has no fixed pose (its position would be arbitrary)."""
    X = np.array(poses, dtype=float).reshape(-1, 3)
    n = len(X)
    fixed = sorted(set(int(f) for f in fixed))
    if not edges:
        return GraphSolution(X, 0, 0.0, np.zeros(0))
    src = np.array([e.i for e in edges])
    dst = np.array([e.j for e in edges])
    if src.min() < 0 or dst.min() < 0 or max(src.max(), dst.max()) >= n:
        raise ValueError("an edge refers to a pose outside the graph")
    _check_gauge(n, src, dst, fixed)
    Z = np.array([e.z for e in edges], dtype=float)
    L = np.linalg.cholesky(np.array([e.information for e in edges]))  # Ω = L Lᵀ
    robust = np.array([e.robust for e in edges])
    free = np.ones(n, dtype=bool)
    free[fixed] = False
    col = np.full(n, -1)
    col[free] = np.arange(int(free.sum()))
    # (M, 6) the variable of each Jacobian column; negative for a fixed pose's
    cols = np.concatenate(
        [3 * col[src][:, None] + np.arange(3), 3 * col[dst][:, None] + np.arange(3)], 1
    )
    rows = np.broadcast_to(
        3 * np.arange(len(edges))[:, None, None] + np.arange(3)[:, None], (len(edges), 3, 6)
    )
    cc = np.broadcast_to(cols[:, None, :], rows.shape)
    mask = cc >= 0
    Lt = np.swapaxes(L, 1, 2)
    omega = L @ Lt
    w = np.ones(len(edges))
    cost = 0.0
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        e, A = _residuals(X, src, dst, Z)
        chi2 = np.einsum("mk,mkl,ml->m", e, omega, e)
        w = np.where(robust, 1.0 / (1.0 + chi2 / ROBUST_CHI2), 1.0)
        sw = np.sqrt(w)[:, None, None]
        r = (sw * (Lt @ e[:, :, None]))[:, :, 0]  # whitened residuals (M, 3)
        Aw = sw * (Lt @ A)  # whitened Jacobians (M, 3, 6)
        cost = float(np.sum(r**2))
        Jac = sp.csr_matrix(
            (Aw[mask], (rows[mask], cc[mask])), shape=(3 * len(edges), 3 * int(free.sum()))
        )
        H = (Jac.T @ Jac).tocsc()
        g = Jac.T @ r.reshape(-1)
        dx = np.atleast_1d(spsolve(H, -g)).reshape(-1, 3)
        X[free] += dx
        X[:, 2] = wrap_angle(X[:, 2])
        if np.max(np.abs(dx), initial=0.0) < CONVERGED_STEP:
            break
    return GraphSolution(X, iterations, cost, w)


def _component_labels(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The connected component of each of the n poses, edges taken both ways."""
    adjacency = sp.coo_matrix((np.ones(len(src)), (src, dst)), shape=(n, n))
    return connected_components(adjacency, directed=False)[1]


def _check_gauge(n: int, src: np.ndarray, dst: np.ndarray, fixed: list[int]) -> None:
    labels = _component_labels(n, src, dst)
    anchored = set(labels[fixed]) if fixed else set()
    if set(labels) - anchored:
        raise ValueError("a connected component of the pose graph has no fixed pose")


def component_anchors(n: int, edges: Sequence[Edge]) -> list[int]:
    """The first pose of each connected component of the graph (isolated poses included)."""
    src = np.array([e.i for e in edges], dtype=int)
    dst = np.array([e.j for e in edges], dtype=int)
    _, first = np.unique(_component_labels(n, src, dst), return_index=True)
    return sorted(int(f) for f in first)
