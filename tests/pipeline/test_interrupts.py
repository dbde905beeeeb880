"""SIGINT / SIGTERM sent to a real `bsplam run` / `bsplam replay` process while it steps: the
outputs of the steps done are complete and readable, metrics.json says `"interrupted": true`, no
temporary file is left, the exit code is 130 (issue 8, item 4)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

from bsplam.io.outputs import TMP_PREFIX, read_curves, read_occupancy_map, read_tum

LOGS = Path(__file__).parents[1] / "data" / "logs"
STARTED_TIMEOUT_S = 120.0  # [s] generous: the machine is shared and numba may compile first
EXIT_TIMEOUT_S = 60.0  # [s] from the signal to the exit, the final writes included


def _long_log(path: Path, scans: int) -> Path:
    """The first Intel scan repeated `scans` times, 0.1 s apart: a replay of many scans that
    takes little to build."""
    line = next(
        ln for ln in (LOGS / "intel_head.clf").read_text().splitlines() if ln.startswith("FLASER")
    )
    tok = line.split()
    t0 = float(tok[-3])
    rows = [" ".join([*tok[:-3], f"{t0 + 0.1 * k:.6f}", *tok[-2:]]) for k in range(scans)]
    path.write_text("\n".join(rows) + "\n")
    return path


def _interrupt_once_stepping(cmd: list[str], sig: int) -> tuple[int, str]:
    """Start `cmd`, wait for its first progress line on standard error (it is stepping, see
    bsplam.progress: a line every few seconds without a terminal), send `sig`; (exit code, stderr)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + STARTED_TIMEOUT_S
        seen = []
        while time.monotonic() < deadline:
            line = proc.stderr.readline()
            if not line:
                break  # the process ended before stepping long enough
            seen.append(line)
            if " steps" in line or " scans" in line:
                proc.send_signal(sig)
                break
        _, rest = proc.communicate(timeout=EXIT_TIMEOUT_S)
        return proc.returncode, "".join(seen) + rest
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _check_complete(out: Path, key: str) -> dict:
    m = json.loads((out / "metrics.json").read_text())
    assert m["interrupted"] is True
    t, poses = read_tum(out / "trajectory_est.tum")
    assert len(poses) == m[key] > 0
    assert len(read_tum(out / "trajectory_odom.tum")[1]) == m[key]
    read_curves(out / "curves.json")
    assert read_occupancy_map(out / "map.yaml").cells.size > 0
    assert (out / "figures" / "map.png").stat().st_size > 0
    assert not [p for p in out.rglob(f"{TMP_PREFIX}*")]
    return m


def test_sigterm_during_run(tmp_path: Path) -> None:
    """SIGTERM (a job scheduler's stop) raises like Ctrl-C in the step loop."""
    sig = signal.SIGTERM
    out = tmp_path / "o"
    cmd = [
        sys.executable,
        "-m",
        "bsplam",
        "run",
        "lirmm",
        "--max-steps",
        "20000",
        "--out",
        str(out),
    ]
    code, err = _interrupt_once_stepping(cmd, sig)
    assert code == 130, err[-2000:]
    m = _check_complete(out, "steps")
    assert m["steps"] < 20000 and not m["exploration_complete"]
    assert len(read_tum(out / "trajectory_gt.tum")[1]) == m["steps"]
    assert "Traceback" not in err


def test_sigint_during_replay(tmp_path: Path) -> None:
    """Ctrl-C: KeyboardInterrupt in the scan loop."""
    sig = signal.SIGINT
    log = _long_log(tmp_path / "long.clf", 30000)
    out = tmp_path / "o"
    code, err = _interrupt_once_stepping(
        [sys.executable, "-m", "bsplam", "replay", str(log), "--out", str(out)], sig
    )
    assert code == 130, err[-2000:]
    m = _check_complete(out, "scans_used")
    assert m["scans_used"] < 30000
    assert "Traceback" not in err
