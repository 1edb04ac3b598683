"""Checks on the shipped real logs."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

from corobot_env.core.rotations import wrap_angle
from corobot_env.data import shipped_rig_path
from corobot_env.fusion import PointCloud, SensorLog, align, read_log
from corobot_env.fusion.anchor import FREIBURG_ANCHOR
from corobot_env.fusion.pipeline import fuse, fuse_report, register
from corobot_env.fusion.rig import SensorRig

#: SOURCE.md of freiburg-campus-carmen: occupied 10 cm cells of the returns under 30 m.
#: (SOURCE.md says "under 40 m", but its two figures are reproduced exactly with 30 m.)
CELLS_CORRECT, CELLS_LINSPACE = 108_055, 112_799
CELL_M, MAX_RANGE_M = 0.1, 30.0


def _cells(cloud: PointCloud) -> int:
    rng = np.linalg.norm(cloud.points - cloud.scan_origin[cloud.scan_index], axis=1)
    ne = cloud.points[rng < MAX_RANGE_M, :2]
    return int(np.unique(np.floor(ne / CELL_M).astype(np.int64), axis=0).shape[0])


@pytest.fixture(scope="module")
def freiburg() -> SensorLog:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the reader warns that the log has no clock
        return read_log("freiburg-campus")


def _with_angles(log: SensorLog, angles: np.ndarray) -> SensorLog:
    assert log.scans is not None
    return dataclasses.replace(log, scans=dataclasses.replace(log.scans, beam_angles=angles))


def test_freiburg_cloud_occupies_about_108k_cells(freiburg: SensorLog) -> None:
    rig = SensorRig.from_toml(shipped_rig_path("freiburg-campus"))
    traj = fuse(freiburg, rig, anchor=FREIBURG_ANCHOR)
    cloud = register(freiburg, traj, rig)
    assert cloud.n_scans == 2008
    assert cloud.n_points + int(cloud.no_return.sum()) == 722_880
    ours = _cells(cloud)
    assert abs(ours - CELLS_CORRECT) <= 0.03 * CELLS_CORRECT, ours
    # The two wrong conventions, computed here, give blurrier (larger) maps.
    assert freiburg.scans is not None
    n = freiburg.scans.ranges.shape[1]
    linspace = _cells(register(_with_angles(freiburg, np.linspace(-np.pi / 2, np.pi / 2, n)), traj))
    mirrored = _cells(register(_with_angles(freiburg, -freiburg.scans.beam_angles), traj))
    # Printed for docs/fusion.md (``pytest tests/fusion/test_real_data.py -s``).
    print(f"freiburg 10 cm cells: ours {ours}, linspace {linspace}, mirrored {mirrored}")
    assert abs(linspace - CELLS_LINSPACE) <= 0.03 * CELLS_LINSPACE, linspace
    assert ours < 0.98 * linspace and ours < 0.5 * mirrored, (ours, linspace, mirrored)


def test_freiburg_trajectory_matches_source_md(freiburg: SensorLog) -> None:
    fused = fuse_report(freiburg, anchor=FREIBURG_ANCHOR)
    traj = fused.trajectory
    # SOURCE.md: x in [-11.9, 204.5], y in [-147.4, 32.8] m; first pose at the origin.
    assert traj.ned[:, 0].min() == pytest.approx(-11.9, abs=0.1)
    assert traj.ned[:, 0].max() == pytest.approx(204.5, abs=0.1)
    assert (-traj.ned[:, 1]).min() == pytest.approx(-147.4, abs=0.1)
    assert (-traj.ned[:, 1]).max() == pytest.approx(32.8, abs=0.1)
    assert traj.path_length_m() == pytest.approx(1754, abs=1.0)
    assert np.all(np.diff(traj.t_ns) > 0)
    assert traj.t_ns[-1] / 1e9 == pytest.approx(1754.4 / 0.33, rel=0.01)
    assert fused.time_base == "scans" and any(s.startswith("time:") for s in traj.synthetic)


@pytest.fixture(scope="module")
def husky() -> SensorLog:
    return read_log("husky-test1")


def _heading_error_deg(log: SensorLog, rig: SensorRig) -> tuple[float, float, int]:
    """Median |IMU heading − GPS course| and median signed difference over moving fixes."""
    traj = fuse(log, rig, altitude="flat")
    course, speed = align.course_over_ground(traj.t_ns, traj.ned)
    moving = speed > align.MOVING_SPEED_MPS
    d = np.degrees(wrap_angle(traj.rpy[:, 2] - course))[moving]
    return float(np.median(np.abs(d))), float(np.median(d)), int(moving.sum())


def test_husky_imu_heading_agrees_with_gps_course(husky: SensorLog) -> None:
    rig = SensorRig.from_toml(shipped_rig_path("husky-test1"))
    err, bias, n = _heading_error_deg(husky, rig)
    print(
        f"husky heading vs GPS course: median |diff| {err:.1f} deg, "
        f"signed {bias:+.1f} deg, {n} moving fixes"
    )
    assert n > 400
    assert err < 20.0, (err, bias)
    # SOURCE.md found the course 113° ± 15° from the raw yaw, vs 104.8° from the config: the
    # residual (+8°) is the magnetometer's; ours must agree in sign and size.
    assert 0.0 < bias < 15.0
    # The same mount with the ROS heading correction's sign not converted is far off.
    wrong = dataclasses.replace(rig, yaw_offset_deg=90.0, declination_deg=14.7833333)
    assert _heading_error_deg(husky, wrong)[0] > 60.0
    # Without the rotated mount the attitude is nonsense (roll near 90°).
    assert abs(np.degrees(fuse(husky, SensorRig()).rpy[:, 0]).mean()) > 80


def test_husky_body_attitude_is_level_after_the_mount_correction(husky: SensorLog) -> None:
    traj = fuse(husky, SensorRig.from_toml(shipped_rig_path("husky-test1")))
    roll, pitch = np.degrees(traj.rpy[:, 0]), np.degrees(traj.rpy[:, 1])
    print(
        f"husky body roll [{roll.min():.1f}, {roll.max():.1f}] deg, "
        f"pitch [{pitch.min():.1f}, {pitch.max():.1f}] deg"
    )
    # SOURCE.md: base roll in [-2.0, 4.1] deg and pitch in [-3.9, 4.4] deg
    assert roll.min() > -2.1 and roll.max() < 4.2
    assert pitch.min() > -4.0 and pitch.max() < 4.5
    # SOURCE.md: N in [-1.4, 144.8] m, E in [-35.9, 21.6] m from the first fix
    assert traj.ned[:, 0].max() == pytest.approx(144.8, abs=1.0)
    assert traj.ned[:, 1].min() == pytest.approx(-35.9, abs=1.0)


def test_bu353s4_track_matches_pymap3d_and_source_md() -> None:
    pm = pytest.importorskip("pymap3d")
    log = read_log("bu353s4")
    fused = fuse_report(log, SensorRig.from_toml(shipped_rig_path("bu353s4")))
    ned = fused.trajectory.ned
    g = log.gps
    assert g is not None
    ref = np.column_stack(
        pm.geodetic2ned(g.lat_deg, g.lon_deg, g.alt_m, g.lat_deg[0], g.lon_deg[0], g.alt_m[0])
    )
    # antenna = CM in this rig; N, E hardly depend on the (smoothed) altitude
    np.testing.assert_allclose(ned[:, :2], ref[:, :2], atol=0.01)
    box = (ned[:, 0].min(), ned[:, 0].max(), ned[:, 1].min(), ned[:, 1].max())
    print("bu353s4 NED track: N {:.1f}…{:.1f} m, E {:.1f}…{:.1f} m".format(*box))
    # SOURCE.md: N in [-982.8, 429.5] m, E in [-362.5, 523.2] m from the first fix (its own,
    # approximate conversion: pymap3d and we give N [-979.9, 428.2], E [-362.9, 523.8]); ~4.0 km
    for got, want in zip(
        box,
        (-982.8, 429.5, -362.5, 523.2),
        strict=True,
    ):
        assert got == pytest.approx(want, abs=3.5)
    assert fused.trajectory.path_length_m() == pytest.approx(4000, rel=0.05)
    assert fused.heading_source == "gps-course"
    # Ellipsoidal origin height = MSL + 23.7 m geoid separation (SOURCE.md: 45.6 … 67.2 MSL)
    assert 45.6 + 23.7 - 1 < fused.trajectory.origin_lla[2] < 67.2 + 23.7 + 1
    assert math.isfinite(fused.trajectory.origin_lla[0])
