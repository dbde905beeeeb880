"""Kidnap detection: the paper's two signs, as a small state machine fed once per step.

1. "If ... the robot is unable to associate any of the curves in its current LSR with those
   obtained in the q_curr position, it means that the robot has been kidnapped": a scan with curves
   and a map in view, and nothing associates — no curve paired and most laser points off the map,
   or the correction rejected (the view contradicts the map) with most points off it or with the
   beams at the prediction going through most of the map in view.
2. The SRT's backtracking: the robot returns to a parent node and cannot reach it, or does not
   recognise it on arrival (the explorer's `parent_unreachable`: the paper's second solution, for
   look-alike corridors, where the scan fits the map at a wrong place).
Beyond the paper, so that full runs without a kidnap never trip it:
- a kidnap is a jump: the non-associating scans must start right after a scan that tracked the map
  well, and last `confirm_scans` scans (a slow degradation of the localization is no kidnap, and one
  or two unlucky scans are noise);
- a correction that turns the pose by more than `JUMP_RAD` in one step, from a tracking state, is a
  kidnap at once: the localization snapping to a look-alike place (a corridor seen turned by half a
  turn fits as well); odometry never drifts that much in 0.1 s;
- `parent_unreachable` counts only while the localization tracks the map well (a robot already
  failing to localize also fails to reach nodes), and `unreachable_events` of them within
  `UNREACHABLE_WINDOW_STEPS` are needed (a blocked passage is an obstacle, not a kidnap). It is
  off by default: in full runs the explorer raised it 3 times within a minute while the scans fit
  the map at 92-96 % (false alarms after correct merges), and the heading-jump sign caught every
  look-alike kidnap logged;
- beyond the paper too, a bumper contact where the map shows free space around the estimate
  (`unexplained_contact`) is a kidnap at once, whatever the scans say (a look-alike place fits
  them): the SRT moves within Local Safe Regions, so a localized robot touches nothing the map does
  not hold (0 contacts in the full runs of every built-in world); it is the last resort for a
  look-alike place that fits every scan;
- no curve paired is no kidnap while the beams confirm most of the map in view;
- a few curves paired by chance (a fresh place has look-alike wall pieces) still do not associate
  when most points lie off the map and the beams contradict much of the map in view;
- the view contradicts the map (`view_contradicted`, the correction applied or refused): the scan
  fits some map walls (a parallel corridor, a look-alike room, or the true place too far away for
  a correction) but its beams pass through much of the rest of the map in view; or, with too
  little of the map in view to correct against, the beams pass through what there is
  (`view_left_refuted`: a robot carried away just as it leaves the mapped part).
  Either counts as a non-associating scan only inside a run begun right after a tracking scan whose
  view agreed (a jump of the agreement, not a slow slide of a drifting estimate), and it begins
  such a run only when the correction stayed small: a snap of the estimate onto look-alike walls
  nearby also contradicts the view (office, no kidnap: 0.37 m, 0.68-0.71 for 3 scans, then back),
  but there the estimate moved, not the robot;
- a correction that moves the position more than `JUMP_M` in one step from tracking and does not
  land on a tracking fit is the first non-associating scan of a run (the localization grabbing
  the nearest look-alike walls of the old place).
- a scan without curves (open space, or too few returns to fit) does not associate when its beams
  go through most of the map in view at the prediction (`refutes_unseen`): a robot carried into
  open space sees none of the walls its map puts within the laser's reach.
Never declared otherwise in open space, or with nothing to match against (an empty map, no map
curve in view, no tested sample refuted): the localization quality says so (`nothing_to_match`).
"""

from __future__ import annotations

import math
from typing import Protocol

from bsplam.geometry.se2 import Pose

CONFIRM_SCANS = 3  # consecutive non-associating scans: detection 2 steps after the kidnap
TRACKING_MIN_INLIERS = 0.6  # a corrected scan with ≥ 60 % of its points on the map tracks it
UNMATCHED_MAX_INLIERS = 0.6  # no curve paired and < 60 % of the points on the map: no association
# (measured right after kidnaps on the built-in worlds: 0.02-0.53; short curves that pair badly but
# whose points fit stay above) ...
SINGLE_CURVE_MAX_INLIERS = 0.25  # one observed curve that does not pair is weak evidence: it also
# needs most points clearly off the map (0.01-0.02 measured after kidnaps; 0.47 in a false alarm)
AGREEING_VIEW = 0.8  # ... unless the beams confirm ≥ 80 % of the map in view (a young map's short
# curves pair badly; after kidnaps the share was 0.0-0.55, in such false alarms 0.91-1.0)
LOST_MAX_INLIERS = 0.4  # a corrected scan whose curves paired, but only by chance: < 40 % of the
# points on the map and the map in view not confirmed (< AGREEING_VIEW) (office after a kidnap: 1-3
# chance pairs, 0.23-0.34 of the points, 0.55-0.78 agreement; no run of 3 such scans right after
# tracking in 21 000 logged steps of office, curves, twin-wings and lirmm without a kidnap)
REFUTED_VIEW = 0.3  # a rejected correction whose prediction's beams confirm < 30 % of the map in
# view (the rest goes through mapped walls) does not associate, whatever share of the points some
# wrong fit found: twin-wings, kidnapped at step 3972 into the other wing, refused every scan with
# 0.12-0.19 of 25-35 tested samples confirmed, while the refused fits kept 0.64-0.71 of the points
# on the map (too few samples for CONTRADICTED_MIN_TESTED); it was detected 25 steps later, by a
# bump ...
REFUTED_MIN_TESTED = 20  # ... judged on ≥ 20 tested map samples (2 m of wall)
REJECTED_MAX_INLIERS = 0.5  # a rejected correction with < 50 % of the points on the map: a kidnap
# (a rejection with most points on the map is the map disagreeing in part: 0.72-0.99 measured)
JUMP_RAD = 0.25  # [rad] one-step heading correction that is a kidnap: 0.31-0.83 measured when the
# localization snapped after kidnaps in twin-wings; ≤ 0.13 over four full runs without one
CONTRADICTED_VIEW = 0.7  # a scan whose beams confirm < 70 % of the map in view (the rest
# goes through mapped walls) contradicts the map: 0.50-0.68 measured in the first scans after three
# kidnaps into look-alike corridors (lirmm, office) that fitted 0.9-1.0 of the points; ...
CONTRADICTED_MIN_TESTED = 40  # ... judged on ≥ 40 tested map samples (4 m of wall; 49-128 there)
CONTRADICTED_MIN_CURVES = 2  # ... and ≥ 2 observed curves (one arc sliding along a mapped arc in
# the curves world contradicts its view without a kidnap)
LEFT_MIN_TESTED = 10  # a view with too little of the map to correct against (< 20 samples in
# view: NO_OVERLAP) counts as refuted when ≥ 10 tested samples (1 m of wall) confirm < REFUTED_VIEW
JUMP_M = 0.3  # [m] one-step position correction from tracking onto a poor fit: a kidnap sign
# (0.49 m onto 41 % of the points after an office kidnap; ≤ 0.09 m per step over nine 6000-step
# runs without one, bar one 0.37-0.43 m snap and back that kept 84-90 % of the points on the map)
UNREACHABLE_EVENTS = 3  # `parent_unreachable` events while tracking that declare a kidnap, when on
UNREACHABLE_WINDOW_STEPS = 600  # ... within 60 s (the robot tries the next ancestor in between)


class QualityLike(Protocol):
    """What the detector reads of the localization fit quality (`localization.FitQuality`)."""

    @property
    def nothing_to_match(self) -> bool: ...  # no map, no scan, or no map curve in view

    @property
    def corrected(self) -> bool: ...  # False with something to match: the view contradicts the map

    n_observed_curves: int
    n_matched_curves: int
    inlier_share: float
    map_agreement: float  # share of the map in view the beams confirm (NaN: none tested)
    map_tested: int  # map samples in view the beams confirm or contradict


def does_not_associate(q: QualityLike) -> bool:
    """True when the scan had curves and something to match against, yet nothing associated;
    or when it had no curve and its beams went through the map in view (`refutes_unseen`)."""
    if q.n_observed_curves == 0:
        return refutes_unseen(q)
    if q.nothing_to_match:
        return False
    limit = UNMATCHED_MAX_INLIERS if q.n_observed_curves > 1 else SINGLE_CURVE_MAX_INLIERS
    if q.n_matched_curves == 0 and q.inlier_share < limit:
        return not q.map_agreement >= AGREEING_VIEW  # NaN (nothing tested): no say
    if q.inlier_share < LOST_MAX_INLIERS and q.map_agreement < AGREEING_VIEW:
        return True  # the few pairs are chance ones: the beams go through the map (NaN: no say)
    if not q.corrected and q.map_tested >= REFUTED_MIN_TESTED and q.map_agreement < REFUTED_VIEW:
        return True  # the beams refute the map in view at the prediction
    rejected = not q.corrected and q.inlier_share < REJECTED_MAX_INLIERS
    return rejected and not q.map_agreement >= AGREEING_VIEW  # a rejection in an agreeing view:
    # the fit failed, not the place (twin-wings seed 2: 0.49 of the points, 0.96-0.98 agreement)


def refutes_unseen(q: QualityLike) -> bool:
    """True when a scan without curves (open space, or too few returns) has its beams go through
    most of a map in view that it should have seen: curves kidnapped at step 3378 into open space
    saw no curve for 30 scans while 93-108 map samples in view were tested, none confirmed."""
    return q.map_tested >= CONTRADICTED_MIN_TESTED and q.map_agreement < REFUTED_VIEW


def view_contradicted(q: QualityLike) -> bool:
    """True when the scan's beams go through much of the map in view: the scan fits some walls,
    but not the place the map has there. Corrected or refused: a refused fit may explain the points
    well elsewhere (office after a 1.2 m kidnap along a corridor: 0.99 of them at the true place,
    too far for a correction, with 0.02-0.04 of the map in view confirmed at the prediction)."""
    return (
        q.n_observed_curves >= CONTRADICTED_MIN_CURVES
        and q.map_tested >= CONTRADICTED_MIN_TESTED
        and q.map_agreement < CONTRADICTED_VIEW
    )


def view_left_refuted(q: QualityLike) -> bool:
    """True when a scan with curves has too little of the map in view to correct against
    (`nothing_to_match`), yet its beams go through what there is (a scan without curves is
    `refutes_unseen`'s, judged on more samples): rotunda seed 1, carried at step 600 from the end
    of a mapped corridor into a round hall, had 16, 14, 14 map samples in view, none confirmed,
    and the hall's arc was mapped at the corridor's end 17 scans later, where the next scans then
    fitted it."""
    return (
        q.nothing_to_match
        and q.n_observed_curves > 0
        and q.map_tested >= LEFT_MIN_TESTED
        and q.map_agreement < REFUTED_VIEW
    )


def tracks(q: QualityLike) -> bool:
    """True when the scan was corrected against the map and most of its points lie on it."""
    return not q.nothing_to_match and q.corrected and q.inlier_share >= TRACKING_MIN_INLIERS


class KidnapDetector:
    """Feed `update` every step; it returns True on the step a kidnap is declared.

    After a declaration it starts afresh (the pipeline begins a new map, and a second kidnap can
    happen before the first is resolved).
    """

    def __init__(
        self, confirm_scans: int = CONFIRM_SCANS, unreachable_events: int | None = None
    ) -> None:
        """`unreachable_events`: how many `parent_unreachable` events while tracking, within
        `UNREACHABLE_WINDOW_STEPS`, declare a kidnap (None: that sign is not used)."""
        if confirm_scans < 1:
            raise ValueError("confirm_scans must be at least 1")
        if unreachable_events is not None and unreachable_events < 1:
            raise ValueError("unreachable_events must be at least 1 (or None)")
        self.confirm_scans = confirm_scans
        self.unreachable_events = unreachable_events
        self.suspect_count = 0  # consecutive non-associating scans so far
        self._armed = False  # the current run of bad scans began right after a tracking scan
        self._tracking = False  # the last localized scan tracked the map
        self._agreeing = False  # ... and its beams confirmed the map in view
        self._step = 0
        self._unreachable: list[int] = []  # steps of `parent_unreachable` events while tracking

    def update(
        self,
        quality: QualityLike | None,
        parent_unreachable: bool = False,
        correction: Pose | None = None,
        unexplained_contact: bool = False,
    ) -> bool:
        """One step: `quality` of this step's localization (None when it did not run, which
        neither counts nor breaks a run of bad scans), the explorer's event, the correction
        the localization applied to the odometric prediction (`predicted.between(pose)`), and
        whether the bumpers touched something where the map shows free space."""
        self._step += 1
        if unexplained_contact:
            return self._declare()
        if (
            parent_unreachable
            and self.unreachable_events is not None
            and self._tracking
            and self._unreachable_repeated(self.unreachable_events)
        ):
            return self._declare()
        if correction is not None and self._tracking and abs(correction.theta) > JUMP_RAD:
            return self._declare()
        if quality is None:
            return False
        moved = correction is not None and math.hypot(correction.x, correction.y) > JUMP_M
        lost = does_not_associate(quality) or (moved and self._tracking and not tracks(quality))
        # a contradicted view begins a run only where the estimate stayed put: after a jump of
        # the estimate onto a good fit, the localization moved, not the robot; and only right
        # after a view that agreed: a map wrong in view is no kidnap (lirmm's drifted east half,
        # tracked at 0.99 of the points with 0.47-0.54 agreement, then one refused correction)
        contradicted = (view_contradicted(quality) or view_left_refuted(quality)) and (
            self.suspect_count > 0 or (self._agreeing and not moved)
        )
        if lost or contradicted:
            if self.suspect_count == 0:
                self._armed = self._tracking if lost else self._agreeing
            self.suspect_count += 1
            self._tracking = self._agreeing = False
            if self._armed and self.suspect_count >= self.confirm_scans:
                return self._declare()
            return False
        self.suspect_count = 0
        self._tracking = tracks(quality)
        self._agreeing = self._tracking and not quality.map_agreement < AGREEING_VIEW
        return False

    def _unreachable_repeated(self, needed: int) -> bool:
        """Record an event; True when `needed` fall within the window."""
        self._unreachable = [
            s for s in self._unreachable if self._step - s < UNREACHABLE_WINDOW_STEPS
        ] + [self._step]
        return len(self._unreachable) >= needed

    def _declare(self) -> bool:
        self.suspect_count = 0
        self._armed = False
        self._tracking = self._agreeing = False
        self._unreachable = []
        return True
