"""World and map builders shared by the localization tests."""

from __future__ import annotations

import numpy as np

from bsplam.geometry.se2 import Pose
from bsplam.mapping.curvemap import CurveMap
from bsplam.mapping.fitting import extract_curves
from bsplam.sim.laser import Laser
from bsplam.sim.world import World


def moved_world(world: World, g: Pose) -> World:
    """The same walls moved rigidly by g (arcs: centre moved, start angle turned)."""
    s = world.segments
    seg = np.hstack([g.transform_points(s[:, :2]), g.transform_points(s[:, 2:])])
    arcs = world.arcs.copy()
    if len(arcs):
        arcs[:, :2] = g.transform_points(arcs[:, :2])
        arcs[:, 3] += g.theta
    return World("moved", g.compose(world.start), seg, arcs)


def map_from_scan(laser: Laser, true: Pose) -> CurveMap:
    """The curve map of one noiseless scan at the true pose (map frame = world frame)."""
    curve_map = CurveMap()
    curve_map.integrate(extract_curves(laser.scan(true), true))
    return curve_map
