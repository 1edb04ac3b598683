from __future__ import annotations

import gzip
import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from corobot_env.fusion import LogError, SensorLog, read_log
from corobot_env.fusion.readers.carmen import read_carmen


@pytest.fixture(scope="module")
def freiburg() -> SensorLog:
    with pytest.warns(UserWarning, match="no usable clock"):
        return read_log("freiburg-campus")


def _flaser(ranges: list[float], pose: tuple[float, float, float], ts: float = 0.0) -> str:
    r = " ".join(f"{v:.3f}" for v in ranges)
    x, y, th = pose
    return f"FLASER {len(ranges)} {r} {x} {y} {th} {x} {y} {th} {ts} host {ts}\n"


def _odom(x: float, ts: float) -> str:
    return f"ODOM {x} 0 0 0.5 0.1 0 {ts} host {ts}\n"


def _write(tmp_path: Path, lines: list[str], name: str = "t.log") -> Path:
    p = tmp_path / name
    p.write_text("".join(lines))
    return p


# ---------------------------------------------------------------- real data (shipped copy)


def test_freiburg_counts_and_no_returns(freiburg: SensorLog) -> None:
    assert freiburg.format == "carmen"
    assert freiburg.scans is not None and freiburg.poses is not None
    assert freiburg.scans.ranges.shape == (2008, 360)
    assert len(freiburg.poses) == 2008
    assert freiburg.odometry is not None and len(freiburg.odometry) == 17_691
    assert freiburg.skipped == {"NEFF": 2008}
    # the all-zero clock is no clock: one note, no scan dropped
    assert [i.location for i in freiburg.issues] == ["clock"]
    assert "no usable clock" in freiburg.issues[0].problem
    # both of the SICK's codes are no return: 81.91 m (the scans' maximum) and 81.83 m
    readings = freiburg.metadata["readings"]
    assert readings["no_return_source"] == "data"
    assert readings["no_return_codes_m"] == [81.83, 81.91]
    assert readings["counts"]["no_return"] == 187_059
    assert readings["lines"][0].startswith("187,059 readings at 81.91 m")
    no_return = 1.0 - freiburg.scans.valid.mean()
    assert no_return == pytest.approx(0.2588, abs=0.0005)
    # invalid beams hold range_max, valid ones are the sensor's readings (min 0.56 m)
    assert np.all(freiburg.scans.ranges[~freiburg.scans.valid] == freiburg.scans.range_max)
    assert freiburg.scans.ranges[freiburg.scans.valid].min() == pytest.approx(0.56)
    assert freiburg.scans.ranges[freiburg.scans.valid].max() < freiburg.scans.range_max < 81.7


def test_freiburg_bearings_are_ros_convention(freiburg: SensorLog) -> None:
    assert freiburg.scans is not None
    a = freiburg.scans.beam_angles
    expected = -np.pi / 2 + np.arange(360) * np.pi / 360
    np.testing.assert_allclose(a, expected, rtol=0, atol=1e-15)
    assert a[0] == -np.pi / 2 and a[-1] < np.pi / 2  # -90° … +89.5°, CCW


def test_freiburg_synthetic_stamps_and_metadata(freiburg: SensorLog) -> None:
    assert freiburg.stamps_synthetic
    assert freiburg.scans is not None and freiburg.odometry is not None
    for t in (freiburg.scans.t_ns, freiburg.odometry.t_ns):
        assert t.dtype == np.int64 and np.all(np.diff(t) > 0)
    # placeholder = line number, so the two streams interleave in file order
    assert freiburg.scans.t_ns[0] == 252 and freiburg.odometry.t_ns[0] == 251
    meta = freiburg.metadata
    assert meta["laser_offset_m"] == -0.04
    assert meta["laser_max_param_m"] == 80.99
    assert meta["sensor"] == "LMS"
    assert meta["clock"].startswith("synthetic")
    assert meta["ignored_nonzero_stamps"] == 1140
    assert meta["params"]["robot_front_laser_max"] == "80.99"


def test_freiburg_pose_extent_matches_source(freiburg: SensorLog) -> None:
    assert freiburg.poses is not None
    lo, hi = freiburg.poses.xy.min(axis=0), freiburg.poses.xy.max(axis=0)
    np.testing.assert_allclose(lo, [-11.9, -147.4], atol=0.05)
    np.testing.assert_allclose(hi, [204.5, 32.8], atol=0.05)
    steps = np.linalg.norm(np.diff(freiburg.poses.xy, axis=0), axis=1).sum()
    assert steps == pytest.approx(1754, rel=0.01)


# ---------------------------------------------------------------- fixtures of our own


def test_wall_on_the_right_is_at_negative_angles_low_indices(tmp_path: Path) -> None:
    n = 180
    angles = -np.pi / 2 + np.arange(n) * np.pi / n
    # a wall 2 m to the robot's right (y = -2 in the laser frame, y left positive)
    ranges = [2.0 / -math.sin(a) if a < -0.2 else 81.91 for a in angles]
    p = _write(tmp_path, [_flaser(ranges, (0.0, 0.0, 0.0), 1.0)])
    log = read_carmen(p)
    assert log.scans is not None
    hit = np.flatnonzero(log.scans.valid[0])
    assert hit.size > 0 and hit.max() < n // 2
    assert np.all(log.scans.beam_angles[hit] < 0)
    y = log.scans.ranges[0, hit] * np.sin(log.scans.beam_angles[hit])
    np.testing.assert_allclose(y, -2.0, atol=0.01)


def test_real_stamps_unsorted_and_duplicate_rows_are_dropped_with_issues(tmp_path: Path) -> None:
    lines = [
        _flaser([1.0] * 4, (0, 0, 0), 10.0),
        _flaser([1.0] * 4, (1, 0, 0), 11.0),
        _flaser([1.0] * 4, (2, 0, 0), 11.0),  # duplicate stamp (line 3)
        _flaser([1.0] * 4, (3, 0, 0), 9.0),  # backwards (line 4)
        _flaser([1.0] * 4, (4, 0, 0), 12.0),
        _odom(0.0, 10.5),
        _odom(1.0, 11.5),
    ]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # real stamps: no synthetic-clock warning
        log = read_carmen(_write(tmp_path, lines))
    assert not log.stamps_synthetic
    assert log.scans is not None and log.poses is not None and log.odometry is not None
    np.testing.assert_array_equal(log.scans.t_ns, [10_000_000_000, 11_000_000_000, 12 * 10**9])
    np.testing.assert_array_equal(log.poses.xy[:, 0], [0, 1, 4])
    assert {i.location for i in log.issues} == {"line 3", "line 4"}
    assert log.skipped["unsorted_stamp"] == 2
    np.testing.assert_allclose(log.odometry.v, 0.5)
    np.testing.assert_allclose(log.odometry.omega, -0.1)  # NED sense: -CARMEN rv


def test_malformed_lines_are_issues_and_good_lines_kept(tmp_path: Path) -> None:
    lines = [
        "# comment\n",
        "\n",
        _flaser([1.0, 2.0, 3.0], (0, 0, 0), 1.0),
        "FLASER 3 1.0 2.0\n",  # too short (line 4)
        "FLASER 3 1.0 abc 3.0 0 0 0 0 0 0 2.0 host 2.0\n",  # not a number (line 5)
        "FLASER 3 1.0 2.0 3.0 nan 0 0 0 0 0 3.0 host 3.0\n",  # NaN pose (line 6)
        "FLASER x\n",  # bad count (line 7)
        "\x00\x01garbage\n",  # line 8
        _flaser([1.0, 2.0, 3.0], (1, 0, 0), 4.0),
        "NEFF 12.5\n",
        "PARAM robot_front_laser_max 2.5 0 host 0\n",
    ]
    log = read_carmen(_write(tmp_path, lines))
    assert log.scans is not None and len(log.scans) == 2
    assert [i.location for i in log.issues] == ["line 4", "line 5", "line 7", "line 8", "line 6"]
    assert all(i.source.endswith("t.log") for i in log.issues)
    assert log.skipped["NEFF"] == 1 and log.skipped["malformed"] == 4
    # PARAM robot_front_laser_max 2.5 (< 80 m) is the threshold: 3.0 m is no return
    assert log.scans.range_max == 2.5
    np.testing.assert_array_equal(log.scans.valid[0], [True, True, False])
    with pytest.raises(LogError, match=r"t\.log: line 4: FLASER with 3 beams"):
        read_carmen(_write(tmp_path, lines), strict=True)


def test_robotlaser1_geometry_and_max_range(tmp_path: Path) -> None:
    n = 5
    ranges = "1.0 2.0 30.0 4.0 0.0"
    line = (
        f"ROBOTLASER1 0 -1.0 2.0 0.5 20.0 0.01 0 {n} {ranges} 0 "
        "1.0 2.0 0.3 0.9 2.0 0.3 0.2 -0.1 0 0 0 5.0 host 5.0\n"
    )
    log = read_log(_write(tmp_path, [line, line.replace("5.0 host", "6.0 host")]))
    assert log.scans is not None and log.poses is not None
    np.testing.assert_allclose(log.scans.beam_angles, -1.0 + 0.5 * np.arange(n))
    assert log.scans.range_max == 20.0
    np.testing.assert_array_equal(log.scans.valid[0], [True, True, False, True, False])
    np.testing.assert_allclose(log.poses.xy[0], [1.0, 2.0])
    assert log.poses.theta[0] == pytest.approx(0.3)
    assert log.metadata["laser_message"] == "ROBOTLASER1"


def test_nothing_usable_raises_naming_the_file(tmp_path: Path) -> None:
    with pytest.raises(LogError, match=r"only_neff\.log: no usable"):
        read_carmen(_write(tmp_path, ["NEFF 1\n", "PARAM a b\n"], "only_neff.log"))
    empty = _write(tmp_path, [], "empty.log")
    with pytest.raises(LogError, match=r"empty\.log: empty file"):
        read_carmen(empty)
    with pytest.raises(LogError, match="no such file"):
        read_carmen(tmp_path / "missing.log")


def test_truncated_gzip_keeps_the_lines_before_the_cut(tmp_path: Path) -> None:
    lines = [_flaser([1.0 + 0.001 * i] * 50, (i, 0, 0), 1.0 + i) for i in range(400)]
    data = gzip.compress("".join(lines).encode())
    p = tmp_path / "cut.log.gz"
    p.write_bytes(data[: len(data) // 2])
    log = read_log(p)
    assert log.format == "carmen"
    assert log.scans is not None and 0 < len(log.scans) < 400
    assert any("truncated" in i.problem for i in log.issues)
    p.write_bytes(data[:30])
    with pytest.raises(LogError, match=r"cut\.log\.gz"):
        read_log(p)
