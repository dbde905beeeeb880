"""`bsplam sweep`: many runs (worlds × seeds × kidnap scenarios) as independent tasks.

One run = one task, a pure function of its `SweepTask` (world, seed, kidnaps, max steps): the run
spawns every generator it uses from `numpy.random.SeedSequence(seed)`, so `bsplam run WORLD --seed
S` with the same options reproduces the sweep's run WORLD-S exactly (its `metrics.json`, timing
fields aside); each summary row carries that command. A `--kidnap random` draws its step from a
stream of the same seed apart from the run's own.

Tasks go to an embedded `dask.distributed.LocalCluster` of processes, to an existing Dask scheduler
(`--scheduler`), or, when Dask is not installed, to a local process pool. A task runs in a private
temporary directory on its worker and sends its output files back, so the workers need no shared
file system; the sweep process writes them into DIR/<world>-<seed>/ (each file atomically,
`metrics.json` last: its presence means the run is complete) and rewrites DIR/summary.csv and
DIR/summary.json after each result. A rerun skips the complete runs of the same task.

Ctrl-C or SIGTERM: the sweep asks the running tasks to stop (they write their outputs with
`"interrupted": true`, which a rerun redoes), leaves the rest unstarted, writes the summary and
reports `interrupted`; the CLI then exits with 130.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import logging
import math
import multiprocessing
import os
import queue
import shlex
import signal
import tempfile
import time
import traceback
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from bsplam.errors import InputError
from bsplam.pipeline.interrupts import deferred_interrupts, sigint_ignored, sigterm_as_interrupt
from bsplam.sim.world import World

DASK_EXTRA = "pip install 'bsplam[dask]'"  # what the no-Dask error tells the user to run
# `--kidnap random`: the kidnap step is drawn uniformly from this range [steps] (20-80 s into the
# run: the robot has mapped landmarks to recover with, and the built-in worlds are not yet
# explored); with `--max-steps N` the range shrinks to [N/4, 3N/4] when that is earlier.
RANDOM_KIDNAP_STEPS = (200, 800)
# The spawn key of the kidnap-step stream: SeedSequence(seed, spawn_key=(k,)) is child k of the
# run's SeedSequence(seed); the run uses children 0-3, so this one is independent of all of them.
KIDNAP_STEP_STREAM = 1000
STOP_POLL_S = 0.5  # [s] how often a running task asks whether the sweep is being stopped
STOP_GRACE_S = 60.0  # [s] after Ctrl-C, how long running tasks get to write interrupted outputs
CONNECT_TIMEOUT_S = 20  # [s] to reach an existing Dask scheduler
RESULT_POLL_S = 1.0  # [s] the sweep process waits for results in slices this long
SWEEP_RECORD = "sweep.json"  # per-run record: the task it ran, the worker, its wall time

# The metrics copied from each run's metrics.json into its summary row.
RUN_METRICS = (
    "steps",
    "distance_m",
    "exploration_complete",
    "coverage",
    "ate_rmse_m",
    "heading_rmse_rad",
    "odometry_ate_rmse_m",
    "map_error_m",
    "collisions",
    "tree_nodes",
    "curves",
    "false_kidnap_detections",
)
# Columns derived from nested metrics (kidnap records, step times).
DERIVED_METRICS = ("kidnaps_detected", "kidnaps_recovered", "ms_per_step_p50", "ms_per_step_p95")
SUMMARY_METRICS = (*RUN_METRICS, *DERIVED_METRICS, "wall_s")
CSV_COLUMNS = (
    "world",
    "seed",
    "kidnaps",
    "status",
    "skipped",
    "worker",
    *SUMMARY_METRICS,
    "error",
    "command",
)
BOXPLOT_METRICS = {  # the summary figure's panels: column → axis title
    "coverage": "coverage (fraction of free cells)",
    "ate_rmse_m": "ATE RMSE [m]",
    "map_error_m": "map error [m]",
    "ms_per_step_p50": "time per step, median [ms]",
}
STATUSES = ("ok", "error", "interrupted", "pending")  # pending: not started (sweep interrupted)


@dataclass(frozen=True)
class SweepTask:
    """One run of the sweep: what `bsplam run WORLD_REF --seed SEED [--kidnap K]... [--max-steps
    N]` would do. `kidnaps` are `--kidnap` texts (random steps already drawn)."""

    world: World
    world_ref: str  # the world as the user named it (built-in name or file path)
    seed: int
    kidnaps: tuple[str, ...] = ()
    max_steps: int | None = None

    @property
    def run_id(self) -> str:
        return f"{self.world.name}-{self.seed}"

    def key(self) -> dict:
        """What identifies the task's outputs (a rerun reuses them only when this matches)."""
        return {
            "world": self.world.name,
            "world_ref": self.world_ref,
            "seed": self.seed,
            "kidnaps": list(self.kidnaps),
            "max_steps": self.max_steps,
        }

    def command(self) -> str:
        """The `bsplam run` command line that reproduces this run."""
        parts = ["bsplam", "run", self.world_ref, "--seed", str(self.seed)]
        for k in self.kidnaps:
            parts += ["--kidnap", k]
        if self.max_steps is not None:
            parts += ["--max-steps", str(self.max_steps)]
        return shlex.join(parts)


@dataclass(frozen=True)
class TaskResult:
    """What a task sends back. `files`: output path relative to the run directory → bytes."""

    status: str  # one of STATUSES
    worker: str
    wall_s: float
    files: dict[str, bytes] = field(default_factory=dict)
    error: str | None = None
    traceback: str | None = None


StopCheck = Callable[[], bool]
TaskFunction = Callable[[SweepTask, StopCheck], TaskResult]


@dataclass(frozen=True)
class SweepOutcome:
    """Every row of the sweep (sorted by world, seed) and whether it was interrupted."""

    rows: list[dict]
    interrupted: bool
    out_dir: Path


# -- the tasks -------------------------------------------------------------------------------
def random_kidnap_steps(seed: int, count: int, max_steps: int | None) -> list[int]:
    """`count` distinct kidnap steps drawn from the seed's kidnap-step stream."""
    lo, hi = RANDOM_KIDNAP_STEPS
    if max_steps is not None:
        lo, hi = min(lo, max_steps // 4), min(hi, (3 * max_steps) // 4)
    hi = max(hi, lo + count - 1)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(KIDNAP_STEP_STREAM,)))
    return sorted(int(s) for s in rng.choice(np.arange(lo, hi + 1), size=count, replace=False))


def make_tasks(
    world_refs: Sequence[str],
    seeds: Sequence[int],
    kidnaps: Sequence[str] = (),
    max_steps: int | None = None,
) -> list[SweepTask]:
    """The tasks of a sweep, world-major; every option checked first (`InputError`).

    `kidnaps`: `--kidnap` texts; `random` is one kidnap at a step drawn from each run's seed to
    a random free pose (`STEP:random`), the others are passed to every run as they are.
    """
    from bsplam.io.options import parse_kidnap
    from bsplam.io.worldfile import load_world
    from bsplam.pipeline.run import check_kidnaps

    if not world_refs:
        raise InputError("--worlds: give at least one world (e.g. --worlds office,curves)")
    if not seeds:
        raise InputError("--seeds: give at least one seed (e.g. --seeds 1-20)")
    if max_steps is not None and max_steps < 1:
        raise InputError(f"--max-steps {max_steps}: must be at least 1")
    fixed = [k.strip() for k in kidnaps if k.strip() != "random"]
    n_random = len(kidnaps) - len(fixed)
    parsed = [parse_kidnap(k) for k in fixed]
    if len({k.step for k in parsed}) != len(parsed):
        raise InputError("--kidnap: two kidnaps at the same step")
    worlds: dict[str, tuple[str, World]] = {}
    for ref in world_refs:
        world = load_world(ref)
        if world.name in worlds:
            raise InputError(
                f"--worlds: two worlds named {world.name!r} ({worlds[world.name][0]}, {ref})"
            )
        check_kidnaps(world, tuple(parsed))
        worlds[world.name] = (ref, world)
    tasks = []
    for ref, world in worlds.values():
        for seed in seeds:
            texts = list(fixed)
            if n_random:
                taken = {k.step for k in parsed}
                steps = random_kidnap_steps(seed, n_random + len(taken), max_steps)
                texts += [f"{s}:random" for s in steps if s not in taken][:n_random]
            tasks.append(SweepTask(world, ref, seed, tuple(texts), max_steps))
    return tasks


def worker_address() -> str:
    """The Dask worker's address, or `local-pid-N` in a local process."""
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"local-pid-{os.getpid()}"


def _stop_poller(stop: StopCheck) -> Callable[[int, int], None]:
    """A run progress callback that ends the run (as an interruption) once the sweep stops."""
    last = [time.monotonic()]

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] >= STOP_POLL_S:
            last[0] = now
            if stop():
                raise KeyboardInterrupt

    return progress


def read_tree(root: Path) -> dict[str, bytes]:
    """Every file under root, by its path relative to root."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def run_task(task: SweepTask, stop: StopCheck) -> TaskResult:
    """Run one task in a temporary directory and return its output files; never raises (a
    failure is the result's status and error)."""
    from bsplam.pipeline.run import execute_run

    worker = worker_address()
    t0 = time.perf_counter()
    if stop():
        return TaskResult("pending", worker, 0.0)
    try:
        with tempfile.TemporaryDirectory(prefix="bsplam-sweep-") as tmp:
            execute_run(
                task.world,
                seed=task.seed,
                kidnaps=task.kidnaps,
                max_steps=task.max_steps,
                out_dir=Path(tmp),
                progress=_stop_poller(stop),
            )
            files = read_tree(Path(tmp))
    except Exception as e:  # noqa: BLE001 - a failed run is recorded, the sweep goes on
        return TaskResult(
            "error",
            worker,
            time.perf_counter() - t0,
            error=f"{type(e).__name__}: {e}",
            traceback=traceback.format_exc(),
        )
    interrupted = json.loads(files["metrics.json"]).get("interrupted", False)
    return TaskResult(
        "interrupted" if interrupted else "ok", worker, time.perf_counter() - t0, files
    )


# -- rows, summary, figure -------------------------------------------------------------------
def metric_columns(metrics: dict) -> dict:
    """The summary columns of one run's metrics.json."""
    out = {k: metrics.get(k) for k in RUN_METRICS}
    kid = metrics.get("kidnaps") or []
    out["kidnaps_detected"] = sum(1 for k in kid if k.get("detected_step") is not None)
    out["kidnaps_recovered"] = sum(1 for k in kid if k.get("recovered_step") is not None)
    ms = metrics.get("ms_per_step") or {}
    out["ms_per_step_p50"] = ms.get("p50")
    out["ms_per_step_p95"] = ms.get("p95")
    return out


def make_row(
    task: SweepTask,
    status: str,
    worker: str | None,
    wall_s: float | None,
    metrics: dict | None = None,
    error: str | None = None,
    skipped: bool = False,
) -> dict:
    """One summary row."""
    return {
        "world": task.world.name,
        "seed": task.seed,
        "kidnaps": " ".join(task.kidnaps),
        "status": status,
        "skipped": skipped,
        "worker": worker,
        **metric_columns(metrics or {}),
        "wall_s": None if wall_s is None else round(float(wall_s), 3),
        "error": error,
        "command": task.command(),
    }


def finished_row(task: SweepTask, out_root: Path) -> dict | None:
    """The row of a complete run of this very task under out_root (metrics.json present and not
    interrupted, sweep.json naming the same task), else None."""
    run_dir = out_root / task.run_id
    try:
        metrics = json.loads((run_dir / "metrics.json").read_text())
        record = json.loads((run_dir / SWEEP_RECORD).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(metrics, dict) or not isinstance(record, dict):
        return None
    if metrics.get("interrupted") or record.get("task") != task.key():
        return None
    return make_row(task, "ok", record.get("worker"), record.get("wall_s"), metrics, skipped=True)


def store_result(task: SweepTask, result: TaskResult, out_root: Path) -> dict:
    """Write a result's files into out_root/<run_id>/ (atomically, metrics.json last) and return
    its row. The directory then holds exactly this run's outputs."""
    from bsplam.io.outputs import atomic_write_bytes, atomic_write_text

    metrics = None
    if result.files:
        run_dir = out_root / task.run_id
        run_dir.mkdir(parents=True, exist_ok=True)
        (run_dir / "metrics.json").unlink(missing_ok=True)  # incomplete until rewritten
        keep = {*result.files, SWEEP_RECORD}
        for old in run_dir.rglob("*"):
            if old.is_file() and old.relative_to(run_dir).as_posix() not in keep:
                old.unlink()
        for rel, data in sorted(result.files.items()):
            if rel != "metrics.json":
                (run_dir / rel).parent.mkdir(parents=True, exist_ok=True)
                atomic_write_bytes(run_dir / rel, data)
        record = {"task": task.key(), "worker": result.worker, "wall_s": result.wall_s}
        atomic_write_text(run_dir / SWEEP_RECORD, json.dumps(record, indent=2))
        if "metrics.json" in result.files:
            metrics = json.loads(result.files["metrics.json"])
            atomic_write_bytes(run_dir / "metrics.json", result.files["metrics.json"])
    return make_row(task, result.status, result.worker, result.wall_s, metrics, result.error)


def _numbers(rows: list[dict], key: str) -> np.ndarray:
    vals = [
        float(r[key])
        for r in rows
        if isinstance(r.get(key), (int, float)) and not isinstance(r.get(key), bool)
    ]
    arr = np.array(vals, dtype=float)
    return arr[np.isfinite(arr)]


def aggregate(rows: list[dict]) -> dict:
    """Per world: the count of runs by status, and the mean, median and p95 of every summary
    metric over its complete (`ok`) runs."""
    out: dict = {}
    for world in sorted({r["world"] for r in rows}):
        mine = [r for r in rows if r["world"] == world]
        ok = [r for r in mine if r["status"] == "ok"]
        entry: dict = {
            "runs": len(mine),
            **{s: sum(r["status"] == s for r in mine) for s in STATUSES},
        }
        entry["skipped"] = sum(r.get("skipped") is True for r in mine)
        entry["exploration_complete"] = sum(r.get("exploration_complete") is True for r in ok)
        for key in SUMMARY_METRICS:
            vals = _numbers(ok, key)
            if len(vals):
                entry[key] = {
                    "mean": float(vals.mean()),
                    "median": float(np.median(vals)),
                    "p95": float(np.percentile(vals, 95)),
                }
        out[world] = entry
    return out


def _sorted_rows(rows: dict[str, dict] | list[dict]) -> list[dict]:
    values = rows.values() if isinstance(rows, dict) else rows
    return sorted(values, key=lambda r: (r["world"], r["seed"]))


def _plain(v: object) -> object:
    """JSON has no NaN: a non-finite float is null."""
    return None if isinstance(v, float) and not math.isfinite(v) else v


def write_summary(out_root: Path, rows: list[dict]) -> None:
    """Rewrite summary.json and summary.csv atomically (rows sorted by world, seed)."""
    from bsplam.io.outputs import atomic_write_text

    rows = _sorted_rows(rows)
    clean = [{k: _plain(v) for k, v in r.items()} for r in rows]
    agg = json.loads(json.dumps(aggregate(rows)))  # numpy-free
    doc = {"runs": clean, "aggregate": agg}
    atomic_write_text(out_root / "summary.json", json.dumps(doc, indent=2) + "\n")
    buf = io.StringIO()
    w = csv.DictWriter(
        buf, fieldnames=list(CSV_COLUMNS), extrasaction="ignore", lineterminator="\n"
    )
    w.writeheader()
    for r in clean:
        w.writerow({k: "" if r.get(k) is None else r[k] for k in CSV_COLUMNS})
    atomic_write_text(out_root / "summary.csv", buf.getvalue())


def write_boxplot(out_root: Path, rows: list[dict]) -> None:
    """figures/summary.png: one panel per key metric, one box per world over its complete runs,
    every run drawn as a dot."""
    from matplotlib.figure import Figure

    from bsplam.io.outputs import atomic_write_bytes

    worlds = sorted({r["world"] for r in rows})
    fig = Figure(figsize=(3.2 * len(BOXPLOT_METRICS), 3.4), dpi=110)
    axes = fig.subplots(1, len(BOXPLOT_METRICS))
    jitter = np.random.default_rng(0)  # dot spread only; fixed so the figure is reproducible
    ok = {w: [r for r in rows if r["world"] == w and r["status"] == "ok"] for w in worlds}
    labels = [f"{w}\n(n={len(ok[w])})" for w in worlds]
    for ax, (key, title) in zip(axes, BOXPLOT_METRICS.items()):
        data = [_numbers(ok[w], key) for w in worlds]
        ax.boxplot(
            [d if len(d) else [math.nan] for d in data], tick_labels=labels, showfliers=False
        )
        for i, d in enumerate(data, start=1):
            ax.plot(
                i + jitter.uniform(-0.12, 0.12, len(d)), d, "o", ms=3, alpha=0.6, color="tab:blue"
            )
        ax.set_title(title, fontsize=10)
        ax.tick_params(axis="x", labelsize=8)
        ax.grid(axis="y", alpha=0.3)
    n_ok = sum(r["status"] == "ok" for r in rows)
    fig.suptitle(f"bsplam sweep: {n_ok} complete runs of {len(rows)}", fontsize=10)
    fig.tight_layout()
    (out_root / "figures").mkdir(exist_ok=True)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(out_root / "figures" / "summary.png", buf.getvalue())


def remove_temporaries(out_root: Path, tasks: Sequence[SweepTask]) -> None:
    """Delete leftover `.tmp-*` files of our atomic writers (a killed earlier sweep) in the
    sweep's own directories."""
    from bsplam.io.outputs import TMP_PREFIX

    dirs = [out_root, out_root / "figures"]
    for t in tasks:
        dirs += [out_root / t.run_id, out_root / t.run_id / "figures"]
    for d in dirs:
        for p in d.glob(f"{TMP_PREFIX}*") if d.is_dir() else ():
            with contextlib.suppress(FileNotFoundError):
                p.unlink()


# -- engines ---------------------------------------------------------------------------------
class Engine(Protocol):
    """Where the tasks run: submit them all, then take results as they finish."""

    remaining: int

    def submit(self, tasks: Sequence[SweepTask]) -> None: ...

    def next_result(self, timeout: float) -> tuple[SweepTask, TaskResult] | None: ...

    def request_stop(self) -> None: ...

    def close(self) -> None: ...


def dask_available() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class DaskStopFlag:
    """A task's `stop()` on a Dask worker: is the sweep's stop event set on the scheduler?"""

    event_name: str

    def __call__(self) -> bool:
        from distributed import Event

        return Event(self.event_name).is_set()


def local_cluster_options(workers: int) -> dict:
    """`LocalCluster` keywords of the embedded cluster: `workers` one-thread processes on
    127.0.0.1, no dashboard (its HTTP port chosen freely, so that other clusters on the machine
    cause no warning), only errors logged (a worker slow to exit is no news for the user)."""
    return {
        "n_workers": workers,
        "threads_per_worker": 1,
        "processes": True,
        "host": "127.0.0.1",
        "dashboard_address": None,
        "scheduler_kwargs": {"dashboard_address": ":0"},
        "silence_logs": logging.ERROR,
    }


class DaskEngine:
    """Tasks as futures on a Dask cluster: an embedded LocalCluster of `workers` one-thread
    processes, or the existing cluster at `scheduler`."""

    def __init__(self, task_fn: TaskFunction, workers: int, scheduler: str | None) -> None:
        from distributed import Client, Event, LocalCluster

        self.task_fn = task_fn
        self.cluster = None
        if scheduler is None:
            with sigint_ignored():
                self.cluster = LocalCluster(**local_cluster_options(workers))
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError) as e:
                raise InputError(f"--scheduler {scheduler}: cannot connect ({e})") from e
        self.stop = DaskStopFlag(f"bsplam-sweep-stop-{uuid.uuid4().hex}")
        self.event = Event(self.stop.event_name, client=self.client)
        self.done: queue.Queue = queue.Queue()
        self.tasks: dict[str, SweepTask] = {}
        self.futures: dict[str, object] = {}
        self.remaining = 0

    def submit(self, tasks: Sequence[SweepTask]) -> None:
        token = uuid.uuid4().hex[:8]
        for t in tasks:
            key = f"bsplam-run-{t.run_id}-{token}"
            fut = self.client.submit(self.task_fn, t, self.stop, key=key, pure=False)
            self.tasks[key], self.futures[key] = t, fut
            fut.add_done_callback(lambda f: self.done.put(f.key))
        self.remaining += len(tasks)

    def next_result(self, timeout: float) -> tuple[SweepTask, TaskResult] | None:
        try:
            key = self.done.get(timeout=timeout)
        except queue.Empty:
            return None
        self.remaining -= 1
        fut = self.futures.pop(key)
        try:
            result = fut.result()
        except Exception as e:  # noqa: BLE001 - a lost worker (KilledWorker) fails one run only
            result = TaskResult("error", "unknown", math.nan, error=f"{type(e).__name__}: {e}")
        fut.release()
        return self.tasks.pop(key), result

    def request_stop(self) -> None:
        self.event.set()

    def close(self) -> None:
        # The stop event, once set, stays set: a task still running on an existing cluster
        # after the grace period stops at its next poll instead of running to its end.
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


_POOL_STOP: list = []  # in a pool process: the sweep's stop event (set by `_pool_init`)


def _pool_init(stop_event: object) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the sweep process handles Ctrl-C
    _POOL_STOP[:] = [stop_event]


def pool_stop_requested() -> bool:
    """A task's `stop()` in a pool process."""
    return bool(_POOL_STOP) and _POOL_STOP[0].is_set()


class PoolEngine:
    """Tasks on a local `multiprocessing` pool of `workers` processes (no Dask needed)."""

    def __init__(self, task_fn: TaskFunction, workers: int) -> None:
        ctx = multiprocessing.get_context("spawn")  # no fork of a process with threads
        self.task_fn = task_fn
        self.stop_event = ctx.Event()
        with sigint_ignored():
            self.pool = ctx.Pool(workers, initializer=_pool_init, initargs=(self.stop_event,))
        self.done: queue.Queue = queue.Queue()
        self.remaining = 0

    def submit(self, tasks: Sequence[SweepTask]) -> None:
        for t in tasks:
            self.pool.apply_async(
                self.task_fn,
                (t, pool_stop_requested),
                callback=lambda r, t=t: self.done.put((t, r)),
                error_callback=lambda e, t=t: self.done.put(
                    (t, TaskResult("error", "unknown", math.nan, error=f"{type(e).__name__}: {e}"))
                ),
            )
        self.remaining += len(tasks)

    def next_result(self, timeout: float) -> tuple[SweepTask, TaskResult] | None:
        try:
            item = self.done.get(timeout=timeout)
        except queue.Empty:
            return None
        self.remaining -= 1
        return item

    def request_stop(self) -> None:
        self.stop_event.set()

    def close(self) -> None:
        if self.remaining:
            self.pool.terminate()
        else:
            self.pool.close()
        self.pool.join()


def make_engine(task_fn: TaskFunction, workers: int, scheduler: str | None, engine: str) -> Engine:
    """engine: "auto" (Dask when installed), "dask" or "pool"."""
    if engine not in ("auto", "dask", "pool"):
        raise ValueError(f"unknown engine {engine!r}")
    if scheduler is not None or engine == "dask" or (engine == "auto" and dask_available()):
        return DaskEngine(task_fn, workers, scheduler)
    return PoolEngine(task_fn, workers)


# -- the sweep -------------------------------------------------------------------------------
def run_sweep(
    tasks: Sequence[SweepTask],
    out_root: Path,
    workers: int = 2,
    scheduler: str | None = None,
    engine: str = "auto",
    task_fn: TaskFunction = run_task,
    progress: Callable[[int, int], None] | None = None,
) -> SweepOutcome:
    """Run the tasks whose outputs under out_root are not complete; returns every row (the
    skipped ones included). Ctrl-C / SIGTERM stop it early (`interrupted`), nothing finished lost.

    `task_fn` (default `run_task`) must be importable by the workers (a module-level function).
    """
    from bsplam.io.outputs import prepare_out_dir

    if (scheduler is not None or engine == "dask") and not dask_available():
        raise InputError(f"--scheduler needs Dask, the optional extra [dask]: {DASK_EXTRA}")
    if workers < 1:
        raise InputError(f"--workers {workers}: must be at least 1")
    out_root = prepare_out_dir(out_root)
    remove_temporaries(out_root, tasks)
    rows: dict[str, dict] = {}
    todo = []
    for t in tasks:
        row = finished_row(t, out_root)
        if row is None:
            todo.append(t)
        else:
            rows[t.run_id] = row

    def report() -> None:
        if progress:
            progress(len(rows), len(tasks))

    def take(item: tuple[SweepTask, TaskResult]) -> bool:
        """Store one result; False when a signal came meanwhile."""
        task, result = item
        with deferred_interrupts() as came:
            rows[task.run_id] = store_result(task, result, out_root)
            write_summary(out_root, list(rows.values()))
        report()
        return not came

    report()
    interrupted = False
    with sigterm_as_interrupt():
        if todo:
            eng = None
            try:
                eng = make_engine(task_fn, workers, scheduler, engine)
                eng.submit(todo)
                while eng.remaining:
                    item = eng.next_result(RESULT_POLL_S)
                    if item is not None and not take(item):
                        raise KeyboardInterrupt
            except KeyboardInterrupt:
                interrupted = True
                if eng is not None:
                    _drain(eng, take)
            finally:
                if eng is not None:
                    with deferred_interrupts():
                        eng.close()
        for t in todo:
            rows.setdefault(t.run_id, make_row(t, "pending", None, None))
        with deferred_interrupts() as came:
            final = _sorted_rows(rows)
            write_summary(out_root, final)
            write_boxplot(out_root, final)
            remove_temporaries(out_root, tasks)
    return SweepOutcome(final, interrupted or bool(came), out_root)


def _drain(eng: Engine, take: Callable[[tuple[SweepTask, TaskResult]], bool]) -> None:
    """After an interrupt: stop the tasks and store what they send back within STOP_GRACE_S
    (unstarted tasks return at once); a second interrupt gives up waiting."""
    deadline = time.monotonic() + STOP_GRACE_S
    try:
        eng.request_stop()
        while eng.remaining and (left := deadline - time.monotonic()) > 0:
            item = eng.next_result(min(left, RESULT_POLL_S))
            if item is not None and item[1].status != "pending" and not take(item):
                return
    except KeyboardInterrupt:
        return
