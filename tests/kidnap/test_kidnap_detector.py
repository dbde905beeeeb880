"""The kidnap detector on synthetic localization-quality sequences."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import pytest

from bsplam.geometry.se2 import Pose
from bsplam.kidnap.detector import (
    CONFIRM_SCANS,
    JUMP_M,
    JUMP_RAD,
    UNREACHABLE_EVENTS,
    UNREACHABLE_WINDOW_STEPS,
    KidnapDetector,
    does_not_associate,
    refutes_unseen,
    view_contradicted,
    view_left_refuted,
)


@dataclass(frozen=True)
class Q:
    """A stand-in for the localization fit quality (only what the detector reads)."""

    nothing_to_match: bool = False
    corrected: bool = True
    n_observed_curves: int = 4
    n_matched_curves: int = 3
    inlier_share: float = 0.8
    map_agreement: float = 0.95
    map_tested: int = 100


GOOD = Q()
LOST = Q(n_matched_curves=0, inlier_share=0.05, map_agreement=0.1)  # curves seen, none associates
REJECTED = Q(corrected=False, n_matched_curves=2, inlier_share=0.1, map_agreement=0.2)
UNTESTED = Q(n_matched_curves=0, inlier_share=0.05, map_agreement=math.nan)  # nothing tested
YOUNG_MAP = Q(n_matched_curves=0, inlier_share=0.5, map_agreement=0.95)  # short curves, view agrees
OPEN_SPACE = Q(n_observed_curves=0, n_matched_curves=0, inlier_share=0.0)
# too few returns to fit, while the beams go through the map in view (a kidnap into open space)
BLIND = replace(OPEN_SPACE, nothing_to_match=True, corrected=False, map_agreement=0.0)
EMPTY_MAP = Q(nothing_to_match=True, corrected=False, n_matched_curves=0, inlier_share=0.0)
NO_MAP_IN_VIEW = Q(nothing_to_match=True, corrected=False, n_matched_curves=0, inlier_share=0.0)
SHORT_CURVES = Q(n_matched_curves=0, inlier_share=0.6)  # nothing paired, but the points fit
PARTLY_WRONG = Q(corrected=False, n_matched_curves=4, inlier_share=0.75, map_agreement=0.75)
MEDIOCRE = Q(n_matched_curves=2, inlier_share=0.4)  # corrected, but not tracking well


def run(seq, **kw) -> list[int]:
    det = KidnapDetector(**kw)
    return [i for i, q in enumerate(seq) if det.update(q)]


def test_a_kidnap_is_declared_after_the_confirming_scans() -> None:
    seq = [GOOD] * 10 + [LOST] * CONFIRM_SCANS + [EMPTY_MAP] * 5  # then a new, empty map
    assert run(seq) == [10 + CONFIRM_SCANS - 1]
    assert CONFIRM_SCANS - 1 <= 3  # within 3 steps of the kidnap


def test_rejected_corrections_count_as_not_associating() -> None:
    assert run([GOOD] * 5 + [REJECTED, LOST, REJECTED]) == [7]


def test_one_unpaired_curve_needs_its_points_clearly_off_the_map() -> None:
    one = Q(n_observed_curves=1, n_matched_curves=0, map_agreement=0.5)
    assert not does_not_associate(replace(one, inlier_share=0.45))
    assert does_not_associate(replace(one, inlier_share=0.02))
    assert does_not_associate(replace(one, n_observed_curves=2, inlier_share=0.45))


def test_without_a_map_agreement_the_curves_decide() -> None:
    assert does_not_associate(UNTESTED)
    assert run([GOOD] + [UNTESTED] * CONFIRM_SCANS) == [CONFIRM_SCANS]


def test_isolated_bad_scans_do_not_trip_it() -> None:
    seq = ([GOOD] * 3 + [LOST] * (CONFIRM_SCANS - 1)) * 20
    assert run(seq) == []


@pytest.mark.parametrize(
    "q", [OPEN_SPACE, EMPTY_MAP, NO_MAP_IN_VIEW, SHORT_CURVES, YOUNG_MAP, GOOD]
)
def test_never_without_something_to_match(q: Q) -> None:
    assert not does_not_associate(q)
    assert run([q] * 50) == []


def test_open_space_between_bad_scans_breaks_the_streak() -> None:
    assert run([LOST, LOST, OPEN_SPACE, LOST, LOST, GOOD] * 10) == []


def test_a_kidnap_into_open_space_is_seen_through_the_map_in_view() -> None:
    assert refutes_unseen(BLIND) and does_not_associate(BLIND)
    assert run([GOOD] * 5 + [BLIND] * CONFIRM_SCANS) == [4 + CONFIRM_SCANS]
    # the beams confirming the map in view, or too little of it tested, say nothing
    assert run([GOOD] * 5 + [replace(BLIND, map_agreement=0.9)] * 20) == []
    assert run([GOOD] * 5 + [replace(BLIND, map_tested=20)] * 20) == []


# rotunda seed 1, carried from the end of a mapped corridor into a round hall: the hall's arc,
# nothing of the map in view to correct against, and the corridor's last samples seen through
LEFT_REFUTED = replace(NO_MAP_IN_VIEW, n_observed_curves=1, map_tested=16, map_agreement=0.0)


def test_leaving_the_map_as_the_beams_go_through_its_last_walls_is_a_kidnap() -> None:
    assert view_left_refuted(LEFT_REFUTED) and not does_not_associate(LEFT_REFUTED)
    assert run([GOOD] * 5 + [LEFT_REFUTED] * CONFIRM_SCANS) == [4 + CONFIRM_SCANS]
    # leaving the map while its last walls are confirmed, or too few tested, or after a view
    # that did not agree (a drifting estimate), is not
    assert run([GOOD] * 5 + [replace(LEFT_REFUTED, map_agreement=0.9)] * 20) == []
    assert run([GOOD] * 5 + [replace(LEFT_REFUTED, map_tested=5)] * 20) == []
    assert run([replace(GOOD, map_agreement=0.5)] * 5 + [LEFT_REFUTED] * 20) == []


def test_steps_without_localization_neither_count_nor_reset() -> None:
    assert run([GOOD, LOST, None, LOST, None, None, LOST]) == [6]


def test_a_slow_loss_of_tracking_is_no_kidnap() -> None:
    # a kidnap is a jump from tracking to nothing associating; a localization that degrades first
    # (or a run that starts lost) is not declared
    assert run([GOOD] * 5 + [MEDIOCRE] * 5 + [LOST] * 20) == []
    assert run([LOST] * 20) == []


def test_a_rejected_correction_with_most_points_on_the_map_is_no_kidnap() -> None:
    assert not does_not_associate(PARTLY_WRONG)
    assert run([GOOD] * 5 + [PARTLY_WRONG] * 30) == []


def test_parent_unreachable_is_off_by_default() -> None:
    det = KidnapDetector()
    det.update(GOOD)
    assert not any(det.update(GOOD, parent_unreachable=True) for _ in range(10))


def test_parent_unreachable_repeated_while_tracking_is_a_kidnap() -> None:
    det = KidnapDetector(unreachable_events=UNREACHABLE_EVENTS)
    assert not det.update(GOOD)
    for _ in range(UNREACHABLE_EVENTS - 1):  # blocked passages: obstacles
        assert not det.update(GOOD, parent_unreachable=True)
        for _ in range(100):
            assert not det.update(GOOD)
    assert det.update(GOOD, parent_unreachable=True)  # the next ancestor unreachable too
    assert not det.update(GOOD)


def test_parent_unreachable_is_ignored_when_far_apart_or_not_tracking() -> None:
    det = KidnapDetector(unreachable_events=UNREACHABLE_EVENTS)
    det.update(GOOD)
    for _ in range(UNREACHABLE_EVENTS - 1):
        assert not det.update(GOOD, parent_unreachable=True)
    for _ in range(UNREACHABLE_WINDOW_STEPS):
        det.update(GOOD)
    assert not det.update(GOOD, parent_unreachable=True)  # the first ones are too old
    lost = KidnapDetector(unreachable_events=1)
    for _ in range(5):
        lost.update(MEDIOCRE)
        assert not lost.update(MEDIOCRE, parent_unreachable=True)


def test_the_watch_goes_on_after_a_declaration() -> None:
    # a new map is begun after the first kidnap; a second kidnap is caught the same way
    seq = [GOOD] + [LOST] * CONFIRM_SCANS + [EMPTY_MAP] * 5 + [GOOD] * 5 + [LOST] * CONFIRM_SCANS
    first, second = CONFIRM_SCANS, len(seq) - 1
    assert run(seq) == [first, second]


def test_confirm_scans_is_configurable() -> None:
    assert run([GOOD] + [LOST] * 2, confirm_scans=2) == [2]
    assert run([GOOD] + [LOST] * 2, confirm_scans=3) == []
    with pytest.raises(ValueError):
        KidnapDetector(confirm_scans=0)
    with pytest.raises(ValueError):
        KidnapDetector(unreachable_events=0)


def test_a_snap_of_the_heading_from_tracking_is_a_kidnap() -> None:
    det = KidnapDetector()
    for _ in range(5):
        assert not det.update(GOOD, correction=Pose(0.01, 0.0, 0.01))
    assert det.update(GOOD, correction=Pose(0.05, 0.0, JUMP_RAD + 0.05))
    # while not tracking (lost already) a big correction is the localization's business
    lost = KidnapDetector()
    lost.update(MEDIOCRE)
    assert not lost.update(MEDIOCRE, correction=Pose(0.0, 0.0, 0.8))
    # ordinary corrections never trip it
    ok = KidnapDetector()
    assert not any(ok.update(GOOD, correction=Pose(0.2, 0.1, -0.12)) for _ in range(100))


CHANCE_PAIRS = Q(n_matched_curves=2, inlier_share=0.28, map_agreement=0.6)  # office, kidnapped
NEW_AREA = Q(n_matched_curves=1, inlier_share=0.3, map_agreement=0.95)  # unmapped walls ahead


def test_chance_pairs_in_a_contradicting_view_do_not_associate() -> None:
    """After a kidnap a few wall pieces pair by chance; the beams still go through the map."""
    assert does_not_associate(CHANCE_PAIRS)
    assert run([GOOD] * 5 + [CHANCE_PAIRS] * CONFIRM_SCANS) == [5 + CONFIRM_SCANS - 1]
    assert not does_not_associate(NEW_AREA)  # most points off the map, but the map in view agrees
    assert run([GOOD] * 5 + [NEW_AREA] * 20) == []


def test_a_refused_fit_where_the_predicted_view_contradicts_the_map_is_a_kidnap() -> None:
    """Office, a 1.2 m kidnap along a corridor: the refused fit put 0.99 of the points on the map
    (at the true place, too far for a correction), while the beams at the predicted pose
    confirmed 0.02-0.04 of the map in view."""
    refused = Q(corrected=False, n_matched_curves=0, inlier_share=0.99, map_agreement=0.03)
    assert view_contradicted(refused)
    assert run([GOOD] * 5 + [refused] * 10) == [5 + CONFIRM_SCANS - 1]
    assert run([GOOD] * 5 + [MEDIOCRE] + [refused] * 10) == []  # a run must follow tracking
    # too little of the map tested, a single curve, or a view that mostly agrees: no say
    assert not view_contradicted(replace(refused, map_tested=20))
    assert not view_contradicted(replace(refused, n_observed_curves=1))
    assert not view_contradicted(replace(refused, map_agreement=0.75))


def test_a_map_wrong_in_view_while_tracking_is_no_kidnap() -> None:
    """lirmm, frontier explorer, no kidnap: tracked at 0.99 of the points while the beams confirmed
    0.47-0.54 of a drifted map in view, then one refused correction and two corrected scans in that
    view. The contradiction is not new, so it begins no run."""
    sliding = [replace(GOOD, map_agreement=0.75)] * 3  # the agreement slid down as the map drifted
    wrong_map = replace(GOOD, map_agreement=0.5)
    refused = Q(corrected=False, n_matched_curves=2, inlier_share=0.94, map_agreement=0.47)
    assert run([GOOD] * 5 + sliding + [wrong_map] * 5 + [refused] + [wrong_map] * 10) == []
    assert run([GOOD] * 5 + [refused] * 3) == [5 + CONFIRM_SCANS - 1]  # a sudden one is


def test_a_rejected_fit_in_an_agreeing_view_is_no_kidnap() -> None:
    """The correction refused, half the points off the map, but the beams confirm the map in view
    (a full twin-wings run without a kidnap declared one here)."""
    refused = Q(corrected=False, n_matched_curves=2, inlier_share=0.49, map_agreement=0.97)
    assert not does_not_associate(refused)
    assert run([GOOD] * 5 + [refused] * 10) == []


LOOK_ALIKE = Q(n_matched_curves=4, inlier_share=0.98, map_agreement=0.55)  # lirmm, kidnapped into
# a parallel corridor: every point on mapped walls, but the beams go through half the map in view


def test_a_view_that_contradicts_the_map_right_after_tracking_is_a_kidnap() -> None:
    assert view_contradicted(LOOK_ALIKE) and not does_not_associate(LOOK_ALIKE)
    assert run([GOOD] * 5 + [LOOK_ALIKE] * 10) == [5 + CONFIRM_SCANS - 1]
    # it also carries on a run begun by scans that associate nothing
    assert run([GOOD] * 5 + [LOST] * 2 + [LOOK_ALIKE] * 3) == [5 + CONFIRM_SCANS - 1]
    # too little of the map tested, or a single curve: no say
    assert not view_contradicted(replace(LOOK_ALIKE, map_tested=20))
    assert not view_contradicted(replace(LOOK_ALIKE, n_observed_curves=1))


def test_a_slow_slide_of_the_agreement_is_no_kidnap() -> None:
    """A drifting estimate loses the map's agreement scan by scan: no jump from an agreeing view."""
    slide = [replace(GOOD, map_agreement=a) for a in (0.9, 0.85, 0.78, 0.72, 0.66, 0.6, 0.5, 0.4)]
    assert run([GOOD] * 5 + slide + [replace(GOOD, map_agreement=0.4)] * 10) == []


def test_a_snap_of_the_estimate_onto_a_good_fit_is_no_kidnap() -> None:
    """The localization jumps 0.37 m onto nearby look-alike walls (the view contradicted) and back:
    the estimate moved, not the robot."""
    det = KidnapDetector()
    for _ in range(5):
        assert not det.update(GOOD, correction=Pose(0.005, 0.0, 0.0))
    snapped = replace(LOOK_ALIKE, map_agreement=0.68, inlier_share=0.89)
    assert not det.update(snapped, correction=Pose(JUMP_M + 0.07, 0.0, 0.0))
    assert not any(det.update(snapped, correction=Pose(0.002, 0.0, 0.0)) for _ in range(5))


def test_a_jump_of_the_position_onto_a_poor_fit_begins_a_kidnap() -> None:
    """office: the first scan after the kidnap pulled the estimate 0.49 m onto 41 % of the points
    (neither tracking nor lost); then the corrections were refused."""
    grabbed = Q(n_matched_curves=3, inlier_share=0.41, map_agreement=0.9)
    refused = Q(corrected=False, n_matched_curves=3, inlier_share=0.47, map_agreement=0.58)
    still = Pose(0.005, 0.0, 0.0)

    def feed(jump: float) -> list[int]:
        det = KidnapDetector()
        out = [det.update(GOOD, correction=still) for _ in range(5)]
        out.append(det.update(grabbed, correction=Pose(jump, 0.0, 0.0)))
        out += [det.update(refused, correction=Pose.identity()) for _ in range(5)]
        return [i for i, d in enumerate(out) if d]

    assert feed(JUMP_M + 0.19) == [5 + CONFIRM_SCANS - 1]
    assert feed(0.02) == []  # without the jump the run of refusals began after no tracking scan


def test_a_contact_the_map_does_not_explain_is_a_kidnap_whatever_the_scans_say() -> None:
    det = KidnapDetector()
    for _ in range(20):  # a look-alike place: every scan fits the map
        assert not det.update(GOOD)
    assert det.update(GOOD, unexplained_contact=True)
    assert not det.update(GOOD)  # declared once, then afresh


def test_a_refused_fit_in_a_refuted_view_does_not_associate_even_if_its_points_fit() -> None:
    """twin-wings, kidnapped into the other wing at step 3972: every correction refused, the beams
    at the prediction confirming 0.12-0.19 of only 25-35 tested map samples (too few to call the
    view contradicted), while some wrong fit kept 0.64-0.71 of the points on the map. Detected two
    steps after the kidnap; a view merely disagreeing, or tested too little, has no say."""
    refuted = Q(
        corrected=False, n_matched_curves=0, inlier_share=0.7, map_agreement=0.14, map_tested=35
    )
    assert does_not_associate(refuted) and not view_contradicted(refuted)
    assert run([GOOD] * 5 + [refuted] * 10) == [5 + CONFIRM_SCANS - 1]
    assert not does_not_associate(replace(refuted, map_agreement=0.45))
    assert not does_not_associate(replace(refuted, map_tested=15))
    assert not does_not_associate(replace(refuted, corrected=True))
