"""Relocalization when the new map holds too few landmarks for a zone code (beyond the paper).

A new map built along smooth curved walls may hold one or two landmarks for a long time (curves
world: 35 m of new curve, 1-3 landmarks, while a zone code needs 3 within a node's reach). The
curves themselves are then the evidence: each new anchor is put on each old one, the new map
turned about it in steps of `ROT_STEP_RAD`, and each such transform scored by how many of the
new curves' samples land near old curves, less those landing where the old laser saw free space
(grids of the old map: one lookup per sample). Anchors are the landmarks and every curve end,
cut ones too: a wall end seen at grazing incidence or next to a no-return beam is flagged a cut,
in one map or in both. The best distinct transforms go to the paper's final fit
(`merge.final_check`: the point-to-curve refinement, the overlap and what both lasers saw).
Two transforms the final fit confirms, each overlapping the old curves about as much, are
look-alike places: wait. A single one is merged only
under stricter terms than after a landmark match, for the landmarks that would have vouched for
it: `MIN_OVERLAP_M` of new curve on old curves and at most `MAX_CONTRADICTION_M` of contradiction
(the east wing of twin-wings turned by half a turn fits the west one at 0.956 agreement, but
with 1.7 m of new wall where the old laser saw through). Stricter terms only delay a merge:
the look-alike test counts every transform the final fit confirms.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from bsplam.exploration.tree import Tree
from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose
from bsplam.kidnap.landmarks import DEDUP_M
from bsplam.kidnap.matching import RIVAL_RATIO, transforms_differ
from bsplam.kidnap.merge import (
    CONTRADICTION_MARGIN_M,
    CurveView,
    FinalFit,
    final_check,
    sample_curves,
)

ROT_STEP_RAD = math.radians(3.0)  # headings tried about each landmark pair: ≤ 1.5° off the truth,
# 0.1 m at 4 m from the landmark, well inside the point-to-curve refinement's reach
GRID_M = 0.05  # [m] cell of the old map's distance grid
HIT_M = 0.15  # [m] a sample this close to an old curve counts for a transform (coarse score)
SCORE_SPACING_M = 0.25  # [m] new curves sampled this often for the coarse score
MAX_SCORE_SAMPLES = 200  # ... at most this many samples (evenly spread)
MAX_NEW_ANCHORS = 6  # new anchor points tried: those nearest the robot
MAX_FITTED = 12  # best distinct coarse transforms sent to the final fit
MIN_OVERLAP_M = 5.0  # [m] new curve on old curves needed without a landmark match: 2.5× the
# landmark path's 2 m, for the landmarks that are missing
MAX_CONTRADICTION_M = 0.5  # [m] ... and at most this much contradiction (10 samples): the right
# transforms measured in the curves world 0.05-0.42 m, wrong ones 1.7 m and more


@dataclass(frozen=True, eq=False)
class AnchoredResult:
    """`confirmed`: the distinct transforms (new map → old map) the final fit confirmed, with
    their fits and the anchor pair (old, new) each came from; `tried`: the fits made."""

    confirmed: tuple[tuple[FinalFit, np.ndarray, np.ndarray], ...]
    tried: int

    @property
    def rivals(self) -> tuple[tuple[FinalFit, np.ndarray, np.ndarray], ...]:
        """The confirmed transforms, best overlap first, that overlap at least `RIVAL_RATIO` as
        much as the best (a short straight piece fits along any wall: no rival place)."""
        ranked = sorted(self.confirmed, key=lambda c: -c[0].overlap_m)
        return tuple(c for c in ranked if c[0].overlap_m >= RIVAL_RATIO * ranked[0][0].overlap_m)

    @property
    def accepted(self) -> tuple[FinalFit, np.ndarray, np.ndarray] | None:
        """The one confirmed transform without rival, when it meets the stricter terms."""
        rivals = self.rivals
        if len(rivals) != 1:
            return None
        fit = rivals[0][0]
        strict = fit.overlap_m >= MIN_OVERLAP_M and fit.contradiction_m <= MAX_CONTRADICTION_M
        return rivals[0] if strict else None


def anchor_points(landmarks: np.ndarray, curves: Sequence[Curve]) -> np.ndarray:
    """Where a map may be pinned (m, 2) [m]: its landmarks, then every curve end, cut ends too
    (a cut end is only a guess of a place, but the curve fit judges each guess), one point per
    `DEDUP_M` neighbourhood."""
    ends = np.array([c.endpoints for c in curves]).reshape(-1, 2)
    P = np.concatenate([np.asarray(landmarks, float).reshape(-1, 2), ends])
    keep: list[int] = []
    for i in range(len(P)):
        if all(np.hypot(*(P[i] - P[j])) >= DEDUP_M for j in keep):
            keep.append(i)
    return P[keep]


class OldMapGrid:
    """Two boolean grids of the old map (old map frame): cells within `HIT_M` of its curves
    (`near`), and cells off them where its laser saw free space (`free`, the final check's
    contradiction test on a grid: `CONTRADICTION_MARGIN_M` short of what the laser hit)."""

    def __init__(self, view: CurveView, tree: Tree | None) -> None:
        P = view.points
        if len(P) == 0:
            self.near = self.free = np.zeros((0, 0), bool)
            self.origin = np.zeros(2)
            return
        self.origin = P.min(axis=0) - 2 * HIT_M
        shape = np.ceil((P.max(axis=0) + 2 * HIT_M - self.origin) / GRID_M).astype(int) + 1
        occ = np.ones((shape[1], shape[0]), bool)
        ij = np.floor((P - self.origin) / GRID_M).astype(int)
        occ[ij[:, 1], ij[:, 0]] = False
        self.near = distance_transform_edt(occ) * GRID_M <= HIT_M
        self.free = np.zeros_like(self.near)
        if tree is not None and len(tree):
            jj, ii = np.nonzero(~self.near)
            centres = self.origin + (np.column_stack([ii, jj]) + 0.5) * GRID_M
            self.free[jj, ii] = tree.seen(centres, margin=CONTRADICTION_MARGIN_M)

    def score(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., K, 2) points → (...,) counts of those near an old curve, and of those where the
        old laser saw free space."""
        if self.near.size == 0:
            z = np.zeros(points.shape[:-2], int)
            return z, z
        ij = np.floor((points - self.origin) / GRID_M).astype(np.intp)
        h, w = self.near.shape
        inside = (ij[..., 0] >= 0) & (ij[..., 0] < w) & (ij[..., 1] >= 0) & (ij[..., 1] < h)
        ij[~inside] = 0
        i, j = ij[..., 0], ij[..., 1]
        return (
            np.count_nonzero(self.near[j, i] & inside, axis=-1),
            np.count_nonzero(self.free[j, i] & inside, axis=-1),
        )


def anchored_search(
    new_curves: Sequence[Curve],
    new_anchors: np.ndarray,
    robot: np.ndarray,
    old_anchors: np.ndarray,
    view: CurveView,
    grid: OldMapGrid,
    old_tree: Tree | None,
    new_tree: Tree | None,
) -> AnchoredResult:
    """The curve-fit search from anchor points (`anchor_points`): `new_anchors` (n, 2) in the new
    map frame (the `MAX_NEW_ANCHORS` nearest `robot` (2,) are used), `old_anchors` (m, 2) in the
    old."""
    if not len(new_anchors) or not len(old_anchors) or not new_curves:
        return AnchoredResult((), 0)
    P = sample_curves(new_curves, SCORE_SPACING_M)
    if len(P) > MAX_SCORE_SAMPLES:
        P = P[np.linspace(0, len(P) - 1, MAX_SCORE_SAMPLES).round().astype(int)]
    if len(P) * SCORE_SPACING_M < MIN_OVERLAP_M:
        return AnchoredResult((), 0)
    near = np.argsort(np.hypot(*(new_anchors - robot).T))[:MAX_NEW_ANCHORS]
    th = np.arange(0.0, 2 * math.pi, ROT_STEP_RAD)
    c, s = np.cos(th), np.sin(th)
    hyps = []  # rows x, y, θ, hits, hits - contradictions, old index, new index
    for k in near:
        Q = P - new_anchors[k]
        rot = np.stack([c[:, None] * Q[:, 0] - s[:, None] * Q[:, 1],
                        s[:, None] * Q[:, 0] + c[:, None] * Q[:, 1]], -1)  # fmt: skip
        # (R, K, 2) turned about the anchor; + each old landmark: (m, R, K, 2)
        hit, free = grid.score(rot[None] + old_anchors[:, None, None, :])  # (m, R)
        lm = new_anchors[k]
        t = old_anchors[:, None, :] - np.stack([c * lm[0] - s * lm[1], s * lm[0] + c * lm[1]], -1)
        m, R = hit.shape
        hyps.append(np.column_stack([
            t.reshape(-1, 2), np.tile(th, m), hit.ravel(), (hit - free).ravel(),
            np.repeat(np.arange(m), R), np.full(m * R, k),
        ]))  # fmt: skip
    H = np.concatenate(hyps)
    H = H[H[:, 3] * SCORE_SPACING_M >= MIN_OVERLAP_M]
    H = H[np.argsort(-H[:, 4], kind="stable")]
    centre = P.mean(axis=0)
    picked: list[Pose] = []
    rows = []
    for x, y, a, _, _, i, k in H:
        T = Pose(float(x), float(y), float(a))
        if all(transforms_differ(T, q, centre) for q in picked):
            picked.append(T)
            rows.append((int(i), int(k)))
            if len(picked) >= MAX_FITTED:
                break
    confirmed: list[tuple[FinalFit, np.ndarray, np.ndarray]] = []
    for T, (i, k) in zip(picked, rows):
        fit = final_check(new_curves, view, T, old_tree, new_tree)
        if not fit.confirmed:
            continue
        if all(transforms_differ(f.transform, fit.transform, centre) for f, _, _ in confirmed):
            confirmed.append((fit, old_anchors[i], new_anchors[k]))
    return AnchoredResult(tuple(confirmed), len(picked))
