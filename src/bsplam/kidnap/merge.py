"""The final check of a relocalization and the merge of the new map into the old one.

Merge (the paper): the transform is applied to the new tree and curves, new nodes that repeat old
ones are dropped, new nodes inside an old node's LSR become its children, the curves are merged
into one curve map, and exploration goes on from the merged tree.

Final check (the paper: "a global positioning final step is performed adjusting the curves
segments of the new environment that are sufficiently close to the stored in the old map"): the
new map's curves, sampled and moved by the landmark transform, are refined point-to-curve against
the old curves (the localization's Gauss-Newton, `localization.refine`), then scored: how much of
them lies on old curves, and — beyond the paper, for look-alike places — how much contradicts
what a laser saw: a new wall where the old robot's laser saw free space, or an old wall where the
new robot's laser did, away from the other map's walls (a wall within `DISPLACED_M` of one is
that wall, displaced by drift). Only a transform with enough overlap and almost no contradiction
is confirmed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from bsplam.exploration.tree import Tree
from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose
from bsplam.localization.curve_index import CurveIndex
from bsplam.localization.refine import refine

if TYPE_CHECKING:
    from bsplam.mapping.curvemap import CurveMap

SAMPLE_SPACING_M = 0.05  # [m] new curves are checked every 5 cm (each sample stands for 5 cm)
VIEW_SPACING_M = (
    0.02  # [m] old curve samples for distances: a nearest sample is ≤ 1 cm off the curve
)
FIT_TOL_M = 0.05  # [m] a sample this close to an old curve lies on it (map error target)
NEAR_GATE_M = 0.5  # [m] distances are looked up this far; beyond, a sample is off the old curves
CONTRADICTION_MARGIN_M = 0.15  # [m] a sample off the old curves contradicts them when the old
# laser saw free space this far beyond it (3× the fit tolerance: never the old wall's own noise)
DISPLACED_M = 0.2  # [m] a new sample off the old curves but this close to one is the same wall
# displaced by the two maps' drift, not a contradiction: an online map is tenths of a metre off
# in places (curves seed 0: map error 0.226 m), and no rigid transform undoes that (curves seed 0
# kidnapped at step 3378: the right transform's agreement fell from 0.94 to 0.77 as the new map
# grew, three quarters of its contradicting samples within 0.18 m of an old wall, and it was
# never merged)
MIN_OVERLAP_M = 2.0  # [m] of new curve lying on old curves: less is too little wall to trust
MIN_AGREEMENT = 0.95  # overlap / (overlap + contradiction): a right merge contradicts ~nothing
MAX_REFINE_SHIFT_M = 0.3  # [m] the curve refinement may move the landmark transform this much
MAX_REFINE_TURN_RAD = 0.15  # [rad] ... and turn it this much (more: the landmarks were wrong)
DISCARD_NODE_M = 0.5  # [m] a new node this close to an old one repeats it (the SRT's node spacing)


@dataclass(frozen=True)
class FinalFit:
    """The curve fit of a candidate transform (new map → old map).

    `transform`: refined by the point-to-curve fit (the candidate's when the fit failed);
    `mean_distance_m`: mean distance of the samples lying on old curves; `overlap_m` /
    `contradiction_m`: length [m] of new curve on old curves / where the old laser saw free space
    (and the new laser saw through old curves), more than `DISPLACED_M` from the other map's curves;
    `agreement`: overlap / (overlap + contradiction); `refined`: the point-to-curve fit
    converged within MAX_REFINE_SHIFT_M / MAX_REFINE_TURN_RAD of the candidate.
    """

    transform: Pose
    mean_distance_m: float
    overlap_m: float
    contradiction_m: float
    agreement: float
    refined: bool

    def confirmed_at(self, min_agreement: float) -> bool:
        """The transform may be merged at `min_agreement`: refined, with MIN_OVERLAP_M of new
        curve on old curves and at least that agreement."""
        return self.refined and self.overlap_m >= MIN_OVERLAP_M and self.agreement >= min_agreement

    @property
    def confirmed(self) -> bool:
        """The transform may be merged wherever it was found (MIN_AGREEMENT)."""
        return self.confirmed_at(MIN_AGREEMENT)


def sample_curves(curves: Sequence[Curve], spacing: float = SAMPLE_SPACING_M) -> np.ndarray:
    """(K, 2) points every ~`spacing` [m] along all curves."""
    parts = [c.sample(spacing) for c in curves]
    return np.concatenate(parts) if parts else np.zeros((0, 2))


class CurveView:
    """A fixed set of curves made ready for the final check: the localization's index (for the
    point-to-curve refinement) and a k-d tree of samples every `VIEW_SPACING_M` (distances)."""

    def __init__(self, curves: Sequence[Curve]) -> None:
        self.curves = tuple(curves)
        self.index = CurveIndex(self.curves)
        self.points = sample_curves(self.curves, VIEW_SPACING_M)
        self._tree = cKDTree(self.points) if len(self.points) else None

    def __len__(self) -> int:
        return len(self.points)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance [m] of each (K, 2) point to the curves (to `VIEW_SPACING_M` / 2; inf beyond
        `NEAR_GATE_M`)."""
        P = np.atleast_2d(points)
        if self._tree is None or len(P) == 0:
            return np.full(len(P), np.inf)
        return self._tree.query(P, distance_upper_bound=NEAR_GATE_M)[0]


def final_check(
    new_curves: Sequence[Curve],
    old: CurveView,
    transform: Pose,
    old_tree: Tree | None = None,
    new_tree: Tree | None = None,
) -> FinalFit:
    """Refine `transform` (new map → old map) on the curves and decide whether it is confirmed.

    `old`: the old map's curves (`CurveView(old_curves)`); `old_tree` / `new_tree`: the two SRTs,
    whose LSR ranges say where each laser saw free space: a new wall where the old laser saw
    through, or an old wall where the new laser saw through, contradicts the transform (None: that
    test is skipped).
    """
    P = sample_curves(new_curves)
    if len(P) == 0 or len(old) == 0:
        return FinalFit(transform, math.nan, 0.0, 0.0, 0.0, False)
    ref = refine(P, transform, transform, old.index)
    T = transform if ref is None else ref.pose
    centre = P.mean(axis=0)
    a, b = transform.transform_points(centre[None])[0], T.transform_points(centre[None])[0]
    shift = float(np.hypot(*(a - b)))
    turn = abs(math.remainder(T.theta - transform.theta, 2 * math.pi))
    W = T.transform_points(P)
    d = old.distance(W)
    on = d <= FIT_TOL_M
    overlap = float(np.count_nonzero(on)) * SAMPLE_SPACING_M
    contradiction = _seen_through(W[d > DISPLACED_M], old_tree) * SAMPLE_SPACING_M
    if new_tree is not None and len(new_tree):
        contradiction += _old_walls_seen_through(P, old, T, new_tree)
    agreement = overlap / max(overlap + contradiction, 1e-12)
    refined = ref is not None and shift <= MAX_REFINE_SHIFT_M and turn <= MAX_REFINE_TURN_RAD
    mean = float(np.mean(d[on])) if np.any(on) else math.nan
    return FinalFit(T, mean, overlap, contradiction, agreement, refined)


def _seen_through(points: np.ndarray, tree: Tree | None) -> int:
    """How many of `points` lie where the tree's laser saw free space (`CONTRADICTION_MARGIN_M`
    short of what it hit)."""
    if tree is None or len(tree) == 0 or len(points) == 0:
        return 0
    return int(np.count_nonzero(tree.seen(points, margin=CONTRADICTION_MARGIN_M)))


def _old_walls_seen_through(new_pts: np.ndarray, old: CurveView, T: Pose, new_tree: Tree) -> float:
    """Length [m] of old curve, near the new map (samples `new_pts`, new map frame), off the new
    curves where the new laser saw free space: the other half of the contradiction test."""
    lo, hi = new_pts.min(axis=0), new_pts.max(axis=0)
    old_pts = T.inverse_transform_points(old.points)  # old samples in the new map frame
    near = np.all(np.abs(old_pts - 0.5 * (lo + hi)) <= 0.5 * (hi - lo) + NEAR_GATE_M, axis=1)
    old_pts = old_pts[near]
    if len(old_pts) == 0:
        return 0.0
    d = cKDTree(new_pts).query(old_pts, distance_upper_bound=NEAR_GATE_M)[0]
    off = d > DISPLACED_M + 0.5 * SAMPLE_SPACING_M  # new samples are 5 cm apart
    return _seen_through(old_pts[off], new_tree) * VIEW_SPACING_M


@dataclass(frozen=True, eq=False)
class Merged:
    """The one map after a recovery (old map frame).

    `tree`: the old tree with the new nodes merged in; `node_map`: new node id → merged node id
    (a discarded node maps to the old node it repeated), so exploration goes on from
    `node_map[current]`; `curve_ids`: the map curve each new curve went into; `transform`: new map
    → old map, to carry the robot's pose over (`transform.compose(pose)`).
    """

    tree: Tree
    node_map: dict[int, int]
    curve_ids: list[int]
    transform: Pose


def merge_maps(
    old_map: CurveMap,
    old_tree: Tree,
    new_curves: Sequence[Curve],
    new_tree: Tree,
    transform: Pose,
    discard_within: float = DISCARD_NODE_M,
) -> Merged:
    """The paper's merge: `transform` (new map → old map) applied to the new tree and curves; new
    nodes closer than `discard_within` [m] to an old node are dropped as repetitions, new nodes
    inside an old node's LSR become its children (`Tree.merged`); the new curves are integrated
    into `old_map` (which is changed in place: it becomes the merged curve map)."""
    tree, node_map = old_tree.merged(new_tree, transform, discard_within)
    curve_ids = old_map.integrate([c.transformed(transform) for c in new_curves])
    return Merged(tree, node_map, curve_ids, transform)
