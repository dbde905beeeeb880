"""Kidnap detection and recovery of the whole system, measured over many kidnaps.

For each world and seed: one reference run without a kidnap (its `false_kidnap_detections`, and
its true trajectory: where the robot had been), then `--per-seed` runs with one kidnap each, at a
random step into a random place the reference run visited before that step (so into an explored
area), with a random heading, at least `MIN_JUMP_M` from where the robot was. Each kidnapped run
goes on `--post` steps after the kidnap (or to the end of the exploration).

One JSON line per run on stdout (and in `--out`/rows.jsonl), then per world: kidnaps, detected
within 3 steps, recovered, median steps to recovery, median pose / heading error just after
recovery, false merges (error > 0.3 m), false detections of the reference runs.

    PYTHONPATH=src .venv/bin/python benchmarks/kidnap_recovery.py --worlds office,twin-wings \
        --seeds 0,1 --per-seed 2
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from pathlib import Path

import numpy as np

from bsplam.geometry.se2 import Pose
from bsplam.io.worldfile import load_world
from bsplam.pipeline.run import execute_run
from bsplam.sim.world import Kidnap

WORLDS = ("lirmm", "curves", "office", "twin-wings")
MIN_JUMP_M = 3.0  # [m] a kidnap moves the robot at least this far (a short one is tracked)
CLEARANCE_M = 0.15  # [m] free margin beyond the robot's radius at the kidnap pose
MIN_PAST_STEPS = 300  # the destination was visited at least 30 s before the kidnap
STEP_RANGE = (0.2, 0.8)  # kidnap steps within this share of the reference run
DETECT_WITHIN = 3  # steps: the target
FALSE_MERGE_M = 0.3  # [m] a merge this far off is a false one


def pick_kidnap(world, gt: np.ndarray, rng: np.random.Generator) -> Kidnap:  # noqa: ANN001
    """A kidnap at a random step to a random earlier-visited pose (world frame)."""
    start = world.start
    n = len(gt)
    for _ in range(1000):
        step = int(rng.integers(int(STEP_RANGE[0] * n), int(STEP_RANGE[1] * n)))
        if step < MIN_PAST_STEPS + 1:
            continue
        t = int(rng.integers(0, step - MIN_PAST_STEPS))
        to = start.compose(Pose(gt[t, 0], gt[t, 1], float(rng.uniform(-math.pi, math.pi))))
        here = start.compose(Pose(*gt[step]))
        if here.distance_to(to) < MIN_JUMP_M:
            continue
        clear = world.distance_to_walls(np.array([[to.x, to.y]]))[0]
        if clear > world.robot.radius + CLEARANCE_M:
            return Kidnap(step, to)
    raise RuntimeError("no kidnap pose found")


def row_of(world: str, seed: int, m: dict) -> dict:
    k = m["kidnaps"][0] if m["kidnaps"] else None
    out = {
        "world": world,
        "seed": seed,
        "steps": m["steps"],
        "false_detections": m["false_kidnap_detections"],
        "exploration_complete": m["exploration_complete"],
        "ate_rmse_m": m["ate_rmse_m"],
    }
    if k is not None:
        det, rec = k["detected_step"], k["recovered_step"]
        out.update(
            kidnap_step=k["step"],
            to=k["to"],
            detect_delay=None if det is None else det - k["step"],
            recover_steps=None if rec is None else rec - k["step"],
            pose_error_m=k["pose_error_m"],
            heading_error_rad=k["heading_error_rad"],
            unresolvable=k.get("unresolvable", False),
            searches=k.get("searches", {}),
        )
    return out


def emit(rows: list[dict], log, row: dict) -> None:  # noqa: ANN001
    rows.append(row)
    print(json.dumps(row), file=log, flush=True)
    print(json.dumps(row), flush=True)


def summarize(rows: list[dict]) -> list[str]:
    head = (
        f"{'world':11s} {'kidnaps':>7s} {'det<=3':>6s} {'recov':>5s} {'med_steps':>9s} "
        f"{'med_err_m':>9s} {'max_err_m':>9s} {'med_rad':>7s} {'false_m':>7s} {'false_det':>9s}"
    )
    lines = [head]
    for w in dict.fromkeys(r["world"] for r in rows):
        ref = [r for r in rows if r["world"] == w and "kidnap_step" not in r]
        kid = [r for r in rows if r["world"] == w and "kidnap_step" in r]
        det = sum(r["detect_delay"] is not None and r["detect_delay"] <= DETECT_WITHIN for r in kid)
        rec = [r for r in kid if r["recover_steps"] is not None]
        err = [r["pose_error_m"] for r in rec if r["pose_error_m"] is not None]
        rad = [r["heading_error_rad"] for r in rec if r["heading_error_rad"] is not None]
        false_m = sum(e > FALSE_MERGE_M for e in err)
        med = statistics.median
        lines.append(
            f"{w:11s} {len(kid):7d} {det:6d} {len(rec):5d} "
            f"{med([r['recover_steps'] for r in rec]) if rec else math.nan:9.0f} "
            f"{med(err) if err else math.nan:9.3f} {max(err) if err else math.nan:9.3f} "
            f"{med(rad) if rad else math.nan:7.3f} {false_m:7d} "
            f"{sum(r['false_detections'] for r in ref):4d}/{len(ref)}"
        )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default=",".join(WORLDS))
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--per-seed", type=int, default=2, help="kidnapped runs per world and seed")
    ap.add_argument("--post", type=int, default=1500, help="steps after the kidnap")
    ap.add_argument("--ref-max-steps", type=int, default=None, help="cap the reference runs")
    ap.add_argument("--out", type=Path, default=Path("/tmp/kidnap_recovery"))
    ap.add_argument("--reuse", action="store_true", help="reuse cached reference trajectories")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    with open(args.out / "rows.jsonl", "w") as log:
        for w in args.worlds.split(","):
            world = load_world(w)
            for seed in (int(s) for s in args.seeds.split(",")):
                cache = args.out / f"ref-{w}-{seed}.npy"
                ref_dir = args.out / f"{w}-{seed}-ref"
                if args.reuse and cache.exists() and (ref_dir / "metrics.json").exists():
                    gt = np.load(cache)
                    m = json.loads((ref_dir / "metrics.json").read_text())
                else:
                    try:
                        ref = execute_run(world, seed, (), args.ref_max_steps, ref_dir)
                    except Exception as e:  # a crash is a result too: say so, go on
                        print(json.dumps({"world": w, "seed": seed, "crash": repr(e)}), flush=True)
                        continue
                    gt, m = ref.result.gt, ref.metrics
                    np.save(cache, gt)
                emit(rows, log, row_of(w, seed, m))
                rng = np.random.default_rng([seed, 7919])
                for i in range(args.per_seed):
                    k = pick_kidnap(world, gt, rng)
                    out = args.out / f"{w}-{seed}-k{i}"
                    try:
                        run = execute_run(world, seed, (k,), k.step + args.post, out)
                    except Exception as e:
                        print(json.dumps({"world": w, "seed": seed, "crash": repr(e)}), flush=True)
                        continue
                    emit(rows, log, row_of(w, seed, run.metrics))
    print("\n".join(summarize(rows)))


if __name__ == "__main__":
    main()
