"""`bsplam bench`: one JSON object with the ray-casting keys (smoke: no timing asserts)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bsplam.bench import TILES, run_benchmarks, tile_world
from bsplam.geometry.se2 import Pose
from bsplam.io.worldfile import load_world
from bsplam.sim.raycast import RayCaster

BSPLAM = str(Path(sys.executable).parent / "bsplam")
RAYCAST_KEYS = {
    "raycast_rays_per_s",
    "raycast_bruteforce_rays_per_s",
    "raycast_rays_per_s_10x_walls",
}


def test_bench_json_prints_one_object_with_the_raycast_keys():
    out = subprocess.run(
        [BSPLAM, "bench", "--json", "--quick", "--only", "raycast"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)  # the whole of stdout is one JSON object
    assert isinstance(doc, dict) and set(doc) >= RAYCAST_KEYS
    assert all(doc[k] > 0 for k in RAYCAST_KEYS)
    assert doc["raycast_walls_10x"] >= 10 * doc["raycast_walls"]


def test_bench_unknown_name_is_bad_input():
    out = subprocess.run(
        [BSPLAM, "bench", "--only", "nope"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [out.stderr.strip()]  # one line
    assert "nope" in out.stderr and "raycast" in out.stderr
    with pytest.raises(KeyError):
        run_benchmarks(["nope"])


def test_tiled_world_sees_the_same_walls_in_every_copy():
    world = load_world("lirmm")
    tiled = tile_world(world, *TILES)
    assert len(tiled.segments) == TILES[0] * TILES[1] * len(world.segments)
    x0, y0, x1, y1 = world.bounds()
    pose = Pose(world.start.x, world.start.y, 0.3)
    angles = world.laser.angles
    ref = RayCaster(world).cast(pose, angles, 4.0)
    caster = RayCaster(tiled)
    for i, j in [(0, 0), (TILES[0] - 1, TILES[1] - 1), (1, 2)]:
        dx, dy = i * (x1 - x0 + 1.0), j * (y1 - y0 + 1.0)
        got = caster.cast(Pose(pose.x + dx, pose.y + dy, pose.theta), angles, 4.0)
        np.testing.assert_allclose(got, ref, atol=1e-9)


def test_replay_memory_keys_are_per_child(tmp_path):
    """Each replay's peak memory is its own child's (`os.wait4`), on the log under BSPLAM_DATA."""
    import bz2

    head = Path(__file__).parent / "data" / "logs" / "intel_head.clf"
    (tmp_path / "intel.clf.bz2").write_bytes(bz2.compress(head.read_bytes()))
    out = subprocess.run(
        [BSPLAM, "bench", "--json", "--quick", "--only", "replay_memory"],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "BSPLAM_DATA": str(tmp_path)},
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["replay_scans"] == 10 and doc["replay_scans_quarter"] == 2
    assert 50 < doc["replay_peak_rss_mb_quarter"] < 2000 and 50 < doc["replay_peak_rss_mb"] < 2000


def _own_hwm_mb() -> float:
    with open("/proc/self/status") as status:
        return float(next(ln.split()[1] for ln in status if ln.startswith("VmHWM:"))) / 1024.0


def test_child_peak_is_its_own_not_its_big_parents():
    """A bench child started from a process holding ~600 MB more reports its own peak: Linux's
    ru_maxrss would have carried the parent's resident set over through fork and exec."""
    from bsplam.pipeline.bench_run import _child

    ballast = np.ones(600 * 2**20 // 8)  # 600 MB, touched
    parent = _own_hwm_mb()
    world = Path(__file__).parent / "data" / "worlds" / "two_rooms.yaml"
    metrics, peak = _child(["run", str(world), "--max-steps", "5"])
    assert metrics["steps"] == 5
    assert 50.0 < peak < parent - 300.0
    del ballast
