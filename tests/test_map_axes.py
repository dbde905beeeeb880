"""benchmarks/map_axes.py: the wall direction it reads off a map is the one the walls were drawn at."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from bsplam.geometry.bspline_basis import clamped_uniform_knots
from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose

_SPEC = importlib.util.spec_from_file_location(
    "map_axes", Path(__file__).parents[1] / "benchmarks" / "map_axes.py"
)
map_axes = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(map_axes)


def _wall(a: np.ndarray, b: np.ndarray) -> Curve:
    return Curve(3, clamped_uniform_knots(4, 3), np.linspace(a, b, 4))


def _rooms(g: Pose) -> list[Curve]:
    """A 4 × 3 grid of 5 m square rooms (walls only), moved rigidly by g."""
    walls = [((x, 0.0), (x, 15.0)) for x in range(0, 21, 5)]
    walls += [((0.0, y), (20.0, y)) for y in range(0, 16, 5)]
    return [_wall(*g.transform_points(np.array(w, float))) for w in walls]


@pytest.mark.parametrize("theta", [0.0, 0.3, 1.2, -2.0])
def test_axis_is_the_walls_direction_modulo_90_degrees(theta: float) -> None:
    ang, w, _ = map_axes.chords(_rooms(Pose(7.0, -3.0, theta)), 0.5)
    phi, share = map_axes.axis(ang, w)
    want = math.degrees(theta) % 90.0
    assert abs((phi - want + 45.0) % 90.0 - 45.0) <= 0.25  # the candidates' step
    assert share == pytest.approx(1.0)


def test_a_turned_part_of_the_map_reads_as_its_own_axis() -> None:
    """Two buildings 10° apart: the one with more wall sets the map's axis, each its own."""
    big = _rooms(Pose(0.0, 0.0, 0.0))
    small = _rooms(Pose(100.0, 0.0, math.radians(10.0)))[:5]
    ang, w, mid = map_axes.chords(big + small, 0.5)
    phi, share = map_axes.axis(ang, w)
    right = mid[:, 0] > 50.0
    phi_small, _ = map_axes.axis(ang[right], w[right])
    assert abs(phi) <= 0.25 or abs(phi - 90.0) <= 0.25
    assert abs(phi_small - 10.0) <= 0.25
    assert share == pytest.approx(w[~right].sum() / w.sum())
