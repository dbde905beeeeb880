"""Where a run's pose and map errors come from: one `bsplam run`, instrumented, step by step.

Runs the very `SplamRun` of `bsplam run` (same seed, same metrics.json figures) and records at each
step the true and estimated pose (start frame), the localization status, how many pose directions
the scan observed (`observable_dims`) and the weakest eigenvalue, and at each map update the map
error (mean distance to the true walls [m], `map_error_m`'s definition) of every curve the update
created, extended or merged, before and after. Reported:

- the pose error per window of steps, with where the robot was, how often only two directions were
  observable (a corridor: the pose follows the odometry along it) and how often a correction was
  refused, and the travelled distance of truth, estimate and odometry over each window;
- the final map's error by 5 m × 3 m cell of the world, the heaviest first;
- the final map's error split into what curves had when laid down (created, or extended past
  their ends) and what later updates changed of the parts already there, each by whether the
  pose was within `POSE_OK_M` of the truth at the update.

    PYTHONPATH=src .venv/bin/python benchmarks/error_sources.py lirmm --seed 0 [--window 250]
"""

from __future__ import annotations

import argparse
import math
from collections import Counter

import numpy as np

from bsplam.geometry.curve import Curve
from bsplam.io.worldfile import load_world
from bsplam.pipeline.run import RunOptions, SplamRun, run_metrics
from bsplam.sim.world import World

SAMPLE_SPACING_M = 0.05  # [m] curve samples for the map error (map_error_m's spacing)
POSE_OK_M = 0.08  # [m] a map update at a pose this close to the truth counts as well localized
CELL_M = (5.0, 3.0)  # [m] cells of the map error table


def curve_error(curve: Curve, world: World) -> tuple[float, int]:
    """Mean distance [m] of the curve's samples (start frame) to the true walls, and their count."""
    pts = world.start.transform_points(curve.sample(SAMPLE_SPACING_M))
    return float(np.mean(world.distance_to_walls(pts))), len(pts)


class InstrumentedRun(SplamRun):
    """`SplamRun` that records each step's errors and each map update's effect on the curves."""

    def __init__(self, world: World, options: RunOptions) -> None:
        super().__init__(world, options)
        self.steps: list[dict] = []
        self.updates: list[dict] = []

    def _explore(self, pose, scan, observed, quality):  # noqa: ANN001, ANN202
        before = {cid: self.curve_map.curve(cid) for cid in self.curve_map.ids}
        n_keys = len(self.keyframes)
        decision = super()._explore(pose, scan, observed, quality)
        true = self.world.start.between(self.robot.true_pose)
        pose_error = math.hypot(pose.x - true.x, pose.y - true.y)
        if len(self.keyframes) > n_keys:
            changed = {}
            for cid in self.curve_map.ids:
                new = self.curve_map.curve(cid)
                old = before.get(cid)
                if old is not new:
                    changed[cid] = (
                        None if old is None else curve_error(old, self.world),
                        curve_error(new, self.world),
                    )
            ids = set(self.curve_map.ids)
            gone = [curve_error(c, self.world) for cid, c in before.items() if cid not in ids]
            self.updates.append({"pose_error": pose_error, "changed": changed, "removed": gone})
        self.steps.append(
            {
                "true": true.as_array(),
                "est": pose.as_array(),
                "odom": self.robot.odom_pose.as_array(),
                "status": None if quality is None else quality.status.value,
                "dims": -1 if quality is None else quality.observable_dims,
                "weakest": math.nan if quality is None else quality.min_eigenvalue,
            }
        )
        return decision


def path_length(xy: np.ndarray) -> float:
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))


def report_steps(run: InstrumentedRun, window: int) -> None:
    true = np.array([s["true"] for s in run.steps])
    est = np.array([s["est"] for s in run.steps])
    odom = np.array([s["odom"] for s in run.steps])
    err = np.hypot(*(est[:, :2] - true[:, :2]).T)
    heading = np.array([math.remainder(a, 2 * math.pi) for a in est[:, 2] - true[:, 2]])
    start = run.world.start
    print(
        "steps       pose error [m]   heading err [rad]   world x, y [m]  2-dim  refused"
        "  weakest eig (median)  path true / est / odom [m]"
    )
    for k in range(0, len(run.steps), window):
        w = slice(k, min(k + window, len(run.steps)))
        last = w.stop - 1
        status = Counter(s["status"] for s in run.steps[w])
        dims = [s["dims"] for s in run.steps[w]]
        weakest = np.nanmedian([s["weakest"] for s in run.steps[w]])
        wx, wy = start.transform_points(true[k : k + 1, :2])[0]
        print(
            f"{k:5d}-{last:5d}  {err[k]:.3f} -> {err[last]:.3f}   {heading[k]:+.4f} -> "
            f"{heading[last]:+.4f}   {wx:5.1f}, {wy:5.1f}   {dims.count(2):4d}   "
            f"{status['mismatch'] + status['no_overlap']:4d}     {weakest:10.2f}        "
            f"{path_length(true[w, :2]):.2f} / {path_length(est[w, :2]):.2f} / "
            f"{path_length(odom[w, :2]):.2f}"
        )


def report_map(run: InstrumentedRun, curves: list[Curve]) -> None:
    world = run.world
    cells: dict[tuple[float, float], list[float]] = {}
    every = []
    for c in curves:
        pts = world.start.transform_points(c.sample(SAMPLE_SPACING_M))
        d = world.distance_to_walls(pts)
        every.append(d)
        for (x, y), di in zip(pts, d):
            key = (CELL_M[0] * math.floor(x / CELL_M[0]), CELL_M[1] * math.floor(y / CELL_M[1]))
            cells.setdefault(key, []).append(float(di))
    d = np.concatenate(every)
    total = float(d.sum())
    print(f"\nmap error {d.mean():.4f} m over {len(d)} samples; share of samples > 0.05 / 0.1 m:")
    print(
        f"  {np.mean(d > 0.05):.2f} / {np.mean(d > 0.1):.2f} (they carry {d[d > 0.1].sum() / total:.2f} of the error)"
    )
    print("cell (world x, y) [m]   mean error [m]  samples  share of the error")
    for key in sorted(cells, key=lambda k: -sum(cells[k]))[:12]:
        v = np.array(cells[key])
        print(
            f"  {key[0]:4.0f}, {key[1]:4.0f}            {v.mean():.3f}      {len(v):5d}    {v.sum() / total:.3f}"
        )
    laid = {True: 0.0, False: 0.0}  # error of the wall laid down (created or extended)
    moved = {True: 0.0, False: 0.0}  # error change of the parts already mapped
    merged = 0.0
    for u in run.updates:
        ok = u["pose_error"] <= POSE_OK_M
        for old, (e, n) in u["changed"].values():
            if old is None:
                laid[ok] += e * n
            else:
                moved[ok] += (e - old[0]) * old[1]
                laid[ok] += e * (n - old[1])
        merged -= sum(e * n for e, n in u["removed"])
    print(
        f"error sum {total:.1f} (sample-metres): laid down at a pose within {POSE_OK_M} m "
        f"{laid[True]:.1f}, beyond {laid[False]:.1f}; parts already mapped moved by updates at "
        f"a pose within {moved[True]:+.1f}, beyond {moved[False]:+.1f}; curves merged away "
        f"{merged:+.1f}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("world")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=30_000)
    ap.add_argument("--window", type=int, default=250, help="steps per row of the step table")
    args = ap.parse_args()
    world = load_world(args.world)
    run = InstrumentedRun(world, RunOptions(seed=args.seed, max_steps=args.max_steps))
    result = run.run()
    m = run_metrics(result)
    print(
        f"{args.world} seed {args.seed}: {m['steps']} steps, ATE {m['ate_rmse_m']:.3f} m, "
        f"map error {m['map_error_m']:.3f} m"
    )
    report_steps(run, args.window)
    report_map(run, list(result.curves))


if __name__ == "__main__":
    main()
