"""The online odometry scale: converges to the true scale from corrected motion, ignores turns,
jumps and poses set from outside."""

from __future__ import annotations

import numpy as np
import pytest

from bsplam.geometry.se2 import Pose
from bsplam.localization.odometry_calibration import MAX_SCALE_ERROR, OdometryScale


def drive_straight(est: OdometryScale, true_scale: float, steps: int, seed: int) -> None:
    """Odometry reading `1 / true_scale` × the true 4 cm steps plus noise, the corrected pose
    following the truth to within 5 mm."""
    rng = np.random.default_rng(seed)
    true, corrected = Pose(0.0, 0.0, 0.3), Pose(0.0, 0.0, 0.3)
    for _ in range(steps):
        u = Pose(0.04 / true_scale + rng.normal(0.0, 0.003), rng.normal(0.0, 0.0005), 0.0)
        predicted = corrected.compose(est.apply(u))
        true = true.compose(Pose(0.04, 0.0, 0.0))
        after = Pose(true.x + rng.normal(0.0, 0.005), true.y + rng.normal(0.0, 0.005), true.theta)
        est.observe(u, corrected, after, predicted)
        corrected = after


@pytest.mark.parametrize("true_scale", [0.97, 0.99, 1.0, 1.02])
def test_scale_converges_to_the_true_scale(true_scale: float) -> None:
    est = OdometryScale()
    drive_straight(est, true_scale, 2000, seed=1)  # 80 m
    assert est.scale == pytest.approx(true_scale, abs=0.002)


def test_scale_starts_at_one_and_stays_bounded() -> None:
    est = OdometryScale()
    assert est.scale == 1.0
    assert est.apply(Pose(0.1, 0.02, 0.3)) == Pose(0.1, 0.02, 0.3)
    drive_straight(est, 0.5, 500, seed=2)
    assert est.scale == pytest.approx(1.0 - MAX_SCALE_ERROR)


def test_turns_in_place_and_jumps_are_no_evidence() -> None:
    est = OdometryScale()
    start = Pose(1.0, 2.0, 0.0)
    turn = Pose(0.002, -0.001, 0.05)  # a turn in place reads millimetres of translation noise
    est.observe(turn, start, Pose(1.0, 2.0, 0.05), start.compose(turn))
    step = Pose(0.04, 0.0, 0.0)
    jumped = Pose(1.2, 2.0, 0.0)  # 16 cm past the prediction: a re-association, not a scale
    est.observe(step, start, jumped, start.compose(step))
    assert (est.moved, est.read) == (0.0, 0.0)
