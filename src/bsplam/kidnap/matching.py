"""Matching a zone's signature against the stored ones, then eq. 3-5: where is the new map?

The paper's search (section "A novel proposal for the kidnapping problem"): a stored code with the
same N whose distances agree within ε_d and angles within ε_a; the relationship matrix of its
Fig. 2-3 gives the landmark correspondences (for each stored landmark, the found landmark that
appears N − 1 times across the distance pairs it belongs to); eq. 3 then eq. 4-5
(`align_graphs`, weights c_ij = segment lengths) give the transform old map ← new map.

Beyond the paper:
- Occlusion changes N, and then no code of the same N exists. So sub-sets match too: the code of
  every 4 landmarks of every stored zone (6 sorted distances, the paper's D_n for N = 4) sits in a
  k-d tree; the found zone's 4-landmark codes are looked up in it, the relationship matrix pairs
  their landmarks, eq. 3-5 on each pairing votes for a transform, and the best voted transforms
  are verified on all stored landmarks. In 6 distances, chance coincidences stay rare as the
  store grows (a triangle's 3 would not).
- Every candidate must explain what both maps saw: of the landmarks where both looked (stored
  ones near a found one, found ones near a stored one), at least `MIN_SHARE` must pair up (a
  coincidental fit of a few landmarks in a cluttered floor leaves most of them unexplained).
- Places that match with different transforms, each pairing about as many landmarks as the best,
  are reported as ambiguous (look-alike corridors): the caller waits rather than merging.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from itertools import combinations, permutations

import numpy as np
from scipy.spatial import cKDTree

from bsplam.geometry.alignment import align_graphs
from bsplam.geometry.se2 import Pose
from bsplam.kidnap.signature import Signature, line_angle_difference

EPS_D_PAPER_M = 0.01  # [m] the paper's distance tolerance
EPS_A_PAPER_RAD = 0.01  # [rad] the paper's angle tolerance
LANDMARK_SIGMA_M = 0.02  # [m] per-axis landmark noise measured on noisy simulated scans of the
# built-in worlds: 0.011-0.016 (lirmm, office, twin-wings) and 0.026-0.029 (curves) for a landmark
# re-found from the same pose; 0.015-0.027 and 0.031-0.033 from 0.4 m away
N_SIGMA = 3.0  # tolerances from measured noise span ±3σ: a true match fails ~0.3 % per element
DIST_KEY_M = 0.05  # [m] bin of the longest-distance key: one bin holds few zones of a floor
SAME_LANDMARK_M = 0.05  # [m] stored positions closer than this (from overlapping zones) are one
SUBSET_SIZE = 4  # landmarks per sub-set code: 6 distances (3 would match by chance too often)
SUBSET_MAX_LANDMARKS = 9  # sub-sets of a stored zone's 9 most central landmarks: C(9,4) = 126
SUBSET_NEAREST = 8  # stored codes looked at per found sub-set code (nearest first, within ε_d)
SUBSET_QUERY_MAX = 10  # sub-sets of the 10 most central found landmarks: C(10,4) = 210 lookups
VOTE_BIN_M = 0.2  # [m] sub-set hypotheses within a bin of this size (and `VOTE_BIN_RAD`) agree
VOTE_BIN_RAD = 0.1  # [rad]
MAX_VERIFIED = 8  # at most this many voted transforms are verified per query (best voted first)
SUBSET_MIN_MATCHES = 4  # a sub-set candidate pairs ≥ 4 landmarks
MIN_SHARE = 0.5  # share of the stored landmarks inside the found footprint a candidate re-finds
FOOTPRINT_M = 1.0  # [m] a stored landmark this close to a found one lies where the new map looked
VERIFY_MIN_M = 0.05  # [m] floor of the verification radius around each stored landmark
DISTINCT_M = 0.2  # [m] two transforms moving the found zone further apart than this are two places
DISTINCT_RAD = 0.1  # [rad] ... or rotating it more differently than this
RIVAL_RATIO = 0.6  # a place pairing < 60 % of the best place's landmarks is a coincidence, no rival

_QUAD = np.array(list(combinations(range(SUBSET_SIZE), 2)), np.intp)  # the 6 pairs of 4 points
_PERMS = np.array(list(permutations(range(SUBSET_SIZE))), np.intp)  # the 24 pairings of 4 points


@dataclass(frozen=True)
class MatchTolerance:
    """ε_d [m] and ε_a [rad]; with `sigma` > 0 (landmark position noise, m) both widen to ±n_sigma σ.

    A distance between two landmarks each off by σ is off by ~√2 σ; the orientation of a segment of
    length d by ~√2 σ / d, and angles are read against the reference segment, so their errors add.
    """

    eps_d: float = EPS_D_PAPER_M
    eps_a: float = EPS_A_PAPER_RAD
    sigma: float = 0.0
    n_sigma: float = N_SIGMA

    @staticmethod
    def paper() -> MatchTolerance:
        """The paper's fixed 0.01 m and 0.01 rad."""
        return MatchTolerance()

    @staticmethod
    def from_noise(sigma: float, n_sigma: float = N_SIGMA) -> MatchTolerance:
        """Tolerances from a measured landmark noise σ [m] (the paper's values as floors)."""
        return MatchTolerance(sigma=sigma, n_sigma=n_sigma)

    @property
    def distance_eps(self) -> float:
        """[m]"""
        return max(self.eps_d, self.n_sigma * math.sqrt(2.0) * self.sigma)

    def angle_eps(self, d: np.ndarray, d_ref: float) -> np.ndarray:
        """[rad] per segment of length d [m], angles read against a reference of length d_ref [m]."""
        spread = math.sqrt(2.0) * self.sigma * np.sqrt(1.0 / np.square(d) + 1.0 / d_ref**2)
        return np.maximum(self.eps_a, self.n_sigma * spread)

    @property
    def verify_radius(self) -> float:
        """[m] a transformed found landmark this close to a stored one is the same landmark."""
        return max(VERIFY_MIN_M, self.n_sigma * math.sqrt(2.0) * self.sigma, 2.0 * self.eps_d)


class MatchStatus(Enum):
    NONE = "none"
    UNIQUE = "unique"  # every matching stored zone agrees on one transform
    AMBIGUOUS = "ambiguous"  # look-alike places: several transforms; do not merge yet


@dataclass(frozen=True, eq=False)
class Candidate:
    """One place the found zone matches: `transform` maps the new map into the old (stored) one.

    `stored` and `found` (M, 2) [m]: corresponding landmarks (old-map and new-map frames);
    `rms` [m]: landmark residual after eq. 3-5; `share`: of the stored landmarks inside the found
    zone's footprint, the share re-found; `zones`: stored zone ids holding the matched landmarks;
    `subset`: found by 4-landmark sub-sets rather than by the full code of the same N.
    """

    transform: Pose
    stored: np.ndarray
    found: np.ndarray
    rms: float
    share: float
    zones: tuple[int, ...]
    subset: bool


@dataclass(frozen=True, eq=False)
class MatchResult:
    """`candidates`: one per distinct transform, best first (most landmarks, then lowest rms)."""

    status: MatchStatus
    candidates: tuple[Candidate, ...] = ()

    @property
    def best(self) -> Candidate | None:
        return self.candidates[0] if self.candidates else None


def relationship_correspondences(stored: Signature, found: Signature) -> np.ndarray | None:
    """The paper's Fig. 2-3: found landmark index for each stored landmark (N,), or None.

    Distance k pairs stored landmarks (s_a, s_b) with found ones (f_a, f_b): each of s_a, s_b is
    related to both f_a and f_b (the relationship matrix). Sorted by stored landmark, the found
    landmark that appears N − 1 times for it (in every distance the stored landmark belongs to) is
    its correspondent. None when some stored landmark has none or two share one.
    """
    corr = _vote_correspondences(stored.pairs[None], found.pairs[None], stored.n)[0]
    return None if corr[0] < 0 else corr


def _vote_correspondences(sp: np.ndarray, fp: np.ndarray, n: int) -> np.ndarray:
    """The relationship-matrix vote for H codes at once: sp, fp (H, K, 2) landmark pairs of each
    sorted distance → (H, n) found index per stored landmark, rows that fail all -1."""
    H = len(sp)
    h = np.arange(H)[:, None] * (n * n)
    flat = [h + sp[..., a] * n + fp[..., b] for a in (0, 1) for b in (0, 1)]
    votes = np.bincount(np.concatenate(flat, axis=None), minlength=H * n * n).reshape(H, n, n)
    best = np.argmax(votes, axis=2)
    ok = np.all(np.take_along_axis(votes, best[..., None], 2)[..., 0] == n - 1, axis=1)
    ok &= np.all(np.sort(best, axis=1) == np.arange(n), axis=1)  # a permutation
    best[~ok] = -1
    return best


def _closest_pairing(ref: np.ndarray, cur: np.ndarray, eps: float) -> np.ndarray:
    """For sets of 4 points ref, cur (H, 4, 2): the pairing (H, 4) (cur index per ref point) whose
    6 distances agree best (smallest largest difference), -1 rows where that exceeds eps [m].

    The relationship matrix needs the sorted distances in the same order in both codes; two
    distances closer than the noise can swap, and then its vote fails: this search does not care.
    """
    dr = np.hypot(*(ref[:, _QUAD[:, 0]] - ref[:, _QUAD[:, 1]]).transpose(2, 0, 1))  # (H, 6)
    pc = cur[:, _PERMS]  # (H, 24, 4, 2)
    dc = np.hypot(*(pc[:, :, _QUAD[:, 0]] - pc[:, :, _QUAD[:, 1]]).transpose(3, 0, 1, 2))
    worst = np.max(np.abs(dc - dr[:, None]), axis=2)  # (H, 24)
    best = np.argmin(worst, axis=1)
    out = _PERMS[best].copy()
    out[worst[np.arange(len(best)), best] > eps] = -1
    return out


def _rms(ref: np.ndarray, T: Pose, cur: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((ref - T.transform_points(cur)) ** 2, axis=1))))


def _subset_codes(P: np.ndarray, sets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """4-landmark codes of the index rows `sets` (S, 4) into P: sorted distances (S, 6) [m] and
    the local landmark pair (S, 6, 2) of each sorted distance (as a signature's D_n and pairs)."""
    Q = P[sets]
    d = np.hypot(*(Q[:, _QUAD[:, 0]] - Q[:, _QUAD[:, 1]]).transpose(2, 0, 1))
    order = np.argsort(d, axis=1, kind="stable")
    return np.take_along_axis(d, order, 1), _QUAD[order]


def _align_many(ref: np.ndarray, cur: np.ndarray) -> np.ndarray:
    """eq. 3-5 on many small corresponding point sets at once (the batched form of
    `align_graphs`): ref, cur (H, n, 2) → (H, 3) rows x, y, θ with ref ≈ T(cur)."""
    i, j = np.triu_indices(ref.shape[1], 1)
    dr, dc = ref[:, j] - ref[:, i], cur[:, j] - cur[:, i]
    c = np.minimum(np.hypot(dr[..., 0], dr[..., 1]), np.hypot(dc[..., 0], dc[..., 1]))
    diff = np.arctan2(dr[..., 1], dr[..., 0]) - np.arctan2(dc[..., 1], dc[..., 0])
    th = np.arctan2(np.sum(c * np.sin(diff), 1), np.sum(c * np.cos(diff), 1))  # eq. 3
    cs, sn = np.cos(th)[:, None], np.sin(th)[:, None]
    mr, mc = 0.5 * (ref[:, i] + ref[:, j]), 0.5 * (cur[:, i] + cur[:, j])
    rot = np.stack([cs * mc[..., 0] - sn * mc[..., 1], sn * mc[..., 0] + cs * mc[..., 1]], -1)
    t = np.sum(c[..., None] * (mr - rot), axis=1) / np.sum(c, axis=1)[:, None]  # eq. 4-5
    return np.column_stack([t, th])


def _moved(H: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Points P (H, n, 2) moved by the transforms H (H, 3)."""
    c, s = np.cos(H[:, 2])[:, None], np.sin(H[:, 2])[:, None]
    x, y = P[..., 0], P[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], -1) + H[:, None, :2]


def _merge_positions(P: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """One landmark per cluster of positions within `radius` [m]: (U, 2) means and (len(P),) ids."""
    label = np.full(len(P), -1, np.intp)
    means = []
    for i, near in enumerate(cKDTree(P).query_ball_point(P, radius)):
        if label[i] >= 0:
            continue
        members = [j for j in near if label[j] < 0]
        label[members] = len(means)
        means.append(P[members].mean(axis=0))
    return np.array(means).reshape(-1, 2), label


@dataclass
class _ByN:
    """The stored codes of one N, stacked for vectorised comparison."""

    ids: list[int] = field(default_factory=list)
    D: np.ndarray | None = None  # (m, K)
    A: np.ndarray | None = None  # (m, K)


class SignatureStore:
    """Stored zone signatures (the paper's list), indexed for matching.

    Codes are indexed by (N, longest distance // `DIST_KEY_M`), so a query compares only the codes of
    its N whose longest distance lies within ε_d of its own. Positions repeated by overlapping zones
    are merged into landmarks; the 4-landmark sub-set codes of every zone sit in a k-d tree. The
    indexes are (re)built on the first query after an `add`.
    """

    def __init__(self) -> None:
        self._sigs: list[Signature] = []
        self._zones: list[int] = []
        self._dirty = True
        self._by_n: dict[int, _ByN] = {}
        self._bins: dict[tuple[int, int], np.ndarray] = {}
        self._landmarks = np.zeros((0, 2))  # merged stored landmarks (U, 2)
        self._landmark_tree: cKDTree | None = None
        self._landmark_zones: list[list[int]] = []  # zone ids holding each landmark
        self._sets = np.zeros((0, SUBSET_SIZE), np.intp)  # landmark ids of each sub-set
        self._set_pairs = np.zeros((0, 6, 2), np.intp)  # local pair of each sorted distance
        self._set_tree: cKDTree | None = None

    def __len__(self) -> int:
        return len(self._sigs)

    def add(self, signature: Signature, zone: int) -> None:
        """Store the code of zone `zone` (e.g. the id of the SRT node that saw it)."""
        self._sigs.append(signature)
        self._zones.append(int(zone))
        self._dirty = True

    # -- indexes --------------------------------------------------------------------------------
    def _build(self) -> None:
        self._by_n = {}
        bins: dict[tuple[int, int], list[int]] = {}
        for k, s in enumerate(self._sigs):
            self._by_n.setdefault(s.n, _ByN()).ids.append(k)
            bins.setdefault((s.n, int(s.distances[-1] // DIST_KEY_M)), []).append(k)
        for group in self._by_n.values():
            group.D = np.stack([self._sigs[k].distances for k in group.ids])
            group.A = np.stack([self._sigs[k].angles for k in group.ids])
        self._bins = {key: np.asarray(v, np.intp) for key, v in bins.items()}
        self._build_subsets()
        self._dirty = False

    def _build_subsets(self) -> None:
        """Merged landmarks and the deduplicated 4-landmark sub-sets of every zone."""
        if not self._sigs:
            self._landmark_tree = self._set_tree = None
            return
        P = np.concatenate([s.positions for s in self._sigs])
        self._landmarks, label = _merge_positions(P, SAME_LANDMARK_M)
        self._landmark_tree = cKDTree(self._landmarks)
        self._landmark_zones = [[] for _ in range(len(self._landmarks))]
        sets, start = [], 0
        for s, z in zip(self._sigs, self._zones):
            ids = label[start : start + s.n]
            start += s.n
            for i in np.unique(ids):
                self._landmark_zones[i].append(z)
            ids = np.unique(ids)
            if len(ids) < SUBSET_SIZE:
                continue
            centre = self._landmarks[ids].mean(axis=0)
            central = ids[np.argsort(np.hypot(*(self._landmarks[ids] - centre).T))]
            central = np.sort(central[:SUBSET_MAX_LANDMARKS])
            sets.append(central[np.array(list(combinations(range(len(central)), SUBSET_SIZE)))])
        if not sets:
            self._set_tree = None
            return
        self._sets = np.unique(np.concatenate(sets), axis=0)
        keys, self._set_pairs = _subset_codes(self._landmarks, self._sets)
        self._set_tree = cKDTree(keys)

    # -- matching -------------------------------------------------------------------------------
    def match(self, found: Signature, tol: MatchTolerance, subsets: bool = True) -> MatchResult:
        """Every stored place the found zone matches (by the paper's code, and by sub-sets when
        `subsets`), clustered by transform: UNIQUE when they agree, AMBIGUOUS when they do not."""
        if self._dirty:
            self._build()
        cands = self._match_codes(found, tol)
        if subsets:
            cands += self._match_subsets(found, tol)
        return _cluster(cands, found.positions.mean(axis=0))

    def _match_codes(self, found: Signature, tol: MatchTolerance) -> list[Candidate]:
        """The paper's search: same N, D_n and A_n within tolerance, Fig. 2-3, eq. 3-5."""
        group = self._by_n.get(found.n)
        if group is None:
            return []
        eps = tol.distance_eps
        dmax = found.distances[-1]
        rows = [
            self._bins[key]
            for b in range(int((dmax - eps) // DIST_KEY_M), int((dmax + eps) // DIST_KEY_M) + 1)
            if (key := (found.n, b)) in self._bins
        ]
        if not rows:
            return []
        ids = np.concatenate(rows)
        local = np.searchsorted(group.ids, ids)  # ids are ascending inside each group
        D, A = group.D[local], group.A[local]
        ok = np.all(np.abs(D - found.distances) <= eps, axis=1)
        eps_a = tol.angle_eps(found.distances, found.distances[found.reference])
        ok &= np.all(np.abs(line_angle_difference(A, found.angles)) <= eps_a, axis=1)
        out = []
        for k in ids[ok]:
            stored = self._sigs[k]
            corr = relationship_correspondences(stored, found)
            if corr is None:
                continue
            ref, cur = stored.positions, found.positions[corr]
            T = align_graphs(ref, cur)  # eq. 3-5, c_ij = segment lengths
            rms = _rms(ref, T, cur)
            if rms <= tol.verify_radius:
                share = self._share(T, found.positions, tol.verify_radius)
                if share >= MIN_SHARE:
                    out.append(Candidate(T, ref.copy(), cur, rms, share, (self._zones[k],), False))
        return out

    def _match_subsets(self, found: Signature, tol: MatchTolerance) -> list[Candidate]:
        """4-landmark codes → relationship matrix → eq. 3-5 votes → best voted places verified."""
        if self._set_tree is None or found.n < SUBSET_SIZE:
            return []
        P = found.positions
        central = np.sort(np.argsort(np.hypot(*(P - P.mean(axis=0)).T))[:SUBSET_QUERY_MAX])
        qsets = central[np.array(list(combinations(range(len(central)), SUBSET_SIZE)), np.intp)]
        qkeys, qpairs = _subset_codes(found.positions, qsets)
        # the nearest stored codes only: a query's true match is among its nearest in code space,
        # and bounding the hits keeps the cost flat as the store grows
        dist, nn = self._set_tree.query(
            qkeys, k=SUBSET_NEAREST, p=np.inf, distance_upper_bound=tol.distance_eps
        )
        qi, kth = np.nonzero(np.isfinite(dist))
        if not len(qi):
            return []
        si = nn[qi, kth]
        corr = _vote_correspondences(self._set_pairs[si], qpairs[qi], SUBSET_SIZE)
        failed = np.flatnonzero(corr[:, 0] < 0)
        close = np.min(np.diff(qkeys[qi[failed]], axis=1), axis=1) <= 2.0 * tol.distance_eps
        failed = failed[close]  # two distances within the noise of each other may have swapped
        if len(failed):
            corr[failed] = _closest_pairing(
                self._landmarks[self._sets[si[failed]]],
                found.positions[qsets[qi[failed]]],
                tol.distance_eps,
            )
        good = corr[:, 0] >= 0
        qi, si, corr = qi[good], si[good], corr[good]
        if not len(qi):
            return []
        ref = self._landmarks[self._sets[si]]
        cur = found.positions[np.take_along_axis(qsets[qi], corr, 1)]
        H = _align_many(ref, cur)
        fit = np.max(np.hypot(*(_moved(H, cur) - ref).transpose(2, 0, 1)), axis=1)
        H, fit = H[fit <= tol.verify_radius], fit[fit <= tol.verify_radius]
        if not len(H):
            return []
        # vote: where each hypothesis puts the found zone's centroid, and its rotation, binned
        at = _moved(H, np.broadcast_to(found.positions.mean(axis=0), (len(H), 1, 2)))[:, 0]
        bins = np.floor(np.column_stack([at / VOTE_BIN_M, H[:, 2] / VOTE_BIN_RAD])).astype(np.int64)
        _, inverse, counts = np.unique(bins, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        best_fit = np.full(len(counts), np.inf)
        np.minimum.at(best_fit, inverse, fit)
        lone_only = counts.max() == 1  # a zone of 4 landmarks: every place is one sub-set
        out = []
        for b in np.lexsort((best_fit, -counts))[:MAX_VERIFIED]:  # most votes, then best fit
            if counts[b] == 1 and out and not lone_only:
                break  # a lone sub-set only counts while nothing better was found
            cand = self._verify(found, Pose(*np.median(H[inverse == b], axis=0)), tol)
            if cand is not None:
                out.append(cand)
        return out

    def _verify(self, found: Signature, T: Pose, tol: MatchTolerance) -> Candidate | None:
        """Pair each found landmark moved by T with the nearest stored landmark within the verify
        radius; with ≥ `SUBSET_MIN_MATCHES` pairs, eq. 3-5 on them, then the share test."""
        r = tol.verify_radius
        for _ in range(2):  # re-pair once with the refined transform
            dist, idx = self._landmark_tree.query(T.transform_points(found.positions))
            good = np.flatnonzero(dist <= r)
            good = good[np.argsort(dist[good], kind="stable")]
            good = np.sort(good[np.unique(idx[good], return_index=True)[1]])  # one found per stored
            if len(good) < SUBSET_MIN_MATCHES:
                return None
            ref, cur = self._landmarks[idx[good]], found.positions[good]
            T = align_graphs(ref, cur)  # eq. 3-5
        rms = _rms(ref, T, cur)
        share = self._share(T, found.positions, r)
        if rms > r or share < MIN_SHARE:
            return None
        counts: dict[int, int] = {}
        for i in idx[good]:
            for z in self._landmark_zones[i]:
                counts[z] = counts.get(z, 0) + 1
        top = max(counts.values())
        zones = tuple(sorted(z for z, c in counts.items() if c == top))
        return Candidate(T, ref.copy(), cur.copy(), rms, share, zones, True)

    def _share(self, T: Pose, found: np.ndarray, radius: float) -> float:
        """Landmarks paired within `radius` [m] over the landmarks where both maps looked: the
        stored ones within `FOOTPRINT_M` of a found one (moved by T), and the found ones within
        `FOOTPRINT_M` of a stored one, whichever are more."""
        moved = T.transform_points(found)
        centre = moved.mean(axis=0)
        reach = float(np.max(np.hypot(*(moved - centre).T))) + FOOTPRINT_M
        S = self._landmarks[self._landmark_tree.query_ball_point(centre, reach)]
        if not len(S):
            return 0.0
        d_s = cKDTree(moved).query(S, distance_upper_bound=FOOTPRINT_M)[0]
        d_f = cKDTree(S).query(moved, distance_upper_bound=FOOTPRINT_M)[0]
        paired = min(np.count_nonzero(d_s <= radius), np.count_nonzero(d_f <= radius))
        looked = max(np.count_nonzero(d_s <= FOOTPRINT_M), np.count_nonzero(d_f <= FOOTPRINT_M))
        return float(paired / max(looked, 1))


def transforms_differ(a: Pose, b: Pose, at: np.ndarray) -> bool:
    """True when a and b put the point `at` (new-map frame) more than `DISTINCT_M` apart or rotate
    more than `DISTINCT_RAD` differently: they are two places, not one."""
    pa, pb = a.transform_points(at[None])[0], b.transform_points(at[None])[0]
    dth = abs(math.remainder(a.theta - b.theta, 2 * math.pi))
    return bool(np.hypot(*(pa - pb)) > DISTINCT_M or dth > DISTINCT_RAD)


def _cluster(cands: list[Candidate], centre: np.ndarray) -> MatchResult:
    """Group candidates by transform; the best of each group represents it."""
    cands = sorted(cands, key=lambda c: (-len(c.stored), c.rms))
    reps: list[Candidate] = []
    zones: list[set[int]] = []
    for c in cands:
        for k, r in enumerate(reps):
            if not transforms_differ(r.transform, c.transform, centre):
                zones[k].update(c.zones)
                break
        else:
            reps.append(c)
            zones.append(set(c.zones))
    reps = [
        Candidate(r.transform, r.stored, r.found, r.rms, r.share, tuple(sorted(z)), r.subset)
        for r, z in zip(reps, zones)
    ]
    if not reps:
        return MatchResult(MatchStatus.NONE)
    reps = [r for r in reps if len(r.stored) >= RIVAL_RATIO * len(reps[0].stored)]
    status = MatchStatus.UNIQUE if len(reps) == 1 else MatchStatus.AMBIGUOUS
    return MatchResult(status, tuple(reps))
