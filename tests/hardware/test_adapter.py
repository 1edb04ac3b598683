"""CorobotHardware: exactly the env's observation and action, the env's EKF order, the beam map."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest
from hw_helpers import emulated_hardware

import corobot_env  # noqa: F401  (registers Corobot-RHC-v0)
from corobot_env.baselines.rhc_policy import RHCPolicy
from corobot_env.envs.kinematics import action_to_wheel_speeds, apply_wheel_limits
from corobot_env.envs.lidar import LidarParams
from corobot_env.fusion.estimator import CorobotEkf
from corobot_env.fusion.geodesy import geodetic_to_ned, ned_to_geodetic
from corobot_env.fusion.rig import SensorRig
from corobot_env.hardware.adapter import BeamMap, CorobotHardware, build_observation
from corobot_env.hardware.clock import ManualClock, ScaledClock
from corobot_env.hardware.emulators.emulated_robot import EmulatedRobot
from corobot_env.hardware.emulators.robot import EmulatedCorobot
from corobot_env.hardware.errors import HardwareError
from corobot_env.hardware.loop import ControlLoop
from corobot_env.hardware.mip_codec import InsAttitude
from corobot_env.hardware.nmea_device import GpsFix
from corobot_env.hardware.robot_config import load_robot
from corobot_env.hardware.scip import UTM30LX, LidarScan
from corobot_env.worlds import load_world

ORIGIN = (48.0133, 7.834, 0.0)
NS = 1_000_000_000


class FakeSource:
    """A record source on a ManualClock: ``make(t_ns)`` at every multiple of the period."""

    def __init__(self, name, clock, period_s, make, *, until_s=math.inf):
        self.name, self.clock, self.make = name, clock, make
        self.period_ns = round(period_s * NS)
        self.until_ns = clock.now_ns() + round(until_s * NS) if until_s < math.inf else None
        self.next_ns = clock.now_ns()
        self.entered = self.exited = False

    def __enter__(self):
        self.entered = True
        return self

    def __exit__(self, *exc):
        self.exited = True

    def drain(self):
        out = []
        now = self.clock.now_ns()
        limit = now if self.until_ns is None else min(now, self.until_ns)
        while self.next_ns <= limit:
            out.append(self.make(self.next_ns))
            self.next_ns += self.period_ns
        return out


def circle_scan(t_ns, radius_m=5.0):
    raw = np.full(UTM30LX.n_steps, round(radius_m * 1000), dtype=np.int64)
    return LidarScan(t_ns, t_ns // 1_000_000, raw / 1000.0, np.ones(raw.size, bool), raw)


def thesis_rig_robot():
    """The emulated robot file with the thesis rig (no lever arms: fakes report the CM)."""
    return dataclasses.replace(load_robot("emulated"), rig=SensorRig())


def fake_hardware(clock, *, robot=None, goal=(3.0, 0.0), lidar_until_s=math.inf, **kw):
    """A CorobotHardware on fake sources (5 m circle scans, truthful INS and GPS) and an
    EmulatedCorobot drive, all on ``clock``."""
    robot = robot or thesis_rig_robot()
    body = EmulatedCorobot(
        motors=robot.calibration.motors,
        encoders=robot.calibration.encoders,
        drive=robot.drive,
        clock=clock,
    )

    def ins(t_ns):
        return InsAttitude(t_ns, np.array([0.0, 0.0, float(body.pose[2])]), (0x80, 0x0C))

    def gps(t_ns):
        n, e, _ = body.pose
        lat, lon, alt = ned_to_geodetic([n, e, 0.0], *ORIGIN)
        return GpsFix(t_ns, 0, float(lat), float(lon), float(alt), 1.1, 5.5, 1, 8)

    sources = [
        FakeSource("lidar", clock, 0.025, circle_scan, until_s=lidar_until_s),
        FakeSource("ins", clock, 0.02, ins),
        FakeSource("gps", clock, 1.0, gps),
    ]
    hw = CorobotHardware(
        robot,
        sources=sources,
        encoders=body,
        motors=body,
        goal_ne=goal,
        clock=clock,
        origin=ORIGIN,
        **kw,
    )
    return hw, body


@pytest.fixture(scope="module")
def env():
    e = gym.make("Corobot-RHC-v0", world="small-test")
    yield e
    e.close()


def test_beam_map_goes_by_angle_and_never_reads_unscanned_beams_as_free():
    dev = UTM30LX.step_angles()
    ranges = np.full(dev.size, 4.0)
    valid = np.ones(dev.size, bool)
    valid[:180] = valid[901:] = False  # a 180° driver's sector: steps 180…900 only
    ranges[540] = 45.0  # beyond the env's 30 m: no return for the policy
    ranges[541] = 0.05  # nearer than the env's 0.1 m
    full = BeamMap(dev, LidarParams())
    r, v = full(ranges, valid)
    assert r.dtype == v.dtype == np.float32 and r.shape == (1081,)
    assert not v[:180].any() and not v[901:].any() and v[180:540].all()
    assert r[:180].tolist() == [30.0] * 180 and (v[540], r[540], v[541], r[541]) == (0, 30, 0, 30)
    narrow = BeamMap(dev, LidarParams.ros_driver_180())  # 721 beams, −90°…+90°
    assert narrow.index[0] == 180 and narrow.index[360] == 540 and narrow.covered.all()
    wide = BeamMap(dev, LidarParams(n_beams=1440, angle_min_rad=-math.pi))  # 360° env beams
    r, v = wide(np.full(dev.size, 4.0), np.ones(dev.size, bool))
    assert not v[:180].any() and v[180:1261].all() and not v[1261:].any()
    with pytest.raises(HardwareError, match="1081 steps"):
        full(np.ones(100), np.ones(100, bool))


def test_observation_is_exactly_the_envs(env):
    clock = ManualClock(start_s=100.0)
    hw, _ = fake_hardware(clock, goal=(2.0, 2.0))
    assert hw.observation_space == env.observation_space
    assert hw.action_space == env.action_space
    env_obs, _ = env.reset(seed=0)
    with hw:
        obs, info = hw.reset()
        assert env.observation_space.contains(obs)
        for key, value in env_obs.items():
            assert obs[key].shape == value.shape and obs[key].dtype == value.dtype, key
        assert obs["goal"][0] == pytest.approx(math.hypot(2.0, 2.0), abs=1e-5)
        assert obs["goal"][1] == pytest.approx(math.pi / 4, abs=1e-5)  # to the right of North
        assert info["pose_fused"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-6)
        for _ in range(5):
            hw.apply(np.array([0.5, 0.5], np.float32))
            clock.advance(0.1)
            obs, _ = hw.observe()
            assert env.observation_space.contains(obs)
    assert all(s.entered and s.exited for s in hw.sources)


def test_build_observation_clips_wraps_and_replaces_nan_like_the_env(env):
    hw, _ = fake_hardware(ManualClock())
    scan = np.full(1081, 30.0, np.float32)
    state = [6000.0, -1.0, 3.5 * math.pi, math.nan, 100.0]
    obs = build_observation(state, [0.0, 0.0], scan, scan * 0, hw._limits)
    assert obs["pose"].tolist() == pytest.approx([5000.0, -1.0, -0.5 * math.pi], abs=1e-6)
    assert obs["velocity"][0] == 0.0 and obs["velocity"][1] == pytest.approx(math.pi)
    assert env.observation_space.contains(obs)


def constant_nav(clock, yaw=0.05, ne=(0.3, -0.2)):
    lat, lon, alt = ned_to_geodetic([ne[0], ne[1], 0.0], *ORIGIN)
    ins = FakeSource("ins", clock, 0.02, lambda t: InsAttitude(t, np.array([0, 0, yaw]), (1, 1)))
    gps = FakeSource("gps", clock, 1.0, lambda t: GpsFix(t, 0, lat, lon, alt, 1.0, 5.5, 1, 8))
    return [ins, gps], (float(lat), float(lon), float(alt))


def test_estimator_sees_the_envs_call_order():
    """INS and GPS samples of a period are applied in time order between predictions driven by
    the period's mean encoder speeds, then the filter is predicted to the tick (the env's
    ``_nav_step``): a reference EKF fed by hand in that order ends identical (to rounding)."""
    clock = ManualClock(start_s=10.0)
    hw, body = fake_hardware(clock)
    nav, lla = constant_nav(clock)
    hw.sources = [hw.sources[0], *nav]
    cal, sigma_yaw = hw.robot.calibration.encoders, math.radians(0.5)
    with hw:
        hw.reset()
        ref = CorobotEkf(hw.robot.estimator)
        ref.x, ref.P, ref.t_ns = hw.ekf.x.copy(), hw.ekf.P.copy(), hw.ekf.t_ns
        gps_ne = geodetic_to_ned(*lla, *ORIGIN)[:2]
        prev = body.read_encoders()
        for _ in range(25):
            hw.apply([0.6, 0.4])
            t0 = clock.now_ns()
            clock.advance(0.1)
            hw.observe()
            counts = body.read_encoders()
            dt = (counts.t_ns - prev.t_ns) / NS
            wl = (counts.left - prev.left) / cal.ticks_per_m_left / dt
            wr = (counts.right - prev.right) / cal.ticks_per_m_right / dt
            prev = counts
            samples = [(t0 + k * NS // 50, "ins") for k in range(1, 6)]
            samples += [(t, "gps") for t in range(t0 // NS * NS + NS, counts.t_ns + 1, NS)]
            for t, kind in sorted(samples):
                ref.predict_to(t, wl, wr)
                if kind == "ins":
                    ref.update_ins_yaw(0.05, sigma_yaw)
                else:
                    ref.update_gps(gps_ne, 5.5)
            if ref.t_ns != counts.t_ns:  # the env skips a zero-length prediction too
                ref.predict_to(counts.t_ns, wl, wr)
        assert hw.stats["gps"] == 3 and hw.stats["attitude"] == 126 and hw.stats["late"] == 0
        assert hw.ekf.t_ns == ref.t_ns
        np.testing.assert_allclose(hw.ekf.x, ref.x, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(hw.ekf.P, ref.P, rtol=1e-12, atol=1e-15)
        assert hw.ekf.x[3] > 0.1  # it did move


def test_action_is_scaled_and_limited_like_the_env_then_clamped_by_safety():
    clock = ManualClock(start_s=5.0)
    hw, body = fake_hardware(clock)
    drive = hw.robot.drive
    with hw:
        hw.reset()
        expected = np.zeros(2)
        for action in ([1.0, -1.0], [1.0, -1.0], [2.0, 1.0], [0.2, 0.2]):
            result = hw.apply(np.array(action, np.float32))
            cmd = action_to_wheel_speeds(np.clip(action, -1, 1), drive)
            expected = apply_wheel_limits(cmd, expected, 0.1, drive)
            assert result.requested == pytest.approx(tuple(expected))
            assert body.log.last[1:3] == pytest.approx(result.sent)
            clock.advance(0.1)
            hw.observe()
        with pytest.raises(HardwareError, match="must be 2 finite numbers; motors stopped"):
            hw.apply([math.nan, 0.0])
        assert body.log.last[1:] == (0.0, 0.0, 0.0)
    assert body.log.last[1:] == (0.0, 0.0, 0.0)


def test_missing_stream_at_start_is_named():
    clock = ManualClock()
    robot = load_robot("emulated")
    hw, _ = fake_hardware(clock, robot=robot)
    hw.sources = [s for s in hw.sources if s.name != "gps"]
    with hw, pytest.raises(HardwareError, match=r"no data from gps within 5.0 s"):
        hw.reset()


def test_lever_arm_and_ins_mount_are_undone_through_the_rig():
    """An antenna 0.3 m right of the CM and an INS yawed 90° on the box: the emulator reports
    what such sensors would, and the adapter recovers the true CM pose."""
    clock = ManualClock(start_s=1.0)
    base = load_robot("emulated")
    rig = dataclasses.replace(base.rig, r_GA_S_m=(0.0, 0.3, 0.0), rpy_S_INS_deg=(0.0, 0.0, 90.0))
    robot = dataclasses.replace(base, rig=rig)
    world = load_world("small-test")
    start = np.array([2.0, 1.0, 0.7])
    emu = EmulatedRobot(world, start, robot, clock=clock)
    lat, lon, h = emu._antenna_lla()
    yaw = emu._attitude(0.0)[2]
    assert yaw == pytest.approx(0.7 + math.pi / 2)  # its x axis points 90° right of the body
    hw, _ = fake_hardware(clock, robot=robot)
    fix = GpsFix(clock.now_ns(), 0, lat, lon, h, 1.0, 1.0, 1, 8)
    ne, _ = hw._gps_ne(fix, 0.7)
    np.testing.assert_allclose(ne, start[:2], atol=1e-6)
    body_yaw = hw._body_yaw(InsAttitude(0, np.array(emu._attitude(0.0)), (0x80, 0x0C)))
    assert body_yaw == pytest.approx(0.7, abs=1e-9)


def test_the_same_policy_object_runs_on_the_env_and_on_the_emulated_robot(env, tmp_path):
    """One RHCPolicy instance: an episode on the env, then a run on the emulated Corobot (real
    SCIP/MIP/NMEA bytes on ptys), every observation inside the env's space, then the env
    again — the policy is never told which it drives."""
    policy = RHCPolicy()
    world = load_world("small-test")
    seen = []

    def on_env(n):
        obs, _ = env.reset(seed=1)
        policy.reset(context=None)
        for _ in range(n):
            obs, *_ = env.step(policy.act(obs))
            seen.append(env.observation_space.contains(obs))

    on_env(10)
    robot = load_robot("emulated")
    start, goal = np.array([1.0, 0.0, 0.0]), np.array([3.0, 0.5])
    with EmulatedRobot(world, start, robot, clock=ScaledClock(2.0)) as emu:
        hw = emulated_hardware(emu, goal)

        def check(k, obs, info, command):
            seen.append(env.observation_space.contains(obs))

        result = ControlLoop(hw, policy, max_time_s=3.0, on_step=check).run()
        moved = float(np.hypot(*(emu.truth_pose()[:2] - start[:2])))
    assert result.reason in ("max-time", "goal"), result.message
    on_env(10)
    assert len(seen) >= 30 and all(seen)
    assert moved > 0.2  # it drove
    assert hw.motors.sent == (0.0, 0.0)


def test_a_sector_scan_over_scip_reaches_the_policy_with_unscanned_beams_invalid():
    """A driver asking for steps 180…900 (a 180° scan) over SCIP 2.0 on a pty: a wall 1 m to
    the right shows at low indices, the steps never scanned are invalid, never free."""
    from corobot_env.hardware.emulators.scip_device import ScipDevice
    from corobot_env.hardware.emulators.transport import EmulatorServer
    from corobot_env.hardware.scip import ScipConfig, Utm30lx

    angles = UTM30LX.step_angles()
    wall = np.where(angles < 0, 1.0 / np.maximum(np.sin(-angles), 1e-9), np.inf)
    wall[wall > 59.0] = np.inf  # a wall along the right side, 1 m away; nothing on the left
    with EmulatorServer(ScipDevice(lambda t: wall), kind="pty") as server:
        config = ScipConfig(first_step=180, last_step=900)
        with Utm30lx(server.url, config=config) as lidar:
            lidar.start()
            scan = lidar.read(timeout_s=5.0)
    assert scan is not None
    r, v = BeamMap(angles, LidarParams())(scan.ranges_m, scan.valid)
    assert not v[:180].any() and not v[901:].any()  # outside the requested sector
    assert r[180] == pytest.approx(1.0, abs=1e-3) and v[180:500].all()  # the wall, right side
    assert not v[541:901].any() and (r[541:] == 30.0).all()  # nothing on the left: no return
    r180, v180 = BeamMap(angles, LidarParams.ros_driver_180())(scan.ranges_m, scan.valid)
    assert v180[0] and r180[0] == pytest.approx(1.0, abs=1e-3) and v180.shape == (721,)
