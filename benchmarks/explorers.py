"""SRT against the frontier explorer on the built-in worlds, same worlds and seeds, true pose.

Each run drives the simulated robot with the explorer's (v, ω), giving it the true pose in the
start frame (the pipeline's map frame) as the estimate, this step's noisy scan and the bumper,
until the explorer says done or stuck (or `--max-steps`). Coverage is the CONTRACT's: the
fraction of the world's free 0.05 m cells crossed by the true beams so far. Reported per world,
explorer and seed: steps and path length to the end, steps and metres to 90 % and 95 % coverage
(— if never reached), final coverage, bumps, tree size (SRT nodes; for the frontier explorer the
goals reached or given up), the explorer's CPU time per step (process time, so other jobs on a
shared machine weigh less) as median / mean, and the number of scans it offered for the curve
map (`integrate_scan`).

    .venv/bin/python benchmarks/explorers.py [--worlds lirmm,office,curves,twin-wings]
        [--explorers srt,frontier] [--seeds 0] [--max-steps 30000]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np

from bsplam.io.worldfile import load_world
from bsplam.pipeline.run import make_explorer as pipeline_explorer
from bsplam.sim.freespace import free_space
from bsplam.sim.laser import Laser
from bsplam.sim.robot import SimRobot
from bsplam.sim.world import World

DEFAULT_MAX_STEPS = 30_000  # the pipeline's cap (50 simulated minutes)
MILESTONES = (0.90, 0.95)  # coverage fractions whose first step and metres are reported


@dataclass
class Result:
    world: str
    explorer: str
    seed: int
    steps: int
    path_m: float
    to_cov: dict[float, tuple[int, float] | None]  # milestone → (steps, metres) or None
    coverage: float
    done: bool
    stuck: bool
    bumps: int
    tree: int
    integrations: int
    ms_p50: float
    ms_mean: float


def make_explorer(kind: str, world: World, rng: np.random.Generator):  # noqa: ANN201
    """The pipeline's explorer of that kind (the SRT's parameters fitted to the world's laser)."""
    if kind not in ("srt", "frontier"):
        raise SystemExit(f"unknown explorer {kind!r}: expected srt or frontier")
    return pipeline_explorer(kind, world, rng)


def run(world: World, kind: str, seed: int, max_steps: int) -> Result:
    """One exploration; the seed's child streams feed the robot, the laser and the explorer."""
    robot_ss, laser_ss, explore_ss = np.random.SeedSequence(seed).spawn(3)
    robot = SimRobot(world, np.random.default_rng(robot_ss))
    laser, laser_rng = Laser(world), np.random.default_rng(laser_ss)
    explorer = make_explorer(kind, world, np.random.default_rng(explore_ss))
    space = free_space(world)
    covered = space.new_coverage()
    angles = laser.params.angles
    path, bumps, bumped, integrations = 0.0, 0, False, 0
    to_cov: dict[float, tuple[int, float] | None] = dict.fromkeys(MILESTONES)
    cpu_ms, coverage, decision = [], 0.0, None
    for step in range(max_steps):
        true = robot.true_pose
        ranges = laser.true_ranges(true)
        ends = true.transform_points(
            np.column_stack([ranges * np.cos(angles), ranges * np.sin(angles)])
        )
        space.mark_beams(covered, np.array([true.x, true.y]), ends)
        coverage = space.coverage(covered)
        for m in MILESTONES:
            if to_cov[m] is None and coverage >= m:
                to_cov[m] = (step, path)
        scan = laser.noisy_scan(ranges, laser_rng)
        t0 = time.process_time()
        decision = explorer.step(world.start.between(true), scan, bumped)
        cpu_ms.append(1e3 * (time.process_time() - t0))
        integrations += decision.integrate_scan
        if decision.done or decision.stuck:
            break
        res = robot.step(decision.v, decision.w)
        bumped = res.bumped
        bumps += res.bumped
        path += res.travelled_m
    tree = len(explorer.tree) if kind == "srt" else len(explorer.goals)
    return Result(
        world.name, kind, seed, len(cpu_ms), path, to_cov, coverage,
        bool(decision and decision.done), bool(decision and decision.stuck), bumps, tree,
        integrations, float(np.median(cpu_ms)), float(np.mean(cpu_ms)),
    )  # fmt: skip


def table(results: list[Result]) -> str:
    head = (
        f"{'world':11s} {'explorer':8s} {'seed':>4s} {'end':>5s} {'steps':>6s} {'path m':>7s}"
        f" {'→90% st':>8s} {'m':>6s} {'→95% st':>8s} {'m':>6s} {'cover':>6s} {'bumps':>5s}"
        f" {'tree':>5s} {'integ':>5s} {'ms p50':>6s} {'mean':>6s}"
    )
    lines = [head, "-" * len(head)]
    for r in results:
        end = "done" if r.done else "stuck" if r.stuck else "max"
        cells = []
        for m in MILESTONES:
            hit = r.to_cov[m]
            cells += [f"{hit[0]:8d}", f"{hit[1]:6.1f}"] if hit else [f"{'—':>8s}", f"{'—':>6s}"]
        lines.append(
            f"{r.world:11s} {r.explorer:8s} {r.seed:4d} {end:>5s} {r.steps:6d} {r.path_m:7.1f} "
            + " ".join(cells)
            + f" {r.coverage:6.3f} {r.bumps:5d} {r.tree:5d} {r.integrations:5d}"
            f" {r.ms_p50:6.2f} {r.ms_mean:6.2f}"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="lirmm,office,curves,twin-wings")
    ap.add_argument("--explorers", default="srt,frontier")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds")
    ap.add_argument("--max-steps", type=int, default=DEFAULT_MAX_STEPS)
    args = ap.parse_args()
    results = []
    for name in args.worlds.split(","):
        world = load_world(name)
        for seed in (int(s) for s in args.seeds.split(",")):
            for kind in args.explorers.split(","):
                results.append(run(world, kind, seed, args.max_steps))
                print(table(results[-1:]).splitlines()[-1], flush=True)
    print()
    print(table(results))


if __name__ == "__main__":
    main()
