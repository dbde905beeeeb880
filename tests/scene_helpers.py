"""Worlds and lasers shared by tests in several folders (the test root is on sys.path)."""

from __future__ import annotations

import math

import numpy as np

from bsplam.geometry.se2 import Pose
from bsplam.sim.params import LaserParams
from bsplam.sim.world import World

# a SICK LMS-like laser as on the Freiburg clinic log: 181 beams over 180°, 81.9 m, 1 cm noise
SICK = LaserParams(
    n_beams=181,
    angle_min=-math.pi / 2,
    angle_increment=math.pi / 180,
    range_max=81.9,
    sigma_near=0.01,
    near_limit=100.0,
)


def world_of(segments: list[list[float]], arcs: list[list[float]] | None = None) -> World:
    """A world from wall segments (x1 y1 x2 y2) and arcs (cx cy r a0 span) [m, rad]."""
    a = np.asarray(arcs if arcs else np.zeros((0, 5)), dtype=float).reshape(-1, 5)
    return World("test", Pose(0.0, 0.0, 0.0), np.asarray(segments, dtype=float).reshape(-1, 4), a)
