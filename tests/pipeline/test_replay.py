"""`bsplam replay`: outputs of a replayed log, relations, bad input, interruption."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import signal
import sys
from pathlib import Path

import numpy as np
import pytest

from bsplam.errors import InputError
from bsplam.geometry.se2 import Pose
from bsplam.io.carmen import CarmenLog
from bsplam.io.outputs import TMP_PREFIX, read_curves, read_occupancy_map, read_tum
from bsplam.io.worldfile import load_world
from bsplam.pipeline.interrupts import deferred_interrupts
from bsplam.pipeline.replay import (
    ReplayOptions,
    default_out_dir,
    replay,
    replay_metrics,
    write_outputs,
)
from bsplam.sim.laser import Laser
from bsplam.sim.params import STEP_S
from bsplam.sim.robot import SimRobot

LOGS = Path(__file__).parents[1] / "data" / "logs"
INTEL = LOGS / "intel_head.clf"
MIT = LOGS / "mit_head.clf.gz"
CLINIC = LOGS / "clinic_head.clf.bz2"
DRIVE_TEST = Path(__file__).parents[1] / "localization" / "test_drive.py"


def _odometry_relations(path: Path, tmp_path: Path, pairs) -> Path:
    """A relations file whose ground truth is the log's own odometry (start frame free)."""
    recs = list(CarmenLog(path))
    lines = []
    for i, j in pairs:
        d = recs[i].odom_pose.between(recs[j].odom_pose)
        lines.append(f"{recs[i].timestamp:.6f} {recs[j].timestamp:.6f} {d.x} {d.y} 0 0 0 {d.theta}")
    p = tmp_path / "log.relations"
    p.write_text("\n".join(lines) + "\n")
    return p


@pytest.mark.parametrize(
    "log", [INTEL, MIT, CLINIC], ids=["flaser", "flaser361-gz", "robotlaser1-bz2"]
)
def test_replay_writes_every_output(tmp_path, log):
    out = tmp_path / "out"
    r = replay(log, ReplayOptions())
    write_outputs(r, out)
    names = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert names >= {
        "metrics.json",
        "trajectory_est.tum",
        "trajectory_odom.tum",
        "curves.json",
        "map.yaml",
        "map.pgm",
        "figures/map.png",
    }
    assert not [n for n in names if Path(n).name.startswith(TMP_PREFIX)]
    recs = list(CarmenLog(log))
    m = json.loads((out / "metrics.json").read_text())
    assert m["scans_used"] == len(recs) and m["skipped_lines"] == 0 and m["interrupted"] is False
    assert set(m["ms_per_scan"]) == {"mean", "p50", "p95"}
    # TUM stamps are the scans' ipc timestamps with microseconds; poses in the start frame
    t, poses = read_tum(out / "trajectory_odom.tum")
    np.testing.assert_allclose(t, sorted(r.timestamp for r in recs), atol=5e-7, rtol=0)
    first = (out / "trajectory_odom.tum").read_text().split()[0]
    assert len(first.split(".")[1]) == 6
    o0 = recs[0].odom_pose
    for rec, p in zip(sorted(recs, key=lambda x: x.timestamp), poses):
        expect = o0.between(rec.odom_pose)
        assert (p.x, p.y) == pytest.approx((expect.x, expect.y), abs=2e-6)
    assert len(read_curves(out / "curves.json")) == m["curves"]
    grid = read_occupancy_map(out / "map.yaml")
    assert grid.shape == r.grid.shape


def test_relations_block_and_perfect_odometry(tmp_path):
    rel = _odometry_relations(INTEL, tmp_path, [(0, 3), (2, 9), (4, 5)])
    r = replay(INTEL, ReplayOptions(relations=rel))
    m = replay_metrics(r)
    block = m["relations"]
    assert set(block) >= {"translational_error_m", "rotational_error_deg", "count"}
    assert set(block["translational_error_m"]) == {"mean", "std"}
    assert block["count"] == 3 and m["odometry_relations"]["count"] == 3
    assert m["odometry_relations"]["translational_error_m"]["mean"] < 1e-9


def test_max_scans(tmp_path):
    r = replay(MIT, ReplayOptions(max_scans=5))
    assert len(r.times) == 5 and not r.interrupted
    with pytest.raises(InputError, match="max-scans"):
        replay(MIT, ReplayOptions(max_scans=0))


def test_interrupt_keeps_what_was_done(tmp_path):
    def stop_after_four(done, total):
        if done == 4:
            raise KeyboardInterrupt

    r = replay(CLINIC, ReplayOptions(), stop_after_four)
    assert r.interrupted and len(r.times) == 4
    write_outputs(r, tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["interrupted"] is True and m["scans_used"] == 4
    assert len(read_tum(tmp_path / "trajectory_est.tum")[1]) == 4
    assert r.online_est is None and "loop_closure" not in m  # the online estimate, not closed


def test_default_out_dir():
    assert default_out_dir("/x/intel.clf.bz2") == Path("runs/intel")
    assert default_out_dir("fr-clinic.log.gz") == Path("runs/fr-clinic")


def _cli(monkeypatch, capsys, cwd: Path, *args: str) -> tuple[int, str, str]:
    """Run `bsplam ARGS` in this process through the console entry point: (exit code, out, err)."""
    from bsplam.cli import main

    monkeypatch.chdir(cwd)
    monkeypatch.setattr(sys, "argv", ["bsplam", *args])
    monkeypatch.setenv("COLUMNS", "120")
    with pytest.raises(SystemExit) as e:
        main()
    out, err = capsys.readouterr()
    return int(e.value.code or 0), out, err


def test_cli_replay(tmp_path, monkeypatch, capsys):
    rel = _odometry_relations(CLINIC, tmp_path, [(0, 5), (5, 12)])
    code, out, err = _cli(
        monkeypatch, capsys, tmp_path, "replay", str(CLINIC), "--relations", str(rel), "--out", "o"
    )
    assert code == 0, err
    assert "scans used" in out and "relation error" in out
    o = tmp_path / "o"
    assert (o / "figures" / "relations.png").read_bytes()[:4] == b"\x89PNG"
    head, *rows = (o / "relations.tsv").read_text().splitlines()
    assert head.split("\t")[:4] == ["t1", "t2", "error_m", "error_deg"] and len(rows) == 2
    head, *rows = (o / "localization.tsv").read_text().splitlines()
    assert head.split("\t")[:2] == ["t", "status"] and len(rows) == 20
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["relations"]["count"] == 2


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda d: d / "missing.clf", "missing.clf"),
        (lambda d: (d / "empty.clf").write_bytes(b"# nothing\n") and d / "empty.clf", "empty.clf"),
    ],
    ids=["missing", "no-scan"],
)
def test_cli_bad_log_is_one_line_exit_2(tmp_path, monkeypatch, capsys, make, match):
    path = make(tmp_path)
    code, _, err = _cli(monkeypatch, capsys, tmp_path, "replay", str(path), "--out", "o")
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bsplam: error:") and match in lines[0]
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_cli_out_is_a_file(tmp_path, monkeypatch, capsys):
    (tmp_path / "o").write_text("")
    code, _, err = _cli(monkeypatch, capsys, tmp_path, "replay", str(INTEL), "--out", "o")
    assert code == 2 and "not a directory" in err


def test_cli_warns_about_skipped_lines(tmp_path, monkeypatch, capsys):
    lines = INTEL.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith("FLASER"))
    lines.insert(k + 1, "FLASER 3 1.0 nan")
    log = tmp_path / "damaged.clf"
    log.write_text("\n".join(lines) + "\n")
    code, _, err = _cli(monkeypatch, capsys, tmp_path, "replay", str(log), "--out", "o")
    assert code == 0, err
    warn = [ln for ln in err.splitlines() if "warning" in ln]
    assert len(warn) == 1 and "skipped 1" in warn[0] and f"line {k + 2}" in warn[0]
    assert json.loads((tmp_path / "o" / "metrics.json").read_text())["skipped_lines"] == 1
    assert math.isfinite(Pose(*read_tum(tmp_path / "o" / "trajectory_est.tum")[1][-1]).x)


def test_sigterm_stops_like_ctrl_c(tmp_path):
    def terminate_at_three(done, total):
        if done == 3:
            os.kill(os.getpid(), signal.SIGTERM)

    r = replay(INTEL, ReplayOptions(), terminate_at_three)
    assert r.interrupted and len(r.times) == 3
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handler restored


def test_interrupt_while_writing_is_deferred(tmp_path):
    r = replay(INTEL, ReplayOptions())
    with deferred_interrupts() as came:
        os.kill(os.getpid(), signal.SIGINT)
        write_outputs(r, tmp_path)
    assert came == [signal.SIGINT]
    assert json.loads((tmp_path / "metrics.json").read_text())["scans_used"] == len(r.times)


def test_cli_interrupted_exits_130_with_complete_outputs(tmp_path, monkeypatch, capsys):
    from bsplam.pipeline import replay as replay_module

    real_step = replay_module.Replayer.step
    calls = []

    def step(self, rec):
        calls.append(1)
        if len(calls) == 6:
            os.kill(os.getpid(), signal.SIGTERM)
        real_step(self, rec)

    monkeypatch.setattr(replay_module.Replayer, "step", step)
    code, out, _ = _cli(monkeypatch, capsys, tmp_path, "replay", str(MIT), "--out", "o")
    assert code == 130
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    # the scan in progress when the signal came is finished, then the loop stops
    assert m["interrupted"] is True and m["scans_used"] == 6
    assert len(read_tum(tmp_path / "o" / "trajectory_est.tum")[1]) == 6
    assert not [p for p in (tmp_path / "o").rglob(f"{TMP_PREFIX}*")]


def test_odometry_only_estimate_is_dead_reckoning():
    r = replay(MIT, ReplayOptions(odometry_only=True))
    np.testing.assert_allclose(r.est[:, :2], r.odom[:, :2], atol=1e-9)
    assert r.curves == [] and replay_metrics(r)["odometry_only"] is True


def test_localized_replay_builds_a_curve_map():
    r = replay(MIT, ReplayOptions())
    m = replay_metrics(r)
    assert m["curves"] > 0 and m["keyframes"] >= 1
    assert sum(m["localization"].values()) == m["scans_used"]
    assert m["localization"].get("corrected", 0) >= m["scans_used"] // 2


def test_cli_interrupt_before_the_first_scan_writes_nothing(tmp_path, monkeypatch, capsys):
    from bsplam.pipeline import replay as replay_module

    def stop(self, rec):
        raise KeyboardInterrupt

    monkeypatch.setattr(replay_module.Replayer, "step", stop)
    code, _, err = _cli(monkeypatch, capsys, tmp_path, "replay", str(MIT), "--out", "o")
    assert code == 130 and "interrupted" in err
    assert not (tmp_path / "o" / "metrics.json").exists()


def _simulated_log(path: Path, seed: int) -> np.ndarray:
    """A ROBOTLASER1 log (laser at the robot's centre) of the simulated robot driving one lap of
    lirmm's west loop (tests/localization/test_drive.py's route and controls) back to its start;
    the true poses (start frame), one per scan."""
    spec = importlib.util.spec_from_file_location("test_drive", DRIVE_TEST)
    route = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(route)
    world = load_world("lirmm")
    robot_ss, laser_ss = np.random.SeedSequence(seed).spawn(2)
    robot = SimRobot(world, np.random.default_rng(robot_ss))
    laser = Laser(world)
    laser_rng = np.random.default_rng(laser_ss)
    lines, truth = [], []
    for k, (v, w) in enumerate([(0.0, 0.0), *route.scripted_controls(route.WEST_LOOP)]):
        if k:
            robot.step(v, w)
        s = laser.scan(robot.true_pose, laser_rng)
        o = robot.odom_pose
        n = len(s.ranges)
        t = f"{1000.0 + k * STEP_S:.6f}"
        pose = [repr(float(x)) for x in (o.x, o.y, o.theta)]
        lines.append(
            " ".join(
                ["ROBOTLASER1", "0", repr(s.angle_min), repr(s.angle_increment * (n - 1))]
                + [repr(s.angle_increment), repr(s.range_max), "0.01", "0", str(n)]
                + [repr(float(r)) for r in s.ranges]
                + ["0", *pose, *pose, "0", "0", "0", "0", "0", t, "sim", t]
            )
        )
        truth.append(world.start.between(robot.true_pose).as_array())
    path.write_text("\n".join(lines) + "\n")
    return np.array(truth)


def test_loop_closure_corrects_a_lap_back_to_the_start(tmp_path):
    """A simulated lap whose end sees its start again: the keyframe pose graph at the end brings
    the trajectory closer to the truth than the online estimate, and the map is rebuilt at the
    corrected poses; relations scored against the truth show both."""
    log = tmp_path / "lap.clf"
    truth = _simulated_log(log, seed=2)
    pairs = [(i, i + 50) for i in range(0, len(truth) - 50, 25)] + [(0, len(truth) - 1)]
    rel = tmp_path / "lap.relations"
    t = 1000.0 + STEP_S * np.arange(len(truth))
    rel.write_text(
        "".join(
            f"{t[i]:.6f} {t[j]:.6f} {d.x} {d.y} 0 0 0 {d.theta}\n"
            for i, j in pairs
            for d in [Pose(*truth[i]).between(Pose(*truth[j]))]
        )
    )
    r = replay(log, ReplayOptions(relations=rel, loop_closure=True))
    m = replay_metrics(r)
    err_closed = np.hypot(*(r.est[:, :2] - truth[:, :2]).T)
    err_online = np.hypot(*(r.online_est[:, :2] - truth[:, :2]).T)
    rmse = lambda e: math.sqrt(float(np.mean(e**2)))  # noqa: E731
    assert rmse(err_closed) < rmse(err_online)
    assert rmse(err_closed) <= 0.05
    lc = m["loop_closure"]
    assert lc["keyframes"] == m["keyframes"] and lc["loop_edges"] > 0
    assert m["relations"]["count"] == m["online_relations"]["count"] == len(pairs)
    closed, online = (
        m[k]["translational_error_m"]["mean"] for k in ("relations", "online_relations")
    )
    assert closed < online
    off = replay(log, ReplayOptions())  # the default: the online estimate
    np.testing.assert_array_equal(off.est, r.online_est)
    assert off.online_est is None and "loop_closure" not in replay_metrics(off)


FAR_WALL = [60.0, -80.0, 60.0, 80.0]  # [m] seen from the start, mapped by the first scan
SCREEN = [[5.0, -5.0, 5.0, -0.25], [5.0, 0.25, 5.0, 5.0]]  # near walls with a 0.5 m slit


@pytest.mark.parametrize("far_wall_moved", [False, True])
def test_new_ground_before_a_far_mapped_wall_is_mapped(far_wall_moved: bool) -> None:
    """A long-range laser maps a far wall, then drives 0.5 m up to near walls not in the map
    that hide the far wall but for a slit: too few points pair for a correction (refused), yet
    the beams through the slit confirm the far wall's samples, so the near walls are new ground
    and join the map. If the beams pass where the map's wall is (the wall stands 5 m farther),
    the prediction is contradicted and nothing is integrated."""
    from scene_helpers import SICK, world_of

    from bsplam.io.carmen import LogRecord
    from bsplam.localization.localizer import LocalizationStatus
    from bsplam.pipeline.replay import Replayer

    first = Laser(world_of([FAR_WALL]), SICK).scan(Pose(0.0, 0.0, 0.0))
    far = np.add(FAR_WALL, [5.0, 0.0, 5.0, 0.0]) if far_wall_moved else FAR_WALL
    at = Pose(0.5, 0.0, 0.0)
    second = Laser(world_of([list(far), *SCREEN]), SICK).scan(at)
    system = Replayer(ReplayOptions())
    system.step(LogRecord(0.0, Pose(0.0, 0.0, 0.0), first))
    mapped = len(system.curve_map)
    system.step(LogRecord(0.1, at, second))
    assert system.diagnostics[-1][1] == LocalizationStatus.MISMATCH.value
    assert system.pose == at  # the prediction stands
    if far_wall_moved:
        assert len(system.curve_map) == mapped
    else:
        assert len(system.curve_map) > mapped
        points = np.vstack([c.sample(0.1) for c in system.curve_map.curves])
        assert np.sum(np.abs(points[:, 0] - 5.0) < 0.05) > 50  # the screen, where it stands


L_ROOM = [  # an L-shaped room, 8 × 6 m with a 3 × 2 m notch: no turn maps it onto itself
    [-3.0, -3.0, 5.0, -3.0], [5.0, -3.0, 5.0, 1.0], [5.0, 1.0, 2.0, 1.0],
    [2.0, 1.0, 2.0, 3.0], [2.0, 3.0, -3.0, 3.0], [-3.0, 3.0, -3.0, -3.0],
]  # fmt: skip


@pytest.mark.parametrize("stale", [0, 4])
def test_stale_odometry_during_a_turn_is_not_counted_twice(stale: int) -> None:
    """The robot turns in place at 0.15 rad per scan; its odometry repeats its reading for
    `stale` scans mid-turn (the localizer tracks the turn from the scans meanwhile), then
    reports the whole turn since. Each estimate stays within 0.02 rad of the truth."""
    from scene_helpers import world_of

    from bsplam.io.carmen import LogRecord
    from bsplam.pipeline.replay import Replayer

    laser = Laser(world_of(L_ROOM))
    rng = np.random.default_rng(3)
    system = Replayer(ReplayOptions())
    odom = Pose(0.0, 0.0, 0.0)
    for k in range(16):
        truth = Pose(0.0, 0.0, 0.15 * k)
        if not 6 <= k < 6 + stale:
            odom = truth
        system.step(LogRecord(0.1 * k, odom, laser.scan(truth, rng)))
        assert abs(system.pose.theta - truth.theta) < 0.02, k


ROOM = [  # 9 × 4 m, the laser (4 m) sees the side walls and the east end
    [-3.0, -2.0, 4.0, -2.0], [4.0, -2.0, 4.0, 2.0], [4.0, 2.0, -3.0, 2.0], [-3.0, 2.0, -3.0, -2.0],
]  # fmt: skip
DOOR = [2.5, -2.0, 2.5, 2.0]  # [m] a partition across the room, closed for the first scans


@pytest.mark.parametrize("door_opens", [False, True])
def test_a_wall_the_laser_now_sees_through_leaves_the_map(door_opens: bool) -> None:
    """The robot drives east towards a closed partition, mapping it; then (door_opens) it is
    gone and the beams return from the end wall 1.5 m behind where it stood: the corrected
    keyframes remove it from the map and map the end wall. Kept closed, it stays."""
    from scene_helpers import world_of

    from bsplam.io.carmen import LogRecord
    from bsplam.pipeline.replay import Replayer

    closed, opened = Laser(world_of([*ROOM, DOOR])), Laser(world_of(ROOM))
    rng = np.random.default_rng(5)
    system = Replayer(ReplayOptions())
    for k in range(13):
        truth = Pose(0.1 * k, 0.0, 0.0)
        laser = opened if door_opens and k >= 6 else closed
        system.step(LogRecord(0.1 * k, truth, laser.scan(truth, rng)))
        assert math.hypot(system.pose.x - truth.x, system.pose.y - truth.y) < 0.02, k
    points = np.vstack([c.sample(0.05) for c in system.curve_map.curves])
    across = np.abs(points[:, 1]) < 1.8  # off the side walls
    on_door = np.sum(across & (np.abs(points[:, 0] - 2.5) < 0.05))
    on_end = np.sum(across & (np.abs(points[:, 0] - 4.0) < 0.05))
    if door_opens:
        assert system.seen_through_count >= 1
        assert on_door == 0 and on_end > 40  # 2 m of the end wall mapped
    else:
        assert system.seen_through_count == 0 and on_door > 40
