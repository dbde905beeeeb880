"""benchmarks/curve_origins.py: the scans and ranges it reports for a box are those the
simulated robot mapped that wall from."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
from scene_helpers import world_of

from bsplam.geometry.se2 import Pose
from bsplam.io.carmen import LogRecord
from bsplam.sim.laser import Laser

_SPEC = importlib.util.spec_from_file_location(
    "curve_origins", Path(__file__).parents[1] / "benchmarks" / "curve_origins.py"
)
curve_origins = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(curve_origins)

# a corridor along x, 3 m wide, closed at both ends
WALLS = [
    [-1.0, -1.5, 12.0, -1.5],
    [-1.0, 1.5, 12.0, 1.5],
    [-1.0, -1.5, -1.0, 1.5],
    [12.0, -1.5, 12.0, 1.5],
]


def _drive() -> list[LogRecord]:
    """Noiseless scans every 0.1 m along the corridor's axis from x = 0 to 8 m (perfect odometry)."""
    laser = Laser(world_of(WALLS))
    poses = [Pose(0.1 * k, 0.0, 0.0) for k in range(81)]
    return [LogRecord(0.1 * k, p, laser.scan(p)) for k, p in enumerate(poses)]


def test_origins_of_a_wall_are_the_keyframes_that_saw_it_at_their_range() -> None:
    records = _drive()
    box = (4.0, 6.0, 1.3, 1.7)  # 2 m of the north wall
    found = curve_origins.origins(records, box)
    assert found
    assert all(0 <= o.scan < len(records) for o in found)
    for o in found:
        # the part in the box is on the wall, seen from the robot on the axis: between 1.5 m
        # (abeam) and the box's far corner
        x = records[o.scan].odom_pose.x
        far = max(np.hypot(4.0 - x, 1.5), np.hypot(6.0 - x, 1.5))
        assert 1.5 - 0.02 <= o.range_min_m <= o.range_median_m <= far + 0.02
        assert 0.0 < o.length_m <= 2.0 + 1e-9
        assert o.pose.distance_to(records[o.scan].odom_pose) < 0.02  # tracked, not drifted
    # integration happens at keyframes (0.3 m apart), not at every scan
    assert len({o.scan for o in found}) < len(records) / 2


def test_a_box_with_no_wall_has_no_origins() -> None:
    assert curve_origins.origins(_drive(), (4.0, 6.0, -0.5, 0.5)) == []
