"""Where the scripted drive of issue 3 (tests/localization/test_drive.py) loses its accuracy.

The test's route, controls, seeds and map cadence, driven with the same localizer and curve map;
per seed it reports the position RMSE over both laps, the same after the loop closure at the end
(the keyframe pose graph over the map updates, as `bsplam run` closes its map), over lap 1 (the map is being built) and
lap 2 (it localizes in lap 1's map), dead reckoning's RMSE, lap 1's heading error RMS, the
heading jitter of single corrections (step-to-step differences on the straight legs / √2: the
part of a correction's error that is new each scan), and the position RMSE per leg of lap 1.

Ablations, to tell the map's drift from the localizer's own error:
- `--oracle-map`: the map is integrated at the true pose (start frame) instead of the estimate;
  the localizer still tracks from its own estimate, so what is left is its error on a right map;
- `--laser-noise F`, `--odom-noise F`: the laser's range noise and the odometry's random noise
  (α1-α4) scaled by F (0: none); the odometry's systematic errors (wheel scale, heading drift)
  are kept.

    PYTHONPATH=src .venv/bin/python benchmarks/drive_drift.py --seeds 0 1 2 3 [--oracle-map]
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import math
from pathlib import Path

import numpy as np

from bsplam.geometry.se2 import wrap_angle
from bsplam.io.worldfile import load_world
from bsplam.sim.world import World

TEST = Path(__file__).resolve().parents[1] / "tests" / "localization" / "test_drive.py"
LEG_NAMES = ("lobby S", "south corr. E", "C1 N", "north corr. W", "lobby S")


def _route():  # noqa: ANN202 - the test module
    """The test module: its route, laps, map cadence and control script are what is measured."""
    spec = importlib.util.spec_from_file_location("test_drive", TEST)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def noisy_world(laser_noise: float, odom_noise: float) -> World:
    """`lirmm` with the laser's range noise and the odometry's random noise scaled."""
    w = load_world("lirmm")
    la, od = w.laser, w.odometry
    return dataclasses.replace(
        w,
        laser=dataclasses.replace(
            la, sigma_near=la.sigma_near * laser_noise, sigma_rel=la.sigma_rel * laser_noise
        ),
        odometry=dataclasses.replace(
            od,
            alpha1=od.alpha1 * odom_noise,
            alpha2=od.alpha2 * odom_noise,
            alpha3=od.alpha3 * odom_noise,
            alpha4=od.alpha4 * odom_noise,
        ),
    )


def rmse(e: np.ndarray) -> float:
    return math.sqrt(float(np.mean(e**2)))


def summary(rows: np.ndarray, closed: np.ndarray, lap_steps: int) -> dict:
    """The figures of the module doc from one drive's per-step rows, online and loop-closed."""
    true, est, odom, v = rows[:, 0:3], rows[:, 3:6], rows[:, 6:9], rows[:, 9]
    err = np.hypot(*(est[:, :2] - true[:, :2]).T)
    dth = np.asarray(wrap_angle(est[:, 2] - true[:, 2]))
    lap1 = slice(0, lap_steps)
    straight = (v[1:] > 0) & (v[:-1] > 0)
    legs, start = [], None
    for k in range(lap_steps):  # lap 1's straight legs, in order
        if v[k] > 0 and start is None:
            start = k
        if start is not None and (k == lap_steps - 1 or v[k + 1] <= 0):
            legs.append(rmse(err[start : k + 1]))
            start = None
    return {
        "rmse": rmse(err),
        "closed": rmse(np.hypot(*(closed[:, 3:5] - true[:, :2]).T)),
        "lap1": rmse(err[lap1]),
        "lap2": rmse(err[lap_steps:]),
        "odom": rmse(np.hypot(*(odom[:, :2] - true[:, :2]).T)),
        "heading_lap1_mrad": 1e3 * rmse(dth[lap1]),
        "jitter_mrad": 1e3 * float(np.std(np.diff(dth)[straight])) / math.sqrt(2.0),
        "legs": legs,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(8)))
    ap.add_argument("--oracle-map", action="store_true", help="integrate at the true pose")
    ap.add_argument("--laser-noise", type=float, default=1.0, help="range noise scale")
    ap.add_argument("--odom-noise", type=float, default=1.0, help="odometry α1-α4 scale")
    args = ap.parse_args()
    route = _route()
    world = noisy_world(args.laser_noise, args.odom_noise)
    print(
        "seed  rmse  closed  lap1   lap2   odom  | lap-1 heading rms, jitter [mrad] | lap-1 legs: "
        + ", ".join(LEG_NAMES)
    )
    for seed in args.seeds:
        rows, _, keyframes = route.drive(world, seed, args.oracle_map)
        closed = route.loop_closed(rows, keyframes)
        s = summary(rows, closed, 1 + len(route.scripted_controls(route.WEST_LOOP)))
        legs = " ".join(f"{x:.3f}" for x in s["legs"])
        print(
            f"{seed:4d}  {s['rmse']:.3f}  {s['closed']:.3f}  {s['lap1']:.3f}  {s['lap2']:.3f}  {s['odom']:.2f}  |"
            f"  {s['heading_lap1_mrad']:5.2f}  {s['jitter_mrad']:4.2f}  |  {legs}",
            flush=True,
        )


if __name__ == "__main__":
    main()
