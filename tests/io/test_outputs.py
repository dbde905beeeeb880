"""Output files: atomic writes and round trips of every format."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bsplam.errors import InputError
from bsplam.geometry.bspline_basis import clamped_uniform_knots
from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose
from bsplam.io import outputs
from bsplam.io.outputs import (
    TMP_PREFIX,
    atomic_write_text,
    prepare_out_dir,
    read_curves,
    read_metrics,
    read_occupancy_map,
    read_tum,
    write_curves,
    write_map_figure,
    write_metrics,
    write_occupancy_map,
    write_tum,
)
from bsplam.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid

_coord = st.floats(-1e4, 1e4, allow_nan=False)


def test_atomic_write_replaces_and_leaves_no_temporary(tmp_path):
    p = tmp_path / "a.txt"
    atomic_write_text(p, "old")
    atomic_write_text(p, "new")
    assert p.read_text() == "new"
    assert os.listdir(tmp_path) == ["a.txt"]


def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    p = tmp_path / "a.txt"
    atomic_write_text(p, "complete")

    def boom(src, dst):
        raise KeyboardInterrupt  # an interrupt between writing and renaming

    monkeypatch.setattr(outputs.os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(p, "half")
    assert p.read_text() == "complete"
    assert not [n for n in os.listdir(tmp_path) if n.startswith(TMP_PREFIX)]


def test_prepare_out_dir(tmp_path):
    d = prepare_out_dir(tmp_path / "x" / "y")
    assert (d / "figures").is_dir()
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(InputError, match="not a directory"):
        prepare_out_dir(f)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0, 2e9, allow_nan=False), _coord, _coord, st.floats(-math.pi, math.pi)),
        max_size=20,
    )
)
def test_tum_round_trip(tmp_path_factory, rows):
    p = tmp_path_factory.mktemp("tum") / "t.tum"
    ts = [r[0] for r in rows]
    poses = [Pose(r[1], r[2], r[3]) for r in rows]
    write_tum(p, ts, poses)
    t2, p2 = read_tum(p)
    assert len(p2) == len(poses)
    for a, b, ta, tb in zip(poses, p2, ts, t2):
        assert tb == pytest.approx(ta, abs=1e-6)
        assert (b.x, b.y) == pytest.approx((a.x, a.y), abs=1e-6)
        assert abs(math.remainder(b.theta - a.theta, 2 * math.pi)) < 1e-8


def test_tum_format_reads_in_evo(tmp_path):
    from evo.tools import file_interface

    p = tmp_path / "t.tum"
    write_tum(p, [976052857.337530, 976052857.537530], [Pose(1.0, 2.0, 0.5), Pose(1.5, 2.0, -3.0)])
    line = p.read_text().splitlines()[0].split()
    assert line[0] == "976052857.337530" and len(line) == 8
    assert float(line[3]) == 0.0 and float(line[6]) == pytest.approx(math.sin(0.25))
    traj = file_interface.read_tum_trajectory_file(str(p))
    np.testing.assert_allclose(traj.positions_xyz[:, :2], [[1.0, 2.0], [1.5, 2.0]])
    np.testing.assert_allclose(traj.timestamps, [976052857.337530, 976052857.537530])


def test_tum_reader_refuses_bad_lines(tmp_path):
    p = tmp_path / "t.tum"
    p.write_text("1 2 3\n")
    with pytest.raises(InputError, match="line 1"):
        read_tum(p)


def test_curves_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    curves = [
        Curve(3, clamped_uniform_knots(n, 3), rng.normal(size=(n, 2)) * 5) for n in (4, 7, 12)
    ]
    p = tmp_path / "curves.json"
    write_curves(p, curves)
    doc = json.loads(p.read_text())
    assert set(doc) == {"curves"}
    assert set(doc["curves"][0]) >= {"degree", "knots", "control_points"}
    back = read_curves(p)
    for a, b in zip(curves, back):
        assert a.degree == b.degree
        np.testing.assert_array_equal(a.knots, b.knots)
        np.testing.assert_array_equal(a.control_points, b.control_points)
    p.write_text('{"curves": [{"degree": 3, "knots": [0, 1], "control_points": [[0, 0]]}]}')
    with pytest.raises(InputError):
        read_curves(p)


def test_occupancy_map_round_trip_and_orientation(tmp_path):
    rng = np.random.default_rng(1)
    cls = rng.choice([OCCUPIED, FREE, UNKNOWN], size=(30, 50)).astype(np.int8)
    cls[-1, 0] = OCCUPIED  # the top-left corner of the world (highest y, lowest x)
    cls[0, :] = FREE  # the bottom row
    grid = OccupancyGrid.from_classes(cls, (-3.25, 7.5), 0.05)
    y = write_occupancy_map(tmp_path / "map.yaml", grid)
    meta = y.read_text()
    for key in (
        "image: map.pgm",
        "resolution: 0.05",
        "origin: [-3.250000, 7.500000, 0.0]",
        "negate: 0",
        "occupied_thresh: 0.65",
        "free_thresh: 0.196",
    ):
        assert key in meta
    data = (tmp_path / "map.pgm").read_bytes()
    assert data.startswith(b"P5\n")
    img = outputs._parse_pgm(data)
    assert img.shape == (30, 50)
    assert img[0, 0] == 0  # the image's first row is the world's top
    assert set(np.unique(img[-1])) == {254}
    assert set(np.unique(img)) <= {0, 205, 254}
    back = read_occupancy_map(y)
    np.testing.assert_array_equal(back.classes(), cls)
    assert back.origin == (-3.25, 7.5) and back.resolution == 0.05


def test_metrics_json_sorted_indented_and_plain(tmp_path):
    p = tmp_path / "metrics.json"
    m = {"z": np.float64(1.5), "a": {"n": np.int64(3), "nan": math.nan}, "flag": np.bool_(True)}
    write_metrics(p, m)
    text = p.read_text()
    assert (
        text
        == json.dumps(
            {"a": {"n": 3, "nan": None}, "flag": True, "z": 1.5}, sort_keys=True, indent=2
        )
        + "\n"
    )
    assert read_metrics(p) == {"a": {"n": 3, "nan": None}, "flag": True, "z": 1.5}


def test_map_figure_is_a_png(tmp_path):
    cls = np.full((20, 20), FREE, np.int8)
    cls[5, :] = OCCUPIED
    grid = OccupancyGrid.from_classes(cls, (0.0, 0.0), 0.05)
    xy = np.column_stack([np.linspace(0, 1, 10), np.full(10, 0.5)])
    p = write_map_figure(tmp_path / "map.png", grid, (), [("estimate", xy, "tab:red")], "t")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_big_map_figure_is_shrunk_keeping_walls():
    cls = np.full((4100, 300), FREE, np.int8)
    cls[:50] = UNKNOWN
    cls[:, 150] = OCCUPIED  # a one-cell wall
    level = outputs._figure_levels(OccupancyGrid.from_classes(cls, (0.0, 0.0), 0.05))
    f = math.ceil(4100 / outputs.FIGURE_MAX_CELLS)
    assert level.shape == (math.ceil(4100 / f), math.ceil(300 / f))
    assert np.all(level[:, 150 // f] == 2)  # the wall survives the shrinking
    assert level[0, 0] == 0 and level[-1, 0] == 1
    assert np.all(level[:, : 150 // f] <= 1)


def test_interrupted_atomic_open_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt), outputs.atomic_open(tmp_path / "m.pgm") as f:
        f.write(b"P5\n")
        raise KeyboardInterrupt
    assert os.listdir(tmp_path) == []


def test_table_has_header_and_microsecond_floats(tmp_path):
    p = outputs.write_table(tmp_path / "t.tsv", ("t", "status"), [(976052857.3375301, "ok")])
    assert p.read_text() == "t\tstatus\n976052857.337530\tok\n"


@settings(max_examples=30, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(1, 3), st.integers(0, 8), st.integers(0, 2**31 - 1)),
        max_size=6,
    )
)
def test_curves_json_round_trip_is_exact(tmp_path_factory, specs):
    curves = []
    for degree, extra, seed in specs:
        n = degree + 1 + extra
        pts = np.random.default_rng(seed).uniform(-1e3, 1e3, (n, 2))
        curves.append(Curve(degree, clamped_uniform_knots(n, degree), pts))
    p = tmp_path_factory.mktemp("curves") / "curves.json"
    write_curves(p, curves)
    back = read_curves(p)
    assert len(back) == len(curves)
    for a, b in zip(curves, back, strict=True):
        assert a.degree == b.degree
        np.testing.assert_array_equal(a.knots, b.knots)
        np.testing.assert_array_equal(a.control_points, b.control_points)


@settings(max_examples=30, deadline=None)
@given(
    st.integers(1, 40),
    st.integers(1, 40),
    st.integers(0, 2**31 - 1),
    st.tuples(_coord, _coord),
    st.sampled_from([0.01, 0.05, 0.1, 0.25]),
)
def test_occupancy_map_round_trip_keeps_every_class(
    tmp_path_factory, rows, cols, seed, origin, res
):
    cls = np.random.default_rng(seed).choice([OCCUPIED, FREE, UNKNOWN], (rows, cols))
    grid = OccupancyGrid.from_classes(cls.astype(np.int8), origin, res)
    y = write_occupancy_map(tmp_path_factory.mktemp("map") / "map.yaml", grid)
    back = read_occupancy_map(y)
    np.testing.assert_array_equal(back.classes(), cls)
    assert back.origin == pytest.approx(origin, abs=1e-6) and back.resolution == res


_json_leaf = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**53), 2**53),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(max_size=12),
)
_json = st.recursive(
    _json_leaf,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.text(max_size=10), _json, max_size=6))
def test_metrics_json_round_trip(tmp_path_factory, metrics):
    p = tmp_path_factory.mktemp("metrics") / "metrics.json"
    write_metrics(p, metrics)
    assert read_metrics(p) == metrics
