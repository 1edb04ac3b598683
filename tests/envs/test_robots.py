"""Robot profiles: ``gym.make(..., robot="jackal")`` and what policies read from the context."""

from __future__ import annotations

import gymnasium as gym
import pytest

import corobot_env  # noqa: F401  (registers Corobot-RHC-v0)
from corobot_env.envs import EnvError
from corobot_env.envs.robots import ROBOTS, robot_profile
from corobot_env.evaluation.episode import policy_context


def test_the_jackal_profile_sets_the_drive_lidar_and_gps() -> None:
    env = gym.make("Corobot-RHC-v0", world="barn-0", robot="jackal")
    cfg = env.unwrapped.config
    assert (cfg.drive.length_m, cfg.drive.width_m) == (0.508, 0.430)
    assert cfg.drive.max_wheel_speed_mps == 2.0 and cfg.drive.max_yaw_rate_rps == 4.0
    assert cfg.drive.effective_track_m == pytest.approx(0.37559 * 1.5)
    assert cfg.lidar.mount_x_m == pytest.approx(0.055) and cfg.lidar.n_beams == 720
    assert cfg.lidar.angle_max_rad == pytest.approx(2.35619)  # the UST-10LX's 270°
    assert env.observation_space["scan"].shape == (720,)
    assert cfg.gps.enabled is False
    assert cfg.safety_margin_m == ROBOTS["jackal"].safety_margin_m
    assert env.observation_space["velocity"].high[0] == pytest.approx(4.0)  # 2 × max speed


def test_explicit_models_override_the_profile() -> None:
    env = gym.make("Corobot-RHC-v0", world="barn-0", robot="jackal", gps={"enabled": True})
    assert env.unwrapped.config.gps.enabled is True
    assert env.unwrapped.config.drive.max_wheel_speed_mps == 2.0


def test_the_default_robot_is_the_corobot() -> None:
    env = gym.make("Corobot-RHC-v0", world="small-test")
    assert env.unwrapped.config.robot == "corobot"
    assert env.unwrapped.config.drive == ROBOTS["corobot"].drive


def test_an_unknown_robot_names_the_known_ones() -> None:
    with pytest.raises(EnvError, match="unknown robot 'husky'; known robots: corobot, jackal"):
        gym.make("Corobot-RHC-v0", world="small-test", robot="husky")
    with pytest.raises(EnvError, match="unknown robot"):
        robot_profile("husky")


def test_the_policy_context_carries_the_profile() -> None:
    env = gym.make("Corobot-RHC-v0", world="barn-0", robot="jackal")
    ctx = policy_context(env, None, "online")
    jackal = ROBOTS["jackal"]
    assert ctx.robot == "jackal" and ctx.v_max_mps == 2.0
    assert ctx.footprint_radius_m == pytest.approx(jackal.drive.footprint_radius_m)
    assert ctx.safety_margin_m == jackal.safety_margin_m
    assert ctx.cruise_speed_mps == jackal.cruise_speed_mps
    assert ctx.max_wheel_accel_mps2 == jackal.drive.max_wheel_accel_mps2
    assert ctx.lidar_mount[0] == pytest.approx(0.055)
    assert ctx.margin_m(0.1) == jackal.safety_margin_m and ctx.cruise_mps(0.33) == 1.5
    corobot = policy_context(gym.make("Corobot-RHC-v0", world="small-test"), None, "online")
    assert corobot.safety_margin_m is None and corobot.margin_m(0.1) == 0.1
    assert corobot.cruise_mps(0.33) == 0.33
