"""Shared scenes for the SRT tests: hand-made scans, small worlds, a true-pose exploration run."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bsplam.exploration.srt import Decision, SRTExplorer, SRTParams
from bsplam.geometry.se2 import Pose
from bsplam.scan import Scan
from bsplam.sim.freespace import free_space
from bsplam.sim.laser import Laser
from bsplam.sim.params import LaserParams, RobotParams
from bsplam.sim.robot import SimRobot
from bsplam.sim.world import World

LASER = LaserParams()
ROBOT = RobotParams()


def scan_from(ranges: np.ndarray, params: LaserParams = LASER) -> Scan:
    """A Scan of the default laser geometry with the given per-beam ranges [m]."""
    return Scan(
        ranges=np.asarray(ranges, dtype=float),
        angle_min=params.angle_min,
        angle_increment=params.angle_increment,
        range_min=params.range_min,
        range_max=params.range_max,
    )


def sector_scan(base: float, sectors: dict[tuple[float, float], float]) -> Scan:
    """Ranges `base` everywhere except in the given (deg_from, deg_to) sectors."""
    deg = np.degrees(LASER.angles)
    r = np.full(LASER.n_beams, base)
    for (a, b), value in sectors.items():
        r[(deg >= a) & (deg <= b)] = value
    return scan_from(r)


def world_of(segments: list[tuple[float, float, float, float]], start: Pose, arcs=()) -> World:
    return World(
        name="test",
        start=start,
        segments=np.array(segments, dtype=float).reshape(-1, 4),
        arcs=np.array(arcs, dtype=float).reshape(-1, 5),
    )


def polygon(points: list[tuple[float, float]]) -> list[tuple[float, float, float, float]]:
    return [(*points[i], *points[(i + 1) % len(points)]) for i in range(len(points))]


def three_rooms() -> World:
    """A 2 m corridor (y 4-6) with two rooms south and one north, doors 1.0-1.2 m."""
    walls = polygon([(0, 0), (10, 0), (10, 6), (8, 6), (8, 10), (2, 10), (2, 6), (0, 6)])
    walls += [
        (0, 4, 1.5, 4), (2.7, 4, 7.0, 4), (8.0, 4, 10, 4),  # corridor south wall, 2 doors
        (4.5, 0, 4.5, 4),  # room A | room B
        (2, 6, 4.5, 6), (5.5, 6, 8, 6),  # corridor north wall, door to room C
    ]  # fmt: skip
    return world_of(walls, Pose(1.0, 5.0, 0.0))


class Sim:
    """The true robot and laser of a world; poses handed to the explorer are in the start frame."""

    def __init__(self, world: World, seed: int) -> None:
        self.world = world
        self.laser = Laser(world, world.laser)
        self.robot = SimRobot(world, np.random.default_rng(seed + 1))
        self.noise = np.random.default_rng(seed + 2)
        self.bumped = False
        self.collisions = 0

    @property
    def pose(self) -> Pose:
        """True pose in the start frame (the explorer's map frame)."""
        return self.world.start.between(self.robot.true_pose)

    def scan(self) -> Scan:
        return self.laser.scan(self.robot.true_pose, self.noise)

    def apply(self, d: Decision) -> None:
        res = self.robot.step(d.v, d.w)
        self.bumped = res.bumped
        self.collisions += int(res.bumped)


@dataclass
class Run:
    steps: int
    decisions: list[Decision]
    true_poses: list[Pose]
    collisions: int
    coverage: float
    explorer: SRTExplorer


DEFAULT = SRTParams()


def explore(
    world: World,
    seed: int,
    params: SRTParams = DEFAULT,
    max_steps: int = 6000,
    block_backtrack: int | None = None,
) -> Run:
    """Drive the true robot with the true pose (start frame) as the estimate until `done`.
    `block_backtrack` = k: the k-th backtracking move (from 1) meets the bumper at once, held
    until the explorer gives that move up (as an obstacle in the way would)."""
    sim = Sim(world, seed)
    explorer = SRTExplorer(world.robot, params, np.random.default_rng(seed))
    fs = free_space(world)
    covered = fs.new_coverage()
    decisions, poses = [], []
    for _ in range(max_steps):
        tp = sim.robot.true_pose
        poses.append(tp)
        r = sim.laser.true_ranges(tp)
        a = world.laser.angles + tp.theta
        ends = np.column_stack([tp.x + r * np.cos(a), tp.y + r * np.sin(a)])
        fs.mark_beams(covered, np.array([tp.x, tp.y]), ends)
        d = explorer.step(sim.pose, sim.scan(), sim.bumped)
        starts = d.backtracking and not (decisions and decisions[-1].backtracking)
        if starts and block_backtrack is not None:
            block_backtrack -= 1
            while block_backtrack == 0 and not d.parent_unreachable:
                d = explorer.step(sim.pose, sim.scan(), bumper=True)
        decisions.append(d)
        if d.done or d.stuck:
            break
        sim.apply(d)
    return Run(len(decisions), decisions, poses, sim.collisions, fs.coverage(covered), explorer)
