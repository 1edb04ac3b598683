"""Fixtures for the reader tests: bags written with rosbags' own writers into ``tmp_path``."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from corobot_env.core.ros_frames import ned_rpy_to_ros_orientation

#: The UTM-30LX beam layout of DESIGN.md: 1081 beams from -135° in 0.25° steps.
SCAN_ANGLES = np.radians(-135.0 + 0.25 * np.arange(1081))
WALL_RIGHT_M = 1.5  # a wall parallel to the path, 1.5 m on the robot's right (ROS y = -1.5)
T0_NS = 1_700_000_000 * 10**9


def wall_on_the_right_ranges(range_max: float = 30.0) -> np.ndarray:
    """Ranges (float32) of a scan with only a wall at y = -1.5 m (ROS frame): inf elsewhere."""
    s = np.sin(SCAN_ANGLES)
    with np.errstate(divide="ignore"):
        r = np.where(s < -1e-6, WALL_RIGHT_M / -s, np.inf)
    r[r >= range_max] = np.inf
    return r.astype(np.float32)


@dataclass
class BagSpec:
    """What the fixture bag holds; tests compare the reader's output with it."""

    n_gps: int = 10
    n_imu: int = 40
    n_scan: int = 5
    n_odom: int = 20
    no_fix_index: int = 3  # this NavSatFix has status -1 (no fix)
    rpy: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    recv_delay_ns: int = 25_000_000  # receive time = header stamp + this
    zero_stamps: bool = False
    shuffle_gps: bool = False
    corrupt_gps_index: int | None = None
    huge_altitude_index: int | None = None  # this NavSatFix claims 3.8e156 m (a flipped bit)
    extra_gps_topic: bool = True


def _header(ts: Any, ros1: bool, t_ns: int, frame: str) -> Any:
    Header, Time = ts.types["std_msgs/msg/Header"], ts.types["builtin_interfaces/msg/Time"]
    stamp = Time(sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    return (
        Header(seq=0, stamp=stamp, frame_id=frame) if ros1 else Header(stamp=stamp, frame_id=frame)
    )


def _vec(ts: Any, x: float, y: float, z: float) -> Any:
    return ts.types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def _navsat(ts: Any, h: Any, i: int, spec: BagSpec) -> Any:
    st = ts.types["sensor_msgs/msg/NavSatStatus"](
        status=-1 if i == spec.no_fix_index else 0, service=1
    )
    cov = np.diag([4.0, 9.0, 16.0]).ravel()
    return ts.types["sensor_msgs/msg/NavSatFix"](
        header=h,
        status=st,
        latitude=48.0 + 1e-5 * i,
        longitude=7.8 - 1e-5 * i,
        altitude=3.8e156 if i == spec.huge_altitude_index else 280.0 + i,
        position_covariance=cov,
        position_covariance_type=2,
    )


def _imu(ts: Any, h: Any, rpy: np.ndarray) -> Any:
    q = ned_rpy_to_ros_orientation(rpy)
    Q = ts.types["geometry_msgs/msg/Quaternion"]
    cov = np.zeros(9)
    return ts.types["sensor_msgs/msg/Imu"](
        header=h,
        orientation=Q(x=q[0], y=q[1], z=q[2], w=q[3]),
        orientation_covariance=cov,
        angular_velocity=_vec(ts, 0.01, 0.02, 0.1),
        angular_velocity_covariance=cov,
        linear_acceleration=_vec(ts, 0.0, 0.0, 9.81),
        linear_acceleration_covariance=cov,
    )


def _scan(ts: Any, h: Any) -> Any:
    r = wall_on_the_right_ranges()
    r[1000] = np.nan  # a NaN beam (no return)
    r[1001] = 0.05  # below range_min
    return ts.types["sensor_msgs/msg/LaserScan"](
        header=h,
        angle_min=float(SCAN_ANGLES[0]),
        angle_max=float(SCAN_ANGLES[-1]),
        angle_increment=math.radians(0.25),
        time_increment=0.0,
        scan_time=0.025,
        range_min=0.1,
        range_max=30.0,
        ranges=r,
        intensities=np.zeros(0, np.float32),
    )


def _odom(ts: Any, h: Any, i: int) -> Any:
    g = ts.types
    yaw = 0.05 * i  # ROS yaw, CCW
    pose = g["geometry_msgs/msg/Pose"](
        position=g["geometry_msgs/msg/Point"](x=0.1 * i, y=0.0, z=0.0),
        orientation=g["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
        ),
    )
    twist = g["geometry_msgs/msg/Twist"](linear=_vec(ts, 0.5, 0, 0), angular=_vec(ts, 0, 0, 0.2))
    cov = np.zeros(36)
    return g["nav_msgs/msg/Odometry"](
        header=h,
        child_frame_id="base_link",
        pose=g["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
        twist=g["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=cov),
    )


def _messages(ts: Any, ros1: bool, spec: BagSpec) -> list[tuple[str, int, Any]]:
    """(topic, receive time ns, message) in write order; receive = header stamp + delay."""
    out: list[tuple[str, int, Any]] = []

    def stamp(k: int, rate_hz: float) -> int:
        return T0_NS + int(k * 1e9 / rate_hz)

    def add(topic: str, k: int, rate_hz: float, frame: str, make: Callable[[Any], Any]) -> None:
        t = 0 if spec.zero_stamps else stamp(k, rate_hz)
        out.append(
            (topic, stamp(k, rate_hz) + spec.recv_delay_ns, make(_header(ts, ros1, t, frame)))
        )

    for k in range(spec.n_gps):  # header stamps of fixes 4 and 5 swapped if shuffle_gps
        i = {4: 5, 5: 4}.get(k, k) if spec.shuffle_gps else k
        out.append(
            (
                "/fix",
                stamp(k, 1.0) + spec.recv_delay_ns,
                _navsat(
                    ts, _header(ts, ros1, 0 if spec.zero_stamps else stamp(i, 1.0), "gps"), k, spec
                ),
            )
        )
    if spec.extra_gps_topic:
        for k in range(2):
            add("/fix2", k, 1.0, "gps2", lambda h, k=k: _navsat(ts, h, k, spec))
    for k in range(spec.n_imu):
        add(
            "/imu/data",
            k,
            40.0,
            "imu_link",
            lambda h, k=k: _imu(ts, h, spec.rpy[k % len(spec.rpy)]),
        )
    for k in range(spec.n_scan):
        add("/scan", k, 40.0, "laser", lambda h: _scan(ts, h))
    for k in range(spec.n_odom):
        add("/odom", k, 10.0, "odom", lambda h, k=k: _odom(ts, h, k))
    return out


def write_bag(path: Path, kind: str = "ros1", spec: BagSpec | None = None) -> Path:
    """Write the fixture bag: ``kind`` is ``ros1``, ``ros2`` (sqlite3) or ``mcap``."""
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    spec = spec or BagSpec()
    if spec.rpy.shape[0] == 0:
        rng = np.random.default_rng(1)
        spec.rpy = np.column_stack(
            [rng.uniform(-0.5, 0.5, 8), rng.uniform(-0.5, 0.5, 8), rng.uniform(-3.1, 3.1, 8)]
        )
    ros1 = kind == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:
        writer: Any = Writer1(path)
    else:
        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer = Writer2(path, version=9, storage_plugin=plugin)
    serialize = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    with writer:
        conns: dict[str, Any] = {}
        counts: dict[str, int] = {}
        for topic, recv_ns, msg in _messages(ts, ros1, spec):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=ts)
            k = counts.get(topic, 0)
            counts[topic] = k + 1
            raw = serialize(msg, msg.__msgtype__)
            if topic == "/fix" and k == spec.corrupt_gps_index:
                raw = raw[:7]
            writer.write(conns[topic], recv_ns, raw)
    return path


@dataclass(frozen=True)
class BagKit:
    """What the bag tests need: ``make(kind, spec)`` writes a bag; the fixture's constants."""

    make: Callable[..., Path]
    Spec: type[BagSpec] = BagSpec
    scan_angles: np.ndarray = field(default_factory=lambda: SCAN_ANGLES)
    t0_ns: int = T0_NS
    wall_right_m: float = WALL_RIGHT_M


@pytest.fixture
def bagkit(tmp_path: Path) -> BagKit:
    """``bagkit.make(kind="ros1", spec=None)`` writes a fixture bag into tmp_path."""
    counter = iter(range(10_000))

    def make(kind: str = "ros1", spec: BagSpec | None = None) -> Path:
        stem = f"fixture{next(counter)}"
        path = tmp_path / (f"{stem}.bag" if kind == "ros1" else stem)
        return write_bag(path, kind, spec)

    return BagKit(make)


@pytest.fixture(scope="session")
def bag_tools() -> tuple[Callable[..., Path], type[BagSpec]]:
    """(write_bag, BagSpec) for fixtures of wider scope than a test's tmp_path."""
    return write_bag, BagSpec
