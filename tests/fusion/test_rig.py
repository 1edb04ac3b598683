from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import tomllib
from scipy.spatial.transform import Rotation

from corobot_env.core.ros_frames import FLU_TO_FRD, flu_to_frd
from corobot_env.data import SHIPPED_LOGS, shipped_rig_path
from corobot_env.fusion import LogError
from corobot_env.fusion.rig import SensorRig


def test_default_is_the_thesis_identity_rig() -> None:
    rig = SensorRig()
    for R in (rig.R_B_S, rig.R_S_L, rig.R_S_INS, rig.R_S_GA, rig.R_L_B, rig.R_INS_B):
        np.testing.assert_array_equal(R, np.eye(3))
    np.testing.assert_array_equal(rig.antenna_from_cm_body_m, np.zeros(3))
    assert rig.heading_correction_rad == 0.0
    thesis = SensorRig.from_toml(Path(shipped_rig_path("freiburg-campus")).parent / "thesis.toml")
    assert thesis == rig


@pytest.mark.parametrize("name", sorted(SHIPPED_LOGS))
def test_shipped_rigs_load_and_round_trip(name: str, tmp_path: Path) -> None:
    rig = SensorRig.from_toml(shipped_rig_path(name))
    assert rig.name == shipped_rig_path(name).stem  # the corpus logs share carmen-planar
    out = tmp_path / "rig.toml"
    out.write_text(rig.to_toml())
    assert SensorRig.from_toml(out) == rig


def test_mounting_angles_have_the_thesis_meaning() -> None:
    # LIDAR turned 90° to the right on the box: its boresight is the body's +y (right).
    rig = SensorRig(rpy_S_L_deg=(0.0, 0.0, 90.0))
    np.testing.assert_allclose(rig.R_L_B @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    # Box pitched up 10°: a box-forward vector rises, i.e. has negative body z (Down).
    box = SensorRig(rpy_B_S_deg=(0.0, 10.0, 0.0))
    fwd = box.R_S_B @ [1.0, 0.0, 0.0]
    np.testing.assert_allclose(fwd, [math.cos(math.radians(10)), 0, -math.sin(math.radians(10))])


def test_lever_arms_compose_through_the_box_mount() -> None:
    rig = SensorRig(
        r_S_B_m=(0.5, 0.0, -0.3),
        r_GA_S_m=(0.1, 0.0, 0.0),
        r_L_S_m=(0.0, 0.2, 0.0),
        rpy_B_S_deg=(0.0, 0.0, 90.0),
    )
    # Box yawed 90° right: its x is body y, its y is body -x.
    np.testing.assert_allclose(rig.antenna_from_cm_body_m, [0.5, 0.1, -0.3], atol=1e-12)
    np.testing.assert_allclose(rig.lidar_from_cm_body_m, [0.3, 0.0, -0.3], atol=1e-12)


def test_husky_rig_matches_the_ros_static_transform() -> None:
    """SOURCE.md: base_link -> imu_link xyz (0, -0.3, 0.52), yaw -pi/2, pitch 0, roll +pi/2."""
    rig = SensorRig.from_toml(shipped_rig_path("husky-test1"))
    R_base_imu_flu = Rotation.from_euler("ZYX", [-math.pi / 2, 0.0, math.pi / 2]).as_matrix()
    R_INS_B = FLU_TO_FRD @ R_base_imu_flu @ FLU_TO_FRD  # imu FRD comps -> base FRD comps
    np.testing.assert_allclose(rig.R_INS_B, R_INS_B, atol=1e-12)
    np.testing.assert_allclose(rig.r_INS_S_m, flu_to_frd([0.0, -0.3, 0.52]), atol=1e-12)
    # robot_localization adds yaw_offset (pi/2) + declination (0.258017841) counter-clockwise
    assert rig.heading_correction_rad == pytest.approx(-(math.pi / 2 + 0.258017841), abs=1e-8)


def test_unknown_key_is_rejected_listing_the_valid_keys(tmp_path: Path) -> None:
    path = tmp_path / "rig.toml"
    path.write_text('name = "x"\nr_SB_m = [0, 0, 0]\n')
    with pytest.raises(LogError, match=r"unknown rig key\(s\) r_SB_m; valid keys are .*r_S_B_m"):
        SensorRig.from_toml(path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("r_S_B_m = [0, 0, 100.0]", "impossible"),
        ("r_L_S_m = [0, 0]", "must be 3 numbers"),
        ('rpy_S_INS_deg = [0, 0, "x"]', "must be 3 numbers"),
        ("rpy_B_S_deg = [0, 0, 400.0]", "impossible"),
        ("yaw_offset_deg = nan", r"not in \[-360"),
        ('declination_deg = "east"', "must be a number"),
        ("declination_deg = true", "must be a number"),
        ("name = 3", "must be a string"),
    ],
)
def test_impossible_values_raise(text: str, message: str, tmp_path: Path) -> None:
    path = tmp_path / "rig.toml"
    path.write_text(text + "\n")
    with pytest.raises(LogError, match=message) as info:
        SensorRig.from_toml(path)
    assert str(path) in str(info.value)


def test_bad_toml_and_missing_file_name_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("r_S_B_m = [0, 0,\n")
    with pytest.raises(LogError, match=r"bad\.toml: not valid TOML"):
        SensorRig.from_toml(bad)
    with pytest.raises(LogError, match=r"missing\.toml: cannot read"):
        SensorRig.from_toml(tmp_path / "missing.toml")


def test_rig_files_only_use_known_keys() -> None:
    valid = set(SensorRig.__dataclass_fields__)
    for name in SHIPPED_LOGS:
        keys = set(tomllib.loads(Path(shipped_rig_path(name)).read_text()))
        assert keys <= valid, name
