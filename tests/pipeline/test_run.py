"""`bsplam run` end to end on a small world whose truth the simulator knows (CONTRACT §4-5)."""

from __future__ import annotations

import copy
import dataclasses
import functools
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.interpolate import BSpline

from bsplam.geometry.se2 import Pose
from bsplam.io.outputs import read_tum
from bsplam.io.worldfile import load_world
from bsplam.pipeline.run import execute_run

WORLD = Path(__file__).parents[1] / "data" / "worlds" / "two_rooms.yaml"
TIMING_KEYS = {"ms_per_step", "wall_s"}


@pytest.fixture(scope="module")
def full_run(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("run")
    return execute_run(str(WORLD), seed=3, out_dir=out)


def test_exploration_completes_with_accurate_pose_and_map(full_run) -> None:
    m = full_run.metrics
    assert m["exploration_complete"] is True
    assert m["coverage"] >= 0.90
    assert m["collisions"] == 0
    assert m["ate_rmse_m"] <= 0.10
    assert m["ate_rmse_m"] <= 0.25 * m["odometry_ate_rmse_m"]
    assert m["map_error_m"] <= 0.05
    assert m["false_kidnap_detections"] == 0
    for key in ("world", "seed", "steps", "distance_m", "heading_rmse_rad", "tree_nodes",
                "curves", "kidnaps", "ms_per_step"):  # fmt: skip
        assert key in m


def test_trajectories_are_tum_in_the_start_frame(full_run) -> None:
    out, m = full_run.out_dir, full_run.metrics
    world = load_world(str(WORLD))
    rows = np.loadtxt(out / "trajectory_gt.tum")
    assert rows.shape == (m["steps"], 8)
    assert np.allclose(rows[:, 3:6], 0.0)  # z, qx, qy
    assert np.allclose(rows[:, 6] ** 2 + rows[:, 7] ** 2, 1.0)
    assert np.allclose(rows[0, 1:3], 0.0)  # the start frame's origin is the true start
    t, gt = read_tum(out / "trajectory_gt.tum")
    _, est = read_tum(out / "trajectory_est.tum")
    assert np.allclose(np.diff(t), 0.1)
    # the last true pose, taken back to the world frame, is where the robot stands: in free space
    last = world.start.compose(gt[-1])
    assert world.distance_to_walls(np.array([[last.x, last.y]]))[0] > world.robot.radius
    # ate_rmse_m is the plain RMSE of the files' positions (no alignment, no kidnap here)
    g = np.array([[p.x, p.y] for p in gt])
    e = np.array([[p.x, p.y] for p in est])
    assert math.isclose(float(np.sqrt(np.mean(np.sum((g - e) ** 2, axis=1)))), m["ate_rmse_m"],
                        abs_tol=1e-5)  # TUM keeps 6 decimals  # fmt: skip


def test_evo_reads_the_trajectories_without_alignment(full_run) -> None:
    pytest.importorskip("evo")
    from evo.core import metrics as evo_metrics
    from evo.tools import file_interface

    ref = file_interface.read_tum_trajectory_file(str(full_run.out_dir / "trajectory_gt.tum"))
    est = file_interface.read_tum_trajectory_file(str(full_run.out_dir / "trajectory_est.tum"))
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    rmse = ape.get_statistic(evo_metrics.StatisticsType.rmse)
    assert math.isclose(rmse, full_run.metrics["ate_rmse_m"], abs_tol=1e-5)


def test_curves_json_evaluates_with_scipy_and_gives_the_map_error(full_run) -> None:
    world = load_world(str(WORLD))
    data = json.loads((full_run.out_dir / "curves.json").read_text())
    assert len(data["curves"]) == full_run.metrics["curves"] > 0
    pts = []
    for c in data["curves"]:
        spl = BSpline(np.array(c["knots"]), np.array(c["control_points"]), c["degree"])
        u0, u1 = spl.t[spl.k], spl.t[-spl.k - 1]
        pts.append(spl(np.linspace(u0, u1, 50)))
    world_pts = world.start.transform_points(np.vstack(pts))
    d = world.distance_to_walls(world_pts)
    assert np.median(d) < 0.05  # the mapped curves lie on the true walls


def test_map_yaml_is_a_ros_map(full_run) -> None:
    meta = yaml.safe_load((full_run.out_dir / "map.yaml").read_text())
    assert meta["resolution"] == pytest.approx(0.05)
    assert set(meta) >= {
        "image",
        "resolution",
        "origin",
        "negate",
        "occupied_thresh",
        "free_thresh",
    }
    raw = (full_run.out_dir / meta["image"]).read_bytes()
    assert raw.startswith(b"P5")
    assert (full_run.out_dir / "figures" / "map.png").stat().st_size > 10_000
    assert not list(full_run.out_dir.rglob(".tmp-*"))


def _without_timing(m: dict) -> dict:
    return {k: v for k, v in m.items() if k not in TIMING_KEYS}


def test_same_seed_same_metrics(tmp_path: Path) -> None:
    a = execute_run(str(WORLD), seed=5, max_steps=150, out_dir=tmp_path / "a").metrics
    b = execute_run(str(WORLD), seed=5, max_steps=150, out_dir=tmp_path / "b").metrics
    c = execute_run(str(WORLD), seed=6, max_steps=150, out_dir=tmp_path / "c").metrics
    assert _without_timing(a) == _without_timing(b)
    assert _without_timing(a) != _without_timing(c)


def test_odometry_only_estimate_is_dead_reckoning(tmp_path: Path) -> None:
    o = execute_run(str(WORLD), seed=1, max_steps=300, out_dir=tmp_path, odometry_only=True)
    assert np.allclose(o.result.est, o.result.odom, atol=1e-9)
    assert o.metrics["ate_rmse_m"] == pytest.approx(o.metrics["odometry_ate_rmse_m"])
    assert o.metrics["kidnaps"] == [] and o.metrics["false_kidnap_detections"] == 0


def test_kidnap_is_detected_and_recovered(tmp_path: Path) -> None:
    world = load_world(str(WORLD))
    # carried from the first room back near the start, facing the other way
    to = world.start.compose(Pose(0.5, 0.0, math.pi / 2))
    o = execute_run(str(WORLD), seed=2, kidnaps=(f"400:{to.x},{to.y},{to.theta}",),
                    max_steps=2500, out_dir=tmp_path)  # fmt: skip
    (k,) = o.metrics["kidnaps"]
    assert k["step"] == 400
    assert k["detected_step"] is not None and k["detected_step"] - 400 <= 3
    assert k["recovered_step"] is not None
    assert k["pose_error_m"] <= 0.10 and k["heading_error_rad"] <= 0.05
    assert o.metrics["false_kidnap_detections"] == 0
    assert (tmp_path / "figures" / "kidnap.png").exists()


def test_the_map_kept_aside_has_no_scan_taken_after_the_kidnap(tmp_path: Path) -> None:
    """Every step a map update where the run allows one: the scans the detector suspects, from
    the kidnap to its declaration, are not mapped, so the old map kept aside is the map as it was
    before the kidnap and holds no keyframe taken after it. Fails if suspect scans are mapped (at
    every-step updates the kidnapped scan then agrees with the next ones: never declared)."""
    from bsplam.pipeline.run import RunOptions, SplamRun
    from bsplam.sim.world import Kidnap

    world = load_world(str(WORLD))
    to = world.start.compose(Pose(0.5, 0.0, math.pi / 2))
    seen: dict[int, tuple] = {}

    class EveryStep(SplamRun):
        def _is_keyframe(self, pose, quality) -> bool:  # noqa: ANN001
            return True

        def _watch_kidnap(self, step, quality, parent_unreachable) -> None:  # noqa: ANN001
            seen[step] = self.curve_map.curves
            super()._watch_kidnap(step, quality, parent_unreachable)

    # without the loop closure the map kept aside is the online map itself, comparable step by
    # step (closed, it is rebuilt from the same keyframes: the last assertion holds either way)
    options = RunOptions(seed=2, kidnaps=(Kidnap(400, to),), max_steps=404, loop_closure=False)
    run = EveryStep(world, options)
    run.run()
    (k,) = run.kidnaps
    assert k.detected_step is not None and k.detected_step > 400  # steps passed meanwhile
    assert run.old is not None
    _, old_map, old_frame = run.old

    def same(a: tuple, b: tuple) -> bool:
        return len(a) == len(b) and all(
            np.array_equal(x.control_points, y.control_points) and np.array_equal(x.knots, y.knots)
            for x, y in zip(a, b)
        )

    assert not same(seen[399], seen[400])  # the run maps every step before the kidnap
    assert same(old_map.curves, seen[400])  # the map before the first update after the kidnap
    assert same(old_map.curves, seen[k.detected_step])
    assert all(s < 400 for s, f, *_ in run.keyframes if f == old_frame)


def test_a_kidnap_before_anything_distinctive_was_mapped_is_unresolvable(tmp_path: Path) -> None:
    """`STEP:random` at step 3: a free pose drawn from the seed; the map then holds no zone
    signature, so the old map is discarded (the paper) and the kidnap says so."""
    world = load_world(str(WORLD))
    o = execute_run(str(WORLD), seed=0, kidnaps=("3:random",), max_steps=40, out_dir=tmp_path)
    (k,) = o.metrics["kidnaps"]
    assert world.distance_to_walls(np.array(k["to"][:2])[None])[0] > world.robot.radius
    assert k["detected_step"] is not None and k["detected_step"] - 3 <= 3
    assert k["unresolvable"] is True and k["recovered_step"] is None
    assert o.metrics["false_kidnap_detections"] == 0


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--max-steps", "0"], "--max-steps"),
        (["--kidnap", "12:abc"], "--kidnap"),
        (["--kidnap", "12:50,50,0"], "outside"),
        (["--kidnap", "12:5.0,1.0,0"], "wall"),
        (["--explorer", "astar"], "--explorer"),
    ],
)
def test_bad_options_exit_2_with_one_line(tmp_path: Path, args: list[str], needle: str) -> None:
    cmd = [sys.executable, "-m", "bsplam", "run", str(WORLD), "--out", str(tmp_path / "o"), *args]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_out_that_is_a_file_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    cmd = [sys.executable, "-m", "bsplam", "run", str(WORLD), "--out", str(f), "--max-steps", "5"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "--out" in p.stderr


def test_the_work_after_the_steps_is_named_on_standard_error(tmp_path: Path) -> None:
    """Without a terminal, the loop closure and the writing of the outputs each get a line on
    standard error when they start (on lirmm they take about half a minute after the last step)."""
    cmd = [sys.executable, "-m", "bsplam", "run", str(WORLD), "--out", str(tmp_path / "o"),
           "--max-steps", "150"]  # fmt: skip
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    lines = p.stderr.splitlines()
    closure = [i for i, ln in enumerate(lines) if "loop closure over" in ln and "keyframes" in ln]
    writing = [i for i, ln in enumerate(lines) if f"writing the outputs to {tmp_path / 'o'}" in ln]
    assert len(closure) == 1 and len(writing) == 1 and closure[0] < writing[0], p.stderr
    assert (tmp_path / "o" / "metrics.json").exists()


def test_loop_closure_reports_the_online_estimate_it_corrected(full_run) -> None:
    """The pose graph runs after the exploration: without it the same run's estimate is the
    online one, to the digit, and the corrected map is at least as close to the walls."""
    from bsplam.pipeline.run import RunOptions, SplamRun, run_metrics

    m = full_run.metrics
    lc = m["loop_closure"]
    assert lc["keyframes"] > 0 and lc["sequential_edges"] > 0 and lc["loop_edges"] > 0
    assert lc["odometry_edges"] == lc["keyframes"] - 1  # one epoch: no kidnap
    world = load_world(str(WORLD))
    unclosed = SplamRun(world, RunOptions(seed=3, loop_closure=False)).run()
    assert unclosed.online_est is None
    assert np.array_equal(full_run.result.online_est, unclosed.est)  # kept for online scoring
    online = run_metrics(unclosed)
    assert "loop_closure" not in online
    assert online["ate_rmse_m"] == m["online_ate_rmse_m"]
    assert online["map_error_m"] == m["online_map_error_m"]
    assert online["steps"] == m["steps"]
    assert m["map_error_m"] <= m["online_map_error_m"] + 0.005


@functools.cache
def _run_of_700_steps():  # noqa: ANN202
    """The test world's first 700 steps, loop closure off, and their true poses."""
    from bsplam.pipeline.run import RunOptions, SplamRun

    run = SplamRun(load_world(str(WORLD)), RunOptions(seed=2, max_steps=700, loop_closure=False))
    return run, run.run().gt


def _bent_run():
    """A 700-step run of the test world whose keyframes, estimates, map and tree are then bent
    (a frame that turned 0.3 mrad and slid 0.2 mm more each step, as a map drifting between loop
    closings), with the truth and the bent errors: (run, truth, map error, keyframe RMSE,
    estimate RMSE, rmse(steps, poses))."""
    from bsplam.backend.loop_closure import Keyframe, rebuild_map
    from bsplam.metrics import map_error
    from bsplam.pipeline.run import RunOptions

    run, truth = copy.deepcopy(_run_of_700_steps())
    run.options = RunOptions(seed=2, loop_closure=True)

    def bend(step: int) -> Pose:
        return Pose(2e-4 * step, -1e-4 * step, 3e-4 * step)

    tree = run.explorer.tree  # each node bent as the keyframe nearest it
    kf_xy = np.array([[p.x, p.y] for _, _, p, _ in run.keyframes])
    kf_of = [int(np.argmin(np.hypot(*(kf_xy - [n.pose.x, n.pose.y]).T))) for n in tree.nodes]
    node_bend = [bend(run.keyframes[i][0]).compose(n.pose) for i, n in zip(kf_of, tree.nodes)]
    run.explorer.tree = tree.moved(node_bend, tree.abandoned)
    run.keyframes = [(k, f, bend(k).compose(p), s) for k, f, p, s in run.keyframes]
    run.est_log[:] = [bend(t).compose(Pose(*e)).as_array() for t, e in enumerate(run.est_log)]
    kfs = [Keyframe(k, p, Pose(*run.odom_log[k]), s, 0, run.keyframe_curves[k])
           for k, _, p, s in run.keyframes]  # fmt: skip
    run.curve_map = rebuild_map(kfs, np.array([k.pose.as_array() for k in kfs]))
    run.localizer.pose = Pose(*run.est_log[-1])

    def rmse(steps: list[int], poses: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.sum((poses[:, :2] - truth[steps, :2]) ** 2, axis=1))))

    kf_steps = [k for k, *_ in run.keyframes]
    bent_kf = rmse(kf_steps, np.array([p.as_array() for _, _, p, _ in run.keyframes]))
    bent_est = rmse(list(range(len(run.est_log))), np.array(run.est_log))
    bent_map = map_error(run.curve_map.curves, run.world.start, run.world)
    assert bent_map > 0.05 and bent_kf > 0.1  # the bend is a real drift
    return run, truth, bent_map, bent_kf, bent_est, rmse


def _near_the_path(tree, truth: np.ndarray) -> float:  # noqa: ANN001
    """The largest distance of a tree node to the true path [m]."""
    return max(min(math.hypot(n.pose.x - t[0], n.pose.y - t[1]) for t in truth) for n in tree.nodes)


def test_the_map_a_detection_puts_aside_is_loop_closed_first() -> None:
    """A detected kidnap puts the map aside corrected by the keyframe pose graph: the new map is
    matched against that map, and its drift would become the merged pose's error. After the
    detection the bent map (`_bent_run`) kept aside lies on the true walls again, and the
    keyframes, the estimates so far and the pose where the robot was lost were brought back with
    it. Fails if the map is kept as it was."""
    from bsplam.metrics import map_error

    run, truth, bent_map, bent_kf, bent_est, rmse = _bent_run()
    world, last = run.world, len(run.est_log) - 1
    kf_steps = [k for k, *_ in run.keyframes]
    run._start_new_map([])
    assert run.old is not None
    old, old_map, old_frame = run.old
    assert old_frame == 0 and run.frame == 1 and run.curve_map is not old_map
    assert map_error(old_map.curves, world.start, world) < 0.3 * bent_map
    assert map_error(old.curves, world.start, world) < 0.3 * bent_map
    kf_after = np.array([p.as_array() for k, f, p, _ in run.keyframes if f == 0])
    assert rmse(kf_steps, kf_after) < 0.3 * bent_kf
    assert rmse(list(range(last + 1)), np.array(run.est_log)) < 0.3 * bent_est
    assert set(run.est_frames) == {0}
    lost = old.lost_at
    assert math.hypot(lost.x - truth[last, 0], lost.y - truth[last, 1]) < 0.05
    assert _near_the_path(old.tree, truth) < 0.1  # each node back on the path really driven


def test_a_node_that_cannot_be_reached_loop_closes_the_map_and_carries_the_robot() -> None:
    """The SRT's parent unreachable (blocked, or a view on arrival that does not match the
    node's) is most often a map that drifted between two visits: the map is loop-closed there and
    the robot, the tree and the move under way are carried with it, in the same frame. On the
    bent run (`_bent_run`) the pose, the map and the nodes are back near the truth. Fails if
    the event leaves the map as it was."""
    from bsplam.metrics import map_error

    run, truth, bent_map, *_ = _bent_run()
    last = len(run.est_log) - 1
    bent_pose = run.localizer.pose
    run._on_parent_unreachable()
    assert run.frame == 0 and run.old is None and run.closures == [run.step]
    assert map_error(run.curve_map.curves, run.world.start, run.world) < 0.3 * bent_map
    pose = run.localizer.pose
    err = math.hypot(pose.x - truth[last, 0], pose.y - truth[last, 1])
    assert err < 0.05 < math.hypot(bent_pose.x - truth[last, 0], bent_pose.y - truth[last, 1])
    tree = run.explorer.tree
    assert _near_the_path(tree, truth) < 0.1
    move = run.explorer._move
    if move is not None and move.goal_node is not None:  # the goal node, where it is now
        goal = tree.node(move.goal_node).pose
        assert move.goal == pytest.approx((goal.x, goal.y))


def test_a_node_out_of_reach_mid_run_is_closed_with_that_steps_records() -> None:
    """The parent-unreachable event comes with a step's decision, and that step may have made a
    keyframe (a new node): the closure then runs with the step's own records, and the run goes
    on in the same frame, on the truth. Fails if the closure runs before the step is recorded
    (it raised an IndexError mid-run on lirmm seed 4)."""
    from bsplam.pipeline.run import RunOptions, SplamRun

    class OutOfReach(SplamRun):
        fired: int | None = None

        def _explore(self, pose, scan, observed, quality):  # noqa: ANN001,ANN202
            d = super()._explore(pose, scan, observed, quality)
            made_keyframe = bool(self.keyframes) and self.keyframes[-1][0] == self.step
            if self.fired is None and self.step >= 300 and d.new_node and made_keyframe:
                self.fired = self.step
                return dataclasses.replace(d, parent_unreachable=True)
            return d

    run = OutOfReach(load_world(str(WORLD)), RunOptions(seed=2, max_steps=500))
    r = run.run()
    assert run.fired is not None and run.closures == [run.fired]
    assert len(r.gt) == len(r.online_est) == 500 and not r.kidnaps
    assert r.false_kidnap_detections == 0
    after = np.hypot(*(r.online_est[run.fired :, :2] - r.gt[run.fired :, :2]).T)
    assert after.max() < 0.05
