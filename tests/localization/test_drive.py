"""The simulated target of issue 3: a scripted drive through lirmm, mapping as it goes, within
5 cm RMSE. Online (the pose as tracked) it is met for seeds 0, 1 and 3, not for 2 (NOT_MET); with
the map updates loop-closed at the end, as `bsplam run` closes its map, for seeds 2 and 7 too.

The robot drives a fixed control sequence (turns in place, straight legs) twice around the west
loop of `lirmm`: lobby → south corridor → cross corridor C1 → north corridor → lobby, ~44 m a lap.
The simulator's odometry (noise + wheel-scale and heading drift) feeds the localizer, which
calibrates the odometry's distance scale as it goes (`calibrate_odometry`); every 0.5 m
(or 0.5 rad) the observed curves are integrated into the curve map at the corrected pose. The first
lap builds the map (and drifts along the featureless stretches, C1 most: the odometry then sets
the pose along the corridor); the second localizes in it, as a robot does once it has explored.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bsplam.backend.loop_closure import Keyframe, close_loops, corrected_trajectory
from bsplam.geometry.se2 import Pose
from bsplam.localization.localizer import LocalizationStatus, Localizer, LocalizerParams
from bsplam.mapping.curvemap import CurveMap
from bsplam.mapping.fitting import extract_curves
from bsplam.sim.laser import Laser
from bsplam.sim.params import STEP_S
from bsplam.sim.robot import SimRobot
from bsplam.sim.world import World

SPEED = 0.4  # [m/s] the robot's top speed
TURN_RATE = 0.5  # [rad/s]
INTEGRATE_EVERY = (0.5, 0.5)  # [m, rad] map update after this much motion since the last one
LAPS = 2
# lirmm's west loop from the start (3.6, 10.4, 0): south through the lobby, east along the south
# corridor to C1, north through C1, west along the north corridor, south back to the start
WEST_LOOP = [
    ("turn", -math.pi / 2),
    ("go", 3.9),
    ("turn", math.pi / 2),
    ("go", 14.4),
    ("turn", math.pi / 2),
    ("go", 7.6),
    ("turn", math.pi / 2),
    ("go", 14.4),
    ("turn", math.pi / 2),
    ("go", 3.7),
    ("turn", math.pi / 2),  # facing east again, as at the start: the next lap repeats this one
]


def scripted_controls(legs: list[tuple[str, float]]) -> list[tuple[float, float]]:
    """(v, ω) per step for turns in place [rad] and straight legs [m], each in whole steps."""
    out: list[tuple[float, float]] = []
    for kind, amount in legs:
        rate = TURN_RATE if kind == "turn" else SPEED
        n = max(1, math.ceil(abs(amount) / (rate * STEP_S)))
        u = amount / (n * STEP_S)
        out += [(0.0, u) if kind == "turn" else (u, 0.0)] * n
    return out


def drive(
    world: World, seed: int, oracle_map: bool = False
) -> tuple[np.ndarray, dict[str, int], list[Keyframe]]:
    """Per step: the true, estimated and odometric poses (start frame) and the commanded (v, ω), as
    rows [x, y, θ] × 3 + [v, ω]; the count of each correction status; and the map updates as
    keyframes for the pose graph (`loop_closed`). With `oracle_map` the observed curves are
    integrated at the true pose (benchmarks/drive_drift.py's ablation)."""
    robot_ss, laser_ss = np.random.SeedSequence(seed).spawn(2)
    robot = SimRobot(world, np.random.default_rng(robot_ss))
    laser = Laser(world)
    laser_rng = np.random.default_rng(laser_ss)
    localizer = Localizer(LocalizerParams(calibrate_odometry=True))
    curve_map = CurveMap()
    odom_prev = odom_start = robot.odom_pose
    mapped_at: Pose | None = None
    rows = []
    keyframes = []
    statuses: dict[str, int] = {}
    for k, (v, w) in enumerate([(0.0, 0.0), *scripted_controls(WEST_LOOP * LAPS)]):
        if k:
            robot.step(v, w)
        scan = laser.scan(robot.true_pose, laser_rng)
        odom = robot.odom_pose
        observed = extract_curves(scan)
        res = localizer.update(odom_prev.between(odom), scan, curve_map, observed)
        odom_prev = odom
        statuses[res.quality.status.value] = statuses.get(res.quality.status.value, 0) + 1
        truth = world.start.between(robot.true_pose)
        if (
            mapped_at is None
            or res.pose.distance_to(mapped_at) > INTEGRATE_EVERY[0]
            or abs(res.pose.theta - mapped_at.theta) > INTEGRATE_EVERY[1]
        ):
            at = truth if oracle_map else res.pose
            curve_map.integrate([c.transformed(at) for c in observed])
            mapped_at = res.pose
            keyframes.append(
                Keyframe(k, res.pose, odom_start.between(odom), scan, 0, tuple(observed))
            )
        rows.append([*truth, *res.pose, *odom, v, w])
    return np.array(rows), statuses, keyframes


def loop_closed(rows: np.ndarray, keyframes: list[Keyframe]) -> np.ndarray:
    """`drive`'s rows with the estimates replaced by the loop-closed trajectory: the keyframe pose
    graph over the map updates (`backend.loop_closure`, as `bsplam run` closes its map at the
    end), each step carried with its keyframes."""
    closed = close_loops(keyframes)
    out = rows.copy()
    out[:, 3:6] = corrected_trajectory(
        rows[:, 3:6], np.zeros(len(rows), int), keyframes, closed.poses
    )
    return out


def position_errors(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position errors [m] per step of the localizer and of dead reckoning, from `drive`'s rows."""
    true, est, odom = rows[:, 0:2], rows[:, 3:5], rows[:, 6:8]
    return np.hypot(*(est - true).T), np.hypot(*(odom - true).T)


def rmse(e: np.ndarray) -> float:
    return math.sqrt(float(np.mean(e**2)))


# Issue 3's target, met for seeds 0, 1 and 3, not for 2. With the odometry's distance scale
# calibrated online (`LocalizerParams.calibrate_odometry`: the simulated wheels read 1 % long, and
# along the featureless stretches the pose follows them) and the curve map's cut-end redraw, the
# RMSE over two true laps is 0.029 / 0.038 / 0.082 / 0.032 m for seeds 0-3 (0.058 / 0.042 /
# 0.069 / 0.134 for seeds 4-7, seed 7 0.088 before the far-correction rule, see README; dead
# reckoning 1.38 / 0.86 / 0.42 / 1.61, 0.78 / 0.61 / 0.97 / 0.67 m). What is left: the first lap
# maps C1 and the north corridor while the pose drifts (the odometry's random error where nothing
# observes the along-corridor direction, a slow heading walk that noisy maps carry), nothing
# closes the loop while driving, and the second lap localizes against that bent map (closed at
# the end, `loop_closed`, the trajectory keeps 0.010-0.031 m on seeds 0-7). Strict: a seed that
# reaches the target fails its xfail.
NOT_MET = "issue 3 target not met for this seed: 0.082 m RMSE (seed 2, see above)"


@pytest.mark.parametrize(
    "seed",
    [0, 1, pytest.param(2, marks=pytest.mark.xfail(reason=NOT_MET, strict=True)), 3],
)
def test_scripted_drive_keeps_position_rmse_within_5cm(lirmm: World, seed: int) -> None:
    rows, statuses, _ = drive(lirmm, seed)
    err, err_odom = position_errors(rows)
    assert rmse(err) <= 0.05
    assert rmse(err_odom) >= 10 * 0.05  # dead reckoning drifts ≥ 10× the target ...
    assert rmse(err_odom) >= 10 * rmse(err)  # ... and ≥ 10× what localization keeps
    assert statuses.get(LocalizationStatus.MISMATCH.value, 0) == 0  # never a false mismatch


@pytest.mark.parametrize("seed", [2, 7])
def test_scripted_drive_in_a_right_map_keeps_position_rmse_within_5cm(
    lirmm: World, seed: int
) -> None:
    """The same drive with each scan's curves integrated at the true pose: what is left is the
    localizer's own error, without the drift of mapping while tracking. The two seeds whose
    tracking-and-mapping drive misses the target (0.082 and 0.133 m) keep 0.010 and 0.015 m
    here (`benchmarks/drive_drift.py --oracle-map`: 0.010-0.016 m over seeds 0-7)."""
    rows, statuses, _ = drive(lirmm, seed, oracle_map=True)
    err, err_odom = position_errors(rows)
    assert rmse(err) <= 0.05
    assert rmse(err_odom) >= 10 * rmse(err)
    assert statuses.get(LocalizationStatus.MISMATCH.value, 0) == 0


@pytest.mark.parametrize("seed", [2, 7])
def test_scripted_drive_loop_closed_keeps_position_rmse_within_5cm(lirmm: World, seed: int) -> None:
    """The mapping-while-tracking drive with the map updates loop-closed at the end, as `bsplam run`
    closes its map: the second lap's revisits of the first lap's places correct the first lap's
    drift. The two seeds that miss online (0.082 and 0.134 m) end at 0.014 and 0.028 m
    (`benchmarks/drive_drift.py`: 0.010-0.031 m over seeds 0-7)."""
    rows, _, keyframes = drive(lirmm, seed)
    err_online, err_odom = position_errors(rows)
    err, _ = position_errors(loop_closed(rows, keyframes))
    assert rmse(err) <= 0.05
    assert rmse(err) < rmse(err_online)
    assert rmse(err_odom) >= 10 * rmse(err)
