"""benchmarks/closure_error.py: the rotation about the start it reads off is the one applied."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

_SPEC = importlib.util.spec_from_file_location(
    "closure_error", Path(__file__).parents[1] / "benchmarks" / "closure_error.py"
)
closure_error = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(closure_error)


@pytest.mark.parametrize("turn", [0.0, 0.0042, -0.0189])
def test_a_map_turned_about_the_start_is_read_as_that_turn(turn: float) -> None:
    rng = np.random.default_rng(4)
    truth = np.column_stack([rng.uniform(-30, 30, (200, 2)), rng.uniform(-3, 3, 200)])
    c, s = math.cos(turn), math.sin(turn)
    turned = truth.copy()
    turned[:, :2] = truth[:, :2] @ np.array([[c, -s], [s, c]]).T  # rotated by +turn
    angle, left = closure_error.best_rotation(turned, truth)
    assert abs(angle + turn) <= 1e-4  # the rotation that undoes it, to the search's step
    assert left <= 30 * 1e-4
