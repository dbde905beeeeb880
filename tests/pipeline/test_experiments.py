"""The experiments' verdicts (targets met or missed, won or lost) and a real fig5 on a small world."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from bsplam.geometry.se2 import Pose
from bsplam.io.worldfile import load_world
from bsplam.pipeline.experiments import (
    KIDNAP_MIN_AGE_STEPS,
    KIDNAP_TARGET_CLEARANCE_M,
    ExperimentOptions,
    exploration_verdict,
    fig5,
    fig5_verdict,
    kidnap_plan,
    kidnap_verdict,
    online_estimate,
    speed_verdict,
    write_results,
)

TWO_ROOMS = Path(__file__).parents[1] / "data" / "worlds" / "two_rooms.yaml"


def _fig5_rows(ate_odo: float, ate: float, map_err: float, coll: int, cov: float, done: bool):
    """Rows of both modes; the localized run's own dead reckoning is 2 × the odometry-only ATE."""
    return [
        ["w", "odometry only", ate_odo, ate_odo, 0.2, 3, cov, done, 100],
        ["w", "B-spline localization", ate, 2 * ate_odo, map_err, coll, cov, done, 100],
    ]


def test_fig5_verdict_all_met():
    (line,) = fig5_verdict(_fig5_rows(1.0, 0.05, 0.02, 0, 0.95, True))
    assert "all met" in line and "0.050 ×" in line


@pytest.mark.parametrize(
    ("rows", "missed"),
    [
        (_fig5_rows(1.0, 0.2, 0.02, 0, 0.95, True), "ATE 0.200 m"),
        (_fig5_rows(0.15, 0.09, 0.02, 0, 0.95, True), "ATE 0.090 m"),  # > 0.25 × dead reckoning
        (_fig5_rows(1.0, 0.05, 0.08, 0, 0.95, True), "map error 0.080 m"),
        (_fig5_rows(1.0, 0.05, 0.02, 2, 0.95, True), "2 collisions"),
        (_fig5_rows(1.0, 0.05, 0.02, 0, 0.85, True), "coverage 0.850"),
        (_fig5_rows(1.0, 0.05, 0.02, 0, 0.95, False), "not complete"),
    ],
)
def test_fig5_verdict_names_what_is_missed(rows, missed):
    (line,) = fig5_verdict(rows)
    assert "missed:" in line and missed in line


def test_kidnap_verdict_says_lost_when_amcl_recovers_more_or_faster():
    ours = {"success_rate": 0.5, "median_recovery_steps": 40, "median_pose_error_m": 0.02}
    amcl = {"success_rate": 0.8, "median_recovery_steps": 20, "median_pose_error_m": 0.05}
    (line,) = kidnap_verdict({"bsplam": ours, "amcl": amcl})
    assert "LOWER" in line and "LONGER" in line
    (line,) = kidnap_verdict({"bsplam": amcl, "amcl": ours})
    assert "not lower" in line and "not longer" in line
    (line,) = kidnap_verdict({"bsplam": ours})
    assert "not run" in line


def test_exploration_verdict_ratio_of_paths():
    rows = [
        ["w", "srt", 10, 30.0, 20, 60.0],
        ["w", "frontier", 5, 15.0, None, None],
    ]
    (line,) = exploration_verdict(rows)
    assert "2.00 ×" in line and "frontier – m" in line


def test_speed_verdict_bounds():
    assert speed_verdict("step_ms_p50", 4.9) == "met"
    assert speed_verdict("step_ms_p50", 5.1) == "MISSED"
    assert speed_verdict("sweep_speedup_2_workers", 1.8) == "met"
    assert speed_verdict("sweep_speedup_2_workers", 1.2) == "MISSED"
    assert speed_verdict("raycast_walls", 115) == ""


def test_kidnap_plan_targets_an_explored_pose_clear_of_walls():
    """The kidnap target is a true pose visited ≥ KIDNAP_MIN_AGE_STEPS before the kidnap step
    (start frame → world frame by the start pose), clear of walls, ≥ 1 m from the robot."""
    world = load_world(TWO_ROOMS)
    t = np.linspace(0.0, 1.0, 800)
    gt = np.column_stack([0.2 + 7.0 * t, 0.1 * np.sin(6 * t), np.zeros_like(t)])  # start frame
    rng = np.random.default_rng(3)
    for _ in range(20):
        step, to = kidnap_plan(gt, world.start, world, rng)
        visited = np.array(
            [world.start.compose(Pose(*g)) for g in gt[: step - KIDNAP_MIN_AGE_STEPS]]
        )
        d = np.hypot(visited[:, 0] - to.x, visited[:, 1] - to.y)
        assert d.min() < 1e-9
        assert world.distance_to_walls(np.array([[to.x, to.y]]))[0] >= KIDNAP_TARGET_CLEARANCE_M
        here = world.start.compose(Pose(*gt[step]))
        assert math.hypot(here.x - to.x, here.y - to.y) >= 1.0


def test_fig5_on_a_small_world(tmp_path):
    """Both modes run on the same seed; the localized run beats dead reckoning on its ATE; the
    figure is written and the report's rows say what the metrics say."""
    opts = ExperimentOptions(
        worlds=(str(TWO_ROOMS),),
        workers=1,
        figures_dir=tmp_path / "figures",
        runs_dir=tmp_path / "runs",
    )
    rep = fig5(opts)
    odo, loc = rep.rows
    assert odo[1] == "odometry only" and loc[1] == "B-spline localization"
    assert loc[2] < odo[2]
    metrics = json.loads(
        (tmp_path / "runs" / "fig5" / "two_rooms-localized" / "metrics.json").read_text()
    )
    assert loc[2] == metrics["ate_rmse_m"] and loc[3] == metrics["odometry_ate_rmse_m"]
    assert loc[4] == metrics["map_error_m"]
    assert rep.figures[0].exists() and rep.figures[0].stat().st_size > 10_000
    assert "two_rooms" in rep.markdown(tmp_path)


def test_online_estimate_hides_the_steps_between_detection_and_merge():
    est = np.arange(30, dtype=float).reshape(10, 3)
    online = online_estimate(est, {"step": 2, "detected_step": 3, "recovered_step": 6})
    assert np.isnan(online[3:6]).all()
    assert np.array_equal(online[:3], est[:3]) and np.array_equal(online[6:], est[6:])
    never = online_estimate(est, {"step": 2, "detected_step": 4, "recovered_step": None})
    assert np.isnan(never[4:]).all() and np.array_equal(never[:4], est[:4])
    undetected = online_estimate(est, {"step": 2, "detected_step": None, "recovered_step": None})
    assert np.array_equal(undetected, est)


def test_results_header_names_the_numeric_library_versions(tmp_path):
    """RESULTS.md names numpy's and scipy's versions: a full run's step count depends on them."""
    from importlib.metadata import version

    path = tmp_path / "RESULTS.md"
    write_results([], path, tmp_path, ExperimentOptions(trials=2))
    head = path.read_text().splitlines()[2]
    assert "--trials 2" in head
    assert f"numpy {version('numpy')}" in head and f"scipy {version('scipy')}" in head
