"""A localization variant against the defaults over worlds × seeds: is a change better or luck?

One full `bsplam run` per world and seed (the same as `bsplam run WORLD --seed S`), with the
localizer's variant set in the worker before the run. A run is tens of thousands of closed-loop
steps, and one different correction early sends the SRT elsewhere: on one seed a change says
little. This prints each run's ATE / map error / collisions / coverage / false kidnap detections
and the mean ATE per world.

Variants (diagnosis, not options of bsplam):
- `--end-weight W`: equivalent points of an associated pair of real ends (refine.END_WEIGHT, 3);
- `--calibrate-odometry`: the online odometry scale calibration on (`LocalizerParams`).

    python benchmarks/variants.py --worlds lirmm curves office twin-wings --seeds 0 1 2 \\
        --end-weight 8
"""

from __future__ import annotations

import argparse
import dataclasses
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from bsplam.io.worldfile import load_world
from bsplam.pipeline.run import RunOptions, SplamRun, run_metrics


def one_run(world: str, seed: int, end_weight: float | None, calibrate: bool) -> dict:
    """metrics.json of one run of `world` with `seed` under the variant."""
    import bsplam.localization.localizer as localizer
    import bsplam.localization.refine as refine

    if end_weight is not None:
        refine.END_WEIGHT = localizer.END_WEIGHT = end_weight
    run = SplamRun(load_world(world), RunOptions(seed=seed))
    if calibrate:
        run.localizer.params = dataclasses.replace(run.localizer.params, calibrate_odometry=True)
    return run_metrics(run.run())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", nargs="+", default=["lirmm", "curves", "office", "twin-wings"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--end-weight", type=float, default=None)
    ap.add_argument("--calibrate-odometry", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    jobs = [(w, s) for w in a.worlds for s in a.seeds]
    with ProcessPoolExecutor(a.workers) as pool:
        futures = [pool.submit(one_run, w, s, a.end_weight, a.calibrate_odometry) for w, s in jobs]
        rows = [f.result() for f in futures]
    print(
        f"{'world':<12} {'seed':>4} {'ATE m':>7} {'map m':>7} {'coll.':>5} {'cover':>5} {'complete':>8} "
        f"{'false kidnaps':>13} {'online ATE':>10} {'online map':>10}"
    )
    for (w, s), m in zip(jobs, rows):
        print(
            f"{w:<12} {s:>4} {m['ate_rmse_m']:>7.3f} {m['map_error_m']:>7.3f} "
            f"{m['collisions']:>5} {m['coverage']:>5.3f} {m['exploration_complete']!s:>8} "
            f"{m['false_kidnap_detections']:>13} {m.get('online_ate_rmse_m', float('nan')):>10.3f} "
            f"{m.get('online_map_error_m', float('nan')):>10.3f}"
        )
    for w in a.worlds:
        ate = [m["ate_rmse_m"] for (ww, _), m in zip(jobs, rows) if ww == w]
        online = [m.get("online_ate_rmse_m", np.nan) for (ww, _), m in zip(jobs, rows) if ww == w]
        print(
            f"mean ATE {w}: {np.mean(ate):.3f} m over {len(ate)} seeds "
            f"(online, before loop closure: {np.mean(online):.3f} m)"
        )


if __name__ == "__main__":
    main()
