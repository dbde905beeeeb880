"""Corner cases of whole commands (issue 8): open space with no laser return, bad options of
run / replay / sweep refused with one line, exit code 2 and nothing written."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from bsplam.io.outputs import read_tum
from bsplam.pipeline.run import execute_run

WORLD = Path(__file__).parents[1] / "data" / "worlds" / "two_rooms.yaml"
INTEL = Path(__file__).parents[1] / "data" / "logs" / "intel_head.clf"
OPEN_SPACE = """name: open_space
start: [20.0, 20.0, 0.0]
walls:
  - polygon: [[0, 0], [40, 0], [40, 40], [0, 40]]
"""


def test_open_space_falls_back_to_odometry_without_a_kidnap(tmp_path: Path) -> None:
    """Every beam reads range_max: no curve, no correction, the estimate is dead reckoning, and
    an empty view is not a kidnap."""
    world = tmp_path / "open.yaml"
    world.write_text(OPEN_SPACE)
    o = execute_run(str(world), seed=1, max_steps=60, out_dir=tmp_path / "o")
    m = o.metrics
    assert m["steps"] > 10 and m["curves"] == 0
    assert m["false_kidnap_detections"] == 0 and m["kidnaps"] == []
    _, est = read_tum(tmp_path / "o" / "trajectory_est.tum")
    _, odom = read_tum(tmp_path / "o" / "trajectory_odom.tum")
    np.testing.assert_allclose(
        [(p.x, p.y, p.theta) for p in est], [(p.x, p.y, p.theta) for p in odom], atol=1e-5
    )


def _bsplam(monkeypatch, capsys, *args: str) -> tuple[int, str]:
    """`bsplam ARGS` in this process through the console entry point: (exit code, stderr)."""
    from bsplam.cli import main

    monkeypatch.setattr(sys, "argv", ["bsplam", *args])
    code = 0
    try:
        main()
    except SystemExit as e:
        code = int(e.code or 0)
    return code, capsys.readouterr().err


def _refused(result: tuple[int, str], needle: str) -> None:
    code, err = result
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bsplam: error: ") and needle in lines[0]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["run", "lirm"], "did you mean 'lirmm'"),
        (["run", str(WORLD), "--kidnap", "12:1,2"], "--kidnap"),
        (["run", str(WORLD), "--kidnap", "12:nan,1,0"], "--kidnap"),
        (["run", str(WORLD), "--kidnap", "x:random"], "--kidnap"),
        (["run", str(WORLD), "--kidnap", "12:-3,1,0"], "outside"),
        (["run", str(WORLD), "--kidnap", "12:3.2,2.9,0"], "reach"),  # inside the pillar
        (["run", str(WORLD), "--max-steps", "-4"], "--max-steps"),
        (["replay", str(INTEL), "--max-scans", "0"], "--max-scans"),
        (["replay", "missing.clf"], "missing.clf"),
        (["replay", str(INTEL), "--relations", "missing.relations"], "missing.relations"),
        (["sweep", "--worlds", "lirm", "--seeds", "1"], "did you mean 'lirmm'"),
        (["sweep", "--worlds", str(WORLD), "--seeds", "3-1"], "--seeds"),
        (["sweep", "--worlds", str(WORLD), "--seeds", "1", "--max-steps", "0"], "--max-steps"),
        (["sweep", "--worlds", str(WORLD), "--seeds", "1", "--kidnap", "5:"], "--kidnap"),
        (["sweep", "--worlds", str(WORLD), "--seeds", "1", "--workers", "0"], "--workers"),
    ],
)
def test_bad_options_are_one_line_and_write_nothing(
    tmp_path: Path, monkeypatch, capsys, args: list[str], needle: str
) -> None:
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "o"
    _refused(_bsplam(monkeypatch, capsys, *args, "--out", str(out)), needle)
    assert not out.exists()


@pytest.mark.parametrize("command", ["run", "replay"])
def test_out_that_cannot_be_a_directory(tmp_path: Path, monkeypatch, capsys, command: str) -> None:
    """`--out` below a file cannot be created (a read-only directory is no test as root)."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    source = str(WORLD) if command == "run" else str(INTEL)
    _refused(_bsplam(monkeypatch, capsys, command, source, "--out", str(blocker / "sub")), "--out")
    assert blocker.read_text() == "x"


@pytest.mark.parametrize(
    "content", [b"", b"# comments only\n", bytes(range(256)) * 8, b"ODOM 0 0 0 0 0 0 1 h 0\n"]
)
def test_log_without_a_usable_scan_is_refused_before_writing(
    tmp_path: Path, monkeypatch, capsys, content
) -> None:
    log = tmp_path / "hopeless.clf"
    log.write_bytes(content)
    out = tmp_path / "o"
    _refused(_bsplam(monkeypatch, capsys, "replay", str(log), "--out", str(out)), "hopeless.clf")
    assert not out.exists()


def test_replay_warns_once_and_counts_skipped_lines(tmp_path: Path, monkeypatch, capsys) -> None:
    lines = INTEL.read_text().splitlines()
    bad = [i for i, ln in enumerate(lines) if ln.startswith("FLASER")][3]
    lines.insert(bad, "FLASER 3 1.0 garbage")
    log = tmp_path / "bad.clf"
    log.write_text("\n".join(lines) + "\n")
    code, err = _bsplam(monkeypatch, capsys, "replay", str(log), "--out", str(tmp_path / "o"))
    assert code == 0, err
    warnings = [ln for ln in err.splitlines() if "warning" in ln]
    assert len(warnings) == 1 and "skipped 1" in warnings[0] and f"line {bad + 1}" in warnings[0]
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["skipped_lines"] == 1
