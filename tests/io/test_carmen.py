"""CARMEN reader: formats of the three benchmark logs, compression, damaged lines, fuzzing."""

from __future__ import annotations

import bz2
import gzip
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bsplam.errors import InputError
from bsplam.io.carmen import FLASER_RANGE_MAX, CarmenLog, read_relations

LOGS = Path(__file__).parents[1] / "data" / "logs"
INTEL = LOGS / "intel_head.clf"
MIT = LOGS / "mit_head.clf.gz"
CLINIC = LOGS / "clinic_head.clf.bz2"


def _lines(path: Path) -> list[str]:
    opener = {".gz": gzip.open, ".bz2": bz2.open}.get(path.suffix, open)
    with opener(path, "rt") as f:
        return f.read().splitlines()


def _laser_lines(path: Path) -> list[list[str]]:
    return [ln.split() for ln in _lines(path) if ln.startswith(("FLASER ", "ROBOTLASER1 "))]


def _shifted(lines: list[str], dt: float) -> list[str]:
    """The lines with the ipc timestamps of their laser lines moved by dt [s]."""
    out = []
    for ln in lines:
        tok = ln.split()
        if tok and tok[0] in ("FLASER", "ROBOTLASER1"):
            tok[-3] = f"{float(tok[-3]) + dt:.6f}"
            ln = " ".join(tok)
        out.append(ln)
    return out


def _write(tmp_path: Path, lines: list[str], name: str = "log.clf") -> Path:
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def test_flaser_intel_fields():
    recs = list(CarmenLog(INTEL))
    raw = _laser_lines(INTEL)
    assert len(recs) == len(raw) == 10
    for rec, tok in zip(recs, raw):
        n = int(tok[1])
        s = rec.scan
        assert len(s.ranges) == n == 180
        assert s.angles[0] == pytest.approx(-math.pi / 2)
        assert s.angles[-1] == pytest.approx(math.pi / 2)
        assert s.laser_pose == (0.0, 0.0, 0.0)
        raw_r = np.array([float(v) for v in tok[2 : 2 + n]])
        np.testing.assert_allclose(s.ranges, np.minimum(raw_r, FLASER_RANGE_MAX))
        assert rec.odom_pose == pytest.approx([float(v) for v in tok[n + 5 : n + 8]])
        assert rec.timestamp == float(tok[-3])


def test_mit_gzip_361_beams_no_return():
    recs = list(CarmenLog(MIT))
    assert len(recs) == 20
    s = recs[0].scan
    assert len(s.ranges) == 361
    assert s.angle_increment == pytest.approx(math.radians(0.5))
    raw = np.array([float(v) for v in _laser_lines(MIT)[0][2:363]])
    assert np.array_equal(s.valid, raw < 80.0)  # the 81.91 m readings are no return
    assert (raw >= 81.0).any()
    assert np.all(s.ranges[~s.valid] == FLASER_RANGE_MAX)


def test_clinic_robotlaser1_interlaced_and_laser_ahead():
    recs = list(CarmenLog(CLINIC))
    raw = _laser_lines(CLINIC)
    assert len(recs) == 20
    starts = {round(r.scan.angle_min, 6) for r in recs}
    assert len(starts) >= 3  # interlaced start angles
    assert {len(r.scan.ranges) for r in recs} == {180, 181}
    for rec, tok in zip(recs, raw):
        s = rec.scan
        assert s.angle_min == float(tok[2])
        assert s.angle_increment == float(tok[4])
        assert s.range_max == float(tok[5])
        assert s.laser_pose.x == pytest.approx(0.22, abs=1e-5)
        assert abs(s.laser_pose.y) < 1e-5 and abs(s.laser_pose.theta) < 1e-5
        n = int(tok[8])
        raw_r = np.array([float(v) for v in tok[9 : 9 + n]])
        assert np.array_equal(s.valid, raw_r < float(tok[5]))
        assert rec.odom_pose == pytest.approx([float(v) for v in tok[n + 13 : n + 16]], abs=1e-9)
    # laser end points: the laser pose in the line, not the robot's, is the beams' origin
    rec, tok = recs[1], raw[1]
    n = int(tok[8])
    lx, ly, lt = (float(v) for v in tok[n + 10 : n + 13])
    i = int(np.flatnonzero(rec.scan.valid)[0])
    a = rec.scan.angles[i]
    expect = [
        lx + rec.scan.ranges[i] * math.cos(lt + a),
        ly + rec.scan.ranges[i] * math.sin(lt + a),
    ]
    got = rec.odom_pose.transform_points(rec.scan.points()[:1])[0]
    np.testing.assert_allclose(got, expect, atol=1e-6)


def test_compressions_give_the_same_records(tmp_path):
    text = INTEL.read_bytes()
    gz = tmp_path / "a.log"  # named without an extension: told apart by the first bytes
    gz.write_bytes(gzip.compress(text))
    bz = tmp_path / "b.dat"
    bz.write_bytes(bz2.compress(text))
    ref = list(CarmenLog(INTEL))
    for p in (gz, bz):
        got = list(CarmenLog(p))
        assert [r.timestamp for r in got] == [r.timestamp for r in ref]
        assert all(np.array_equal(a.scan.ranges, b.scan.ranges) for a, b in zip(got, ref))


def test_front_laser_offset_param(tmp_path):
    lines = [ln for ln in _lines(INTEL) if not ln.startswith("PARAM robot_frontlaser")]
    p = _write(tmp_path, ["PARAM robot_frontlaser_offset 0.15 nohost 0", *lines])
    recs = list(CarmenLog(p))
    assert all(r.scan.laser_pose == (0.15, 0.0, 0.0) for r in recs)
    # the end points move 0.15 m forward in the robot frame
    base = list(CarmenLog(INTEL))[0].scan
    np.testing.assert_allclose(recs[0].scan.points(), base.points() + [0.15, 0.0], atol=1e-12)


def test_damaged_lines_are_skipped_and_counted(tmp_path):
    lines = _lines(INTEL)
    lines_orig = list(lines)
    laser_idx = [i for i, ln in enumerate(lines) if ln.startswith("FLASER")]
    a, b, c, d, e, f, g = laser_idx[:7]
    tok = lines[b].split()
    lines[a] = lines[a][: len(lines[a]) // 2]  # truncated
    lines[b] = " ".join(tok[:50] + tok[51:])  # one reading missing: wrong count
    tc = lines[c].split()
    tc[-5] = "nan"  # NaN in the odometry pose
    lines[c] = " ".join(tc)
    td = lines[d].split()
    td[10] = "nan"  # one NaN beam: beam dropped, scan kept
    td[11] = "-1.0"  # a negative reading: dropped too
    lines[d] = " ".join(td)
    te = lines[e].split()
    te[-3] = f"{float(te[-3]) - 50.0:.6f}"  # 50 s back in time
    lines[e] = " ".join(te)
    lines.insert(f + 1, lines[f])  # a duplicated line
    lines.insert(g + 2, "\x00\xff\xfe garbage")
    p = tmp_path / "bad.clf"
    p.write_bytes("\n".join(lines).encode("latin-1") + b"\n")
    log = CarmenLog(p)
    recs = list(log)
    assert log.stats.skipped_lines == 6
    assert log.stats.first_bad_line == a + 1
    assert log.stats.dropped_beams == 2
    assert len(recs) == 10 - 4  # truncated, wrong count, NaN pose, back in time; dup not a scan
    kept = next(r for r in recs if r.timestamp == float(td[-3]))
    assert not kept.scan.valid[8] and not kept.scan.valid[9]
    raw_valid = np.array([float(v) < FLASER_RANGE_MAX for v in lines_orig[d].split()[2:182]])
    assert kept.scan.valid.sum() == raw_valid.sum() - 2


def test_jittered_timestamps_are_kept(tmp_path):
    """Intel stamps lines up to 0.9 s before the line written before them: not a bad line."""
    lines = _lines(INTEL)
    idx = [i for i, ln in enumerate(lines) if ln.startswith("FLASER")]
    tok = lines[idx[5]].split()
    tok[-3] = f"{float(tok[-3]) + 0.9:.6f}"  # stamped late: the next ones look 0.7 s older
    lines[idx[5]] = " ".join(tok)
    log = CarmenLog(_write(tmp_path, lines))
    assert len(list(log)) == 10 and log.stats.skipped_lines == 0


@pytest.mark.parametrize(
    "content",
    [b"", b"# only a comment\n# another\n", bytes(range(256)) * 40, b"ODOM 0 0 0 0 0 0 1.0 h 0\n"],
    ids=["empty", "comments", "binary", "no-laser"],
)
def test_no_usable_scan_names_the_file(tmp_path, content):
    p = tmp_path / "hopeless.clf"
    p.write_bytes(content)
    with pytest.raises(InputError, match="hopeless.clf"):
        list(CarmenLog(p))


def test_missing_file_is_input_error(tmp_path):
    with pytest.raises(InputError, match="nope.clf"):
        CarmenLog(tmp_path / "nope.clf")
    with pytest.raises(InputError, match="not a file"):
        CarmenLog(tmp_path)


def test_truncated_bz2_keeps_what_it_read(tmp_path):
    copies = [_shifted(_lines(INTEL), 100.0 * k) for k in range(40)]
    text = ("\n".join(sum(copies, [])) + "\n").encode()  # 500 kB: five 100 kB blocks
    data = bz2.compress(text, compresslevel=1)
    p = tmp_path / "cut.clf.bz2"
    p.write_bytes(data[: len(data) * 2 // 3])
    log = CarmenLog(p)
    recs = list(log)
    assert 0 < len(recs) < 400
    assert log.stats.skipped_lines == 1
    assert "unreadable" in log.stats.first_bad_reason


def test_reading_is_lazy(tmp_path):
    lines = sum((_shifted(_lines(INTEL), 100.0 * k) for k in range(200)), [])
    p = _write(tmp_path, lines)
    log = CarmenLog(p)
    it = iter(log)
    next(it)
    assert log.stats.lines < 20  # the first scan came before reading the rest


def test_relations_file(tmp_path):
    p = _write(tmp_path, ["# t1 t2 dx dy dz roll pitch yaw", "1.5 2.5 0.1 -0.2 0 0 0 3.5"])
    (r,) = read_relations(p)
    assert (r.t1, r.t2) == (1.5, 2.5)
    assert r.delta == pytest.approx((0.1, -0.2, 3.5 - 2 * math.pi))
    bad = _write(tmp_path, ["1.5 2.5 0.1 -0.2 0 0 0"], "bad.relations")
    with pytest.raises(InputError, match="line 1"):
        read_relations(bad)


_TOKENS = st.sampled_from(
    ["FLASER", "ROBOTLASER1", "ODOM", "PARAM", "robot_frontlaser_offset", "#", "nan", "inf",
     "-inf", "0", "1", "3", "180", "-1.5", "1e308", "81.9", "host", "\x00", "é", "1.0.0", ""]
)  # fmt: skip


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    st.lists(
        st.one_of(
            st.lists(st.one_of(_TOKENS, st.floats().map(str)), max_size=30).map(" ".join),
            st.binary(max_size=60).map(lambda b: b.decode("latin-1")),
        ),
        max_size=12,
    ),
    st.integers(0, 11),
)
def test_fuzzed_logs_raise_only_input_error(tmp_path_factory, junk, where):
    lines = _lines(INTEL)[:14]
    lines[where:where] = junk
    p = tmp_path_factory.mktemp("fuzz") / "f.clf"
    p.write_bytes("\n".join(lines).encode("utf-8", errors="surrogateescape"))
    log = CarmenLog(p)
    try:
        recs = list(log)
    except InputError:
        return
    for r in recs:
        assert math.isfinite(r.timestamp)
        assert np.all(np.isfinite(r.odom_pose))
        assert np.all(np.isfinite(r.scan.points()))


def test_inf_and_below_minimum_beams_are_dropped_not_the_scan(tmp_path):
    lines = _lines(INTEL)
    i = next(k for k, ln in enumerate(lines) if ln.startswith("FLASER"))
    tok = lines[i].split()
    tok[2], tok[3], tok[4], tok[5] = "inf", "-inf", "0.0", "0.01"  # beams 0-3
    lines[i] = " ".join(tok)
    log = CarmenLog(_write(tmp_path, lines))
    recs = list(log)
    assert len(recs) == 10 and log.stats.skipped_lines == 0 and log.stats.dropped_beams == 4
    assert not recs[0].scan.valid[:4].any() and recs[0].scan.valid[4:].sum() > 100
    assert np.isfinite(recs[0].scan.points()).all()


def test_a_log_without_odom_lines_replays_from_the_laser_lines(tmp_path):
    """FLASER lines carry their own odometry: ODOM lines are not needed."""
    lines = [ln for ln in _lines(INTEL) if not ln.startswith("ODOM")]
    log = CarmenLog(_write(tmp_path, lines))
    recs = list(log)
    assert len(recs) == 10 and log.stats.odom_lines == 0 and log.stats.skipped_lines == 0
    assert recs[-1].odom_pose == list(CarmenLog(INTEL))[-1].odom_pose
