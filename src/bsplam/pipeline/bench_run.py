"""Benchmarks of whole runs: `step_ms_p50` and the peak memory of a full `lirmm` run, and the
peak memory of the Intel replay (the whole log and its first quarter: memory must not grow with
the log's length beyond the map itself).

Numba compiles each jitted function in the first process that calls it and caches it on disk;
the compilation holds ~250 MB more at its peak than the run itself. The peaks are of runs with
the cache filled (a short unmeasured warm-up first); `first_run_peak_rss_mb` is the one-time
peak of a short run that compiles everything (an empty cache directory).

Each run goes in a child process (`bsplam ...` through `PEAK_LAUNCHER`) that reports its own
peak resident set, VmHWM of /proc/self/status: the peak of its own address space. `wait4`'s or
`getrusage`'s ru_maxrss would not do: Linux carries the resident set of the forked copy of the
parent into it across exec, so a bench started from a big process (`bsplam experiment all`: 650
MB) read that parent's size for every child.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

QUICK_STEPS = 200  # --quick: enough steps to check the keys
QUICK_SCANS = 200  # --quick: replay scans
BENCH_WORLD = "lirmm"
REPLAY_LOG = "intel.clf.bz2"
# Where the real logs are: $BSPLAM_DATA, else the team's shared data next to the repository (as
# `bsplam experiment` looks for them).
DATA_DIR = Path(os.environ.get("BSPLAM_DATA", "../shared/data"))


# `python -c PEAK_LAUNCHER PEAK_FILE ARGS...` runs `bsplam ARGS...` and, however it exits, writes
# its VmHWM [kB] to PEAK_FILE
PEAK_LAUNCHER = """
import runpy, sys
peak_file = sys.argv[1]
sys.argv = ["bsplam", *sys.argv[2:]]
try:
    runpy.run_module("bsplam", run_name="__main__")
finally:
    with open("/proc/self/status") as status:
        hwm = next(line.split()[1] for line in status if line.startswith("VmHWM:"))
    with open(peak_file, "w") as out:
        out.write(hwm)
"""


def _child(command: list[str], env: dict[str, str] | None = None) -> tuple[dict, float]:
    """metrics.json of `bsplam COMMAND --out TMP` run in a child process, and its peak RSS [MB]."""
    with tempfile.TemporaryDirectory() as tmp:
        peak_file = Path(tmp) / "peak_kb"
        out = Path(tmp) / "out"
        cmd = [sys.executable, "-c", PEAK_LAUNCHER, str(peak_file), *command, "--out", str(out)]
        with open(Path(tmp) / "stderr.txt", "w+b") as err:
            proc = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=err, env=env)
            if proc.returncode != 0:
                err.seek(0)
                raise subprocess.CalledProcessError(proc.returncode, cmd, stderr=err.read())
        metrics = json.loads((out / "metrics.json").read_text())
        peak_kb = float(peak_file.read_text())
    return metrics, peak_kb / 1024.0


def bench_run(opts) -> dict:  # noqa: ANN001 - bsplam.bench.BenchOptions
    """`step_ms_p50`: median wall time of one whole step of `bsplam run lirmm` (seed 0, a full
    exploration); `peak_rss_mb`: that run's peak resident memory (numba cache filled);
    `first_run_peak_rss_mb`: a QUICK_STEPS run compiling every jitted function it calls."""
    short = ["run", BENCH_WORLD, "--seed", "0", "--max-steps", str(QUICK_STEPS)]
    with tempfile.TemporaryDirectory() as cache:
        _, first = _child(short, {**os.environ, "NUMBA_CACHE_DIR": cache})
    _child(short)  # fills the cache the measured run uses
    metrics, peak = _child(short if opts.quick else short[:4])
    return {
        "step_ms_p50": round(metrics["ms_per_step"]["p50"], 3),
        "step_ms_p95": round(metrics["ms_per_step"]["p95"], 3),
        "run_steps": metrics["steps"],
        "peak_rss_mb": round(peak, 1),
        "first_run_peak_rss_mb": round(first, 1),
    }


def bench_replay_memory(opts) -> dict:  # noqa: ANN001 - bsplam.bench.BenchOptions
    """`replay_peak_rss_mb`: peak resident memory of `bsplam replay intel.clf.bz2` (the whole
    log); `replay_peak_rss_mb_quarter`: the same for its first quarter."""
    log = DATA_DIR / REPLAY_LOG
    if not log.is_file():
        return {"replay_peak_rss_mb": f"skipped (no {log}; set BSPLAM_DATA)"}
    from bsplam.io.carmen import CarmenLog

    lines = CarmenLog(log).count_laser_lines()
    full = min(lines, QUICK_SCANS) if opts.quick else None
    quarter = max((full or lines) // 4, 1)
    _child(["replay", str(log), "--max-scans", str(QUICK_SCANS)])  # fills the numba cache
    out = {}
    for key, scans in (("replay_peak_rss_mb", full), ("replay_peak_rss_mb_quarter", quarter)):
        args = ["replay", str(log)] + ([] if scans is None else ["--max-scans", str(scans)])
        metrics, peak = _child(args)
        out[key] = round(peak, 1)
        out[key.replace("peak_rss_mb", "scans")] = metrics["scans_used"]
    return out
