"""The kidnapped state: the old map kept aside, and the search for it from the new map.

On a detected kidnap the paper keeps "an auxiliary structure ... to store the environment that had
been built up to that point" and restarts the map at (0, 0, 0). `OldMap` is that structure: the old
curves, tree, landmarks and the zone signatures (one per old SRT node: the landmarks within the
laser's reach of it). While the new map grows, `OldMap.relocalize` is asked at each new node: the
zones of the new nodes are matched against the stored ones (`SignatureStore.match`), every distinct
transform found is checked on the curves (`merge.final_check`), and only a single confirmed one is
a recovery, unless the matched old landmarks also match elsewhere in the old map (a look-alike
place: `has_twin`). With no zone signature stored (nothing distinctive seen before the kidnap) the old
map cannot be found again: the paper then discards it (`OldMap.resolvable` is False).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from bsplam.exploration.tree import Tree
from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose
from bsplam.kidnap.anchored import OldMapGrid, anchor_points, anchored_search
from bsplam.kidnap.landmarks import extract_landmarks, landmark_positions
from bsplam.kidnap.matching import (
    DISTINCT_M,
    LANDMARK_SIGMA_M,
    Candidate,
    MatchStatus,
    MatchTolerance,
    SignatureStore,
    transforms_differ,
)
from bsplam.kidnap.merge import CurveView, FinalFit, final_check
from bsplam.kidnap.signature import MIN_LANDMARKS, Signature, make_signature

ZONE_RADIUS_M = 4.0  # [m] a zone: the landmarks within the laser's range of a node
LOST_RADIUS_M = 0.5  # [m] a transform putting the new map's origin this close to the pose where
LOST_TURN_RAD = 0.1  # [rad] ... the tracking was lost (and this little turned) says "not carried
# away": the detection was the old map failing the tracking (a loop closed onto a drifted part
# of it, lirmm seed 4 at step 3920: the map there held one wall twice, 0.3 m apart), ...
LOST_MIN_AGREEMENT = 0.7  # ... and is merged when this share of the new curves agrees with the old
# map, not the MIN_AGREEMENT (0.95) a transform found anywhere needs: the old map near where it
# failed contradicts the new one by its own drift (there 0.78-0.86 over 28-68 m of overlap, the
# transform 2-4 cm from the lost pose); look-alikes are still refused (`has_twin`, uniqueness)
MAX_ZONE_LANDMARKS = 12  # the nearest 12: a code of 66 distances, sub-sets of the 10 most central


class RecoveryStatus(Enum):
    NO_ZONE = "no_zone"  # no new node sees MIN_LANDMARKS landmarks yet
    NO_MATCH = "no_match"  # no stored zone matches
    UNCONFIRMED = "unconfirmed"  # zones match, but the curves do not confirm any transform
    AMBIGUOUS = "ambiguous"  # several transforms are confirmed (look-alike places): wait
    RECOVERED = "recovered"  # one transform, confirmed: merge


@dataclass(frozen=True, eq=False)
class Relocalization:
    """The answer of one search. `transform` (new map → old map) and `fit` when RECOVERED;
    `candidates`: the distinct landmark matches tried, each with its curve fit (same order)."""

    status: RecoveryStatus
    transform: Pose | None = None
    fit: FinalFit | None = None
    match: Candidate | None = None
    candidates: tuple[tuple[Candidate, FinalFit], ...] = ()


def zone_signature(landmarks: np.ndarray, center: np.ndarray) -> Signature | None:
    """The code of the (at most `MAX_ZONE_LANDMARKS`) landmarks within `ZONE_RADIUS_M` of `center`
    (positions (L, 2) and center in one frame), or None with fewer than `MIN_LANDMARKS`."""
    if len(landmarks) < MIN_LANDMARKS:
        return None
    d, idx = cKDTree(landmarks).query(
        np.asarray(center, float), k=min(MAX_ZONE_LANDMARKS, len(landmarks)),
        distance_upper_bound=ZONE_RADIUS_M,
    )  # fmt: skip
    idx = np.atleast_1d(idx)[np.isfinite(np.atleast_1d(d))]
    if len(idx) < MIN_LANDMARKS:
        return None
    return make_signature(landmarks[np.sort(idx)])


class OldMap:
    """The auxiliary structure of the paper: the map built before the kidnap, ready to be found.

    `curves` and `tree` in the old map frame; `tol`: the matching tolerance (from the measured
    landmark noise by default); `lost_at`: the pose estimate (old map frame) when the kidnap was
    detected, where a robot that was not carried away still is (`LOST_RADIUS_M`).
    """

    def __init__(
        self,
        curves: Sequence[Curve],
        tree: Tree,
        tol: MatchTolerance | None = None,
        lost_at: Pose | None = None,
    ) -> None:
        self.curves = tuple(curves)
        self.tree = tree
        self.lost_at = lost_at
        self.tol = tol or MatchTolerance.from_noise(LANDMARK_SIGMA_M)
        self.landmarks = landmark_positions(extract_landmarks(self.curves))
        self.store = SignatureStore()
        for node in tree.nodes:
            sig = zone_signature(self.landmarks, np.array([node.pose.x, node.pose.y]))
            if sig is not None:
                self.store.add(sig, node.id)
        self.view = CurveView(self.curves)
        self._landmark_tree = cKDTree(self.landmarks) if len(self.landmarks) else None
        self._pairs: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # for `has_twin`

    @property
    def resolvable(self) -> bool:
        """False when nothing distinctive was stored: the paper discards such an old map."""
        return len(self.store) > 0

    def has_twin(self, cand: Candidate) -> bool:
        """True when all but one (at least 3) of the old landmarks of a match also fit other old
        landmarks under another rigid motion: a look-alike place, where the new map may be
        at either (twin-wings: a square room's mirror image is also the room turned by 90°; its
        pillar was mapped 0.3 m off there, so the new map matched only the wrong room, and the
        merge went 12 m wrong). A safety check: a false twin only delays the merge."""
        S = cand.stored
        if len(S) < MIN_LANDMARKS or len(self.landmarks) < MIN_LANDMARKS:
            return False
        need = max(MIN_LANDMARKS, len(S) - 1)
        L, eps, r = self.landmarks, self.tol.distance_eps, self.tol.verify_radius
        if self._pairs is None:  # every old landmark pair, sorted by length (built once)
            i, j = np.triu_indices(len(L), 1)
            d = np.hypot(*(L[j] - L[i]).T)
            order = np.argsort(d)
            self._pairs = (d[order], i[order], j[order])
        d_old, i_old, j_old = self._pairs
        a, b = np.triu_indices(len(S), 1)
        d_s = np.hypot(*(S[b] - S[a]).T)
        lo, hi = np.searchsorted(d_old, d_s - eps), np.searchsorted(d_old, d_s + eps)
        sa = np.repeat(a, hi - lo)
        sb = np.repeat(b, hi - lo)
        k = np.concatenate([np.arange(x, y) for x, y in zip(lo, hi)]).astype(np.intp)
        if not len(k):
            return False
        # both ways round: old pair (p, q) as (S_a, S_b) and as (S_b, S_a)
        p = np.concatenate([i_old[k], j_old[k]])
        q = np.concatenate([j_old[k], i_old[k]])
        sa, sb = np.concatenate([sa, sa]), np.concatenate([sb, sb])
        vs, vo = S[sb] - S[sa], L[q] - L[p]
        th = np.arctan2(vo[:, 1], vo[:, 0]) - np.arctan2(vs[:, 1], vs[:, 0])
        c, s_ = np.cos(th), np.sin(th)
        t = L[p] - np.column_stack([c * S[sa, 0] - s_ * S[sa, 1], s_ * S[sa, 0] + c * S[sa, 1]])
        moved = (
            np.stack(
                [
                    c[:, None] * S[:, 0] - s_[:, None] * S[:, 1],
                    s_[:, None] * S[:, 0] + c[:, None] * S[:, 1],
                ],
                -1,
            )
            + t[:, None]
        )
        elsewhere = np.hypot(*(moved - S).transpose(2, 0, 1)).max(axis=1) > DISTINCT_M
        moved = moved[elsewhere]
        if not len(moved):
            return False
        flat = moved.reshape(-1, 2)
        hit = self._landmark_tree.query(flat)[0] <= r
        hit &= cKDTree(S).query(flat)[0] > r  # on landmarks of the match itself: a symmetric
        # landmark set at one place (a square room's corners), which the curves tell apart
        return bool(np.any(np.count_nonzero(hit.reshape(len(moved), -1), axis=1) >= need))

    def relocalize(
        self, new_curves: Sequence[Curve], centers: np.ndarray, new_tree: Tree | None = None
    ) -> Relocalization:
        """Search the old map from the new one: the zones around `centers` (K, 2) (the new SRT
        nodes, new map frame, newest first) matched against the stored zones, each distinct
        transform checked on all of `new_curves` (new map frame) and against what both lasers
        saw (`new_tree`: the new SRT, whose LSRs hold the new laser's view)."""
        landmarks = landmark_positions(extract_landmarks(new_curves))
        found = self._by_signatures(new_curves, landmarks, centers, new_tree)
        if found.status in (RecoveryStatus.RECOVERED, RecoveryStatus.AMBIGUOUS):
            return found
        robot = np.atleast_2d(centers)[0]
        return self._by_anchors(new_curves, landmarks, robot, new_tree) or found

    def _found_where_lost(self, fit: FinalFit) -> bool:
        """True when `fit` puts the new map's origin where the tracking was lost
        (`LOST_RADIUS_M`, `LOST_TURN_RAD`) and is confirmed at `LOST_MIN_AGREEMENT`."""
        if self.lost_at is None or not fit.confirmed_at(LOST_MIN_AGREEMENT):
            return False
        d = self.lost_at.between(fit.transform)
        return math.hypot(d.x, d.y) <= LOST_RADIUS_M and abs(d.theta) <= LOST_TURN_RAD

    @cached_property
    def _anchor_grid(self) -> tuple[OldMapGrid, np.ndarray]:
        """The old map's grids and anchor points for `_by_anchors`, built on its first use."""
        return OldMapGrid(self.view, self.tree), anchor_points(self.landmarks, self.curves)

    def _by_anchors(
        self, new_curves: Sequence[Curve], landmarks: np.ndarray, robot: np.ndarray,
        new_tree: Tree | None,
    ) -> Relocalization | None:  # fmt: skip
        """The fallback of `anchored`: the curves fitted from landmark anchors; None when it
        accepts nothing (several confirmed transforms: ambiguous)."""
        grid, old_anchors = self._anchor_grid
        res = anchored_search(
            new_curves, anchor_points(landmarks, new_curves), robot, old_anchors, self.view,
            grid, self.tree, new_tree,
        )  # fmt: skip
        tried = tuple(
            (Candidate(f.transform, o[None], n[None], math.nan, math.nan, (), True), f)
            for f, o, n in res.rivals
        )
        if len(tried) > 1:
            return Relocalization(RecoveryStatus.AMBIGUOUS, candidates=tried)
        if res.accepted is None:
            return None
        cand, fit = tried[0]
        return Relocalization(RecoveryStatus.RECOVERED, fit.transform, fit, cand, tried)

    def _by_signatures(
        self, new_curves: Sequence[Curve], landmarks: np.ndarray, centers: np.ndarray,
        new_tree: Tree | None,
    ) -> Relocalization:  # fmt: skip
        """The paper's search: zone codes matched, each distinct transform checked."""
        sigs = [
            s for c in np.atleast_2d(centers) if (s := zone_signature(landmarks, c)) is not None
        ]
        if not sigs:
            return Relocalization(RecoveryStatus.NO_ZONE)
        found: list[Candidate] = []
        for sig in sigs:
            result = self.store.match(sig, self.tol)
            if result.status is MatchStatus.NONE:
                continue
            centre = sig.positions.mean(axis=0)
            for cand in result.candidates:
                if all(transforms_differ(f.transform, cand.transform, centre) for f in found):
                    found.append(cand)
        if not found:
            return Relocalization(RecoveryStatus.NO_MATCH)
        tried = tuple(
            (c, final_check(new_curves, self.view, c.transform, self.tree, new_tree)) for c in found
        )
        at = landmarks.mean(axis=0)
        confirmed: list[tuple[Candidate, FinalFit]] = []
        for c, fit in tried:
            if fit.confirmed and all(
                transforms_differ(f.transform, fit.transform, at) for _, f in confirmed
            ):
                confirmed.append((c, fit))
        if not confirmed:
            confirmed = [(c, fit) for c, fit in tried if self._found_where_lost(fit)]
            if len(confirmed) != 1:
                return Relocalization(RecoveryStatus.UNCONFIRMED, candidates=tried)
        if len(confirmed) > 1 or self.has_twin(confirmed[0][0]):
            return Relocalization(RecoveryStatus.AMBIGUOUS, candidates=tried)
        cand, fit = confirmed[0]
        return Relocalization(RecoveryStatus.RECOVERED, fit.transform, fit, cand, tried)
