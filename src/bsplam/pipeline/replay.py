"""One replay of a recorded CARMEN log (`bsplam replay`): localization and mapping, no exploration.

The log dictates the motion. The data of one scan flows one way, each arrow in one method of
`Replayer`:
    log record → odometry increment (`_predict`) → B-spline curves (`_features`) →
    estimated pose (`_localize`) → curve map, at keyframes (`_update_curve_map`) →
    occupancy grid (`_map`) → records (`_record`).
`replay()` reads the log lazily and feeds the replayer; with `loop_closure` the keyframe pose graph
(`backend.loop_closure`, as `bsplam run` closes its map) then corrects the trajectory and the curve
map, and a second pass over the log redraws the occupancy grid at the corrected poses. Off by
default: on Intel it brings the relation error from 0.067 to 0.029 m, and on MIT CSAIL it keeps
the map a building now that stale odometry is not counted twice (before, it moved the keyframes
20 m RMS and bent the map), but it has been measured on these two logs only.
`write_outputs()` writes DIR (CONTRACT §5 names, ipc timestamps in the TUM files);
`replay_metrics()` is metrics.json.

Every trajectory is in the start frame: the robot's first odometry pose is the origin.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import islice
from pathlib import Path

import numpy as np

from bsplam.backend.loop_closure import (
    Keyframe,
    close_loops,
    corrected_trajectory,
    rebuild_map,
)
from bsplam.errors import InputError
from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose
from bsplam.io.carmen import CarmenLog, LogRecord, LogStats, read_relations
from bsplam.io.outputs import (
    prepare_out_dir,
    write_curves,
    write_map_figure,
    write_metrics,
    write_occupancy_map,
    write_table,
    write_tum,
)
from bsplam.localization.localizer import (
    MIN_TESTED,
    FitQuality,
    LocalizationStatus,
    Localizer,
    LocalizerParams,
)
from bsplam.localization.visibility import seen_through
from bsplam.mapping.curvemap import CurveMap
from bsplam.mapping.fitting import extract_curves
from bsplam.mapping.occupancy import RESOLUTION, OccupancyGrid, OccupancyGridBuilder
from bsplam.metrics import RelationErrors, relation_errors
from bsplam.pipeline.interrupts import deferred_interrupts
from bsplam.progress import PhaseCallback, no_phase

ProgressCallback = Callable[[int, int], None]  # (scans done, expected total)
# A scan's curves join the curve map once the robot moved this far from the last keyframe: dense
# enough that consecutive keyframes overlap widely (a 4 m-range laser sees 3 m past it), sparse
# enough that the map is not refitted at every scan of a robot standing still.
KEYFRAME_DISTANCE = 0.3  # [m]
KEYFRAME_ANGLE = 0.2  # [rad]
SHORT_RELATION_S = 10.0  # [s] relations this short measure local tracking, not loop closure
STATUS_BIN_S = 20.0  # [s] time bins of the refused-correction share in figures/relations.png
# localization.tsv: per localized scan, the outcome and how far the correction moved the
# prediction (robot frame): where along a log the estimate goes wrong, scan by scan.
DIAGNOSTIC_COLUMNS = (
    "t", "status", "corr_x_m", "corr_y_m", "corr_theta_rad", "observed_curves", "matched_curves",
    "inlier_share", "rms_residual_m", "observable_dims", "map_tested", "map_agreement",
    "map_curves",
)  # fmt: skip
# Corrections that leave the pose a bare prediction against a map in view (or with nothing seen):
# integrating then would draw the walls a second time, shifted ...
_NO_INTEGRATION = (LocalizationStatus.MISMATCH, LocalizationStatus.NO_SCAN)
NEW_GROUND_AGREEMENT = 0.9  # ... unless the prediction's beams confirm this share of ≥ MIN_TESTED
# map samples they test: the map in view agrees with the prediction, and the refusal is new ground
# in front of it (a long-range laser entering an unmapped hall still sees mapped walls 50-80 m
# away; refusing the near walls kept the Freiburg clinic unmapped and refused for 250 scans)


def _new_ground(q: FitQuality) -> bool:
    """A refused correction whose prediction the map in view confirms (NEW_GROUND_AGREEMENT)."""
    return (
        q.status is LocalizationStatus.MISMATCH
        and q.map_tested >= MIN_TESTED
        and q.map_agreement >= NEW_GROUND_AGREEMENT
    )


@dataclass(frozen=True)
class ReplayOptions:
    """What `bsplam replay` was asked to do."""

    relations: Path | None = None  # Kümmerle et al. 2009 relations file of the log
    max_scans: int | None = None  # stop after this many scans
    odometry_only: bool = False  # localization off: the estimate is dead reckoning
    map_resolution: float = RESOLUTION  # [m] occupancy cells
    loop_closure: bool = False  # the keyframe pose graph at the end (module doc: why off)


@dataclass
class ReplayResult:
    """Everything a replay produced: per-scan records (start frame), maps, counts, timings."""

    log: Path
    options: ReplayOptions
    times: np.ndarray  # (T,) ipc timestamps [s], in log order
    est: np.ndarray  # (T, 3) estimated poses, start frame
    odom: np.ndarray  # (T, 3) dead reckoning, start frame
    curves: list[Curve]
    grid: OccupancyGrid
    stats: LogStats
    scan_ms: np.ndarray  # (T,) wall time of one scan through the system [ms]
    wall_s: float
    interrupted: bool
    relations: RelationErrors | None = None
    odometry_relations: RelationErrors | None = None
    online_est: np.ndarray | None = None  # (T, 3) `est` before the loop closure (None: not closed)
    online_relations: RelationErrors | None = None
    diagnostics: list[tuple] = field(default_factory=list)  # DIAGNOSTIC_COLUMNS rows
    extra: dict = field(default_factory=dict)


class Replayer:
    """The per-scan system: turns log records into poses and maps (one verb, `step`)."""

    def __init__(self, options: ReplayOptions) -> None:
        self.options = options
        self.localizer = Localizer(LocalizerParams(search_on_mismatch=True))
        self.curve_map = CurveMap()
        self.grid = OccupancyGridBuilder(options.map_resolution)
        self.origin: Pose | None = None  # first odometry pose: the start frame's origin
        self.last_odom: Pose | None = None  # the last fresh odometry reading
        self.before_stale: Pose | None = None  # the estimate when the odometry went stale
        self.last_keyframe: Pose | None = None
        self.keyframe_count = 0  # map updates
        self.seen_through_count = 0  # map curves removed for the laser seeing through them
        self.keyframes: list[Keyframe] = []  # ...kept for the loop closure (with `loop_closure`)
        self.status: Counter[str] = Counter()
        self.diagnostics: list[tuple] = []  # one DIAGNOSTIC_COLUMNS row per localized scan
        self.times: list[float] = []
        self.est: list[Pose] = []
        self.odom: list[Pose] = []

    @property
    def pose(self) -> Pose:
        """The estimated pose, start frame."""
        return self.localizer.pose

    def step(self, rec: LogRecord) -> None:
        delta = self._predict(rec)
        observed = self._features(rec)
        quality = self._localize(delta, rec, observed)
        self._update_curve_map(observed, quality, rec)
        self._map(rec)
        self._record(rec)

    def _predict(self, rec: LogRecord) -> Pose:
        """The motion (Δx, Δy, Δθ) to predict from the estimate, robot frame: the odometric
        increment since the last scan; none while the odometry repeats its last reading (stale);
        and when it moves again, the increment since that reading applied to the estimate from
        before the stale scans: their corrections tracked the motion the increment now reports
        (MIT CSAIL scans 321-325: 0.84 s of a turn, 0.79 rad of corrections, then +0.87 rad)."""
        if self.last_odom is None:
            self.origin = self.last_odom = rec.odom_pose
            return Pose.identity()
        if rec.odom_pose == self.last_odom:
            if self.before_stale is None:
                self.before_stale = self.pose
            return Pose.identity()
        delta = self.last_odom.between(rec.odom_pose)
        self.last_odom = rec.odom_pose
        if self.before_stale is None:
            return delta
        resumed, self.before_stale = self.before_stale.compose(delta), None
        return self.pose.between(resumed)

    def _features(self, rec: LogRecord) -> list[Curve]:
        """The scan's B-spline curves, robot frame (none when localization is off)."""
        if self.options.odometry_only:
            return []
        return extract_curves(rec.scan)

    def _localize(self, delta: Pose, rec: LogRecord, observed: list[Curve]) -> FitQuality | None:
        if self.options.odometry_only:
            self.localizer.pose = self.localizer.pose.compose(delta)
            return None
        result = self.localizer.update(delta, rec.scan, self.curve_map, observed)
        q = result.quality
        self.status[q.status.value] += 1
        c = result.predicted.between(result.pose)
        self.diagnostics.append(
            (rec.timestamp, q.status.value, c.x, c.y, c.theta, q.n_observed_curves,
             q.n_matched_curves, q.inlier_share, q.rms_residual_m, q.observable_dims,
             q.map_tested, q.map_agreement, len(self.curve_map))
        )  # fmt: skip
        return q

    def _update_curve_map(
        self, observed: list[Curve], quality: FitQuality | None, rec: LogRecord
    ) -> None:
        """Integrate the scan's curves at keyframes (KEYFRAME_DISTANCE / KEYFRAME_ANGLE apart),
        unless the correction failed on a map in view (then the pose is only a prediction) that
        does not confirm the prediction (`_new_ground`); a corrected keyframe first removes the
        map curves its laser sees through (`seen_through`)."""
        if quality is None or (quality.status in _NO_INTEGRATION and not _new_ground(quality)):
            return
        pose, last = self.pose, self.last_keyframe
        if last is not None:
            moved = last.between(pose)
            if (
                math.hypot(moved.x, moved.y) < KEYFRAME_DISTANCE
                and abs(moved.theta) < KEYFRAME_ANGLE
            ):
                return
        if quality.status is LocalizationStatus.CORRECTED:
            gone = seen_through(rec.scan, pose, self.curve_map)
            self.curve_map.remove(gone)
            self.seen_through_count += len(gone)
        self.curve_map.integrate([c.transformed(pose) for c in observed], pose[:2])
        self.last_keyframe = pose
        self.keyframe_count += 1
        if self.options.loop_closure:
            odom = self.origin.between(rec.odom_pose)
            kf = Keyframe(len(self.times), pose, odom, rec.scan, 0, tuple(observed))
            self.keyframes.append(kf)

    def _map(self, rec: LogRecord) -> None:
        self.grid.add_scan(self.pose, rec.scan)

    def _record(self, rec: LogRecord) -> None:
        self.times.append(rec.timestamp)
        self.est.append(self.pose)
        self.odom.append(self.origin.between(rec.odom_pose))


def check_inputs(log_path: str | Path, options: ReplayOptions) -> CarmenLog:
    """The log, once the options, the relations file and the log's first usable scan are
    checked (`InputError`), so that a bad input is refused before anything is written."""
    log = CarmenLog(Path(log_path))
    if options.max_scans is not None and options.max_scans < 1:
        raise InputError(f"--max-scans {options.max_scans}: must be at least 1")
    if options.relations:
        read_relations(options.relations)
    records = iter(log)
    next(records, None)  # a log without a usable scan raises here
    records.close()
    return log


def replay(
    log_path: str | Path,
    options: ReplayOptions,
    progress: ProgressCallback | None = None,
    phase: PhaseCallback | None = None,
) -> ReplayResult:
    """Replay the log; Ctrl-C or SIGTERM stops it early with what was done (`interrupted`: the
    online estimate, not loop-closed). `progress(scans, total)` after each scan, `phase(text)`
    when work besides the scans starts (counting the log's laser lines, the loop closure)."""
    phase = phase or no_phase
    log = check_inputs(log_path, options)
    relations = read_relations(options.relations) if options.relations else None
    system = Replayer(options)
    scan_ms: list[float] = []
    interrupted = False
    t_start = time.perf_counter()
    # a signal is recorded and the loop stops between scans (raised inside compiled code it
    # would become a SystemError)
    with deferred_interrupts() as stop:
        try:
            phase("counting the log's laser lines")
            total = log.count_laser_lines() if progress else 0
            phase(None)
            if options.max_scans is not None:
                total = min(total, options.max_scans)
            for k, rec in enumerate(islice(log, options.max_scans)):
                if stop:
                    break
                t0 = time.perf_counter()
                system.step(rec)
                scan_ms.append(1e3 * (time.perf_counter() - t0))
                if progress:
                    progress(k + 1, total)
        except KeyboardInterrupt:  # raised by the caller's progress callback
            interrupted = True
        interrupted |= bool(stop)
    if not system.times:
        raise KeyboardInterrupt  # stopped before the first scan: nothing to write
    with deferred_interrupts() as came:  # a signal now would lose every scan done
        result = _result(system, log, options, scan_ms, time.perf_counter() - t_start, interrupted)
        if options.loop_closure and not interrupted and len(system.keyframes) >= 2:
            phase(f"loop closure over {len(system.keyframes)} keyframes")
            _close_loops(result, system.keyframes, log)
        if relations is not None:
            result.relations = relation_errors(result.times, result.est, relations)
            result.odometry_relations = relation_errors(result.times, result.odom, relations)
            if result.online_est is not None:
                result.online_relations = relation_errors(
                    result.times, result.online_est, relations
                )
    result.interrupted |= bool(came)
    return result


def _close_loops(result: ReplayResult, keyframes: list[Keyframe], log: CarmenLog) -> None:
    """Beyond the paper, as `bsplam run` does at its end: the keyframe pose graph over the map
    updates (`backend.loop_closure`); the trajectory, curve map and occupancy grid of `result`
    replaced by the corrected ones (the grid redrawn in a second pass over the log's scans), the
    online trajectory kept beside them, and what the graph did in `extra`."""
    closed = close_loops(keyframes)
    result.online_est = result.est
    result.est = corrected_trajectory(
        result.est, np.zeros(len(result.est), dtype=int), keyframes, closed.poses
    )
    result.curves = list(rebuild_map(keyframes, closed.poses, clear_seen_through=True).curves)
    grid = OccupancyGridBuilder(result.options.map_resolution)
    for pose, rec in zip(result.est, islice(log, len(result.est)), strict=True):
        grid.add_scan(Pose(*pose), rec.scan)
    result.grid = grid.grid()
    result.extra["loop_closure"] = closed.summary(len(keyframes))


def _result(
    system: Replayer,
    log: CarmenLog,
    options: ReplayOptions,
    scan_ms: list[float],
    wall_s: float,
    interrupted: bool,
) -> ReplayResult:
    """The records, maps and counts of what `system` did, as one result."""
    return ReplayResult(
        log=log.path,
        options=options,
        times=np.array(system.times),
        est=np.array(system.est, float),
        odom=np.array(system.odom, float),
        curves=list(system.curve_map.curves),
        grid=system.grid.grid(),
        stats=log.stats,
        scan_ms=np.array(scan_ms),
        wall_s=wall_s,
        interrupted=interrupted,
        diagnostics=system.diagnostics,
        extra={
            "odometry_only": options.odometry_only,
            "keyframes": system.keyframe_count,
            "curves_seen_through": system.seen_through_count,
            "localization": dict(sorted(system.status.items())),
        },
    )


def _relations_block(err: RelationErrors | None) -> dict | None:
    return None if err is None else err.summary()


def replay_metrics(r: ReplayResult) -> dict:
    """metrics.json of a replay."""
    ms = r.scan_ms if len(r.scan_ms) else np.array([math.nan])
    steps = np.diff(r.odom[:, :2], axis=0)
    out = {
        "log": r.log.name,
        "scans_used": int(len(r.times)),
        "skipped_lines": r.stats.skipped_lines,
        "first_bad_line": r.stats.first_bad_line,
        "dropped_beams": r.stats.dropped_beams,
        "log_lines": r.stats.lines,
        "distance_m": float(np.sum(np.hypot(steps[:, 0], steps[:, 1]))),
        "duration_s": float(np.max(r.times) - np.min(r.times)),
        "curves": len(r.curves),
        "ms_per_scan": {
            "mean": float(np.mean(ms)),
            "p50": float(np.percentile(ms, 50)),
            "p95": float(np.percentile(ms, 95)),
        },
        "wall_s": r.wall_s,
        "interrupted": r.interrupted,
        **r.extra,
    }
    if r.relations is not None:
        out["relations"] = _relations_block(r.relations)
        out["odometry_relations"] = _relations_block(r.odometry_relations)
        if r.online_relations is not None:
            out["online_relations"] = _relations_block(r.online_relations)
    return out


def write_outputs(r: ReplayResult, out_dir: str | Path) -> Path:
    """DIR/metrics.json, trajectory_{est,odom}.tum, curves.json, map.yaml+pgm, figures/*.png.

    metrics.json is written last: its presence says the other files are complete. Wrap the call
    in `deferred_interrupts()` so that an interrupt cannot cut the set short.
    """
    out = prepare_out_dir(out_dir)
    order = np.argsort(r.times, kind="stable")  # TUM readers want ascending stamps (Intel jitters)
    t = r.times[order]
    write_tum(out / "trajectory_est.tum", t, [Pose(*p) for p in r.est[order]])
    write_tum(out / "trajectory_odom.tum", t, [Pose(*p) for p in r.odom[order]])
    write_curves(out / "curves.json", r.curves)
    write_occupancy_map(out / "map.yaml", r.grid)
    write_map_figure(
        out / "figures" / "map.png",
        r.grid,
        r.curves,
        [("odometry", r.odom, "tab:orange"), ("estimate", r.est, "tab:red")],
        title=_figure_title(r),
        limits=r.grid.extent() if r.grid.cells.size else None,
    )
    if r.diagnostics:
        write_table(out / "localization.tsv", DIAGNOSTIC_COLUMNS, r.diagnostics)
    if r.relations is not None:
        _write_relation_figure(out / "figures" / "relations.png", r)
        write_table(out / "relations.tsv", RELATION_COLUMNS, _relation_rows(r))
    write_metrics(out / "metrics.json", replay_metrics(r))
    return out


def _figure_title(r: ReplayResult) -> str:
    text = f"{r.log.name}: {len(r.times)} scans"
    if r.relations is not None and len(r.relations.translational):
        e = r.relations
        text += (
            f"; relation error {np.mean(e.translational):.3f} ± {np.std(e.translational):.3f} m, "
            f"{np.mean(e.rotational_deg):.2f}°"
        )
    return text


def _write_relation_figure(path: Path, r: ReplayResult) -> None:
    """Where along the log the estimate goes wrong, three panels against time since the first scan:
    every relation as a segment from t1 to t2 at the height of its error (drift accumulates over
    the span of the long ones: the loop closures); the short relations (< SHORT_RELATION_S) as
    points (local tracking); the share of scans per bin whose correction was refused."""
    import io

    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    from bsplam.io.outputs import atomic_write_bytes

    fig = Figure(figsize=(11, 8), dpi=110)
    spans, local, status = fig.subplots(3, 1, sharex=True, height_ratios=(3, 2, 1))
    t0 = float(np.min(r.times))
    for err, label, colour in (
        (r.odometry_relations, "odometry", "tab:orange"),
        (r.relations, "estimate", "tab:red"),
    ):
        if err is None or not len(err.translational):
            continue
        lo = np.minimum(err.t1, err.t2) - t0
        hi = np.maximum(err.t1, err.t2) - t0
        e = np.maximum(err.translational, 1e-4)
        segs = np.stack([np.column_stack([lo, e]), np.column_stack([hi, e])], axis=1)
        spans.add_collection(LineCollection(segs, colors=colour, lw=0.4, alpha=0.5, label=label))
        short = hi - lo < SHORT_RELATION_S
        local.semilogy(lo[short], e[short], ".", ms=2, color=colour, label=label)
    spans.set_yscale("log")
    spans.autoscale()
    spans.set_ylabel("relation error [m]\n(segment t1 → t2)")
    spans.legend(loc="upper right", fontsize=8)
    local.set_ylabel(f"error [m], relations\nshorter than {SHORT_RELATION_S:g} s")
    if r.diagnostics:
        t = np.array([d[0] for d in r.diagnostics]) - t0
        refused = np.array([d[1] == LocalizationStatus.MISMATCH.value for d in r.diagnostics])
        edges = np.arange(0.0, float(t.max()) + STATUS_BIN_S, STATUS_BIN_S)
        n, _ = np.histogram(t, edges)
        k, _ = np.histogram(t[refused], edges)
        status.stairs(k / np.maximum(n, 1), edges, color="tab:purple", fill=True, alpha=0.6)
        status.set_ylim(0, 1)
    status.set_ylabel("share of scans\nwith a refused\ncorrection")
    status.set_xlabel("time since the first scan [s]")
    for ax in (spans, local, status):
        ax.grid(True, which="major", lw=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue())


RELATION_COLUMNS = ("t1", "t2", "error_m", "error_deg", "odometry_error_m", "odometry_error_deg")


def _relation_rows(r: ReplayResult) -> list[tuple]:
    """relations.tsv: each matched relation's error, estimate and dead reckoning side by side."""
    e, o = r.relations, r.odometry_relations
    return list(
        zip(e.t1, e.t2, e.translational, e.rotational_deg, o.translational, o.rotational_deg)
    )


def default_out_dir(log_path: str | Path) -> Path:
    """runs/<log stem>, the stem without .clf/.log/.gz/.bz2 (intel.clf.bz2 → runs/intel)."""
    name = Path(log_path).name
    for suffix in (".bz2", ".gz", ".clf", ".log", ".txt"):
        name = name.removesuffix(suffix)
    return Path("runs") / (name or "log")
