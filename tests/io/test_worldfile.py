"""World files: validation messages, conversion to `World`, the built-in worlds, the CLI."""

from __future__ import annotations

import math
import subprocess
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import ndimage
from scipy.interpolate import BSpline
from scipy.spatial import cKDTree
from typer.testing import CliRunner

from bsplam.cli import app
from bsplam.errors import InputError
from bsplam.io.worldfile import builtin_world_names, load_world, parse_world_file
from bsplam.sim.params import LaserParams, OdometryParams
from bsplam.sim.world import World

DATA = Path(__file__).resolve().parents[1] / "data" / "worlds"
BOX = "start: [1, 1, 0]\nwalls:\n  - polygon: [[0, 0], [5, 0], [5, 4], [0, 4]]\n"


def _error(tmp_path: Path, text: str | bytes, name: str = "bad.yaml") -> str:
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(InputError) as e:
        load_world(path)
    message = str(e.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    return message


# (case, file text, entry named, problem named)
MALFORMED = [
    ("missing start", "walls:\n  - segment: [0, 0, 1, 1]\n", "start", "missing"),
    (
        "short start",
        BOX.replace("[1, 1, 0]", "[1, 1]"),
        "start",
        "[x, y, theta] (3 numbers), got 2",
    ),
    ("start not a list", BOX.replace("[1, 1, 0]", "7"), "start", "expected a list"),
    (
        "infinite number",
        BOX + "  - circle: {center: [3, .inf], radius: 1}\n",
        "walls[1].circle.center[1]",
        "not a finite number",
    ),
    ("nan", BOX + "  - segment: [3, .nan, 1, 1]\n", "walls[1].segment[1]", "not a finite number"),
    ("boolean as number", BOX.replace("[1, 1, 0]", "[1, yes, 0]"), "start[1]", "expected a number"),
    ("string as number", BOX.replace("[1, 1, 0]", "[1, abc, 0]"), "start[1]", "expected a number"),
    ("unknown wall kind", BOX + "  - box: [1, 2]\n", "walls[1]", "unknown wall kind 'box'"),
    (
        "two kinds in one entry",
        BOX + "  - {segment: [1, 1, 2, 2], circle: {center: [1, 1], radius: 1}}\n",
        "walls[1]",
        "one wall kind per entry",
    ),
    ("entry not a mapping", BOX + "  - [1, 2, 3, 4]\n", "walls[1]", "expected a mapping"),
    ("segment arity", BOX + "  - segment: [1, 2, 3]\n", "walls[1].segment", "(4 numbers), got 3"),
    (
        "point arity",
        BOX + "  - polyline: [[1, 1], [2, 2, 3]]\n",
        "walls[1].polyline[1]",
        "[x, y] (2 numbers), got 3",
    ),
    (
        "zero radius",
        BOX + "  - circle: {center: [3, 3], radius: 0}\n",
        "walls[1].circle.radius",
        "must be > 0",
    ),
    (
        "negative arc radius",
        BOX + "  - arc: {center: [3, 3], radius: -1, start: 0, end: 1}\n",
        "walls[1].arc.radius",
        "must be > 0",
    ),
    (
        "arc without end",
        BOX + "  - arc: {center: [3, 3], radius: 1, start: 0}\n",
        "walls[1].arc.end",
        "missing",
    ),
    (
        "polygon of 2 points",
        BOX + "  - polygon: [[1, 1], [2, 2]]\n",
        "walls[1].polygon",
        "at least 3 points, got 2",
    ),
    (
        "polyline of 1 point",
        BOX + "  - polyline: [[1, 1]]\n",
        "walls[1].polyline",
        "at least 2 points, got 1",
    ),
    ("zero-length segment", BOX + "  - segment: [2, 2, 2, 2]\n", "walls[1].segment", "zero-length"),
    (
        "repeated polyline point",
        BOX + "  - polyline: [[2, 2], [3, 3], [3, 3]]\n",
        "walls[1].polyline",
        "points 1 and 2 coincide",
    ),
    (
        "polygon closed twice",
        BOX + "  - polygon: [[1, 1], [2, 1], [2, 2], [1, 1]]\n",
        "walls[1].polygon",
        "repeats the first",
    ),
    (
        "spline degree = points",
        BOX + "  - spline: {control_points: [[1, 1], [2, 2], [3, 1]], degree: 3}\n",
        "walls[1].spline.degree",
        "at least 4 control points, got 3",
    ),
    (
        "spline default degree 3",
        BOX + "  - spline: {control_points: [[1, 1], [2, 2], [3, 1]]}\n",
        "walls[1].spline.degree",
        "at least 4 control points",
    ),
    (
        "spline degree 0",
        BOX + "  - spline: {control_points: [[1, 1], [2, 2]], degree: 0}\n",
        "walls[1].spline.degree",
        "must be >= 1",
    ),
    (
        "spline of one point",
        BOX + "  - spline: {control_points: [[1, 1], [1, 1], [1, 1]], degree: 2}\n",
        "walls[1].spline.control_points",
        "coincide",
    ),
    ("no walls", "start: [1, 1, 0]\nwalls: []\n", "walls", "no walls"),
    ("walls missing", "start: [1, 1, 0]\n", "walls", "missing"),
    ("empty wall value", BOX + "  - segment:\n", "walls[1].segment", "missing value"),
    (
        "start in a wall",
        BOX.replace("[1, 1, 0]", "[1, 0.1, 0]"),
        "start",
        "robot's disc (radius 0.25 m) on a wall",
    ),
    (
        "start disc touches a pillar",
        BOX + "  - circle: {center: [1.5, 1], radius: 0.25}\n",
        "start",
        "on a wall",
    ),
    (
        "robot override makes the start touch",
        BOX + "robot: {radius: 1.2}\n",
        "start",
        "radius 1.2 m",
    ),
    (
        "kidnap step < 0",
        BOX + "kidnaps:\n  - {step: -1, to: [2, 2, 0]}\n",
        "kidnaps[0].step",
        "must be >= 0",
    ),
    (
        "kidnap pose in a wall",
        BOX + "kidnaps:\n  - {step: 3, to: random}\n  - {step: 9, to: [4.9, 2, 0]}\n",
        "kidnaps[1].to",
        "on a wall",
    ),
    (
        "kidnap pose short",
        BOX + "kidnaps:\n  - {step: 3, to: [2, 2]}\n",
        "kidnaps[0].to",
        "(3 numbers), got 2",
    ),
    (
        "two kidnaps at one step",
        BOX + "kidnaps:\n  - {step: 3, to: random}\n  - {step: 3, to: random}\n",
        "kidnaps",
        "two kidnaps at step 3",
    ),
    (
        "fov and angle_min",
        BOX + "laser: {fov: 1.0, angle_min: 0.1}\n",
        "laser",
        "either fov or angle_min",
    ),
    ("angle_min alone", BOX + "laser: {angle_min: 0.1}\n", "laser", "go together"),
    (
        "range_max below range_min",
        BOX + "laser: {range_max: 0.01}\n",
        "laser",
        "range_min (0.02) must be below",
    ),
    ("one beam", BOX + "laser: {beams: 1}\n", "laser.beams", "must be >= 2"),
    ("fov above 2 pi", BOX + "laser: {fov: 7}\n", "laser.fov", "must be <="),
    (
        "negative odometry noise",
        BOX + "odometry: {alpha3: -0.1}\n",
        "odometry.alpha3",
        "must be >= 0",
    ),
    ("description not a string", BOX + "description: [1]\n", "description", "expected a string"),
]


@pytest.mark.parametrize(
    ("text", "entry", "problem"), [m[1:] for m in MALFORMED], ids=[m[0] for m in MALFORMED]
)
def test_malformed_world_names_file_entry_and_problem(tmp_path, text, entry, problem):
    message = _error(tmp_path, text)
    assert f": {entry}: " in message
    assert problem in message


def test_unknown_keys_get_did_you_mean(tmp_path):
    assert "walls[1].circle.radus: unknown key (did you mean 'radius'?)" in str(
        pytest.raises(InputError, load_world, DATA / "bad_key.yaml").value
    )
    assert _error(tmp_path, BOX + "lazer: {beams: 5}\n").endswith(
        "lazer: unknown key (did you mean 'laser'?)"
    )
    assert "walls[1]: unknown wall kind 'cirle' (did you mean 'circle'?)" in _error(
        tmp_path, BOX + "  - cirle: {center: [3, 3], radius: 1}\n"
    )
    assert (
        "kidnaps[0].to: expected [x, y, theta] or random, got 'randon' (did you mean 'random'?)"
        in (_error(tmp_path, BOX + "kidnaps:\n  - {step: 1, to: randon}\n"))
    )
    assert "laser.noise.sigm: unknown key (did you mean 'sigma'?)" in _error(
        tmp_path, BOX + "laser: {noise: {sigm: 0.1}}\n"
    )


def test_unknown_builtin_name_did_you_mean():
    with pytest.raises(InputError, match=r"unknown world 'lirm'.*did you mean 'lirmm'\?"):
        load_world("lirm")
    with pytest.raises(InputError, match=r"did you mean 'twin-wings'\?"):
        load_world("twin_wings")


@pytest.mark.parametrize(
    ("data", "problem"),
    [
        (b"start: [1, 1, 0]\x00\x01\x02\xff", "not a text file"),
        (b"\xff\xfe\x00s\x00t", "not a text file"),
        (b"start: [1, 1, 0\nwalls: x\n", "not valid YAML at line 2"),
        (b"start: !!python/object:os.system [1]\n", "not valid YAML"),
        (b"", "empty world file"),
        (b"- 1\n- 2\n", "expected a mapping"),
        (b"just words\n", "expected a mapping"),
    ],
    ids=["binary", "utf-16", "syntax", "python tag", "empty", "list", "scalar"],
)
def test_unreadable_files(tmp_path, data, problem):
    assert problem in _error(tmp_path, data)


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(InputError, match="no such world file"):
        load_world(tmp_path / "nope.yaml")
    with pytest.raises(InputError, match="no such world file"):
        load_world("missing/dir/world.yaml")
    with pytest.raises(InputError, match="is a directory"):
        load_world(tmp_path)


# --- conversion ---------------------------------------------------------------------------------


def test_sample_world_converts_every_kind():
    w = load_world(DATA / "good.yaml")
    assert w.name == "sample" and w.description.startswith("Every wall kind")
    # polygon (4) + segment (1) + polyline (2) + the two splines' polylines
    assert np.allclose(w.segments[:4], [[0, 0, 10, 0], [10, 0, 10, 8], [10, 8, 0, 8], [0, 8, 0, 0]])
    assert np.allclose(w.segments[4:7], [[5, 0, 5, 3], [7, 8, 7, 6], [7, 6, 8.5, 6]])
    assert len(w.segments) > 7 and len(w.splines) == 2
    assert w.splines[0].degree == 3 and w.splines[1].degree == 2
    # circle: span 2π; arc -1 → 2: span 3; arc with end = start: full circle
    assert np.allclose(w.arcs[0], [2.5, 6.0, 0.4, 0.0, 2 * math.pi])
    assert np.allclose(w.arcs[1], [7.5, 3.0, 1.0, -1.0, 3.0])
    assert np.allclose(w.arcs[2], [4.0, 5.0, 0.5, 1.0, 2 * math.pi])
    # kidnaps sorted by step; random = None
    assert [(k.step, k.to) for k in w.kidnaps] == [(100, (8.5, 1.5, 3.0)), (300, None)]
    assert (w.robot.radius, w.robot.v_max, w.robot.w_max) == (0.3, 0.5, 1.0)
    assert w.odometry == OdometryParams(alpha1=0.05, wheel_scale=0.98, heading_drift=-0.01)


def test_arc_span_wraps_counter_clockwise(tmp_path):
    path = tmp_path / "arc.yaml"
    path.write_text(BOX + "  - arc: {center: [2.5, 2], radius: 1, start: 3.0, end: -3.0}\n")
    cx, cy, r, a0, span = load_world(path).arcs[0]
    assert span == pytest.approx(2 * math.pi - 6.0)  # the short way through π, counter-clockwise
    assert math.cos(a0) == pytest.approx(math.cos(3.0)) and math.sin(a0) == pytest.approx(
        math.sin(3.0)
    )


def test_laser_overrides():
    base = LaserParams()
    w = load_world(DATA / "good.yaml")
    L = w.laser
    assert L.n_beams == 181 and L.angle_min == pytest.approx(-math.pi / 2)
    assert L.fov == pytest.approx(math.pi) and L.angles[-1] == pytest.approx(math.pi / 2)
    assert (L.range_min, L.range_max) == (base.range_min, 5.5)
    assert (L.sigma_near, L.sigma_rel, L.near_limit) == (0.02, 0.0, base.near_limit)


@pytest.mark.parametrize(
    ("laser", "n", "angle_min", "fov"),
    [
        ("{beams: 101}", 101, LaserParams().angle_min, LaserParams().fov),  # keeps 240°
        ("{fov: 1.0}", LaserParams().n_beams, -0.5, 1.0),
        ("{angle_min: -0.3, angle_increment: 0.01, beams: 61}", 61, -0.3, 0.6),
    ],
)
def test_laser_field_of_view(tmp_path, laser, n, angle_min, fov):
    path = tmp_path / "w.yaml"
    path.write_text(BOX + f"laser: {laser}\n")
    L = load_world(path).laser
    assert L.n_beams == n and len(L.angles) == n
    assert L.angle_min == pytest.approx(angle_min) and L.fov == pytest.approx(fov)


def test_default_name_is_file_stem(tmp_path):
    path = tmp_path / "my-box.yml"
    path.write_text(BOX)
    w = load_world(str(path))
    assert w.name == "my-box" and w.description == "" and w.kidnaps == ()


def test_spline_wall_polyline_within_1mm_of_the_bspline(tmp_path):
    """Each spline of `curves`, alone in a big box: its polyline and scipy's curve agree to 1 mm."""
    splines = load_world("curves").splines
    assert len(splines) >= 2
    for i, s in enumerate(splines):
        P, p = s.control_points, s.degree
        path = tmp_path / f"spline{i}.yaml"
        points = ", ".join(f"[{float(x)!r}, {float(y)!r}]" for x, y in P)
        path.write_text(
            "start: [-40, -40, 0]\nwalls:\n  - polygon: [[-50, -50], [50, -50], [50, 50], [-50, 50]]\n"
            f"  - spline: {{control_points: [{points}], degree: {p}}}\n"
        )
        w = load_world(path)
        polyline = World("p", w.start, w.segments[4:], np.zeros((0, 5)))
        knots = np.r_[np.zeros(p), np.linspace(0, 1, len(P) - p + 1), np.ones(p)]
        curve = BSpline(knots, P, p)(np.linspace(0, 1, 20001))
        assert np.allclose(curve[[0, -1]], P[[0, -1]])  # clamped: ends at the end control points
        assert polyline.distance_to_walls(curve).max() < 1e-3
        assert cKDTree(curve).query(polyline.sample_walls(0.01))[0].max() < 1e-3


def _assert_same_world(a: World, b: World) -> None:
    assert (a.name, a.start, a.description) == (b.name, b.start, b.description)
    np.testing.assert_array_equal(a.segments, b.segments)
    np.testing.assert_array_equal(a.arcs, b.arcs)
    assert a.kidnaps == b.kidnaps
    assert (a.robot, a.laser, a.odometry) == (b.robot, b.laser, b.odometry)
    assert len(a.splines) == len(b.splines)
    for s, t in zip(a.splines, b.splines):
        np.testing.assert_array_equal(s.control_points, t.control_points)
        assert s.degree == t.degree


@pytest.mark.parametrize("source", [str(DATA / "good.yaml"), *builtin_world_names()])
def test_round_trip_through_the_model(tmp_path, source):
    """A world written back from its validated model reloads into the same `World` arrays."""
    if source in builtin_world_names():
        data = resources.files("bsplam").joinpath("worlds", f"{source}.yaml").read_bytes()
    else:
        data = Path(source).read_bytes()
    out = tmp_path / f"{Path(source).stem}.yaml"
    out.write_text(parse_world_file(data, source).to_yaml())
    _assert_same_world(load_world(out), load_world(source))


# --- built-in worlds ----------------------------------------------------------------------------

SIZES = {  # (width, height) [m] as stated in docs/worlds/README.md
    "lirmm": (44.0, 21.0),
    "curves": (22.0, 12.3),
    "office": (16.0, 12.6),
    "twin-wings": (34.0, 14.0),
}
# One free point per room / corridor the robot must reach through doors (world frame).
PLACES = {
    "lirmm": [
        (9.5, 3.5),
        (13.75, 4.2),
        (18.0, 3.0),
        (28.5, 4.2),
        (37.0, 2.8),  # south row
        (12.0, 9.0),
        (31.0, 11.5),
        (18.0, 10.0),
        (37.1, 10.0),
        (43.0, 6.5),
        (43.0, 14.0),
        (2.2, 18.0),
        (9.0, 18.0),
        (14.0, 17.0),
        (18.2, 17.0),
        (23.0, 19.0),
        (28.0, 18.0),
        (33.0, 20.0),
    ],
    "curves": [(18.0, 8.5), (2.0, 6.0), (4.5, 6.0), (20.0, 2.0), (17.5, 11.5), (14.0, 6.0)],
    "office": [
        (4.0, 2.5),
        (7.0, 4.2),
        (12.5, 4.0),
        (2.5, 9.0),
        (7.5, 9.0),
        (15.0, 8.0),
        (15.0, 6.0),
    ],
    "twin-wings": [
        (1.0, 1.0),
        (1.0, 13.0),
        (5.0, 1.0),
        (11.0, 1.5),
        (3.0, 13.0),
        (11.0, 9.5),
        (33.0, 1.0),
        (33.0, 13.0),
        (29.0, 1.0),
        (23.0, 1.5),
        (31.0, 13.0),
        (23.0, 9.5),
    ],
}


def test_builtin_names():
    assert builtin_world_names()[0] == "lirmm"
    assert set(builtin_world_names()) == set(SIZES)


@pytest.mark.parametrize("name", list(SIZES))
def test_builtin_world_loads_with_free_start_and_stated_size(name):
    w = load_world(name)
    assert w.name == name and w.description and "\n" not in w.description
    assert w.distance_to_walls(np.array([w.start[:2]]))[0] >= 0.6
    x0, y0, x1, y1 = w.bounds()
    assert (x1 - x0, y1 - y0) == pytest.approx(SIZES[name], abs=0.05)


HELD_OUT = sorted((Path(__file__).parents[2] / "benchmarks" / "worlds").glob("*.yaml"))


@pytest.mark.parametrize("path", HELD_OUT, ids=[p.stem for p in HELD_OUT])
def test_every_held_out_world_loads_named_after_its_file_with_a_free_start(path):
    w = load_world(str(path))
    assert w.name == path.stem and w.description and "\n" not in w.description
    assert w.distance_to_walls(np.array([w.start[:2]]))[0] >= w.robot.radius + 0.1


def test_lirmm_is_at_least_40_by_20_and_not_much_more():
    x0, y0, x1, y1 = load_world("lirmm").bounds()
    assert 40 <= x1 - x0 <= 45 and 20 <= y1 - y0 <= 22


@pytest.mark.parametrize("name", list(SIZES))
def test_every_room_is_reachable_by_the_robot_disc(name):
    """Free configuration space (disc + 0.1 m margin) on a 0.1 m grid, connected from the start."""
    w = load_world(name)
    h, clearance = 0.1, w.robot.radius + 0.1
    x0, y0, x1, y1 = w.bounds()
    xs, ys = np.arange(x0, x1, h), np.arange(y0, y1, h)
    X, Y = np.meshgrid(xs, ys)
    P = np.column_stack([X.ravel(), Y.ravel()])
    d = np.concatenate([w.distance_to_walls(P[i : i + 4000]) for i in range(0, len(P), 4000)])
    label, _ = ndimage.label((d > clearance).reshape(X.shape))

    def component(x: float, y: float) -> int:
        return label[round((y - y0) / h), round((x - x0) / h)]

    start = component(w.start.x, w.start.y)
    assert start > 0
    for x, y in PLACES[name]:
        assert component(x, y) == start, f"{name}: ({x}, {y}) not reachable from the start"


def test_twin_wings_are_exact_mirror_images():
    w = load_world("twin-wings")
    x0, _, x1, _ = w.bounds()
    axis = 0.5 * (x0 + x1)

    def canonical(S: np.ndarray) -> np.ndarray:
        a, b = S[:, :2], S[:, 2:]
        swap = (a[:, 0] > b[:, 0]) | ((a[:, 0] == b[:, 0]) & (a[:, 1] > b[:, 1]))
        return np.where(swap[:, None], np.hstack([b, a]), S)

    S = canonical(w.segments)
    M = canonical(w.segments * [-1, 1, -1, 1] + [2 * axis, 0, 2 * axis, 0])
    d, _ = cKDTree(S).query(M)
    assert d.max() < 1e-9
    A = w.arcs
    assert np.allclose(A[:, 4], 2 * math.pi)  # circles only: the mirror of a circle is a circle
    Am = A[:, :3] * [-1, 1, 1] + [2 * axis, 0, 0]
    d, _ = cKDTree(A[:, :3]).query(Am)
    assert d.max() < 1e-9
    # and the world is not trivially symmetric about its own wing axes: the wings have rooms
    assert len(S) > 20 and np.any(np.abs(S[:, 0] - axis) > 10)


# --- command line -------------------------------------------------------------------------------


def test_cli_worlds_lists_one_line_per_builtin_world():
    result = CliRunner().invoke(app, ["worlds"])
    assert result.exit_code == 0
    lines = result.stdout.strip().splitlines()
    assert [line.split("\t")[0] for line in lines] == builtin_world_names()
    for line in lines:
        name, size, description = line.split("\t")
        width, height = SIZES[name]
        assert size == f"{width:.1f} m x {height:.1f} m"
        assert description == load_world(name).description


def test_cli_bad_world_exits_2_with_one_line():
    bsplam = Path(sys.executable).with_name("bsplam")
    bad = DATA / "bad_radius.yaml"
    r = subprocess.run(
        [str(bsplam), "scan", str(bad), "--pose", "0", "0", "0"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert r.stdout == ""
    assert r.stderr.count("\n") == 1
    assert r.stderr.startswith(f"bsplam: error: {bad}: walls[1].circle.radius: must be > 0")
    r = subprocess.run(
        [str(bsplam), "scan", "lirm", "--pose", "0", "0", "0"], capture_output=True, text=True
    )
    assert r.returncode == 2 and "did you mean 'lirmm'?" in r.stderr and r.stderr.count("\n") == 1


_WORLD_KEYS = ["name", "start", "walls", "kidnaps", "robot", "laser", "odometry", "segment",
               "polyline", "polygon", "circle", "arc", "spline", "center", "radius", "start",
               "end", "control_points", "degree", "step", "to", "beams", "range_max", "fov"]  # fmt: skip
_world_leaf = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 1000),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(["", "x", "nan", "random", "1e999"]),
)
_world_value = st.recursive(
    _world_leaf,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(st.sampled_from(_WORLD_KEYS), inner, max_size=4),
    ),
    max_leaves=25,
)
_GOOD = """start: [1.0, 1.0, 0.0]
walls:
  - polygon: [[0, 0], [4, 0], [4, 3], [0, 3]]
  - circle: {center: [2.5, 2.0], radius: 0.3}
"""


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.one_of(
        st.dictionaries(st.sampled_from(_WORLD_KEYS), _world_value, max_size=6).map(
            lambda d: yaml.safe_dump(d).encode()
        ),
        st.tuples(st.integers(0, len(_GOOD)), st.binary(max_size=20)).map(
            lambda cut: _GOOD.encode()[: cut[0]] + cut[1] + _GOOD.encode()[cut[0] :]
        ),
        st.binary(max_size=200),
    )
)
def test_fuzzed_world_files_raise_only_input_error(tmp_path_factory, data):
    p = tmp_path_factory.mktemp("fuzz") / "w.yaml"
    p.write_bytes(data)
    try:
        world = load_world(p)
    except InputError as e:
        assert "\n" not in str(e) and "w.yaml" in str(e)
        return
    assert isinstance(world, World) and len(world.segments) + len(world.arcs) > 0
