"""Matching a zone's code against stored codes, then eq. 3-5: known transforms are recovered."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from bsplam.geometry.se2 import Pose
from bsplam.kidnap.matching import (
    LANDMARK_SIGMA_M,
    MatchStatus,
    MatchTolerance,
    SignatureStore,
    _subset_codes,
    relationship_correspondences,
)
from bsplam.kidnap.signature import make_signature
from bsplam.kidnap.synthetic import fill_store, landmark_floor, observe_zone


def _spread_points(rng: np.random.Generator, n: int, size, min_sep: float) -> np.ndarray:
    """n random points in a box of `size` (w, h) [m], at least `min_sep` apart (dart throwing)."""
    out: list[np.ndarray] = []
    while len(out) < n:
        p = rng.uniform((0.0, 0.0), size)
        if all(np.hypot(*(p - q)) >= min_sep for q in out):
            out.append(p)
    return np.array(out)


FLOOR = landmark_floor(150, np.random.default_rng(7))  # a 24 m × 12 m floor, 150 nodes
STORE = fill_store(FLOOR)


def _pose_error(a: Pose, b: Pose, at: np.ndarray) -> tuple[float, float]:
    """Distance between where a and b put the point `at` [m], and their heading difference [rad]."""
    pa, pb = a.transform_points(at[None])[0], b.transform_points(at[None])[0]
    return float(np.hypot(*(pa - pb))), abs(math.remainder(a.theta - b.theta, 2 * math.pi))


poses = st.builds(Pose, st.floats(-20, 20), st.floats(-20, 20), st.floats(-math.pi, math.pi))


@settings(max_examples=40, deadline=None)
@given(poses, st.integers(0, 2**32 - 1))
def test_match_and_eq_3_5_recover_a_random_transform(T: Pose, seed: int) -> None:
    """A stored zone seen again from a new map frame (T: new → old), with 2 mm landmark noise."""
    rng = np.random.default_rng(seed)
    zone = int(rng.integers(len(FLOOR.zones)))
    found = observe_zone(FLOOR, zone, T, 0.002, rng)
    if len(found) < 4:
        return
    result = STORE.match(make_signature(found), MatchTolerance.from_noise(0.002))
    assert result.status is MatchStatus.UNIQUE
    dxy, dth = _pose_error(result.best.transform, T, found.mean(axis=0))
    assert dxy <= 0.01 and dth <= 0.005


def test_recovery_at_the_measured_landmark_noise() -> None:
    """σ = LANDMARK_SIGMA_M (2 cm) and one landmark in two occluded: most zones of ≥ 6 landmarks
    relocalize, each within 5 cm at the zone and 0.02 rad, and none elsewhere."""
    rng = np.random.default_rng(1)
    tol = MatchTolerance.from_noise(LANDMARK_SIGMA_M)
    zones = [z for z, idx in enumerate(FLOOR.zones) if len(idx) >= 6][:60]
    recovered = 0
    for k, zone in enumerate(zones):
        T = Pose(*rng.uniform(-20.0, 20.0, 2), rng.uniform(-math.pi, math.pi))
        found = observe_zone(FLOOR, zone, T, LANDMARK_SIGMA_M, rng, drop=k % 2)
        best = STORE.match(make_signature(found), tol).best
        if best is None:
            continue
        dxy, dth = _pose_error(best.transform, T, found.mean(axis=0))
        assert dxy <= 0.05 and dth <= 0.02  # a wrong place is never the answer
        recovered += 1
    assert recovered >= 0.9 * len(zones)


def test_paper_rule_alone_recovers_a_noiseless_transform() -> None:
    """Same N, ε = 0.01 m / 0.01 rad, the Fig. 2-3 correspondences, eq. 3-5; no sub-sets."""
    T = Pose(4.0, -7.0, 2.5)
    zone = next(z for z, idx in enumerate(FLOOR.zones) if len(idx) >= 6)
    found = observe_zone(FLOOR, zone, T, 0.0, np.random.default_rng(0))
    result = STORE.match(make_signature(found), MatchTolerance.paper(), subsets=False)
    assert result.status is MatchStatus.UNIQUE
    assert not result.best.subset and len(result.best.stored) == len(found)
    dxy, dth = _pose_error(result.best.transform, T, found.mean(axis=0))
    assert dxy < 1e-9 and dth < 1e-9
    assert zone in result.best.zones


def test_relationship_matrix_gives_the_permutation() -> None:
    rng = np.random.default_rng(3)
    P = _spread_points(rng, 6, (4.0, 4.0), 0.5)
    perm = rng.permutation(6)
    stored, found = make_signature(P), make_signature(Pose(1.0, 1.0, 1.0).transform_points(P[perm]))
    store = SignatureStore()
    store.add(stored, 0)
    assert store.match(found, MatchTolerance.paper(), subsets=False).status is MatchStatus.UNIQUE
    corr = relationship_correspondences(stored, found)
    np.testing.assert_array_equal(perm[corr], np.arange(6))  # found[corr[s]] is stored landmark s


def test_an_occluded_view_matches_by_subsets_only() -> None:
    rng = np.random.default_rng(11)
    T = Pose(-3.0, 5.0, -0.7)
    zone = next(z for z, idx in enumerate(FLOOR.zones) if len(idx) >= 9)
    found = observe_zone(FLOOR, zone, T, 0.003, rng, drop=2)  # no stored code has this N
    sig = make_signature(found)
    tol = MatchTolerance.from_noise(0.003)
    assert STORE.match(sig, tol, subsets=False).status is MatchStatus.NONE
    result = STORE.match(sig, tol)
    assert result.status is MatchStatus.UNIQUE and result.best.subset
    dxy, dth = _pose_error(result.best.transform, T, found.mean(axis=0))
    assert dxy <= 0.01 and dth <= 0.005


def test_an_unknown_place_does_not_match() -> None:
    rng = np.random.default_rng(5)
    found = _spread_points(rng, 9, (5.0, 5.0), 0.4)
    assert STORE.match(make_signature(found), MatchTolerance.from_noise(0.003)).status is (
        MatchStatus.NONE
    )


def test_two_look_alike_places_are_ambiguous() -> None:
    """The same landmark pattern stored at two places of the old map: a match, but no merge."""
    rng = np.random.default_rng(9)
    pattern = _spread_points(rng, 6, (4.0, 4.0), 0.5)
    store = SignatureStore()
    store.add(make_signature(pattern), 0)
    store.add(make_signature(Pose(20.0, 3.0, 1.0).transform_points(pattern)), 1)
    found = Pose(2.0, 2.0, -0.5).transform_points(pattern)
    result = store.match(make_signature(found), MatchTolerance.from_noise(0.003))
    assert result.status is MatchStatus.AMBIGUOUS
    assert len(result.candidates) == 2
    assert {z for c in result.candidates for z in c.zones} == {0, 1}


def test_a_mirror_image_place_does_not_match() -> None:
    """Twin wings built as mirror images: the same distances, but no rigid transform maps them."""
    rng = np.random.default_rng(13)
    pattern = _spread_points(rng, 7, (4.0, 4.0), 0.5)
    store = SignatureStore()
    store.add(make_signature(pattern), 0)
    mirrored = pattern * np.array([-1.0, 1.0])
    assert store.match(make_signature(mirrored), MatchTolerance.from_noise(0.003)).status is (
        MatchStatus.NONE
    )


def test_a_sub_set_whose_close_distances_swap_order_still_matches() -> None:
    """Landmark 2 nearly equidistant from 0 and 1 (3 mm longer to 0), seen 6 mm shifted so that
    it is now nearer to 0: the two sorted distances swap, the relationship matrix pairs nothing,
    and the sub-set must still find the place."""
    stored = np.array([[0.0, 0.0], [3.0, 0.0], [1.503, 3.5], [0.3, -2.0]])
    seen_old = stored + [[0.0, 0.0], [0.0, 0.0], [-0.006, 0.0], [0.0, 0.0]]
    order = [_subset_codes(p, np.arange(4)[None])[1].tolist() for p in (stored, seen_old)]
    assert order[0] != order[1]  # the swap happened
    store = SignatureStore()
    store.add(make_signature(np.vstack([stored, [[3.5, 3.5]]])), 0)  # its zone has 5 landmarks
    T = Pose(2.0, -1.0, 0.6)
    seen = T.inverse_transform_points(seen_old)
    result = store.match(make_signature(seen), MatchTolerance.from_noise(0.005))
    assert result.status is MatchStatus.UNIQUE
    dxy, dth = _pose_error(result.best.transform, T, seen.mean(axis=0))
    assert dxy <= 0.01 and dth <= 0.005
