"""`bsplam sweep`: tasks from worlds × seeds, the engines (process pool, embedded LocalCluster, a
real `dask scheduler` + 2 `dask worker` processes), streamed outputs and summaries, skip on rerun,
failed runs, interruption, and exact reproduction of a sweep's run by `bsplam run`."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shlex
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import sweep_fakes

from bsplam.errors import InputError
from bsplam.io.outputs import TMP_PREFIX
from bsplam.pipeline import sweep as sw
from bsplam.pipeline.sweep import (
    SweepTask,
    TaskResult,
    aggregate,
    finished_row,
    make_tasks,
    random_kidnap_steps,
    run_sweep,
    run_task,
    store_result,
)

BIN = Path(sys.executable).parent
BSPLAM = str(BIN / "bsplam")
DASK = str(BIN / "dask")
HERE = Path(__file__).parent
TIMING_KEYS = {"ms_per_step", "wall_s"}  # metrics.json fields that measure time, not behaviour


def _temporaries(root: Path) -> list[Path]:
    return [p for p in root.rglob(f"{TMP_PREFIX}*")]


def _summary(root: Path) -> tuple[list[dict], dict]:
    doc = json.loads((root / "summary.json").read_text())
    rows = {(r["world"], r["seed"]): r for r in doc["runs"]}
    return rows, doc["aggregate"]


# -- tasks -----------------------------------------------------------------------------------
def test_tasks_are_worlds_times_seeds_with_random_kidnap_steps_drawn_from_the_seed():
    tasks = make_tasks(["office", "curves"], [1, 2, 3], ["random", "9:random"], max_steps=400)
    assert [t.run_id for t in tasks] == [
        f"{w}-{s}" for w in ("office", "curves") for s in (1, 2, 3)
    ]
    for t in tasks:
        assert t.kidnaps[0] == "9:random"
        step = int(t.kidnaps[1].split(":")[0])
        assert t.kidnaps[1] == f"{step}:random" and 100 <= step <= 300  # [N/4, 3N/4]
        assert t.command() == (
            f"bsplam run {t.world_ref} --seed {t.seed} --kidnap 9:random "
            f"--kidnap {step}:random --max-steps 400"
        )
    # The step is the seed's: the same in every world and on every call, and seeds differ.
    again = make_tasks(["curves"], [1, 2, 3], ["random", "9:random"], max_steps=400)
    assert (
        [t.kidnaps for t in again]
        == [t.kidnaps for t in tasks[3:]]
        == [t.kidnaps for t in tasks[:3]]
    )
    steps = {random_kidnap_steps(s, 1, None)[0] for s in range(20)}
    assert len(steps) > 10 and min(steps) >= 200 and max(steps) <= 800
    # Two random kidnaps of one run are at distinct steps.
    two = make_tasks(["office"], [5], ["random", "random"], max_steps=8)[0].kidnaps
    assert len({k.split(":")[0] for k in two}) == 2


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        ((["nowhere-world"], [1]), "nowhere-world"),
        ((["office", "office"], [1]), "two worlds named 'office'"),
        ((["office"], []), "--seeds"),
        ((["office"], [1], ["400:oops"]), "--kidnap"),
        ((["office"], [1], ["4:random", "4:1,1,0"]), "same step"),
        ((["office"], [1], (), 0), "--max-steps 0"),
    ],
)
def test_bad_sweep_options_are_refused_before_anything_runs(args, needle):
    with pytest.raises(InputError, match=None) as e:
        make_tasks(*args)
    assert needle in str(e.value)


# -- rows and aggregates ---------------------------------------------------------------------
def test_aggregate_is_mean_median_p95_per_world_over_complete_runs():
    tasks = make_tasks(["office", "curves"], [1, 2, 3, 4, 5], max_steps=10)
    rows = []
    for t in tasks:
        if t.seed == 5:  # a failed run counts as a run, not in the statistics
            rows.append(sw.make_row(t, "error", "w", 1.0, error="boom"))
        else:
            rows.append(sw.make_row(t, "ok", "w", 1.0, sweep_fakes.fake_metrics(t)))
    agg = aggregate(rows)
    assert set(agg) == {"office", "curves"}
    cov = np.array([0.1, 0.2, 0.3, 0.4])
    for entry in agg.values():
        assert (entry["runs"], entry["ok"], entry["error"], entry["pending"]) == (5, 4, 1, 0)
        assert entry["exploration_complete"] == 2  # seeds 1 and 3
        assert entry["coverage"]["mean"] == pytest.approx(cov.mean())
        assert entry["coverage"]["median"] == pytest.approx(np.median(cov))
        assert entry["coverage"]["p95"] == pytest.approx(np.percentile(cov, 95))
        assert entry["kidnaps_detected"]["mean"] == 1 and entry["kidnaps_recovered"]["mean"] == 0
        assert "ate_rmse_m" in entry and "heading_rmse_rad" not in entry  # absent → no entry


def test_a_run_is_complete_only_with_its_metrics_not_interrupted_and_the_same_task(tmp_path):
    task = make_tasks(["office"], [3], max_steps=10)[0]
    assert finished_row(task, tmp_path) is None
    files = {"metrics.json": json.dumps(sweep_fakes.fake_metrics(task, True)).encode()}
    store_result(task, TaskResult("interrupted", "w", 1.0, files), tmp_path)
    assert finished_row(task, tmp_path) is None  # interrupted: redone
    row = store_result(task, TaskResult("ok", "tcp://w:1", 2.0, sweep_fakes._files(task)), tmp_path)
    assert row["status"] == "ok" and row["coverage"] == pytest.approx(0.3)
    again = finished_row(task, tmp_path)
    assert again["skipped"] and again["worker"] == "tcp://w:1" and again["coverage"] == 0.3
    other = make_tasks(["office"], [3], max_steps=11)[0]  # same run id, another task
    assert other.run_id == task.run_id and finished_row(other, tmp_path) is None
    # The run directory holds exactly the last run's outputs (and the sweep record).
    only = {"metrics.json": json.dumps(sweep_fakes.fake_metrics(task)).encode()}
    store_result(task, TaskResult("ok", "w", 1.0, only), tmp_path)
    names = sorted(
        p.relative_to(tmp_path / task.run_id).as_posix()
        for p in (tmp_path / task.run_id).rglob("*")
        if p.is_file()
    )
    assert names == ["metrics.json", "sweep.json"]


def test_run_task_turns_a_failing_run_into_an_error_result():
    task = make_tasks(["office"], [1], max_steps=5)[0]
    bad = SweepTask(task.world, "office", 1, ("3:-100,-100,0",), 5)  # outside the world
    res = run_task(bad, lambda: False)
    assert res.status == "error" and "InputError" in res.error and res.files == {}
    assert "Traceback" in res.traceback


# -- the process pool (no Dask) --------------------------------------------------------------
def test_pool_sweep_streams_outputs_records_failures_and_skips_complete_runs(tmp_path):
    tasks = make_tasks(["office", "curves"], [1, 2, 3], max_steps=20)
    seen: list[tuple[int, int]] = []
    out = run_sweep(
        tasks, tmp_path, workers=2, engine="pool", task_fn=sweep_fakes.quick_task,
        progress=lambda done, total: seen.append((done, total)),
    )  # fmt: skip
    assert not out.interrupted and seen[-1] == (6, 6)
    rows, agg = _summary(tmp_path)
    assert len(rows) == 6 and [(r["world"], r["seed"]) for r in out.rows] == sorted(rows)
    for (world, seed), r in rows.items():
        if seed == sweep_fakes.FAILING_SEED:
            assert r["status"] == "error" and "fails on purpose" in r["error"]
            assert not (tmp_path / f"{world}-{seed}" / "metrics.json").exists()
        else:
            assert r["status"] == "ok" and r["coverage"] == pytest.approx(seed / 10)
            assert r["worker"].startswith("local-pid-") and not r["skipped"]
            run_dir = tmp_path / f"{world}-{seed}"
            assert json.loads((run_dir / "metrics.json").read_text())["seed"] == seed
            assert (run_dir / "figures" / "map.png").read_bytes() == b"\x89PNG fake"
    assert agg["office"]["ok"] == 2 and agg["office"]["error"] == 1
    assert agg["office"]["coverage"]["median"] == pytest.approx(0.2)
    with (tmp_path / "summary.csv").open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == 6 and set(sw.CSV_COLUMNS) == set(table[0])
    assert (tmp_path / "figures" / "summary.png").read_bytes()[:4] == b"\x89PNG"
    assert _temporaries(tmp_path) == []

    # Rerun: the complete runs are not run again (this task function would fail them), the
    # failed ones are retried.
    rerun = run_sweep(tasks, tmp_path, workers=1, engine="pool", task_fn=sweep_fakes.exploding_task)
    by = {(r["world"], r["seed"]): r for r in rerun.rows}
    for (world, seed), r in by.items():
        if seed == sweep_fakes.FAILING_SEED:
            assert r["status"] == "error" and "was run again" in r["error"]
        else:
            assert (
                r["status"] == "ok" and r["skipped"] and r["worker"] == rows[world, seed]["worker"]
            )


def test_without_dask_the_pool_serves_and_scheduler_names_the_extra(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` now fails
    assert not sw.dask_available()
    tasks = make_tasks(["office"], [1], max_steps=20)
    with pytest.raises(InputError, match=r"bsplam\[dask\]"):
        run_sweep(
            tasks, tmp_path / "a", scheduler="tcp://127.0.0.1:8786", task_fn=sweep_fakes.quick_task
        )
    out = run_sweep(tasks, tmp_path / "b", workers=1, task_fn=sweep_fakes.quick_task)  # auto
    assert out.rows[0]["status"] == "ok" and out.rows[0]["worker"].startswith("local-pid-")

    from bsplam.cli import main

    monkeypatch.setattr(
        sys, "argv",
        ["bsplam", "sweep", "--worlds", "office", "--seeds", "1-2", "--out", str(tmp_path / "c"),
         "--scheduler", "tcp://127.0.0.1:8786"],
    )  # fmt: skip
    with pytest.raises(SystemExit) as e:
        main()
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1 and "bsplam[dask]" in err


def test_an_unreachable_scheduler_is_one_line_of_bad_input(tmp_path, monkeypatch):
    monkeypatch.setattr(sw, "CONNECT_TIMEOUT_S", 1)
    addr = f"tcp://127.0.0.1:{_free_port()}"  # nobody listens there
    tasks = make_tasks(["office"], [1], max_steps=20)
    with pytest.raises(InputError, match=f"--scheduler {addr}: cannot connect"):
        run_sweep(tasks, tmp_path, scheduler=addr, task_fn=sweep_fakes.quick_task)


# -- interruption ----------------------------------------------------------------------------
INTERRUPTED_SWEEP = """
import sys
sys.path.insert(0, {here!r})
from pathlib import Path
import sweep_fakes
from bsplam.pipeline.sweep import make_tasks, run_sweep
tasks = make_tasks(["office"], [1, 2, 3, 4, 5, 6], max_steps=20)
out = run_sweep(tasks, Path({out!r}), workers=2, engine={engine!r}, task_fn=sweep_fakes.slow_task)
sys.exit(130 if out.interrupted else 0)
"""


def test_sigterm_stops_a_pool_sweep_keeping_finished_runs_and_leaving_no_temporaries(tmp_path):
    code = INTERRUPTED_SWEEP.format(here=str(HERE), out=str(tmp_path), engine="pool")
    proc = subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            with contextlib.suppress(OSError, ValueError, KeyError):
                rows, _ = _summary(tmp_path)
                if sum(r["status"] == "ok" for r in rows.values()) == 2:
                    break
            time.sleep(0.2)
        time.sleep(1.0)  # the slow runs are under way
        os.kill(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err.decode()[-3000:]
    rows, _ = _summary(tmp_path)
    assert len(rows) == 6
    assert {s for (_, s), r in rows.items() if r["status"] == "ok"} == {1, 2}
    slow = {s: r["status"] for (_, s), r in rows.items() if s >= sweep_fakes.SLOW_FROM_SEED}
    assert set(slow.values()) <= {"interrupted", "pending"} and "interrupted" in slow.values()
    for seed, status in slow.items():
        metrics = tmp_path / f"office-{seed}" / "metrics.json"
        if status == "interrupted":  # its outputs are written and say so
            assert json.loads(metrics.read_text())["interrupted"] is True
        else:
            assert not metrics.exists()
    assert _temporaries(tmp_path) == []
    assert (tmp_path / "figures" / "summary.png").exists()
    # The rerun keeps runs 1-2 and redoes the interrupted and the unstarted ones.
    tasks = make_tasks(["office"], [1, 2, 3, 4, 5, 6], max_steps=20)
    rerun = run_sweep(tasks, tmp_path, workers=1, engine="pool", task_fn=sweep_fakes.quick_task)
    assert [(r["seed"], r["status"], r["skipped"]) for r in rerun.rows][:2] == [
        (1, "ok", True),
        (2, "ok", True),
    ]
    assert all(r["status"] == "ok" and not r["skipped"] for r in rerun.rows[2:])


def test_ctrl_c_stops_a_sweep_on_the_embedded_cluster_with_exit_code_130(tmp_path):
    """A terminal's Ctrl-C (SIGINT to the whole process group, the workers included) during a
    `bsplam sweep` of real runs, 400 steps each: seconds pass between the first run's end and
    the last's, so the Ctrl-C lands mid-sweep on a loaded machine too (at 60 steps the sweep
    sometimes ended first, exit 0)."""
    args = [BSPLAM, "sweep", "--worlds", "office", "--seeds", "1-4", "--max-steps", "400",
            "--workers", "1", "--out", str(tmp_path)]  # fmt: skip
    proc = subprocess.Popen(
        args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            with contextlib.suppress(OSError, ValueError, KeyError):
                if _summary(tmp_path)[0]:  # the first run is done
                    break
            time.sleep(0.2)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err.decode()[-3000:]
    assert b"Traceback" not in err, err.decode()[-3000:]
    rows, _ = _summary(tmp_path)
    status = {s: r["status"] for (_, s), r in rows.items()}
    assert sorted(status) == [1, 2, 3, 4]
    assert set(status.values()) <= {"ok", "interrupted", "pending"} and "ok" in status.values()
    assert set(status.values()) != {"ok"}
    for seed, st in status.items():
        metrics = tmp_path / f"office-{seed}" / "metrics.json"
        if st == "pending":
            assert not metrics.exists()
        else:  # complete outputs; an interrupted run says so
            assert json.loads(metrics.read_text())["interrupted"] is (st == "interrupted")
            assert (tmp_path / f"office-{seed}" / "trajectory_est.tum").is_file()
    assert _temporaries(tmp_path) == []


# -- a real Dask cluster: `dask scheduler` + 2 × `dask worker` on 127.0.0.1 --------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def dask_cluster(tmp_path_factory):
    """(scheduler address, the 2 workers' addresses); the processes are stopped by their ids."""
    from distributed import Client

    logs = tmp_path_factory.mktemp("dask-logs")
    addr = f"tcp://127.0.0.1:{_free_port()}"
    procs: list[subprocess.Popen] = []

    def start(name: str, args: list[str]) -> None:
        with (logs / f"{name}.log").open("wb") as log:
            procs.append(subprocess.Popen([DASK, *args], stdout=log, stderr=subprocess.STDOUT))

    try:
        start("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", addr.rsplit(":", 1)[1],
                            "--no-dashboard"])  # fmt: skip
        for i in range(2):
            start(f"worker-{i}", ["worker", addr, "--host", "127.0.0.1", "--nthreads", "1",
                                  "--no-nanny", "--no-dashboard", "--name", f"w{i}",
                                  "--local-directory", str(logs)])  # fmt: skip
        with Client(addr, timeout=60) as client:
            client.wait_for_workers(2, timeout=90)
            workers = set(client.scheduler_info()["workers"])
        yield addr, workers
    finally:
        for p in procs:
            p.terminate()
        deadline = time.monotonic() + 10
        for p in procs:
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def _untimed(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in TIMING_KEYS}


def test_sweep_on_a_real_dask_cluster_uses_both_workers_and_reruns_reproduce(
    dask_cluster, tmp_path, monkeypatch
):
    addr, workers = dask_cluster
    out = tmp_path / "sweep"
    args = [BSPLAM, "sweep", "--worlds", "office,curves", "--seeds", "1-2", "--kidnap", "random",
            "--max-steps", "30", "--scheduler", addr, "--out", str(out)]  # fmt: skip
    first = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr[-3000:]
    rows, agg = _summary(out)
    assert sorted(rows) == [("curves", 1), ("curves", 2), ("office", 1), ("office", 2)]
    assert all(r["status"] == "ok" and not r["skipped"] for r in rows.values()), rows
    assert {r["worker"] for r in rows.values()} == workers  # both workers ran runs
    assert all(r["steps"] <= 30 for r in rows.values())
    for world in ("office", "curves"):
        assert agg[world]["ok"] == 2 and set(agg[world]["coverage"]) == {"mean", "median", "p95"}
    for (world, seed), _r in rows.items():
        run_dir = out / f"{world}-{seed}"
        for name in ("metrics.json", "trajectory_gt.tum", "trajectory_est.tum", "map.yaml",
                     "map.pgm", "curves.json", "figures/map.png"):  # fmt: skip
            assert (run_dir / name).is_file(), name
    with (out / "summary.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 4
    assert (out / "figures" / "summary.png").is_file() and _temporaries(out) == []

    # The rerun skips every run (nothing is submitted: the cluster is not needed).
    t0 = time.perf_counter()
    again = subprocess.run(args, capture_output=True, text=True, timeout=120)
    rerun_s = time.perf_counter() - t0
    assert again.returncode == 0, again.stderr[-3000:]
    rows2, _ = _summary(out)
    assert all(r["skipped"] and r["worker"] == rows[k]["worker"] for k, r in rows2.items())
    print(f"rerun of a finished sweep: {rerun_s:.1f} s")

    # `bsplam run` with the row's command reproduces the sweep's run exactly.
    row = rows["office", 2]
    alone = tmp_path / "alone"
    cmd = shlex.split(row["command"])
    assert cmd[:3] == ["bsplam", "run", "office"]
    from bsplam.cli import main

    monkeypatch.setattr(sys, "argv", [*cmd, "--out", str(alone)])
    with pytest.raises(SystemExit) as done:
        main()
    assert done.value.code == 0
    swept = json.loads((out / "office-2" / "metrics.json").read_text())
    assert _untimed(json.loads((alone / "metrics.json").read_text())) == _untimed(swept)
