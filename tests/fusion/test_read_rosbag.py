from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from corobot_env.core.rotations import wrap_angle
from corobot_env.fusion import LogError, SensorLog, read_log
from corobot_env.fusion.readers.rosbag import read_rosbag


@pytest.fixture(scope="module")
def husky() -> SensorLog:
    return read_log("husky-test1")


# ---------------------------------------------------------------- real data (shipped copy)


def test_husky_counts_topics_and_frames(husky: SensorLog) -> None:
    assert husky.format == "rosbag"
    assert husky.streams() == {"gps": 989, "attitude": 11_865, "odometry": 3_952}
    assert husky.scans is None and husky.issues == ()
    assert husky.metadata["topics"] == {
        "gps": "/fix",
        "imu": "/imu/data",
        "odom": "/husky_velocity_controller/odom",
    }
    assert husky.metadata["imu_frame_id"] == "imu_link"
    assert husky.metadata["odom_child_frame_id"] == "base_link"
    assert set(husky.metadata["stamp_source"].values()) == {"header"}


def test_husky_values(husky: SensorLog) -> None:
    g, a, o = husky.gps, husky.attitude, husky.odometry
    assert g is not None and a is not None and o is not None
    assert g.lat_deg.min() >= 42.3758 - 1e-4 and g.lat_deg.max() <= 42.3771 + 1e-4
    assert g.lon_deg.min() >= -71.1478 - 1e-4 and g.lon_deg.max() <= -71.1471 + 1e-4
    assert g.alt_m.min() == pytest.approx(-28.0) and g.alt_m.max() == pytest.approx(13.8)
    # covariance type 1, E/N variances 0.64 … 2.89 m² in this bag (SOURCE.md says 0.81 … 1.0)
    assert g.std_m.min() >= 0.8 - 1e-9 and g.std_m.max() <= 1.7 + 1e-9
    assert g.t_ns[0] // 10**9 == 1432235498  # 2015-05-21 19:11:38 UTC (SOURCE.md)
    # no mount correction here: the IMU frame is rolled ~90°, angles are still finite
    assert np.all(np.isfinite(a.rpy)) and np.all(np.abs(a.rpy) <= np.pi + 1e-12)
    assert np.median(np.abs(np.degrees(a.rpy[:, 0]))) == pytest.approx(90, abs=10)
    for t in (g.t_ns, a.t_ns, o.t_ns):
        assert t.dtype == np.int64 and np.all(np.diff(t) > 0)
    span = (a.t_ns[-1] - a.t_ns[0]) / 1e9
    assert span == pytest.approx(395.3, abs=1.0)
    assert np.abs(o.v).max() < 2.0


# ---------------------------------------------------------------- bags written here


@pytest.mark.parametrize("kind", ["ros1", "ros2", "mcap"])
def test_fixture_bag_streams_and_conversions(bagkit: Any, kind: str) -> None:
    spec = bagkit.Spec()
    log = read_log(bagkit.make(kind, spec))
    assert log.format == "rosbag"
    assert log.streams() == {"gps": 9, "attitude": 40, "scans": 5, "odometry": 20}
    assert log.skipped == {"no_fix": 1}
    g = log.gps
    assert g is not None
    assert 48.0 + 3e-5 not in g.lat_deg  # the status -1 fix is a gap
    np.testing.assert_allclose(g.std_m, math.sqrt(6.5))  # sqrt of mean(4, 9) m²
    # header stamps (not receive times, which are 25 ms later)
    assert g.t_ns[0] == bagkit.t0_ns and np.all(np.diff(g.t_ns) % 10**9 == 0)
    a = log.attitude
    assert a is not None
    expected = np.array([spec.rpy[i % len(spec.rpy)] for i in range(40)])
    np.testing.assert_allclose(a.rpy[:, :2], expected[:, :2], atol=1e-9)
    np.testing.assert_allclose(wrap_angle(a.rpy[:, 2] - expected[:, 2]), 0, atol=1e-9)
    np.testing.assert_allclose(a.rate_frd, np.tile([0.01, -0.02, -0.1], (40, 1)))  # FLU→FRD
    o = log.odometry
    assert o is not None
    np.testing.assert_allclose(o.v, 0.5)
    np.testing.assert_allclose(o.omega, -0.2)  # NED sense
    np.testing.assert_allclose(o.yaw, 0.05 * np.arange(20), atol=1e-12)
    assert log.metadata["other_topics"] == {"gps": ["/fix2"]}


def test_wall_on_the_right_appears_at_negative_angles(bagkit: Any) -> None:
    log = read_rosbag(bagkit.make("ros1"))
    s = log.scans
    assert s is not None
    np.testing.assert_allclose(s.beam_angles, bagkit.scan_angles, atol=1e-6)  # float32 fields
    assert s.range_min == pytest.approx(0.1) and s.range_max == pytest.approx(30.0)
    hit = np.flatnonzero(s.valid[0])
    assert hit.size > 300 and hit.max() < 540  # right half: indices below straight ahead
    assert np.all(s.beam_angles[hit] < 0)
    y = s.ranges[0, hit] * np.sin(s.beam_angles[hit])
    np.testing.assert_allclose(y, -bagkit.wall_right_m, atol=1e-5)
    assert not s.valid[0, 1000] and not s.valid[0, 1001]  # NaN and below range_min
    assert np.all(s.ranges[~s.valid] == s.range_max)
    assert log.metadata["frame_ids"]["scan"] == "laser"
    counts = log.metadata["readings"]["counts"]  # every reading's fate, by reason
    assert counts["non_finite"] >= len(s) and counts["below_min"] >= len(s)
    assert counts["returns"] == int(s.valid.sum())
    assert sum(counts.values()) == s.ranges.size


def test_topic_selection_and_missing_topics(bagkit: Any) -> None:
    p = bagkit.make("ros1")
    log = read_rosbag(p, topics={"gps": "/fix2", "scan": None, "odom": None})
    assert log.streams() == {"gps": 2, "attitude": 40}
    with pytest.raises(LogError, match=r"topic '/gnss' not in the bag; topics: /fix \("):
        read_log(p, topics={"gps": "/gnss"})
    with pytest.raises(LogError, match="is sensor_msgs/msg/Imu, not sensor_msgs/msg/NavSatFix"):
        read_rosbag(p, topics={"gps": "/imu/data"})
    with pytest.raises(LogError, match="unknown stream"):
        read_rosbag(p, topics={"lidar": "/scan"})
    with pytest.raises(LogError, match="bad option for the rosbag reader"):
        read_log(p, topic={"gps": "/fix"})


def test_zero_header_stamps_fall_back_to_receive_time(bagkit: Any) -> None:
    p = bagkit.make("ros2", bagkit.Spec(zero_stamps=True, extra_gps_topic=False))
    with pytest.warns(UserWarning, match="all-zero header stamps"):
        log = read_rosbag(p)
    assert set(log.metadata["stamp_source"].values()) == {"receive time"}
    assert log.gps is not None and log.gps.t_ns[0] == bagkit.t0_ns + 25_000_000


def test_unsorted_stamps_and_corrupt_message_are_issues(bagkit: Any) -> None:
    p = bagkit.make("ros1", bagkit.Spec(shuffle_gps=True, corrupt_gps_index=7))
    log = read_rosbag(p)
    assert log.gps is not None and len(log.gps) == 7  # 10 − no fix − out of order − corrupt
    locations = sorted(i.location for i in log.issues)
    assert locations == ["message 5 on /fix", "message 7 on /fix"]  # 5 steps back to 4 s
    assert np.all(np.diff(log.gps.t_ns) > 0)
    with pytest.raises(LogError, match="message"):
        read_rosbag(p, strict=True)


def test_truncated_and_garbage_bags_raise_log_error(bagkit: Any, tmp_path: Path) -> None:
    data = bagkit.make("ros1").read_bytes()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(LogError, match=r"cut\.bag: cannot open the bag, truncated or corrupt"):
        read_log(cut)
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"#ROSBAG V2.0\n" + bytes(range(256)) * 4)
    with pytest.raises(LogError, match=r"junk\.bag"):
        read_log(junk)
    empty = tmp_path / "empty.bag"
    empty.write_bytes(b"")
    with pytest.raises(LogError, match="empty file"):
        read_log(empty)
