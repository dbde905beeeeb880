"""`bsplam experiment NAME`: the paper's experiments re-run with numbers, and the comparisons.

Each experiment is a function `(ExperimentOptions) -> Report` with fixed seeds: a table (rows of
plain values), figures written under `figures_dir`, and the command that reproduces it. `all`
runs every experiment and writes docs/RESULTS.md. Runs that do not depend on each other go to a
process pool of `workers` processes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bsplam.geometry.se2 import Pose

BUILTIN_WORLDS = ("lirmm", "curves", "office", "twin-wings")
KIDNAP_WINDOW = (0.3, 0.7)  # kidnap steps drawn in this fraction of the unkidnapped run
KIDNAP_MIN_AGE_STEPS = 150  # the kidnap target is a true pose visited ≥ this many steps before
KIDNAP_TARGET_CLEARANCE_M = 0.45  # and this far from every wall
POST_KIDNAP_STEPS = 600  # steps scored after a kidnap (60 s), for every system alike
PUBLISHED_INTEL = (  # Kümmerle et al. 2009 (mean ± std m), Hess et al. 2016
    ("scan matching (Kümmerle et al. 2009)", 0.220, 0.296),
    ("RBPF, GMapping 50 particles (Kümmerle et al. 2009)", 0.070, 0.083),
    ("graph mapping (Kümmerle et al. 2009)", 0.031, 0.026),
    ("Cartographer (Hess et al. 2016)", 0.0229, 0.0239),
)


@dataclass(frozen=True)
class ExperimentOptions:
    """`worlds`: the worlds to run; `trials`: kidnaps per world; `seed`: the base seed."""

    worlds: tuple[str, ...] = BUILTIN_WORLDS
    trials: int = 5
    seed: int = 0
    workers: int = 2
    figures_dir: Path = Path("docs/figures")
    runs_dir: Path = Path("runs/experiments")
    data_dir: Path = Path("../shared/data")


@dataclass
class Report:
    """One experiment's outcome: a titled table, notes, figures and the reproducing command."""

    name: str
    title: str
    command: str
    columns: list[str]
    rows: list[list]
    notes: list[str] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    json: dict = field(default_factory=dict)

    def markdown(self, figure_root: Path | None = None) -> str:
        head = f"## {self.title}\n\nReproduce: `{self.command}`\n\n"
        table = "| " + " | ".join(self.columns) + " |\n|" + "---|" * len(self.columns) + "\n"
        for r in self.rows:
            table += "| " + " | ".join(format_cell(v) for v in r) + " |\n"
        notes = "".join(f"\n{n}\n" for n in self.notes)
        figs = ""
        for f in self.figures:
            rel = f.relative_to(figure_root) if figure_root else f
            figs += f"\n![{f.stem}]({rel.as_posix()})\n"
        return head + table + notes + figs


def format_cell(v: object) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        return f"{v:.3f}" if abs(v) < 100 else f"{v:.0f}"
    return str(v)


# --------------------------------------------------------------------------- run in a worker
def _run(args: dict) -> dict:
    """One `execute_run` in a worker process; returns the metrics plus what experiments need."""
    from bsplam.pipeline.run import execute_run

    o = execute_run(
        args["world"],
        seed=args["seed"],
        kidnaps=tuple(args.get("kidnaps", ())),
        max_steps=args.get("max_steps"),
        out_dir=Path(args["out"]),
        odometry_only=args.get("odometry_only", False),
        explorer=args.get("explorer", "srt"),
        record_scans=args.get("record", False),
    )
    r = o.result
    online = r.est if r.online_est is None else r.online_est  # what the robot knew at each step
    out = {"metrics": o.metrics, "gt": r.gt, "est": r.est, "online_est": online,
           "coverage_curve": r.coverage_curve}  # fmt: skip
    if args.get("keep_result"):
        out["result"] = r
    if args.get("amcl"):
        out["amcl"] = _amcl_trials(r, args["amcl_seed"])
    return out


def _pool_map(fn: Callable[[dict], dict], jobs: list[dict], workers: int) -> list[dict]:
    if workers <= 1 or len(jobs) <= 1:
        return [fn(j) for j in jobs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(fn, jobs))


# --------------------------------------------------------------------------- fig5
def fig5(opts: ExperimentOptions) -> Report:
    """The paper's Fig. 5: odometry only vs localized, same seed, on every world."""
    from bsplam.io.run_figures import write_compare_figure

    jobs = [
        {"world": w, "seed": opts.seed, "odometry_only": odo, "keep_result": True,
         "out": str(opts.runs_dir / "fig5" / f"{Path(w).stem}-{'odometry' if odo else 'localized'}")}
        for w in opts.worlds
        for odo in (True, False)
    ]  # fmt: skip
    res = _pool_map(_run, jobs, opts.workers)
    rows, figures = [], []
    for i, w in enumerate(opts.worlds):
        odo, loc = res[2 * i], res[2 * i + 1]
        for label, r in (("odometry only", odo), ("B-spline localization", loc)):
            m = r["metrics"]
            rows.append([w, label, m["ate_rmse_m"], m["odometry_ate_rmse_m"], m["map_error_m"],
                         m["collisions"], m["coverage"], m["exploration_complete"],
                         m["steps"]])  # fmt: skip
        path = opts.figures_dir / f"fig5-{Path(w).stem}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        write_compare_figure(
            path, [(odo["result"], odo["metrics"]), (loc["result"], loc["metrics"])]
        )
        figures.append(path)
    return Report(
        "fig5",
        "Fig. 5: odometry only vs B-spline localization",
        f"bsplam experiment fig5 --seed {opts.seed}",
        [
            "world",
            "mode",
            "ATE RMSE [m]",
            "dead reckoning ATE, same run [m]",
            "map error [m]",
            "collisions",
            "coverage",
            "complete",
            "steps",
        ],  # fmt: skip
        rows,
        notes=fig5_verdict(rows),
        figures=figures,
        json={"rows": rows},
    )


FIG5_TARGETS = "ATE ≤ 0.10 m and ≤ 0.25 × dead reckoning, map error ≤ 0.05 m, no collision, coverage ≥ 0.90, complete"


def fig5_verdict(rows: list[list]) -> list[str]:
    """One line per world: localized against odometry only, and issue 4's targets met or missed
    (the ATE against the dead reckoning of the same run, `odometry_ate_rmse_m`: the odometry-only
    run explores differently and may stop early)."""
    lines = []
    for odo, loc in zip(rows[0::2], rows[1::2]):
        w, _, ate, dead_reckoning, map_err, coll, cov, done, _ = loc
        missed = [
            name
            for name, ok in (
                (f"ATE {format_cell(ate)} m", ate <= 0.10 and ate <= 0.25 * dead_reckoning),
                (f"map error {format_cell(map_err)} m", map_err <= 0.05),
                (f"{coll} collisions", coll == 0),
                (f"coverage {format_cell(cov)}", cov >= 0.90),
                ("exploration not complete", done),
            )
            if not ok
        ]
        ratio = ate / odo[2] if odo[2] > 0 else math.nan
        lines.append(
            f"- **{w}**: localized ATE = {format_cell(ratio)} × odometry only "
            f"({format_cell(ate)} vs {format_cell(odo[2])} m), "
            f"{format_cell(ate / dead_reckoning if dead_reckoning > 0 else math.nan)} × the same "
            f"run's dead reckoning ({format_cell(dead_reckoning)} m); targets ({FIG5_TARGETS}): "
            + ("all met." if not missed else "missed: " + ", ".join(missed) + ".")
        )
    return lines


# --------------------------------------------------------------------------- kidnap
def kidnap_plan(gt: np.ndarray, world_start: Pose, world, rng: np.random.Generator) -> tuple:
    """A kidnap step in KIDNAP_WINDOW of an unkidnapped run's length, to a true pose that run
    visited at least KIDNAP_MIN_AGE_STEPS earlier (an explored area), heading random."""
    n = len(gt)
    lo, hi = int(KIDNAP_WINDOW[0] * n), int(KIDNAP_WINDOW[1] * n)
    for _ in range(200):
        step = int(rng.integers(max(lo, KIDNAP_MIN_AGE_STEPS + 1), max(hi, lo + 2)))
        k = int(rng.integers(0, step - KIDNAP_MIN_AGE_STEPS))
        p = world_start.compose(Pose(*gt[k]))
        if world.distance_to_walls(np.array([[p.x, p.y]]))[0] < KIDNAP_TARGET_CLEARANCE_M:
            continue
        if Pose(*gt[step]).distance_to(Pose(*gt[k])) < 1.0:
            continue  # a kidnap that moves the robot less than 1 m is no kidnap
        return step, Pose(p.x, p.y, float(rng.uniform(-math.pi, math.pi)))
    raise RuntimeError("no kidnap target found in the explored area")


def _amcl_trials(r, seed: int) -> dict:  # noqa: ANN001 - RunResult
    """Nav2's AMCL given the same information as bsplam: the occupancy map bsplam had built
    before the kidnap, the same scans and odometry; it tracks from the start (so that its
    recovery averages are warm, as on a robot that has been running) and meets the kidnap
    untold, relying on Nav2's random-particle recovery. Also on the true map (its best case)."""
    from bsplam.baselines.amcl_baseline import Step, amcl_available, run_kidnap_trial, true_map
    from bsplam.pipeline.run import occupancy_from_keyframes

    if not amcl_available() or not r.kidnaps:
        return {}
    k = r.kidnaps[0].step
    end = min(len(r.recorded), k + POST_KIDNAP_STEPS)
    steps = [Step(r.recorded[i][0], r.recorded[i][1], Pose(*r.gt[i])) for i in range(end)]
    out = {}
    for name, grid in (
        ("amcl", occupancy_from_keyframes(r, before_step=k)),
        ("amcl_true_map", true_map(r.world)),
    ):
        trial = run_kidnap_trial(
            grid, Pose.identity(), steps[:k], steps[k:], np.random.default_rng(seed)
        )
        out[name] = {
            "recovery_step": trial.result.recovery_step,
            "pose_error_m": trial.result.pose_error_m,
            "heading_error_rad": trial.result.heading_error_rad,
            "median_update_ms": trial.median_update_ms,
        }
    return out


def _world_rng(seed: int, world: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, *world.encode()]))


def kidnap(opts: ExperimentOptions) -> Report:
    """N kidnaps per world at random steps to random poses in explored areas: bsplam against
    Nav2's AMCL on the same scans and odometry (our map, and the true map), one shared score."""
    from bsplam.baselines.protocol import RecoveryResult, score_recovery, summarize
    from bsplam.io.worldfile import load_world

    base = _pool_map(
        _run,
        [
            {"world": w, "seed": opts.seed, "out": str(opts.runs_dir / "kidnap" / f"{w}-base")}
            for w in opts.worlds
        ],  # fmt: skip
        opts.workers,
    )
    jobs = []
    for w, b in zip(opts.worlds, base):
        world = load_world(w)
        rng = _world_rng(opts.seed, w)
        for t in range(opts.trials):
            step, to = kidnap_plan(b["gt"], world.start, world, rng)
            jobs.append({
                "world": w, "seed": opts.seed, "record": True, "amcl": True,
                "amcl_seed": opts.seed + t, "kidnaps": (f"{step}:{to.x},{to.y},{to.theta}",),
                "out": str(opts.runs_dir / "kidnap" / f"{Path(w).stem}-trial{t}"),
            })  # fmt: skip
    res = _pool_map(_run, jobs, opts.workers)
    rows = []
    scores: dict[str, list[RecoveryResult]] = {"bsplam": [], "amcl": [], "amcl_true_map": []}
    false_merges = 0
    for job, r in zip(jobs, res):
        (k,) = r["metrics"]["kidnaps"]
        s = k["step"]
        post = slice(s, s + POST_KIDNAP_STEPS)
        ours = score_recovery(online_estimate(r["online_est"], k)[post], r["gt"][post])
        scores["bsplam"].append(ours)
        bad = k["recovered_step"] is not None and (k["pose_error_m"] or 0.0) > 0.3
        false_merges += int(bad)
        path = np.hypot(*np.diff(r["gt"][:, :2], axis=0).T)
        metres = (
            float(path[s : s + ours.recovery_step].sum())
            if ours.recovery_step is not None
            else None
        )
        amcl = r.get("amcl", {})
        for name in ("amcl", "amcl_true_map"):
            a = amcl.get(name)
            if a is not None:
                scores[name].append(
                    RecoveryResult(a["recovery_step"], a["pose_error_m"], a["heading_error_rad"])
                )
        rows.append([
            job["world"], s,
            None if k["detected_step"] is None else k["detected_step"] - s,
            None if k["recovered_step"] is None else k["recovered_step"] - s,
            ours.recovery_step, metres, k["pose_error_m"], k["heading_error_rad"], bad,
            r["metrics"]["exploration_complete"],
            (amcl.get("amcl") or {}).get("recovery_step"),
            (amcl.get("amcl_true_map") or {}).get("recovery_step"),
        ])  # fmt: skip
    summary = {name: summarize(v) for name, v in scores.items() if v}
    notes = [
        "Success (all systems): the estimate within 0.2 m and 0.1 rad of the truth for 10 "
        "consecutive steps (Fox, Burgard & Thrun 1999), within "
        f"{POST_KIDNAP_STEPS} steps of the kidnap; recovery step = the first of those steps.",
        "Summary: "
        + "; ".join(
            f"**{n}** success {v['success_rate']:.2f}, median recovery "
            f"{format_cell(v['median_recovery_steps'])} steps, median pose error "
            f"{format_cell(v['median_pose_error_m'])} m"
            for n, v in summary.items()
        )
        + f"; bsplam false merges (error > 0.3 m): {false_merges}.",
        *kidnap_verdict(summary),
    ]
    return Report(
        "kidnap",
        "Kidnapping: detection, recovery, and Nav2's AMCL on the same data",
        f"bsplam experiment kidnap --trials {opts.trials} --seed {opts.seed}",
        ["world", "kidnap step", "detected after", "merged after", "recovered after (protocol)",
         "metres to recover", "pose error [m]", "heading error [rad]", "false merge",
         "run complete", "AMCL (our map) recovered after", "AMCL (true map) recovered after"],
        rows,
        notes=notes,
        json=summary | {"false_merges": false_merges, "trials": len(rows)},
    )  # fmt: skip


def online_estimate(est: np.ndarray, kidnap: dict) -> np.ndarray:
    """The estimates (start frame, (n, 3)) as the system knew them at each step: from the
    detection until the merge the pose lives in the new map's frame, whose place in the old one
    is not known yet (the run's trajectory re-expresses it afterwards): those steps are NaN, so
    that recovery is scored no earlier than the merge, as AMCL's is scored online."""
    online = est.copy()
    detected, recovered = kidnap["detected_step"], kidnap["recovered_step"]
    if detected is not None:
        online[detected : len(est) if recovered is None else recovered] = np.nan
    return online


def kidnap_verdict(summary: dict[str, dict]) -> list[str]:
    """Issue 6's comparison: bsplam's success rate ≥ AMCL's on the same map, and its median
    recovery no longer; said as won or lost, with the numbers."""
    ours, theirs = summary.get("bsplam"), summary.get("amcl")
    if ours is None or theirs is None:
        return ["AMCL was not run (install the `[baselines]` extra): no comparison."]
    rate_ok = ours["success_rate"] >= theirs["success_rate"]
    a, b = ours["median_recovery_steps"], theirs["median_recovery_steps"]
    time_ok = a is not None and (b is None or a <= b)
    return [
        f"Against AMCL on the same map: success rate {ours['success_rate']:.2f} vs "
        f"{theirs['success_rate']:.2f} ({'not lower' if rate_ok else 'LOWER'}), median recovery "
        f"{format_cell(a)} vs {format_cell(b)} steps ({'not longer' if time_ok else 'LONGER'})."
    ]


# --------------------------------------------------------------------------- exploration
def _steps_to(curve: np.ndarray, level: float) -> int | None:
    hit = np.flatnonzero(curve[:, 1] >= level)
    return int(curve[hit[0], 0]) if len(hit) else None


def exploration(opts: ExperimentOptions) -> Report:
    """SRT (the paper's) against nearest-frontier exploration (Yamauchi 1997), same seeds."""
    jobs = [
        {"world": w, "seed": opts.seed, "explorer": e,
         "out": str(opts.runs_dir / "exploration" / f"{Path(w).stem}-{e}")}
        for w in opts.worlds
        for e in ("srt", "frontier")
    ]  # fmt: skip
    res = _pool_map(_run, jobs, opts.workers)
    rows = []
    for job, r in zip(jobs, res):
        m, curve = r["metrics"], r["coverage_curve"]
        path = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(r["gt"][:, :2], axis=0).T))])
        s90, s95 = _steps_to(curve, 0.90), _steps_to(curve, 0.95)
        rows.append([
            job["world"], job["explorer"], s90, None if s90 is None else float(path[s90]),
            s95, None if s95 is None else float(path[s95]), m["coverage"], m["steps"],
            m["distance_m"], m["exploration_complete"], m["tree_nodes"], m["ate_rmse_m"],
            m["collisions"],
        ])  # fmt: skip
    return Report(
        "exploration",
        "Exploration: SRT against nearest-frontier (Yamauchi 1997)",
        f"bsplam experiment exploration --seed {opts.seed}",
        ["world", "explorer", "steps to 90 %", "metres to 90 %", "steps to 95 %",
         "metres to 95 %", "final coverage", "steps", "path [m]", "complete", "tree nodes",
         "ATE [m]", "collisions"],
        rows,
        notes=exploration_verdict(rows),
    )  # fmt: skip


def exploration_verdict(rows: list[list]) -> list[str]:
    """Per world: SRT's path to 90 % and 95 % coverage against the frontier explorer's."""
    by = {(r[0], r[1]): r for r in rows}
    lines = []
    for w in dict.fromkeys(r[0] for r in rows):
        srt, fr = by.get((w, "srt")), by.get((w, "frontier"))
        if srt is None or fr is None:
            continue
        parts = []
        for label, i in (("90 %", 3), ("95 %", 5)):
            a, b = srt[i], fr[i]
            if a is None or b is None:
                parts.append(f"{label}: SRT {format_cell(a)} m, frontier {format_cell(b)} m")
            else:
                parts.append(f"{label}: SRT {a / b:.2f} × the frontier explorer's path")
        lines.append(f"- **{w}**: " + "; ".join(parts) + ".")
    return lines


# --------------------------------------------------------------------------- relations
def _replay(args: dict) -> dict:
    from bsplam.pipeline.replay import ReplayOptions, replay, replay_metrics, write_outputs

    rel = args.get("relations")
    result = replay(Path(args["log"]), ReplayOptions(relations=Path(rel) if rel else None))
    write_outputs(result, Path(args["out"]))
    return replay_metrics(result)


def relations(opts: ExperimentOptions) -> Report:
    """Every recorded log replayed; the ones with ground-truth relations scored (Kümmerle 2009)."""
    import shutil

    logs = sorted(opts.data_dir.glob("*.clf*"))
    jobs = []
    for log in logs:
        stem = log.name.split(".")[0]
        rel = opts.data_dir / f"{stem}.relations"
        jobs.append({"log": str(log), "relations": str(rel) if rel.exists() else None,
                     "out": str(opts.runs_dir / "replay" / stem), "stem": stem})  # fmt: skip
    res = _pool_map(_replay, jobs, opts.workers)
    rows, figures, blocks = [], [], {}
    for job, m in zip(jobs, res):
        block = m.get("relations") or {}
        odo = m.get("odometry_relations") or {}
        t = block.get("translational_error_m") or {}
        r = block.get("rotational_error_deg") or {}
        to = odo.get("translational_error_m") or {}
        rows.append([job["stem"], m["scans_used"], m["skipped_lines"], m["curves"],
                     t.get("mean"), t.get("std"), r.get("mean"), to.get("mean"),
                     block.get("count"), m["ms_per_scan"]["p50"]])  # fmt: skip
        blocks[job["stem"]] = block
        fig = opts.figures_dir / f"replay-{job['stem']}.png"
        src = Path(job["out"]) / "figures" / "map.png"
        if src.exists():
            opts.figures_dir.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, fig)
            figures.append(fig)
    notes = [
        "Published rows on Intel (mean ± std of the translational relation error, m): "
        + "; ".join(f"{n}: {a:.4f} ± {b:.4f}" for n, a, b in PUBLISHED_INTEL)
        + "."
    ]
    intel = blocks.get("intel", {}).get("translational_error_m")
    if intel:
        beaten = [n for n, a, _ in PUBLISHED_INTEL if intel["mean"] <= a]
        notes.append(
            f"Intel: bsplam {intel['mean']:.3f} ± {intel['std']:.3f} m; "
            + (f"as good as or better than {', '.join(beaten)}." if beaten
               else "worse than every published row.")
        )  # fmt: skip
    return Report(
        "relations",
        "Real laser logs: replay and relation errors (Kümmerle et al. 2009)",
        "bsplam experiment relations",
        ["log", "scans", "skipped lines", "curves", "trans. error mean [m]", "trans. error std [m]",
         "rot. error mean [deg]", "odometry trans. error mean [m]", "relations", "ms/scan p50"],
        rows,
        notes=notes,
        figures=figures,
        json=blocks,
    )  # fmt: skip


# --------------------------------------------------------------------------- speed
SPEED_ANCHORS = {
    "raycast_rays_per_s": "range_libc CDDT 6-14 M rays/s (C++); Bresenham on a grid ≈ 1 M",
    "features_ms_per_scan": "target ≤ 1.0 ms",
    "localize_ms_per_scan": "target ≤ 2.0 ms",
    "step_ms_p50": "target ≤ 5 ms (goal 2 ms)",
    "relocalize_ms": "target ≤ 10 ms",
    "amcl_update_ms": "Nav2 AMCL (beam model) on the same machine",
    "peak_rss_mb": "target ≤ 500 MB",
    "sweep_speedup_2_workers": "target ≥ 1.7",
}


SPEED_TARGETS = {  # issue targets: key -> (at most?, bound)
    "features_ms_per_scan": (True, 1.0),
    "localize_ms_per_scan": (True, 2.0),
    "step_ms_p50": (True, 5.0),
    "relocalize_ms": (True, 10.0),
    "relocalize_10x_cost_ratio": (True, 3.0),
    "peak_rss_mb": (True, 500.0),
    "replay_peak_rss_mb": (True, 500.0),
    "sweep_speedup_2_workers": (False, 1.7),
}


def speed_verdict(key: str, value: object) -> str:
    """ "met" / "MISSED" against SPEED_TARGETS, "" for keys without a target."""
    if key not in SPEED_TARGETS or not isinstance(value, int | float):
        return ""
    at_most, bound = SPEED_TARGETS[key]
    return "met" if (value <= bound if at_most else value >= bound) else "MISSED"


def speed(opts: ExperimentOptions) -> Report:
    """The `bsplam bench` figures, with the anchors and targets beside them."""
    from bsplam.bench import run_benchmarks

    res = run_benchmarks()
    rows = [[k, v, SPEED_ANCHORS.get(k, ""), speed_verdict(k, v)] for k, v in res.items()]
    return Report("speed", "Speed (`bsplam bench`, one run, medians)", "bsplam bench --json",
                  ["key", "value", "anchor / target", "target"], rows, json=res)  # fmt: skip


EXPERIMENTS: dict[str, Callable[[ExperimentOptions], Report]] = {
    "fig5": fig5,
    "kidnap": kidnap,
    "exploration": exploration,
    "relations": relations,
    "speed": speed,
}


def source_revision() -> str:
    """The git commit of the bsplam source that ran (with "+changes" when the tree differs), or
    "unknown" outside a git checkout: RESULTS.md says which code its numbers belong to."""
    import subprocess

    here = Path(__file__).parent
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=here,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "."],
            cwd=here.parents[1],
            capture_output=True,
            text=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+changes" if dirty else "")  # fmt: skip


def numeric_versions() -> str:
    """The versions of the numeric libraries that ran: a full run is chaotic enough (thousands of
    closed-loop steps) that a different numpy or scipy rounding changes its step count and figures,
    so RESULTS.md names them beside the source revision."""
    import sys
    from importlib.metadata import PackageNotFoundError, version

    parts = [f"Python {sys.version.split()[0]}"]
    for name in ("numpy", "scipy", "numba"):
        try:
            parts.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            parts.append(f"{name} missing")
    return ", ".join(parts)


def write_results(
    reports: list[Report], path: Path, figure_root: Path, opts: ExperimentOptions
) -> None:
    """docs/RESULTS.md from the reports, in order."""
    from bsplam.io.outputs import atomic_write_text

    text = (
        "# Results\n\nEvery number below was produced by one run of "
        f"`bsplam experiment all --trials {opts.trials} --seed {opts.seed}` on this machine "
        f"(2 cores, shared), from source revision `{source_revision()}` with "
        f"{numeric_versions()}; each section names the command that reproduces it.\n\n"
        + "\n".join(r.markdown(figure_root) for r in reports)
    )
    atomic_write_text(path, text)


def run_all(opts: ExperimentOptions, results_md: Path) -> list[Report]:
    reports = [EXPERIMENTS[name](opts) for name in EXPERIMENTS]
    write_results(reports, results_md, results_md.parent, opts)
    return reports
