"""One simulated SPLAM run (`bsplam run`): the robot explores a world it does not know.

The data of one step flows one way, each arrow in one method of `SplamRun`:
    true robot → scan (`_sense`) → features → localization (`_localize`) → kidnap detection and
    relocalization (`_watch_kidnap`) → map/tree update and exploration decision (`_explore`) →
    motion (`_move`) → records (`_record`).
The pipeline owns the simulator; the core pieces (features, localizer, explorer, kidnap logic) see
only scans, odometry increments and poses, never the truth.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose, wrap_angle
from bsplam.mapping.segmentation import SegmentationParams
from bsplam.pipeline.interrupts import deferred_interrupts, sigterm_as_interrupt
from bsplam.progress import PhaseCallback, no_phase
from bsplam.scan import Scan
from bsplam.sim.freespace import free_space
from bsplam.sim.laser import Laser
from bsplam.sim.params import STEP_S
from bsplam.sim.robot import SimRobot
from bsplam.sim.world import Kidnap, World

KIDNAP_CLEARANCE_M = 0.45  # random kidnap poses keep the disc this far from walls
KEYFRAME_DISTANCE_M = 0.5  # map update after this much travel since the last one...
KEYFRAME_ANGLE_RAD = 0.35  # ...or this much turning (20°: the laser's view changes markedly)
KEYFRAME_MIN_INLIERS = 0.5  # ...when at least half the scan's points lie on the map (trusted pose)
CONTACT_CLEARANCE_M = 0.1  # [m] a bumper contact with no map curve within the robot's radius plus
# this of the estimate is unexplained by the map (a kidnap sign, `KidnapDetector`)
COVERAGE_CURVE_EVERY = 10  # steps between samples of coverage over time (steps to 90 %, 95 %)
DEFAULT_MAX_STEPS = 30_000  # 50 simulated minutes: far beyond any built-in world's exploration


@dataclass(frozen=True)
class RunOptions:
    """What `bsplam run` was asked to do (CONTRACT §4)."""

    seed: int = 0
    kidnaps: tuple[Kidnap, ...] = ()
    odometry_only: bool = False
    max_steps: int = DEFAULT_MAX_STEPS
    explorer: str = "srt"
    record_scans: bool = False  # keep every step's (odometry pose, scan) for baselines
    loop_closure: bool = True  # the keyframe pose graph (`backend.loop_closure`) at the end, on
    # the map a detected kidnap puts aside, and at an SRT node out of reach or whose view changed


@dataclass
class KidnapRecord:
    """One kidnap as it happened, in the terms of CONTRACT §5 `kidnaps`."""

    step: int
    to: Pose  # world frame
    detected_step: int | None = None
    recovered_step: int | None = None
    pose_error_m: float | None = None
    heading_error_rad: float | None = None
    unresolvable: bool = False
    searches: dict[str, int] = field(default_factory=dict)  # relocalization outcome → count


@dataclass
class RunResult:
    """Everything a run produced: trajectories (start frame), the maps, counts and timings."""

    world: World
    options: RunOptions
    times: np.ndarray
    gt: np.ndarray  # (T, 3) true poses, start frame
    est: np.ndarray  # (T, 3) estimated poses, start frame (during a kidnap: the new map's frame)
    odom: np.ndarray  # (T, 3) dead reckoning, start frame
    scored: np.ndarray  # (T,) bool: steps counted by ate_rmse_m (not between kidnap and recovery)
    curves: list[Curve]
    tree: object
    keyframes: list[tuple[int, Pose, Scan]]  # (step, pose in the start frame, scan) map updates
    coverage: float
    collisions: int
    distance_m: float
    exploration_complete: bool
    kidnaps: list[KidnapRecord]
    false_kidnap_detections: int
    step_ms: np.ndarray
    wall_s: float
    interrupted: bool = False
    coverage_curve: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (step, cov.)
    recorded: list[tuple[Pose, Scan]] = field(default_factory=list)  # with `record_scans`
    extra: dict = field(default_factory=dict)  # more metrics.json keys
    online_est: np.ndarray | None = None  # (T, 3) `est` before loop closure (None: not closed)
    extra_figures: dict = field(default_factory=dict)  # what the kidnap figure draws


ProgressCallback = Callable[[int, int], None]


@dataclass
class RunOutcome:
    """What `execute_run` returns: the metrics written, the result, where it was written."""

    metrics: dict
    result: RunResult
    out_dir: Path


def run_metrics(r: RunResult) -> dict:
    """metrics.json of a run (CONTRACT §5)."""
    from bsplam.metrics import ate_rmse, heading_rmse, map_error

    first_kidnap = min((k.step for k in r.kidnaps), default=len(r.gt))
    before_kidnap = np.arange(len(r.gt)) < first_kidnap
    ms = r.step_ms if len(r.step_ms) else np.array([math.nan])
    return {
        "world": r.world.name,
        "seed": r.options.seed,
        "steps": int(len(r.gt)),
        "distance_m": r.distance_m,
        "exploration_complete": r.exploration_complete,
        "coverage": r.coverage,
        "ate_rmse_m": ate_rmse(r.est, r.gt, r.scored),
        "heading_rmse_rad": heading_rmse(r.est, r.gt, r.scored),
        "odometry_ate_rmse_m": ate_rmse(r.odom, r.gt, before_kidnap),
        "collisions": r.collisions,
        "map_error_m": map_error(r.curves, r.world.start, r.world),
        "tree_nodes": len(r.tree) if r.tree is not None else 0,
        "curves": len(r.curves),
        "kidnaps": [
            {
                "step": k.step,
                "to": list(k.to),
                "detected_step": k.detected_step,
                "recovered_step": k.recovered_step,
                "pose_error_m": k.pose_error_m,
                "heading_error_rad": k.heading_error_rad,
                **({"unresolvable": True} if k.unresolvable else {}),
                "searches": dict(k.searches),
            }
            for k in r.kidnaps
        ],
        "false_kidnap_detections": r.false_kidnap_detections,
        "odometry_only": r.options.odometry_only,
        "explorer": r.options.explorer,
        "ms_per_step": {
            "mean": float(np.mean(ms)),
            "p50": float(np.percentile(ms, 50)),
            "p95": float(np.percentile(ms, 95)),
        },
        "wall_s": r.wall_s,
        "interrupted": r.interrupted,
        **r.extra,
    }


class SplamRun:
    """The SPLAM system and its simulated world for one run; `run()` steps it to the end."""

    def __init__(self, world: World, options: RunOptions) -> None:
        from bsplam.kidnap.detector import KidnapDetector
        from bsplam.localization.localizer import Localizer
        from bsplam.mapping.curvemap import CurveMap

        self.world = world
        self.options = options
        # One SeedSequence per run; each consumer of randomness gets its own child stream.
        robot_ss, laser_ss, explore_ss, kidnap_ss = np.random.SeedSequence(options.seed).spawn(4)
        self.robot = SimRobot(world, np.random.default_rng(robot_ss))
        self.laser = Laser(world)
        self.laser_rng = np.random.default_rng(laser_ss)
        self.segmentation = SegmentationParams.from_laser(world.laser)  # the laser's noise model
        self.space = free_space(world)
        self.covered = self.space.new_coverage()
        self.explorer = make_explorer(options.explorer, world, np.random.default_rng(explore_ss))
        self.localizer = Localizer()
        self.curve_map = CurveMap()
        self.detector = KidnapDetector()
        kidnap_rng = np.random.default_rng(kidnap_ss)
        self.kidnap_plan = {
            k.step: k.to
            if k.to is not None
            else self.space.random_free_pose(kidnap_rng, KIDNAP_CLEARANCE_M)
            for k in sorted(options.kidnaps, key=lambda k: k.step)
        }
        self.kidnaps: list[KidnapRecord] = []
        self.false_detections = 0
        # Map frames: 0 is the start frame; a detected kidnap opens a new frame whose pose in the
        # start frame is unknown (None) until a merge carries it back into an older frame.
        self.frame = 0
        self.frame_in_start: dict[int, Pose | None] = {0: Pose.identity()}
        self.old = (
            None  # (OldMap, its CurveMap, its frame) while kidnapped: the auxiliary structure
        )
        self.keyframes: list[tuple[int, int, Pose, Scan]] = []  # (step, frame, pose, scan)
        self.keyframe_curves: dict[int, tuple[Curve, ...]] = {}  # step → its curves, robot frame
        self.new_map_steps: list[int] = []  # steps at which a detection started a new map
        self.coverage_curve: list[tuple[int, float]] = []
        self.recorded: list[tuple[Pose, Scan]] = []
        self.step = 0
        self.est_log: list[np.ndarray] = []  # each step's estimate (x, y, θ) in its frame...
        self.est_frames: list[int] = []  # ...this one
        self.odom_log: list[np.ndarray] = []  # each step's dead-reckoning pose (start frame)
        self.est_transforms: dict[int, tuple[int, Pose]] = {}  # merged frame → (older frame, T)
        self.kidnap_figures: list[dict] = []
        self.closures: list[int] = []  # steps at which a map was loop-closed during the run
        self._odom_prev = self.robot.odom_pose
        self._last_key: Pose | None = None
        self._correction: Pose | None = None  # this step's localization correction (detector)
        self._bumped = False
        self._phase: PhaseCallback = no_phase
        self._distance = 0.0
        self._collisions = 0
        self._done = False

    # -- one step, in data-flow order ----------------------------------------------------------
    def _apply_kidnap(self, step: int) -> None:
        to = self.kidnap_plan.get(step)
        if to is not None:
            self.robot.teleport(to)
            self.kidnaps.append(KidnapRecord(step, to))

    def _sense(self) -> Scan:
        true = self.robot.true_pose
        ranges = self.laser.true_ranges(true)
        scan = self.laser.noisy_scan(ranges, self.laser_rng)
        a = scan.angles
        ends = true.transform_points(np.column_stack([ranges * np.cos(a), ranges * np.sin(a)]))
        self.space.mark_beams(self.covered, np.array([true.x, true.y]), ends)  # `coverage`
        return scan

    def _localize(self, scan: Scan) -> tuple[Pose, object | None, list[Curve]]:
        from bsplam.mapping.fitting import extract_curves

        odom = self.robot.odom_pose
        delta = self._odom_prev.between(odom)
        self._odom_prev = odom
        observed = extract_curves(scan, segmentation=self.segmentation)
        if self.options.odometry_only:
            self.localizer.pose = self.localizer.pose.compose(delta)
            return self.localizer.pose, None, observed
        result = self.localizer.update(delta, scan, self.curve_map, observed)
        self._correction = result.predicted.between(result.pose)
        return result.pose, result.quality, observed

    def _contact_unexplained(self) -> bool:
        """The last move bumped into something while the map has no curve within the robot's
        radius + CONTACT_CLEARANCE_M of the estimated position."""
        if not self._bumped:
            return False
        pose = self.localizer.pose
        near = self.curve_map.nearest(np.array([[pose.x, pose.y]]))
        return bool(near.distance[0] > self.world.robot.radius + CONTACT_CLEARANCE_M)

    def _watch_kidnap(self, step: int, quality, parent_unreachable: bool) -> None:  # noqa: ANN001
        """Kidnap detection (the paper's two signs) and, on detection, the switch to a new map."""
        if self.options.odometry_only:
            return
        if not self.detector.update(
            quality, parent_unreachable, self._correction, self._contact_unexplained()
        ):
            return
        pending = [k for k in self.kidnaps if k.detected_step is None and k.step <= step]
        if pending:
            for k in pending:
                k.detected_step = step
        else:
            self.false_detections += 1
        self._start_new_map(pending)

    def _start_new_map(self, pending: list[KidnapRecord]) -> None:
        """Keep the map built so far aside (the paper's auxiliary structure) and restart the map,
        the tree and the pose at (0, 0, 0) in a new frame."""
        from bsplam.kidnap.recovery import OldMap
        from bsplam.mapping.curvemap import CurveMap

        if self.old is None:  # kidnapped again before a recovery: the first old map is kept
            tree, lost_at = self.explorer.tree, self.localizer.pose
            correction = self._close_current_map()
            if correction is not None:
                tree, lost_at = correction.tree(tree), correction.recent(lost_at)
            old = OldMap(self.curve_map.curves, tree, lost_at=lost_at)
            if old.resolvable:
                self.old = (old, self.curve_map, self.frame)
            else:  # nothing distinctive stored: the paper discards the old map
                for k in pending:
                    k.unresolvable = True
        self.new_map_steps.append(self.step)
        self.frame = max(self.frame_in_start) + 1
        self.frame_in_start[self.frame] = None
        self.curve_map = CurveMap()
        self.localizer.pose = Pose.identity()
        self.explorer.reset()
        self._last_key = None

    def _close_current_map(self) -> MapCorrection | None:
        """Beyond the paper: the keyframe pose graph (`backend.loop_closure`) over the current
        map's keyframes now, as the run's end does, when the map is about to be matched against
        (a detected kidnap puts it aside) or has shown itself inconsistent
        (`_on_parent_unreachable`). Online, a map drifts between loop closings (curves seed 0 at
        step 3049: keyframe RMSE 0.40 m, 0.54 m off the truth where a kidnap later landed;
        closed, 0.055 m), and a right match to a drifted map is a pose that far off. The
        keyframes, this map's estimates so far and the curve map are replaced by the corrected
        ones; the correction is returned for what the caller carries (tree, pose); None when off
        or with fewer than 2 keyframes."""
        from bsplam.backend.loop_closure import close_loops, corrected_trajectory, rebuild_map

        if not self.options.loop_closure or self.options.odometry_only:
            return None
        mine = [i for i, kf in enumerate(self.keyframes) if kf[1] == self.frame]
        if len(mine) < 2:
            return None
        in_frame = self._frames_in_frame(self.frame)
        steps = [t for t, f in enumerate(self.est_frames) if f in in_frame]
        epochs = self._epochs(len(self.est_log))
        entries = [(k, p, s) for k, _, p, s in (self.keyframes[i] for i in mine)]
        kfs = self._keyframes(entries, self.odom_log, epochs)
        self._phase(f"loop closure at step {self.step} over {len(kfs)} keyframes")
        closed = close_loops(kfs)
        est = np.array(
            [in_frame[self.est_frames[t]].compose(Pose(*self.est_log[t])).as_array() for t in steps]
        ).reshape(-1, 3)
        est = corrected_trajectory(est, epochs[steps], kfs, closed.poses)
        for t, e in zip(steps, est, strict=True):
            self.est_log[t] = e
            self.est_frames[t] = self.frame
        for i, kf, p in zip(mine, kfs, closed.poses, strict=True):
            self.keyframes[i] = (kf.step, self.frame, Pose(*p), kf.scan)
        self.curve_map = rebuild_map(kfs, closed.poses)
        self._phase(None)
        self.closures.append(self.step)
        return MapCorrection(kfs, closed.poses)

    def _on_parent_unreachable(self) -> None:
        """The explorer could not reach a node, or reached it and the scan there disagrees with
        the node's stored view: a kidnap (the paper's second sign) or, far more often, a map that
        drifted between the two visits (curves seed 0, kidnapped at step 3378 and merged: back at
        an old node at step 4507 the estimate was 0.23 m off the merged map's old part, and a
        divergence followed that ended in a false detection; loop-closed there, 0.021 m off, and
        the run ended with ATE 0.014 m). The map is loop-closed and the robot, the tree and the
        explorer's goal carried with it."""
        correction = self._close_current_map()
        if correction is None:
            return
        self.localizer.pose = correction.recent(self.localizer.pose)
        if self._last_key is not None:
            self._last_key = correction.recent(self._last_key)
        self.explorer.carry(correction.tree(self.explorer.tree), correction.recent)

    def _epochs(self, n: int) -> np.ndarray:
        """The tracking epoch of each of the first `n` steps: how many new maps were started up
        to it (keyframes of different epochs have no odometry edge between them)."""
        return np.searchsorted(np.array(self.new_map_steps, dtype=int), np.arange(n), "right")

    def _keyframes(self, entries, odom, epochs: np.ndarray) -> list:  # noqa: ANN001
        """(step, pose, scan) entries as `loop_closure.Keyframe`s, with each step's dead-reckoning
        pose from `odom` (per step, start frame) and its epoch."""
        from bsplam.backend.loop_closure import Keyframe

        return [
            Keyframe(k, p, Pose(*odom[k]), s, int(epochs[k]), self.keyframe_curves[k])
            for k, p, s in entries
        ]

    def _frames_in_frame(self, frame: int) -> dict[int, Pose]:
        """Each frame merged (directly or not) into `frame`, with its pose in it; `frame` itself
        at the identity."""
        roots = {f: self._root(f) for f in self.frame_in_start}
        return {f: T for f, (g, T) in roots.items() if g == frame}

    def _root(self, frame: int) -> tuple[int, Pose]:
        """The frame `frame` was last merged into (itself when never merged), and its pose there."""
        T, g = Pose.identity(), frame
        while g in self.est_transforms:
            older, T_g = self.est_transforms[g]
            T, g = T_g.compose(T), older
        return g, T

    def _explore(self, pose: Pose, scan: Scan, observed: list[Curve], quality):  # noqa: ANN001, ANN202
        decision = self.explorer.step(pose, scan, self._bumped)
        # a scan the map contradicts at this pose (correction refused: a kidnap, a wrong basin),
        # or taken while the detector suspects a kidnap, is not mapped, even at a new SRT node:
        # mapped, its walls of another place would agree with the next scans (and hide the kidnap
        # the detector needs a few such scans in a row to see), then contradict the right merge
        refused = quality is not None and not quality.corrected and not quality.nothing_to_match
        suspect = self.detector.suspect_count > 0
        if not (refused or suspect) and (
            decision.integrate_scan or self._is_keyframe(pose, quality)
        ):
            self.curve_map.integrate([c.transformed(pose) for c in observed], pose[:2])
            self.keyframes.append((self.step, self.frame, pose, scan))
            self.keyframe_curves[self.step] = tuple(observed)
            self._last_key = pose
        return decision

    def _is_keyframe(self, pose: Pose, quality) -> bool:  # noqa: ANN001
        """Beyond the paper (which updates the map only at new SRT nodes): also at a confidently
        localized pose KEYFRAME_DISTANCE_M or KEYFRAME_ANGLE_RAD from the last update, so the map
        grows ahead of the robot between nodes instead of leaving it on odometry there."""
        last = self._last_key
        if last is None:
            return False
        moved = (
            pose.distance_to(last) >= KEYFRAME_DISTANCE_M
            or abs(wrap_angle(pose.theta - last.theta)) >= KEYFRAME_ANGLE_RAD
        )
        if not moved:
            return False
        if self.options.odometry_only or quality is None:
            return True
        return quality.corrected and quality.inlier_share >= KEYFRAME_MIN_INLIERS

    def _relocalize(self, step: int, decision) -> bool:  # noqa: ANN001
        """While kidnapped, at each new SRT node: search the old map; merge on a unique,
        confirmed match (the paper's signature matching, eq. 3-5, final fit and merge). True when
        the maps were merged (the explorer then continues on the merged tree)."""
        from bsplam.kidnap.merge import merge_maps
        from bsplam.kidnap.recovery import RecoveryStatus

        if self.old is None or decision.new_node is None:
            return False
        old, old_map, old_frame = self.old
        tree = self.explorer.tree
        centers = tree.positions[::-1]
        before = list(self.curve_map.curves)
        reloc = old.relocalize(before, centers, tree)
        for k in self.kidnaps:
            if k.detected_step is not None and k.recovered_step is None:
                k.searches[reloc.status.value] = k.searches.get(reloc.status.value, 0) + 1
        if reloc.status is not RecoveryStatus.RECOVERED:
            return False
        T = reloc.transform
        merged = merge_maps(old_map, old.tree, before, tree, T)
        self.kidnap_figures.append(
            {
                "step": step,
                "old_curves": list(old.curves),
                "new_curves": before,
                "merged_curves": list(old_map.curves),
                "landmarks_old": reloc.match.stored if reloc.match else None,
                "landmarks_new": reloc.match.found if reloc.match else None,
                "transform": T,
                "kidnap_step": next(
                    (k.step for k in self.kidnaps if k.recovered_step is None), None
                ),
            }
        )
        new_frame = self.frame
        self.keyframes = [
            (k, old_frame, T.compose(p), s) if f == new_frame else (k, f, p, s)
            for k, f, p, s in self.keyframes
        ]
        self.est_transforms[new_frame] = (old_frame, T)
        self.curve_map = old_map
        self.localizer.pose = T.compose(self.localizer.pose)
        current = self.explorer.current
        self.explorer.adopt(merged.tree, merged.node_map.get(current, 0), self.localizer.pose)
        self.frame = old_frame
        self.old = None
        self._last_key = self.localizer.pose
        in_start = self._frames_in_start().get(old_frame)
        for k in self.kidnaps:
            if k.detected_step is not None and k.recovered_step is None:
                k.recovered_step = step
                if in_start is not None:
                    e = self.world.start.between(self.robot.true_pose).between(
                        in_start.compose(self.localizer.pose)
                    )
                    k.pose_error_m = math.hypot(e.x, e.y)
                    k.heading_error_rad = abs(e.theta)
        return True

    def _move(self, v: float, w: float) -> None:
        before = self.robot.true_pose
        res = self.robot.step(v, w)
        self._bumped = res.bumped
        self._collisions += int(res.bumped)
        self._distance += before.distance_to(res.true_pose)

    # -- the run ---------------------------------------------------------------------------------
    def run(
        self, progress: ProgressCallback | None = None, phase: PhaseCallback | None = None
    ) -> RunResult:
        """Step to the end; `progress(step, max_steps)` after each step, `phase(text)` when work
        besides the steps starts (a loop closure), `phase(None)` when the steps go on."""
        self._phase = phase or no_phase
        start = self.world.start
        gt, est, odom, step_ms = [], self.est_log, self.odom_log, []
        t_run = time.perf_counter()
        interrupted = False
        parent_unreachable = False
        # a signal is recorded and the loop stops between steps: raised inside compiled code
        # (numba) a KeyboardInterrupt becomes a SystemError and loses the run
        with deferred_interrupts() as stop:
            try:
                for step in range(self.options.max_steps):
                    if stop:
                        break
                    t0 = time.perf_counter()
                    self.step = step
                    self._apply_kidnap(step)
                    scan = self._sense()
                    if self.options.record_scans:
                        self.recorded.append((self.robot.odom_pose, scan))
                    if step % COVERAGE_CURVE_EVERY == 0:
                        self.coverage_curve.append((step, self.space.coverage(self.covered)))
                    pose, quality, observed = self._localize(scan)
                    self._watch_kidnap(step, quality, parent_unreachable)
                    pose = self.localizer.pose  # a detected kidnap restarts it at (0, 0, 0)
                    decision = self._explore(pose, scan, observed, quality)
                    parent_unreachable = decision.parent_unreachable
                    merged = self._relocalize(step, decision)
                    gt.append(start.between(self.robot.true_pose).as_array())
                    est.append(self.localizer.pose.as_array())  # after a merge: the merged frame
                    self.est_frames.append(self.frame)
                    odom.append(self.robot.odom_pose.as_array())
                    if parent_unreachable and not merged:  # after this step's records: the
                        self._on_parent_unreachable()  # closure corrects them with the rest
                    # the decision was the kidnap-time tree's: after a merge the explorer goes
                    # on with the merged tree's open nodes, however that tree had ended
                    if (decision.done or decision.stuck) and not merged:
                        self._done = decision.done
                        step_ms.append(1e3 * (time.perf_counter() - t0))
                        break
                    self._move(decision.v, decision.w)
                    step_ms.append(1e3 * (time.perf_counter() - t0))
                    if progress:
                        progress(step + 1, self.options.max_steps)
            except KeyboardInterrupt:  # raised by the caller's progress callback
                interrupted = True
            interrupted |= bool(stop)
        with deferred_interrupts() as came:  # a signal now would lose every step done
            result = self._result(gt, est, odom, step_ms, time.perf_counter() - t_run, interrupted)
        result.interrupted |= bool(came)
        return result

    def _result(self, gt, est, odom, step_ms, wall_s: float, interrupted: bool) -> RunResult:  # noqa: ANN001
        n = min(len(gt), len(est), len(odom), len(self.est_frames))
        est_start = np.array(est[:n]).reshape(-1, 3)
        in_start = self._frames_in_start()
        for i in range(
            n
        ):  # every estimate re-expressed in the start frame where its frame is known
            T = in_start.get(self.est_frames[i])
            if T is not None and Pose.identity() != T:
                est_start[i] = T.compose(Pose(*est_start[i])).as_array()
        scored = np.ones(n, dtype=bool)
        for k in self.kidnaps:
            end = k.recovered_step if k.recovered_step is not None else n
            scored[k.step : end] = False
        curves_frame = self.frame
        T_map = in_start.get(curves_frame) or Pose.identity()
        keyframes = [
            (k, in_start[f].compose(p), s)
            for k, f, p, s in self.keyframes
            if in_start.get(f) is not None
        ]
        curves = [c.transformed(T_map) for c in self.curve_map.curves]
        tree = self.explorer.tree
        extra: dict = {}
        online_est = None
        closing = self.options.loop_closure and not self.options.odometry_only
        if closing and keyframes and in_start.get(curves_frame) is not None:  # start-frame map
            online_est = est_start
            est_start, keyframes, curves, tree, extra = self._close_loops(
                est_start,
                np.array(odom[:n]).reshape(-1, 3),
                keyframes,
                curves,
                gt[:n],
                scored,
                self.explorer.tree.transformed(T_map),
            )
        return RunResult(
            world=self.world,
            options=self.options,
            times=STEP_S * np.arange(n),
            gt=np.array(gt[:n]).reshape(-1, 3),
            est=est_start,
            odom=np.array(odom[:n]).reshape(-1, 3),
            scored=scored,
            curves=curves,
            tree=tree,
            keyframes=keyframes,
            coverage_curve=np.array(self.coverage_curve, dtype=float).reshape(-1, 2),
            recorded=self.recorded,
            coverage=self.space.coverage(self.covered),
            collisions=self._collisions,
            distance_m=self._distance,
            exploration_complete=self._done,
            kidnaps=self.kidnaps,
            false_kidnap_detections=self.false_detections,
            step_ms=np.array(step_ms),
            wall_s=wall_s,
            interrupted=interrupted,
            extra=extra,
            online_est=online_est,
            extra_figures={"kidnap": self.kidnap_figures},
        )

    def _close_loops(self, est, odom, keyframes, curves, gt, scored, tree):  # noqa: ANN001,ANN202
        """The keyframe pose graph over the start-frame keyframes (`backend.loop_closure`): the
        corrected trajectory, keyframes, rebuilt curve map and tree (start frame), and the
        metrics of what it did (with the online trajectory's and map's errors beside them)."""
        from bsplam.backend.loop_closure import close_loops, corrected_trajectory, rebuild_map
        from bsplam.metrics import ate_rmse, map_error

        epochs = self._epochs(len(est))
        kfs = self._keyframes(keyframes, odom, epochs)
        self._phase(f"loop closure over {len(kfs)} keyframes")
        closed = close_loops(kfs)
        new_est = corrected_trajectory(est, epochs, kfs, closed.poses)
        new_curves = list(rebuild_map(kfs, closed.poses).curves)
        new_keyframes = [
            (k, Pose(*p), s) for (k, _, s), p in zip(keyframes, closed.poses, strict=True)
        ]
        new_tree = MapCorrection(kfs, closed.poses).tree(tree)
        gt_arr = np.array(gt).reshape(-1, 3)
        extra = {
            "online_ate_rmse_m": ate_rmse(est, gt_arr, scored),
            "online_map_error_m": map_error(curves, self.world.start, self.world),
            "loop_closure": {
                **closed.summary(len(kfs)),
                "during_run": list(self.closures),  # steps of the closures before the end
            },
        }
        return new_est, new_keyframes, new_curves, new_tree, extra

    def _frames_in_start(self) -> dict[int, Pose | None]:
        """Each frame's pose in the start frame, following the merges (new frame → older frame)."""
        out: dict[int, Pose | None] = {}
        for f in self.frame_in_start:
            g, T = self._root(f)
            base = self.frame_in_start.get(g)
            out[f] = None if base is None else base.compose(T)
        return out


@dataclass(frozen=True)
class MapCorrection:
    """A loop closure's correction of a map: its keyframes (online poses) and their corrected
    poses (N, 3)."""

    keyframes: list
    poses: np.ndarray

    def tree(self, tree):  # noqa: ANN001,ANN201
        """The exploration tree with its nodes and abandoned points moved with the correction of
        the nearest keyframe (`loop_closure.carried`)."""
        from bsplam.backend.loop_closure import carried

        nodes = carried(np.array([n.pose for n in tree.nodes]), self.keyframes, self.poses)
        abandoned = tree.abandoned
        points = np.column_stack([abandoned, np.zeros(len(abandoned))])
        dropped = carried(points, self.keyframes, self.poses)
        return tree.moved([Pose(*p) for p in nodes], dropped[:, :2])

    def recent(self, pose: Pose) -> Pose:
        """A pose placed after the last keyframe (the robot's), moved with that keyframe: its
        pose relative to it kept."""
        from bsplam.backend.loop_closure import with_keyframe

        return Pose(*with_keyframe(pose, self.keyframes[-1], self.poses[-1]))


def make_explorer(name: str, world: World, rng: np.random.Generator):  # noqa: ANN201
    """The exploration strategy: the paper's SRT, or the frontier baseline."""
    from bsplam.exploration.srt import SRTExplorer, SRTParams

    if name == "frontier":
        from bsplam.exploration.frontier import FrontierExplorer, FrontierParams

        return FrontierExplorer(world.robot, FrontierParams(), rng)
    return SRTExplorer(world.robot, SRTParams.for_laser(world.laser), rng)


def occupancy_from_keyframes(
    r: RunResult, resolution: float = 0.05, before_step: int | None = None
):  # noqa: ANN201
    """The occupancy grid (start frame) of the map-update scans at their estimated poses; with
    `before_step`, only those taken before that step (the map a kidnap interrupted)."""
    from bsplam.mapping.occupancy import OccupancyGridBuilder

    builder = OccupancyGridBuilder(resolution)
    for k, pose, scan in r.keyframes:
        if before_step is None or k < before_step:
            builder.add_scan(pose, scan)
    return builder.grid()


def write_run_outputs(r: RunResult, out_dir: Path) -> dict:
    """Every output file of CONTRACT §5 under `out_dir`, each written atomically; metrics.json
    last, so its presence means the run's outputs are complete. Returns the metrics."""
    from bsplam.io.outputs import (
        prepare_out_dir,
        write_curves,
        write_metrics,
        write_occupancy_map,
        write_tum,
    )
    from bsplam.io.run_figures import write_kidnap_figure, write_map_figure

    out = prepare_out_dir(out_dir)
    metrics = run_metrics(r)
    for name, traj in (("gt", r.gt), ("est", r.est), ("odom", r.odom)):
        write_tum(out / f"trajectory_{name}.tum", r.times, [Pose(*p) for p in traj])
    write_occupancy_map(out / "map.yaml", occupancy_from_keyframes(r))
    write_curves(out / "curves.json", r.curves)
    write_map_figure(out / "figures" / "map.png", r, metrics)
    if r.kidnaps:
        write_kidnap_figure(out / "figures" / "kidnap.png", r)
    write_metrics(out / "metrics.json", metrics)
    return metrics


def check_kidnaps(world: World, kidnaps: tuple[Kidnap, ...]) -> None:
    """`InputError` for a kidnap pose in a wall or outside the space connected to the start."""
    from bsplam.errors import InputError

    space = None
    for k in kidnaps:
        if k.to is None:
            continue
        where = f"--kidnap {k.step}:{k.to.x:g},{k.to.y:g},{k.to.theta:g}"
        if world.distance_to_walls(np.array([[k.to.x, k.to.y]]))[0] <= world.robot.radius:
            raise InputError(f"{where}: the robot's disc would touch a wall there")
        space = space or free_space(world)
        i, j = space.cell_of(np.array([[k.to.x, k.to.y]]))[0]
        inside = 0 <= j < space.free.shape[0] and 0 <= i < space.free.shape[1]
        if not inside or not space.free[j, i]:
            raise InputError(f"{where}: the pose is outside the space the robot can reach")


def execute_run(
    world_ref: str | World,
    seed: int = 0,
    kidnaps: tuple[str, ...] | tuple[Kidnap, ...] = (),
    max_steps: int | None = None,
    out_dir: Path | None = None,
    odometry_only: bool = False,
    explorer: str = "srt",
    progress: ProgressCallback | None = None,
    record_scans: bool = False,
    loop_closure: bool = True,
    phase: PhaseCallback | None = None,
) -> RunOutcome:
    """Load, check, run and write one run; returns its metrics (what `bsplam run` and `bsplam
    sweep` do). Bad input raises `InputError` before anything is written."""
    from bsplam.errors import InputError
    from bsplam.io.options import parse_kidnap
    from bsplam.io.worldfile import load_world

    world = world_ref if isinstance(world_ref, World) else load_world(world_ref)
    parsed = tuple(parse_kidnap(k) if isinstance(k, str) else k for k in kidnaps)
    plan = parsed or world.kidnaps
    if len({k.step for k in plan}) != len(plan):
        raise InputError("--kidnap: two kidnaps at the same step")
    check_kidnaps(world, plan)
    if max_steps is not None and max_steps < 1:
        raise InputError(f"--max-steps {max_steps}: must be at least 1")
    if explorer not in ("srt", "frontier"):
        raise InputError(f"--explorer {explorer!r}: expected 'srt' or 'frontier'")
    options = RunOptions(
        seed=seed,
        kidnaps=plan,
        odometry_only=odometry_only,
        max_steps=max_steps or DEFAULT_MAX_STEPS,
        explorer=explorer,
        record_scans=record_scans,
        loop_closure=loop_closure,
    )
    out = Path(out_dir) if out_dir is not None else Path("runs") / f"{world.name}-{seed}"
    from bsplam.io.outputs import prepare_out_dir

    prepare_out_dir(out)  # refuse a bad --out before simulating anything
    with sigterm_as_interrupt():
        result = SplamRun(world, options).run(progress, phase)
    (phase or no_phase)(f"writing the outputs to {out}")
    with deferred_interrupts() as came:
        metrics = write_run_outputs(result, out)
    if came:  # a signal during the writing: the files are whole, metrics.json must say so
        from bsplam.io.outputs import write_metrics

        result.interrupted = True
        metrics["interrupted"] = True
        write_metrics(out / "metrics.json", metrics)
    return RunOutcome(metrics, result, out)


def execute_compare(
    world_ref: str | World,
    seed: int = 0,
    kidnaps: tuple[str, ...] = (),
    max_steps: int | None = None,
    out_dir: Path | None = None,
    explorer: str = "srt",
    progress: ProgressCallback | None = None,
    phase: PhaseCallback | None = None,
) -> RunOutcome:
    """The paper's Fig. 5: the localized run in `out_dir`, the odometry-only run with the same
    seed in `out_dir/odometry-only`, and `figures/compare.png` side by side."""
    from bsplam.io.run_figures import write_compare_figure

    loc = execute_run(
        world_ref, seed, kidnaps, max_steps, out_dir, False, explorer, progress, phase=phase
    )
    if loc.result.interrupted:
        return loc
    odo = execute_run(
        world_ref, seed, kidnaps, max_steps, loc.out_dir / "odometry-only", True, explorer,
        progress, phase=phase,
    )  # fmt: skip
    write_compare_figure(
        loc.out_dir / "figures" / "compare.png",
        [(odo.result, odo.metrics), (loc.result, loc.metrics)],
    )
    if odo.result.interrupted:
        loc.metrics["interrupted"] = True
    return loc
