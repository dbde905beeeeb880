"""The `Scan` value: its valid-beam mask."""

from __future__ import annotations

import numpy as np
import pytest

from bsplam.scan import Scan


@pytest.mark.parametrize("bounds", [(0.02, 10.0), (0, 4), (0.5, np.float64(3.25))])
def test_valid_mask_is_numpys_predicate(bounds: tuple) -> None:
    """`valid` tests float64 ranges compiled: the same mask as numpy's isfinite and bounds, NaN,
    infinities and ranges on either bound included; other dtypes keep numpy's own comparison."""
    lo, hi = bounds
    rng = np.random.default_rng(1)
    r = rng.uniform(-1.0, 12.0, 2000)
    r[::17] = np.nan
    r[::19] = np.inf
    r[::23] = -np.inf
    r[::29] = lo
    r[::31] = hi
    r[::37] = np.nextafter(float(lo), -1.0)
    r[::41] = np.nextafter(float(hi), -1.0)
    for ranges in (r, r[::2], r.astype(np.float32)):
        with np.errstate(invalid="ignore"):
            expected = np.isfinite(ranges) & (ranges >= lo) & (ranges < hi)
        assert np.array_equal(Scan(ranges, -1.0, 0.01, lo, hi).valid, expected)
