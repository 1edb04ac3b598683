"""Case 8 of the reliability issue: device URLs limited to what the drivers need; rig paths."""

from __future__ import annotations

from pathlib import Path

import pytest

from corobot_env.hardware.errors import HardwareError
from corobot_env.hardware.robot_config import ROBOTS_DIR, load_robot
from corobot_env.hardware.serial_link import SerialLink, check_device_url


def _robot_file(tmp_path: Path, lidar_url: str, rig: str = "thesis") -> Path:
    """The shipped corobot.toml with another LIDAR url and ``rig = RIG`` for its [rig] table."""
    text = (ROBOTS_DIR / "corobot.toml").read_text()
    head, _, tail = text.partition("\n[rig]")
    tail = tail[tail.index("\n[control]") :]
    text = f'rig = "{rig}"\n' + head.replace('url = "/dev/ttyACM0"', f'url = "{lidar_url}"', 1)
    path = tmp_path / "robots" / "r.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text + tail)
    return path


@pytest.mark.parametrize(
    "url",
    [
        "spy:///dev/ttyUSB0?file={victim}",
        "rfc2217://10.0.0.1:2217",
        "hwgrep://.*",
        "alt:///dev/ttyUSB0?class=PosixPollSerial",
        "socket://host:99999",
        "socket://host:10940/extra",
        "/dev/ttyUSB0?x=1",
    ],
)
def test_case8_robot_toml_device_urls_reach_every_pyserial_handler(
    tmp_path: Path, url: str
) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    url = url.format(victim=victim)
    with pytest.raises(HardwareError, match=r"\[devices.lidar\] url"):
        load_robot(_robot_file(tmp_path, url))
    with pytest.raises(HardwareError, match="device URL"):
        SerialLink(url, baudrate=115200, name="UTM-30LX")
    assert victim.read_text() == "keep me"


def test_case8_allowed_urls_are_device_paths_and_sockets() -> None:
    ok = ("/dev/ttyACM0", "COM3", "socket://192.168.0.10:10940", "socket://[::1]:80", "loop://")
    for url in ok:
        assert check_device_url(url) == url


def test_case8_rig_path_resolved_relative_to_the_robot_file(tmp_path: Path) -> None:
    rig = tmp_path / "rigs" / "mine.toml"
    rig.parent.mkdir()
    rig.write_text((ROBOTS_DIR.parent / "rigs" / "thesis.toml").read_text())
    robot = load_robot(_robot_file(tmp_path, "/dev/ttyACM0", rig="../rigs/mine.toml"))
    assert robot.rig_source == str(rig.resolve())
    assert load_robot("corobot").rig_source == "[rig] table"
    assert load_robot(_robot_file(tmp_path, "/dev/ttyACM0")).rig_source == "shipped rig 'thesis'"
