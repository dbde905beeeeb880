"""Nav2's AMCL as the kidnap-recovery baseline, through the PyPI `amcl` binding (0.1.2, GPL-3).

`amcl` is the optional `[baselines]` extra: it is imported only inside the functions that need it,
so that `import bsplam.baselines.amcl_baseline` works without it (see `amcl_available`).

What the binding is, as read from its wheel (symbols, disassembly) and checked by calls:
- Laser model: Nav2's **beam** model only (`BeamModel`, ray casting per particle and beam); the
  likelihood-field model Nav2 uses by default is not in the wheel, and the constructor refuses
  `laser_likelihood_max_dist`. Defaults below are Nav2's beam-model parameters.
- `update(scan, odom)` runs motion + sensor + resampling on every call: Nav2's node gates this
  on `update_min_d` / `update_min_a`; `AmclBaseline.update` does that gating (Nav2's defaults).
- `get_pose_mean()` is the weighted mean of *all* particles; Nav2 publishes the mean of the
  heaviest cluster, which the binding does not expose. While the cloud is multi-modal (just
  after a kidnap) the mean lies between the modes.
- Map cells: 0 free, 100 occupied, anything else unknown; rows are y (row 0 = lowest y). AMCL
  reads the origin as the *centre* of cell (0, 0) (ROS map_server means its corner): the origin
  is passed shifted by half a cell so that cell centres land where they belong.
- Unknown cells stop the beam model's rays like walls; random poses (recovery injection) are
  drawn only in free cells.
- `set_map` recreates the laser model and forgets `set_laser_pose`: the laser pose is set after
  every map. Bearings are taken in the robot frame, the laser's mounting angle folded into them.
- No global localization (`pf_init_model` is compiled in but not bound): `start_global` spreads
  the particles as a wide Gaussian over the map's free cells instead of uniformly.
- Randomness: the filter uses libc's `drand48`, reseeded by the binding itself in `pf_alloc`
  (wall-clock seconds) and by `pf_init` (a per-process counter); injected random poses come from
  an `std::random_device`-seeded generator that cannot be reached. We reseed `drand48` from the
  caller's generator after each initialisation, so runs repeat except for injected particles.
- Particle count: not exposed; covariance is (`get_pose_covariance`). KLD sampling keeps pf.c's
  pf_err 0.01 / pf_z 3 (Nav2's node sets 0.05 / 0.99, not settable here): for the same spread
  the binding keeps 4-10× the particles Nav2 would (e.g. 1363 vs 131 for 10 histogram bins).
- Nav2's `w_avg` (the average particle weight behind `alpha_slow`/`alpha_fast`) is the mean
  likelihood divided by the particle count, and `pf_init` starts with `max_particles`: the slow
  average starts ~max/min times below what tracking gives, and recovery injection fires only
  once it has caught up (time constant 1/alpha_slow = 1000 filter updates). A filter that has
  tracked for a while before a kidnap recovers; one started at the kidnap hardly ever does.
"""

from __future__ import annotations

import ctypes
import enum
import importlib.util
import math
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from bsplam.baselines.protocol import RecoveryResult, score_recovery
from bsplam.geometry.se2 import Pose, wrap_angle
from bsplam.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from bsplam.scan import Scan
from bsplam.sim.freespace import free_space
from bsplam.sim.world import World

TRUE_MAP_RESOLUTION = 0.05  # [m] the CONTRACT's map cell, same as the map bsplam builds
ROS_FREE, ROS_OCCUPIED, ROS_UNKNOWN = 0, 100, -1  # nav_msgs/OccupancyGrid cell values
# Nav2's "initialpose" covariance as RViz sends it: (0.5 m)², (0.5 m)², (π/12 rad)².
NAV2_INITIAL_COV = (0.25, 0.25, (math.pi / 12.0) ** 2)
GLOBAL_HEADING_VAR = (2.0 * math.pi) ** 2  # [rad²] a wrapped normal this wide is flat in θ
SEED_BOUND = 2**31  # drand48 seeds drawn in [0, 2³¹)


def amcl_available() -> bool:
    """True when the optional `amcl` binding is installed."""
    return importlib.util.find_spec("amcl") is not None


@dataclass(frozen=True)
class AmclConfig:
    """Nav2 AMCL parameters (nav2_params.yaml defaults unless the issue fixes them).

    Particles 500-5000 and recovery alphas 0.001 / 0.1 are the issue's (Nav2 ships 500-2000 and
    recovery off). The laser parameters are Nav2's beam-model ones (the binding has no other
    model; chi_outlier is unused by it, 0.0 as Nav2 passes). `update_min_d` [m] / `update_min_a`
    [rad]: the odometry motion (per axis, odometry frame) that triggers a filter update; 0 updates
    on every scan.
    """

    min_particles: int = 500
    max_particles: int = 5000
    recovery_alpha_slow: float = 0.001
    recovery_alpha_fast: float = 0.1
    alpha1: float = 0.2  # rotation noise from rotation
    alpha2: float = 0.2  # rotation noise from translation
    alpha3: float = 0.2  # translation noise from translation
    alpha4: float = 0.2  # translation noise from rotation
    alpha5: float = 0.2  # translation noise (omni model only)
    z_hit: float = 0.5
    z_short: float = 0.05
    z_max: float = 0.05
    z_rand: float = 0.5
    sigma_hit: float = 0.2  # [m]
    lambda_short: float = 0.1
    chi_outlier: float = 0.0
    max_beams: int = 60
    update_min_d: float = 0.25  # [m]
    update_min_a: float = 0.2  # [rad]
    robot_model_type: str = "differential"


def ros_cells(grid: OccupancyGrid) -> np.ndarray:
    """(rows, cols) int8 nav_msgs values of `grid`: 100 occupied, 0 free, −1 unknown."""
    classes = grid.classes()
    cells = np.full(classes.shape, ROS_UNKNOWN, np.int8)
    cells[classes == OCCUPIED] = ROS_OCCUPIED
    cells[classes == FREE] = ROS_FREE
    return cells


def true_map(world: World, resolution: float = TRUE_MAP_RESOLUTION) -> OccupancyGrid:
    """The world's walls as a certain occupancy grid in the **start frame** (CONTRACT §2).

    Occupied: cells a wall passes through; free: the cells connected to the start; unknown:
    the rest (outside the building, inside closed obstacles), as a surveyed map would show it.
    """
    to_start = world.start.inverse()
    seg = np.asarray(world.segments, dtype=float).reshape(-1, 4)
    ends = np.hstack([to_start.transform_points(seg[:, :2]), to_start.transform_points(seg[:, 2:])])
    arcs = np.asarray(world.arcs, dtype=float).reshape(-1, 5).copy()
    arcs[:, :2] = to_start.transform_points(arcs[:, :2])
    arcs[:, 3] -= world.start.theta
    local = replace(world, start=Pose.identity(), segments=ends, arcs=arcs, kidnaps=())
    space = free_space(local, resolution)
    classes = np.full(space.free.shape, UNKNOWN, np.int8)
    classes[space.free] = FREE
    classes[space.blocked] = OCCUPIED
    return OccupancyGrid.from_classes(classes, space.origin, resolution)


def _libc_srand48(seed: int) -> None:
    """Seed libc's drand48, the generator of the binding's particle filter."""
    ctypes.CDLL(None).srand48(ctypes.c_long(seed))


class AmclBaseline:
    """One AMCL filter on one map (map frame = the grid's frame), fed per step.

    `update(odom, scan)` takes the odometry pose (any fixed odometry frame, e.g. the start frame)
    and the scan of the same step, and returns the pose estimate in the map frame. Between filter
    updates the estimate follows the odometry from the last update (Nav2's map→odom transform).
    """

    def __init__(
        self, grid: OccupancyGrid, rng: np.random.Generator, config: AmclConfig | None = None
    ) -> None:
        import amcl

        cells = ros_cells(grid)
        if not np.any(cells == ROS_FREE):
            raise ValueError("AMCL needs a map with free cells (its random poses are drawn there)")
        self.config = cfg = config or AmclConfig()
        self.grid = grid
        self._rng = rng
        self._amcl = amcl
        self._filter = amcl.AMCL(
            cfg.min_particles,
            cfg.max_particles,
            cfg.recovery_alpha_slow,
            cfg.recovery_alpha_fast,
            amcl.MotionParameters(cfg.alpha1, cfg.alpha2, cfg.alpha3, cfg.alpha4, cfg.alpha5),
            amcl.LaserParameters(
                cfg.z_hit, cfg.z_short, cfg.z_max, cfg.z_rand, cfg.sigma_hit,
                cfg.lambda_short, cfg.chi_outlier, cfg.max_beams,
            ),
            cfg.robot_model_type,
        )  # fmt: skip
        half = 0.5 * grid.resolution  # AMCL's origin is cell (0, 0)'s centre
        self._filter.set_map(
            amcl.create_occupancy_grid_from_list(
                cells.tolist(), grid.resolution, grid.origin[0] + half, grid.origin[1] + half
            )
        )
        self._free_box = self._free_bounding_box(cells)
        self._laser_pose: Pose | None = None  # set on the first scan (set_map forgot any)
        self._pose: Pose | None = None
        self._pose_at_update: Pose | None = None
        self._odom_at_update: Pose | None = None
        self._initialised = False
        self._needs_update = True
        self.filter_updates = 0
        self.update_seconds: list[float] = []  # wall time of each filter update

    def set_pose(self, pose: Pose, cov: tuple[float, float, float] = NAV2_INITIAL_COV) -> None:
        """Initial belief (Nav2's "initialpose"): Gaussian at `pose`, diagonal `cov` [m², m², rad²]."""
        self._init(pose, cov)

    def start_global(self) -> None:
        """Global localization as near as the binding allows: a Gaussian over the free cells'
        bounding box (σ = half its size) with a flat heading, instead of Nav2's uniform spread."""
        x0, x1, y0, y1 = self._free_box
        centre = Pose(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0)
        self._init(centre, ((0.5 * (x1 - x0)) ** 2, (0.5 * (y1 - y0)) ** 2, GLOBAL_HEADING_VAR))

    @property
    def pose(self) -> Pose | None:
        """The current estimate (map frame), None before the first update."""
        return self._pose

    @property
    def covariance(self) -> np.ndarray:
        """(3, 3) covariance of all particles (x, y, θ) after the last filter update."""
        return np.asarray(self._filter.get_pose_covariance().to_list(), dtype=float)

    def update(self, odom: Pose, scan: Scan) -> Pose:
        """One step: odometry pose + scan → pose estimate in the map frame."""
        if not self._initialised:
            raise RuntimeError("call set_pose or start_global before update")
        if self._needs_update or self._moved_enough(odom):
            self._filter_update(odom, scan)
        else:
            self._pose = self._pose_at_update.compose(self._odom_at_update.between(odom))
        return self._pose

    def _init(self, pose: Pose, cov: tuple[float, float, float]) -> None:
        amcl = self._amcl
        self._filter.set_initial_pose(
            amcl.Vector3D(*pose), amcl.create_diagonal_covariance(*map(float, cov))
        )
        _libc_srand48(int(self._rng.integers(SEED_BOUND)))  # after pf_init, which reseeds it
        self._initialised = True
        self._needs_update = True  # Nav2 updates on the first scan after an initial pose

    def _moved_enough(self, odom: Pose) -> bool:
        """Nav2's shouldUpdateFilter: per-axis odometry motion since the last filter update."""
        last, cfg = self._odom_at_update, self.config
        return (
            abs(odom.x - last.x) > cfg.update_min_d
            or abs(odom.y - last.y) > cfg.update_min_d
            or abs(wrap_angle(odom.theta - last.theta)) > cfg.update_min_a
        )

    def _filter_update(self, odom: Pose, scan: Scan) -> None:
        amcl = self._amcl
        if scan.laser_pose != self._laser_pose:
            lp = scan.laser_pose  # Nav2: mounting angle 0 here, folded into the bearings below
            self._filter.set_laser_pose(amcl.Vector3D(lp.x, lp.y, 0.0))
            self._laser_pose = lp
        r = np.asarray(scan.ranges, dtype=float)
        with np.errstate(invalid="ignore"):  # NaN: no return
            ok = np.isfinite(r) & (r > scan.range_min)
        r = np.where(ok, np.minimum(r, scan.range_max), scan.range_max)  # Nav2: short → max
        bearings = np.asarray(scan.angles, dtype=float) + scan.laser_pose.theta
        s = amcl.create_laser_scan_from_list(
            np.column_stack([r, bearings]).tolist(), scan.range_max
        )
        t0 = time.perf_counter()
        self._filter.update(s, amcl.Vector3D(*odom))
        self.update_seconds.append(time.perf_counter() - t0)
        m = self._filter.get_pose_mean()
        self._pose = self._pose_at_update = Pose(m.x, m.y, float(wrap_angle(m.theta)))
        self._odom_at_update = odom
        self._needs_update = False
        self.filter_updates += 1

    def _free_bounding_box(self, cells: np.ndarray) -> tuple[float, float, float, float]:
        """(xmin, xmax, ymin, ymax) [m] of the free cells."""
        rows, cols = np.nonzero(cells == ROS_FREE)
        res, (ox, oy) = self.grid.resolution, self.grid.origin
        return (
            ox + cols.min() * res,
            ox + (cols.max() + 1) * res,
            oy + rows.min() * res,
            oy + (rows.max() + 1) * res,
        )


class KidnapStart(enum.Enum):
    """What AMCL does at the kidnap: keep tracking and rely on Nav2's random-particle recovery
    (it is not told), or restart by global localization (told, as by Nav2's
    reinitialize_global_localization service)."""

    TRACK = "track"
    GLOBAL = "global"


class Step(NamedTuple):
    """One step of a sequence: odometry pose (odometry frame), scan, true pose (map frame)."""

    odom: Pose
    scan: Scan
    truth: Pose


class AmclTrial(NamedTuple):
    """Estimates (map frame, (n, 3)) before and after the kidnap, the recovery score of the
    post-kidnap part, and the filter's work."""

    pre_estimates: np.ndarray
    post_estimates: np.ndarray
    result: RecoveryResult
    filter_updates: int
    median_update_ms: float


def run_kidnap_trial(
    grid: OccupancyGrid,
    initial_pose: Pose,
    pre: Sequence[Step],
    post: Sequence[Step],
    rng: np.random.Generator,
    config: AmclConfig | None = None,
    start: KidnapStart = KidnapStart.TRACK,
    initial_cov: tuple[float, float, float] = NAV2_INITIAL_COV,
) -> AmclTrial:
    """AMCL on `grid` over `pre` (tracking before the kidnap) then `post` (from the first scan
    after it), scored by the shared protocol on `post`.

    The filter starts at `initial_pose` (with `initial_cov`) at the first step of `pre`, or at
    the first step of `post` when `pre` is empty (then AMCL meets the kidnap with a fresh filter,
    whose recovery hardly ever fires: see the module notes). With `KidnapStart.GLOBAL` the filter
    is restarted by `start_global` at the first step of `post`.
    """
    if not post:
        raise ValueError("no post-kidnap steps to score")
    baseline = AmclBaseline(grid, rng, config)
    baseline.set_pose(initial_pose, initial_cov)
    pre_est = [baseline.update(s.odom, s.scan) for s in pre]
    if start is KidnapStart.GLOBAL:
        baseline.start_global()
    post_est = [baseline.update(s.odom, s.scan) for s in post]
    result = score_recovery(post_est, [s.truth for s in post])
    return AmclTrial(
        np.asarray(pre_est, dtype=float).reshape(-1, 3),
        np.asarray(post_est, dtype=float).reshape(-1, 3),
        result,
        baseline.filter_updates,
        1e3 * statistics.median(baseline.update_seconds),
    )
