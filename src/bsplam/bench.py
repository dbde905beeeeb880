"""`bsplam bench`: the performance figures the issues name, as one flat dict of keys.

A benchmark is a function `(BenchOptions) -> dict[str, float | int | str]` anywhere in the
package; adding one is that function plus one line in `BENCHMARKS` ("module:function", imported
only when it runs). Timings are medians over repeats, after a warm-up (numba compiled or loaded
from its cache), on one core.
"""

from __future__ import annotations

import importlib
import statistics
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace

import numpy as np

from bsplam.geometry.se2 import Pose
from bsplam.sim.world import World

BENCHMARKS: dict[str, str] = {
    "raycast": "bsplam.bench:bench_raycast",
    "features": "bsplam.bench:bench_features",
    "localize": "bsplam.bench:bench_localize",
    "relocalize": "bsplam.bench:bench_relocalize",
    "amcl": "bsplam.bench:bench_amcl",
    "run": "bsplam.pipeline.bench_run:bench_run",
    "replay_memory": "bsplam.pipeline.bench_run:bench_replay_memory",
    "sweep": "bsplam.bench:bench_sweep",
}

BENCH_SEED = 0  # every benchmark's randomness (poses, noise) derives from this seed
RAYCAST_POSES = 200  # random free poses, one 683-beam scan each, per timed repeat
RAYCAST_REPEATS = 7  # timed repeats: the median is reported
TILES = (4, 3)  # copies of `lirmm` along x, y for the 10× walls world (12× the primitives)
RELOCALIZE_OK_M = 0.05  # [m] a relocalization putting the zone's centre this close is a recovery
TILE_GAP_M = 1.0  # [m] between copies, so that no copy's wall touches another's
AMCL_CORRIDOR_STEPS = 340  # office corridor x 2 → 14 m at AMCL_V: ~48 gated filter updates
AMCL_V = 0.35  # [m/s] the bench drive's speed, straight along the corridor's centre line
AMCL_GLOBAL_UPDATES = 10  # filter updates timed after a global start (all particles alive)
FEATURES_SCANS = 50  # simulated `lirmm` scans (random free poses) of `features_ms_per_scan`
FEATURES_REPEATS = 5  # timings of each scan


@dataclass(frozen=True)
class BenchOptions:
    """`quick`: a few repeats on a few poses (smoke test of the keys, not a measurement)."""

    quick: bool = False


def run_benchmarks(names: Iterable[str] | None = None, options: BenchOptions | None = None) -> dict:
    """Run the named benchmarks (all when None) and merge their keys into one dict."""
    opts = options or BenchOptions()
    out: dict = {}
    for name in BENCHMARKS if names is None else names:
        if name not in BENCHMARKS:
            raise KeyError(f"unknown benchmark {name!r}; known: {', '.join(BENCHMARKS)}")
        module, func = BENCHMARKS[name].split(":")
        fn: Callable[[BenchOptions], dict] = getattr(importlib.import_module(module), func)
        out.update(fn(opts))
    return out


def median_times(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Median wall time [s] of each `fn()` over `repeats` rounds; the functions take turns within
    a round, so load from other processes weighs on all of them alike."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[k].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def tile_world(world: World, nx: int, ny: int, gap: float = TILE_GAP_M) -> World:
    """`world` repeated on an nx × ny lattice (copies `gap` [m] apart); start in copy (0, 0)."""
    x0, y0, x1, y1 = world.bounds()
    segs, arcs = [], []
    for i in range(nx):
        for j in range(ny):
            dx, dy = i * (x1 - x0 + gap), j * (y1 - y0 + gap)
            segs.append(world.segments + np.array([dx, dy, dx, dy]))
            arcs.append(world.arcs + np.array([dx, dy, 0.0, 0.0, 0.0]))
    return replace(
        world,
        name=f"{world.name}-{nx}x{ny}",
        segments=np.concatenate(segs).reshape(-1, 4),
        arcs=np.concatenate(arcs).reshape(-1, 5),
    )


def bench_raycast(opts: BenchOptions) -> dict:
    """Grid caster vs brute force on `lirmm`, and the grid caster on `lirmm` tiled (≥ 10× walls).

    The same random free poses serve all three; in the tiled world each pose is moved into a
    random copy, so rays see the same walls nearby while the world holds 12× as many.
    """
    from bsplam.io.worldfile import load_world
    from bsplam.sim.freespace import free_space
    from bsplam.sim.raycast import RayCaster, cast_bruteforce

    n_poses, repeats = (20, 2) if opts.quick else (RAYCAST_POSES, RAYCAST_REPEATS)
    world = load_world("lirmm")
    tiled = tile_world(world, *TILES)
    rng = np.random.default_rng(BENCH_SEED)
    space = free_space(world)
    poses = [space.random_free_pose(rng, world.robot.radius) for _ in range(n_poses)]
    x0, y0, x1, y1 = world.bounds()
    tile = rng.integers(0, TILES, (n_poses, 2)) * np.array(
        [x1 - x0 + TILE_GAP_M, y1 - y0 + TILE_GAP_M]
    )
    tiled_poses = [Pose(p.x + d[0], p.y + d[1], p.theta) for p, d in zip(poses, tile)]
    angles = world.laser.angles
    max_range = world.laser.range_max
    n_rays = n_poses * len(angles)

    caster = RayCaster(world)
    caster_tiled = RayCaster(tiled)
    for c, p in ((caster, poses[0]), (caster_tiled, tiled_poses[0])):  # warm-up (numba)
        c.cast(p, angles, max_range)

    def grid() -> None:
        for p in poses:
            caster.cast(p, angles, max_range)

    def grid_tiled() -> None:
        for p in tiled_poses:
            caster_tiled.cast(p, angles, max_range)

    def brute() -> None:
        for p in poses:
            cast_bruteforce(world, p, angles, max_range)

    t = median_times({"grid": grid, "tiled": grid_tiled, "brute": brute}, repeats)
    rate, rate_tiled, rate_brute = (n_rays / t[k] for k in ("grid", "tiled", "brute"))
    n_walls = len(world.segments) + len(world.arcs)
    return {
        "raycast_rays_per_s": rate,
        "raycast_bruteforce_rays_per_s": rate_brute,
        "raycast_rays_per_s_10x_walls": rate_tiled,
        "raycast_speedup_vs_bruteforce": rate / rate_brute,
        "raycast_10x_walls_cost_ratio": rate / rate_tiled,  # per-ray cost, tiled / lirmm
        "raycast_walls": n_walls,
        "raycast_walls_10x": len(tiled.segments) + len(tiled.arcs),
    }


def bench_features(opts: BenchOptions) -> dict:
    """Segmentation + B-spline fitting (`extract_curves`) of one 683-beam simulated `lirmm` scan.

    FEATURES_SCANS noisy scans from random free poses, each timed FEATURES_REPEATS times; the
    median over all of them is `features_ms_per_scan`."""
    from bsplam.io.worldfile import load_world
    from bsplam.mapping.fitting import extract_curves
    from bsplam.sim.freespace import free_space
    from bsplam.sim.laser import Laser

    n_scans, repeats = (5, 2) if opts.quick else (FEATURES_SCANS, FEATURES_REPEATS)
    world = load_world("lirmm")
    rng = np.random.default_rng(BENCH_SEED)
    space = free_space(world)
    laser = Laser(world)
    poses = [space.random_free_pose(rng, world.robot.radius) for _ in range(n_scans)]
    scans = [laser.scan(p, rng) for p in poses]
    curves = [len(extract_curves(s)) for s in scans]  # warm-up (numba), and the curve count
    times = []
    for _ in range(repeats):
        for s in scans:
            t0 = time.perf_counter()
            extract_curves(s)
            times.append(time.perf_counter() - t0)
    return {
        "features_ms_per_scan": 1e3 * statistics.median(times),
        "features_curves_per_scan": float(np.mean(curves)),
    }


def bench_relocalize(opts: BenchOptions) -> dict:
    """One zone's signature matched against ≥ 1000 stored zones, and against ≥ 10 000.

    Stores: every zone of a synthetic landmark floor (`kidnap.synthetic`, 10× the floor for 10×
    the zones); queries: stored zones re-observed from a random new-map frame with the measured
    landmark noise, one landmark occluded in every other query. Timed: `SignatureStore.match`
    (code lookup, sub-sets, verification, eq. 3-5) with its indexes built; both stores take turns.
    """
    from bsplam.kidnap.matching import LANDMARK_SIGMA_M, MatchTolerance
    from bsplam.kidnap.signature import make_signature
    from bsplam.kidnap.synthetic import (
        BENCH_QUERIES,
        BENCH_ZONES,
        fill_store,
        landmark_floor,
        observe_zone,
    )

    n_zones, n_queries = (BENCH_ZONES // 10, 5) if opts.quick else (BENCH_ZONES, BENCH_QUERIES)
    rng = np.random.default_rng(BENCH_SEED)
    tol = MatchTolerance.from_noise(LANDMARK_SIGMA_M)
    runs = {}
    for key, n in (("relocalize_ms", n_zones), ("relocalize_ms_10x", 10 * n_zones)):
        floor = landmark_floor(n, rng)
        store = fill_store(floor)
        queries = []
        for q in range(n_queries):
            T = Pose(*rng.uniform(-20.0, 20.0, 2), rng.uniform(-np.pi, np.pi))
            zone = int(rng.integers(len(floor.zones)))
            seen = observe_zone(floor, zone, T, LANDMARK_SIGMA_M, rng, drop=q % 2)
            queries.append((T, make_signature(seen)))
        store.match(queries[0][1], tol)  # builds the indexes
        runs[key] = (store, queries, [], [])
    for q in range(n_queries):
        for store, queries, times, errors in runs.values():
            T, sig = queries[q]
            t0 = time.perf_counter()
            result = store.match(sig, tol)
            times.append(time.perf_counter() - t0)
            at = sig.positions.mean(axis=0)
            errors.append(
                np.inf
                if result.best is None
                else float(
                    np.hypot(*(result.best.transform.transform_points(at) - T.transform_points(at)))
                )
            )
    out = {}
    for key, (store, _, times, errors) in runs.items():
        out[key] = 1e3 * statistics.median(times)
        out[key.replace("_ms", "_stored")] = len(store)
        out[key.replace("_ms", "_recovered")] = float(
            np.mean(np.asarray(errors) <= RELOCALIZE_OK_M)
        )
    out["relocalize_10x_cost_ratio"] = out["relocalize_ms_10x"] / out["relocalize_ms"]
    return out


def bench_amcl(opts: BenchOptions) -> dict:
    """Nav2's AMCL (optional `amcl` binding; no keys without it) with its defaults on the true
    map of `office`, driving the corridor from the start: median wall time of one filter update
    while tracking (`amcl_update_ms`), filter time per 10 Hz scan with Nav2's update gating
    (`amcl_ms_per_scan`), and one update just after a global start (`amcl_update_ms_global`).
    """
    from bsplam.baselines.amcl_baseline import AmclBaseline, amcl_available, true_map
    from bsplam.io.worldfile import load_world
    from bsplam.sim.laser import Laser
    from bsplam.sim.robot import SimRobot

    if not amcl_available():
        return {}
    steps, n_global = (40, 2) if opts.quick else (AMCL_CORRIDOR_STEPS, AMCL_GLOBAL_UPDATES)
    world = load_world("office")
    rng = np.random.default_rng(BENCH_SEED)
    robot, laser = SimRobot(world, rng), Laser(world)
    drive = []
    for _ in range(steps):
        drive.append((robot.odom_pose, laser.scan(robot.true_pose, rng)))
        robot.step(AMCL_V, 0.0)
    grid = true_map(world)
    tracker = AmclBaseline(grid, rng)
    tracker.set_pose(Pose.identity())
    t0 = time.perf_counter()
    for odom, scan in drive:
        tracker.update(odom, scan)
    per_scan = (time.perf_counter() - t0) / steps
    lost = AmclBaseline(grid, rng)
    lost.start_global()
    for odom, scan in drive[: n_global * 8 : 8]:  # 8 steps = 0.28 m: one gated update each
        lost.update(odom, scan)
    return {
        "amcl_update_ms": 1e3 * statistics.median(tracker.update_seconds[1:]),
        "amcl_ms_per_scan": 1e3 * per_scan,
        "amcl_filter_updates": tracker.filter_updates,
        "amcl_update_ms_global": 1e3 * statistics.median(lost.update_seconds),
    }


SWEEP_RUNS = 8  # office runs per timed sweep: 4 per worker with 2 workers
SWEEP_STEPS = 300  # steps per run: ~5 s of work, far above a task's overhead (~0.1 s)


def bench_sweep(opts: BenchOptions) -> dict:
    """Runs per hour of `bsplam sweep` on an embedded LocalCluster of 2 workers vs 1.

    Both clusters are started, and every worker has run a short warm-up task (imports, numba
    caches), before the timed region; each timed sweep runs the same SWEEP_RUNS office runs
    (seeds 1..n, SWEEP_STEPS steps) into a fresh directory, outputs and summaries included. The
    two sweeps run 1, 2, 2, 1 workers so that a change of machine load weighs on both alike.
    `quick`: thread workers in this process, 2 runs of 10 steps, no warm-up (checks the keys only).
    """
    import os
    import tempfile
    from pathlib import Path

    from bsplam.pipeline.interrupts import sigint_ignored
    from bsplam.pipeline.sweep import (
        DASK_EXTRA,
        dask_available,
        local_cluster_options,
        make_tasks,
        run_sweep,
    )

    if not dask_available():
        return {"sweep_speedup_2_workers": f"skipped (no Dask: {DASK_EXTRA})"}
    from distributed import LocalCluster

    n_runs, steps = (2, 10) if opts.quick else (SWEEP_RUNS, SWEEP_STEPS)
    tasks = make_tasks(["office"], list(range(1, n_runs + 1)), max_steps=steps)
    warm = make_tasks(["office"], [1001, 1002], max_steps=60)  # reaches most code paths
    clusters: dict[int, LocalCluster] = {}
    times: dict[int, float] = {1: 0.0, 2: 0.0}
    try:
        with sigint_ignored():
            for n in (1, 2):
                threads = {"processes": False, "host": None} if opts.quick else {}
                clusters[n] = LocalCluster(**{**local_cluster_options(n), **threads})
        with tempfile.TemporaryDirectory(prefix="bsplam-bench-sweep-") as tmp:
            for n, cluster in clusters.items():
                if not opts.quick:
                    run_sweep(
                        warm[:n], Path(tmp) / f"warm-{n}", scheduler=cluster.scheduler_address
                    )
            for k, n in enumerate((1, 2) if opts.quick else (1, 2, 2, 1)):
                t0 = time.perf_counter()
                out = run_sweep(
                    tasks, Path(tmp) / f"timed-{k}", scheduler=clusters[n].scheduler_address
                )
                times[n] += time.perf_counter() - t0
                failed = [r for r in out.rows if r["status"] != "ok"]
                if failed:  # a failing run takes no time: the figure would mean nothing
                    raise RuntimeError(f"sweep bench: {failed[0]['command']}: {failed[0]['error']}")
    finally:
        for cluster in reversed(clusters.values()):  # the last one restores the log level
            cluster.close()
    rounds = 1 if opts.quick else 2
    per_hour = {n: 3600.0 * n_runs * rounds / t for n, t in times.items()}
    # Other busy processes (other sessions get their own CPU share) cap what 2 workers can gain:
    # the 1-minute load average at the end tells an idle-machine figure from a contended one.
    return {
        "sweep_speedup_2_workers": per_hour[2] / per_hour[1],
        "sweep_runs_per_hour_1_worker": per_hour[1],
        "sweep_runs_per_hour_2_workers": per_hour[2],
        "sweep_runs": n_runs,
        "sweep_steps_per_run": steps,
        "sweep_load_average": os.getloadavg()[0],
    }


def bench_localize(opts: BenchOptions) -> dict:
    """`localize_ms_per_scan`: one prediction + correction (`Localizer.update`) of a noisy 683-beam
    `lirmm` scan against the curve map built along a short drive from the start (a turn in the
    lobby, 3.9 m south, a turn, 2 m east along the south corridor; curves integrated every 0.5 m
    or 0.5 rad at the corrected pose). Every scan of the drive is timed again on the final map,
    from the pose the drive had before it, with freshly built observed curves as
    `extract_curves` hands them over (their control-polygon length, which the fit measures, but
    no cached spline or sampling); the feature extraction is `features_ms_per_scan`, not counted
    here.
    """
    from bsplam.geometry.curve import Curve
    from bsplam.io.worldfile import load_world
    from bsplam.localization.localizer import Localizer
    from bsplam.mapping.curvemap import CurveMap
    from bsplam.mapping.fitting import extract_curves
    from bsplam.sim.laser import Laser
    from bsplam.sim.robot import SimRobot

    world = load_world("lirmm")
    robot_ss, laser_ss = np.random.SeedSequence(BENCH_SEED).spawn(2)
    robot = SimRobot(world, np.random.default_rng(robot_ss))
    laser = Laser(world)
    laser_rng = np.random.default_rng(laser_ss)
    legs = [(0.0, -0.5, 31), (0.4, 0.0, 98), (0.0, 0.5, 31), (0.4, 0.0, 50)]  # (v, ω, steps)
    controls = [(v, w) for v, w, n in legs for _ in range(n)]
    if opts.quick:
        controls = controls[:40]
    loc, curve_map = Localizer(), CurveMap()
    odom_prev, mapped_at, records = robot.odom_pose, None, []
    for k, (v, w) in enumerate([(0.0, 0.0), *controls]):
        if k:
            robot.step(v, w)
        scan = laser.scan(robot.true_pose, laser_rng)
        delta, odom_prev = odom_prev.between(robot.odom_pose), robot.odom_pose
        observed = extract_curves(scan)
        records.append((loc.pose, delta, scan, observed))
        pose = loc.update(delta, scan, curve_map, observed).pose
        if (
            mapped_at is None
            or pose.distance_to(mapped_at) > 0.5
            or abs(pose.theta - mapped_at.theta) > 0.5
        ):
            curve_map.integrate([c.transformed(pose) for c in observed], pose[:2])
            mapped_at = pose
    loc.update(*records[-1][1:3], curve_map, records[-1][3])  # indexes the final map
    times = []
    for _ in range(1 if opts.quick else 3):
        for before, delta, scan, observed in records:
            fresh = [
                Curve.fitted(
                    c.degree,
                    c.knots,
                    c.control_points,
                    c.polygon_length,
                    c.start_is_end,
                    c.end_is_end,
                )
                for c in observed
            ]
            loc.pose = before
            t0 = time.perf_counter()
            loc.update(delta, scan, curve_map, fresh)
            times.append(time.perf_counter() - t0)
    return {
        "localize_ms_per_scan": 1e3 * statistics.median(times),
        "localize_ms_per_scan_p95": 1e3 * float(np.percentile(times, 95)),
        "localize_map_curves": len(curve_map.curves),
    }


def render_table(results: dict):  # noqa: ANN201 - rich.table.Table, imported lazily
    """The results as a two-column rich table (for the terminal)."""
    from rich.table import Table

    table = Table(title="bsplam bench")
    table.add_column("key")
    table.add_column("value", justify="right")
    for k, v in results.items():
        table.add_row(k, f"{v:,.3f}" if isinstance(v, float) else str(v))
    return table
