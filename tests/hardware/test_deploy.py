"""The loop and ``corobot deploy``: motors at zero on every way out, emulated runs, ROBOT.toml."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import signal
import threading
import time

import numpy as np
import pytest
from hw_helpers import emulated_hardware
from scipy import ndimage
from test_adapter import fake_hardware, thesis_rig_robot

from corobot_env.cli import main
from corobot_env.fusion.cloud import PointCloud
from corobot_env.fusion.geodesy import ecef_to_ned, ned_to_ecef
from corobot_env.hardware.clock import ManualClock, ScaledClock
from corobot_env.hardware.emulators.emulated_robot import EmulatedRobot, EmulatorFaults
from corobot_env.hardware.emulators.kill_drill import drill
from corobot_env.hardware.emulators.scip_device import ScipFaults
from corobot_env.hardware.errors import HardwareError
from corobot_env.hardware.loop import ControlLoop, open_devices
from corobot_env.hardware.robot_config import load_robot, robot_from_dict
from corobot_env.terrain import ImplicitTerrain
from corobot_env.worlds import load_world

NS = 1_000_000_000


class Scripted:
    """A policy driving straight at ``speed``; ``hook(n)`` runs inside the n-th ``act``."""

    def __init__(self, speed=0.5, hook=None):
        self.speed, self.hook, self.calls = speed, hook, 0

    def reset(self, seed=None, *, context=None):
        self.context = context

    def act(self, observation):
        self.calls += 1
        if self.hook is not None:
            self.hook(self.calls)
        return np.array([self.speed, self.speed], dtype=np.float32)


def relaxed(**ages):
    """The thesis-rig test robot with other staleness limits (s)."""
    robot = thesis_rig_robot()
    cal = dataclasses.replace(robot.calibration, max_age_s={**robot.calibration.max_age_s, **ages})
    return dataclasses.replace(robot, calibration=cal)


def moving_after(log, t_ns):
    return [e for e in log.entries if e[0] >= t_ns and (e[1] != 0.0 or e[2] != 0.0)]


# -- motors at zero: watchdog, exception, SIGINT, stale data -------------------------------------
def test_watchdog_zeroes_the_motors_exactly_when_the_policy_stops_answering():
    clock = ManualClock(start_s=1.0)
    hw, body = fake_hardware(
        clock,
        robot=relaxed(scan=5.0, attitude=5.0, encoders=5.0),
        goal=(50.0, 0.0),
        handle_sigint=False,
    )
    blocked, release = threading.Event(), threading.Event()

    def stall(n):
        if n == 6:
            blocked.set()
            release.wait(20.0)

    out = []
    loop = ControlLoop(hw, Scripted(hook=stall), max_time_s=1.0, handle_sigint=False)
    runner = threading.Thread(target=lambda: out.append(loop.run()), daemon=True)
    runner.start()
    try:
        assert blocked.wait(20.0)
        fed = hw.motors.watchdog.fed_ns
        clock.advance((fed + NS // 2 - 1_000_000 - clock.now_ns()) / NS)  # 0.499 s after
        time.sleep(0.4)  # real time: the resend thread ticks several times meanwhile
        assert hw.motors.sent != (0.0, 0.0) and body.wheel_speeds != (0.0, 0.0)
        clock.advance(0.001)  # exactly 0.5 s after the last action
        deadline = time.monotonic() + 5.0
        while hw.motors.sent != (0.0, 0.0) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert body.log.last == (fed + NS // 2, 0.0, 0.0, 0.0)
        assert body.wheel_speeds == (0.0, 0.0)
    finally:
        release.set()
        runner.join(20.0)
    assert out and out[0].reason == "max-time"


def test_a_hung_policy_is_stopped_by_staleness_even_before_the_watchdog():
    """With the shipped limits the streams the loop no longer reads go stale at 0.3 s."""
    clock = ManualClock(start_s=1.0)
    hw, body = fake_hardware(clock, goal=(50.0, 0.0), handle_sigint=False)
    blocked, release = threading.Event(), threading.Event()
    loop = ControlLoop(
        hw,
        Scripted(hook=lambda n: n == 4 and (blocked.set(), release.wait(20))),
        max_time_s=0.6,
        handle_sigint=False,
    )
    runner = threading.Thread(target=loop.run, daemon=True)
    runner.start()
    try:
        assert blocked.wait(20.0)
        fed = hw.motors.watchdog.fed_ns
        clock.advance(0.31)
        deadline = time.monotonic() + 5.0
        while hw.motors.sent != (0.0, 0.0) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert hw.motors.sent == (0.0, 0.0)
        assert body.log.last[0] - fed < NS // 2  # before the watchdog bound
    finally:
        release.set()
        runner.join(20.0)


def test_an_exception_in_the_policy_zeroes_the_motors_and_propagates():
    clock = ManualClock(start_s=1.0)
    hw, body = fake_hardware(clock, goal=(50.0, 0.0), handle_sigint=False)

    def fail(n):
        if n == 8:
            raise RuntimeError("policy bug")

    with pytest.raises(RuntimeError, match="policy bug"):
        ControlLoop(hw, Scripted(hook=fail), resend_thread=False).run()
    assert any(e[1] > 0 for e in body.log.entries)  # it was moving
    assert body.log.last[1:] == (0.0, 0.0, 0.0) and body.wheel_speeds == (0.0, 0.0)
    assert not hw.motors.open


def test_sigint_zeroes_the_motors_at_once_and_ends_the_run_cleanly():
    clock = ManualClock(start_s=1.0)
    hw, body = fake_hardware(clock, goal=(50.0, 0.0))
    sent_at = []

    def interrupt(n):
        if n == 5:
            sent_at.append(clock.now_ns())
            signal.raise_signal(signal.SIGINT)

    before = signal.getsignal(signal.SIGINT)
    result = ControlLoop(hw, Scripted(hook=interrupt), resend_thread=False).run()
    assert result.reason == "interrupted" and result.steps == 4
    stop = [e for e in body.log.entries if e[0] == sent_at[0] and e[1:] == (0.0, 0.0, 0.0)]
    assert stop, "the SIGINT handler stopped the motors at the signal"
    assert moving_after(body.log, sent_at[0]) == [] and body.wheel_speeds == (0.0, 0.0)
    assert hw.estop.active and signal.getsignal(signal.SIGINT) is before


def test_stale_data_stops_the_robot_and_then_ends_the_run_with_a_clear_message():
    clock = ManualClock(start_s=1.0)
    t0 = clock.now_ns()
    hw, body = fake_hardware(clock, goal=(50.0, 0.0), lidar_until_s=1.0, handle_sigint=False)
    result = ControlLoop(hw, Scripted(), resend_thread=False).run()
    assert result.reason == "error"
    assert "stale sensor data: scan:" in result.message and "motors at zero" in result.message
    assert "for 3.00 s" in result.message
    first_stale = t0 + 14 * NS // 10  # the last scan at 1.0 s is 0.4 s > 0.3 s old at 1.4 s
    assert body.log.entries[-1][1:] == (0.0, 0.0, 0.0)
    assert moving_after(body.log, first_stale) == []
    assert any(e[0] == first_stale - NS // 10 and e[1] > 0 for e in body.log.entries)
    assert result.statuses["stale"] == 31 and result.stale_s == pytest.approx(3.0)


class PacedManualClock(ManualClock):
    """A ManualClock that stops for the policy, as a ScaledClock above 1× does."""

    pause_for_policy = True

    def __init__(self, start_s=0.0):
        super().__init__(start_s=start_s)
        self.holds = 0

    @contextlib.contextmanager
    def hold(self):
        self.holds += 1
        yield


class Lagging:
    """A source whose reader falls behind: what is due comes out only at every 4th drain."""

    def __init__(self, source):
        self.source, self.calls = source, 0

    def __enter__(self):
        self.source.__enter__()
        return self

    def __exit__(self, *exc):
        self.source.__exit__(*exc)

    def drain(self):
        self.calls += 1
        return self.source.drain() if self.calls % 4 == 0 else []


@pytest.mark.parametrize("paced", [True, False])
def test_at_a_speed_up_the_loop_waits_for_lagging_devices_with_the_clock_held(paced):
    clock = PacedManualClock(start_s=1.0) if paced else ManualClock(start_s=1.0)
    hw, body = fake_hardware(clock, goal=(50.0, 0.0), handle_sigint=False)
    hw.sources = [Lagging(s) for s in hw.sources]
    result = ControlLoop(hw, Scripted(speed=0.3), max_time_s=3.0, resend_thread=False).run()
    assert result.reason == "max-time" and result.steps >= 29
    if paced:  # each period waited (clock held) for its data: never stale, always moving
        assert "stale" not in result.statuses and clock.holds > result.steps
        assert body.pose[0] == pytest.approx(0.3, abs=0.02)  # 0.1 m/s for 3 s
    else:  # on the robot's own clock a late reader is stale data: the motors stop
        assert result.statuses["stale"] > 0 and body.pose[0] < 0.27


def test_the_run_ends_at_the_goal_by_the_fused_position():
    clock = ManualClock(start_s=1.0)
    hw, body = fake_hardware(clock, goal=(1.0, 0.0), handle_sigint=False)
    result = ControlLoop(hw, Scripted(speed=0.3), resend_thread=False).run()
    assert result.reason == "goal" and result.reached_goal
    assert float(result.final_obs["goal"][0]) <= 0.3
    assert body.pose[0] == pytest.approx(0.7, abs=0.05) and body.wheel_speeds == (0.0, 0.0)


def test_scaled_clock_is_monotonic_and_stands_still_while_held():
    clock = ScaledClock(4.0)
    seen: list[list[int]] = [[] for _ in range(3)]
    stop = threading.Event()

    def read(k):
        while not stop.is_set():
            seen[k].append(clock.now_ns())

    threads = [threading.Thread(target=read, args=(k,)) for k in range(3)]
    for th in threads:
        th.start()
    held = []
    for _ in range(50):
        with clock.hold():
            a = clock.now_ns()
            time.sleep(0.002)
            held.append(clock.now_ns() - a)
    stop.set()
    for th in threads:
        th.join()
    assert held == [0] * 50
    assert all(np.all(np.diff(s) >= 0) for s in seen) and min(map(len, seen)) > 10
    t0 = clock.now_ns()
    clock.sleep(0.2)  # 0.05 s real
    assert clock.now_ns() - t0 >= 0.2 * NS
    assert not ScaledClock(1.0).pause_for_policy and ScaledClock(3.0).pause_for_policy


def test_scaled_clock_holds_nest_and_run_until_stops_at_the_target():
    clock = ScaledClock(10.0)
    with clock.hold():
        t0 = clock.now_ns()
        with clock.hold():
            time.sleep(0.01)
        time.sleep(0.01)  # the inner hold's end does not restart the clock
        assert clock.now_ns() == t0
        clock.run_until(t0 + NS // 10)  # 0.1 s of clock = 10 ms real
        time.sleep(0.02)  # it stands at the target, however late the caller comes back
        assert clock.now_ns() == t0 + NS // 10
    time.sleep(0.01)
    assert clock.now_ns() > t0 + NS // 10  # running again after the outermost hold
    with pytest.raises(HardwareError, match="needs the clock held"):
        clock.run_until(clock.now_ns() + NS)


def test_a_frozen_lidar_stops_the_emulated_robot_with_a_clear_message():
    robot = load_robot("emulated")
    world = load_world("small-test")
    faults = EmulatorFaults(scip=ScipFaults(freeze_after=60))
    with EmulatedRobot(world, [1.0, 0.0, 0.0], robot, clock=ScaledClock(2.0), faults=faults) as emu:
        hw = emulated_hardware(emu, [8.0, 0.0])
        result = ControlLoop(hw, Scripted(speed=0.3), max_time_s=20.0).run()
        assert emu.body.wheel_speeds == (0.0, 0.0)
    assert result.reason == "error", result.message
    assert "frozen: time stamp" in result.message and "power-cycle" in result.message
    assert emu.body.log.last[1:] == (0.0, 0.0, 0.0)


# -- corobot deploy --emulate: the whole pipeline through the real protocols ----------------------
def _deploy(*argv: str) -> tuple[int, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["deploy", *argv])
    return rc, buf.getvalue()


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("deploy") / "run"
    rc, text = _deploy(
        "--emulate",
        "--policy",
        "rhc",
        "--world",
        "small-test",
        "--speedup",
        "3",
        "--max-time",
        "120",
        "--quiet",
        "--out",
        str(out),
    )
    return rc, text, out


def test_deploy_drives_the_emulated_corobot_to_its_goal_and_records_it(small_run):
    rc, text, out = small_run
    assert rc == 0, text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reason"] == "goal" and summary["mode"] == "emulated"
    assert summary["fused_distance_m"] <= 0.3
    assert summary["truth_distance_m"] <= 0.45  # the EKF is a few cm off the truth
    assert summary["motors_last_sent"] == [0.0, 0.0]
    assert all(url.startswith("/dev/pts/") for url in summary["urls"].values())
    bag = summary["bag_messages"]
    for topic in (
        "/scan",
        "/imu/data",
        "/gps/fix",
        "/ins/gps_llh",
        "/encoders",
        "/wheel_odom",
        "/fused/pose",
        "/PhidgetMotor",
        "/cmd_vel",
        "/policy/action",
    ):
        assert bag[topic] > 0, topic
    # a 40 Hz sensor: the emulator sends the scans it was late for and the paced clock never
    # runs ahead of it, so only the scans still in flight when the run ends are missing
    assert bag["/scan"] >= 35 * summary["time_s"]
    assert "result   goal: at the goal" in text and "next     corobot fuse" in text
    assert (out / "rig.toml").is_file() and (out / "bag" / "metadata.yaml").is_file()


def test_the_recorded_run_rebuilds_the_map_with_corobot_fuse_and_terrain(small_run, capsys):
    _, _, out = small_run
    cloud_path, map_path = out / "cloud.npz", out / "map.npz"
    args = [str(out / "bag"), "--rig", str(out / "rig.toml"), "--out", str(cloud_path)]
    assert main(["fuse", *args, "--quiet"]) == 0
    assert "heading from ins" in capsys.readouterr().out
    cloud = PointCloud.load(cloud_path)
    assert cloud.n_points > 50_000
    world = load_world("small-test")  # the truth the emulated LIDAR saw
    ecef = ned_to_ecef(cloud.points, *cloud.origin_lla)
    ne = ecef_to_ned(ecef, *world.meta.origin_lla)[:, :2]
    g = world.truth
    edt = ndimage.distance_transform_edt(~g.occupied) * g.resolution_m
    ij = g.cell_index(ne)
    inside = g.in_bounds(ij)
    d = np.where(
        inside,
        edt[np.clip(ij[:, 0], 0, g.shape[0] - 1), np.clip(ij[:, 1], 0, g.shape[1] - 1)],
        np.inf,
    )
    assert np.mean(d <= 0.1) > 0.9  # returns land on the obstacles they came from
    assert (
        main(["terrain", str(cloud_path), "--out", str(map_path), "--quiet", "--no-surface"]) == 0
    )
    terrain = ImplicitTerrain.load(map_path)
    sample = cloud.points[:: max(1, cloud.n_points // 2000)]
    assert np.median(terrain.distance(sample)) < 0.35  # the isosurface wraps the returns


def test_deploy_refuses_bad_invocations_with_one_clear_line(tmp_path, capsys):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("x")
    assert main(["deploy", "--emulate", "--out", str(tmp_path / "full")]) == 2
    assert "is not empty" in capsys.readouterr().err
    assert main(["deploy", "--robot", "corobot", "--out", str(tmp_path / "a")]) == 2
    assert "--goal N,E is required on a real robot" in capsys.readouterr().err
    assert main(["deploy", "--out", str(tmp_path / "b")]) == 2
    assert "--robot ROBOT.toml is required" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(
        '[devices.lidar]\nurl = "/dev/ttyACM0"\n[devices.ins]\nurl = "x"\n[devices.gps]\nport = 1\n'
    )
    assert main(["deploy", "--robot", str(bad), "--goal", "1,1", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "unknown keys ['port'] in [devices.gps]" in err
    args = ["--emulate", "--world", "small-test", "--goal", "1000,0", "--out", str(tmp_path / "d")]
    assert main(["deploy", *args]) == 2
    assert "goal (1000.000, 0.000) m NED is off the map" in capsys.readouterr().err


@pytest.mark.slow
def test_deploy_drives_the_emulated_corobot_to_its_goal_in_the_campus(tmp_path):
    """The done-when run: ``corobot deploy --emulate --policy rhc`` with the shipped robot file
    (the campus world, its default scenario), through the real protocols, writing its bag."""
    rc, text = _deploy(
        "--emulate",
        "--policy",
        "rhc",
        "--speedup",
        "3",
        "--max-time",
        "120",
        "--quiet",
        "--out",
        str(tmp_path / "campus"),
    )
    assert rc == 0, text
    summary = json.loads((tmp_path / "campus" / "summary.json").read_text())
    from corobot_env.worlds.scenarios import load_suite

    suite_name, scenario_id = load_robot("emulated").emulation.scenario.split(":")
    goal = next(s.goal for s in load_suite(suite_name).scenarios if s.id == scenario_id)
    assert summary["world"] == "freiburg-campus"
    assert summary["goal_ne"] == pytest.approx(list(goal[:2]))
    assert summary["truth_distance_m"] <= 0.45
    # the bag holds every scan the driver delivered (40 Hz, as above) and one pose and action
    # per period
    bag, steps = summary["bag_messages"], summary["steps"]
    assert bag["/scan"] == summary["stats"]["scans"] >= 35 * summary["time_s"]
    assert bag["/policy/action"] == steps and bag["/fused/pose"] == steps + 1


@pytest.mark.slow
def test_sigint_to_a_deploy_process_stops_the_motors_and_keeps_the_bag(tmp_path):
    out = tmp_path / "run"
    result = drill(signal.SIGINT, out, after_steps=50)
    assert result.returncode == 130, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reason"] == "interrupted" and summary["motors_last_sent"] == [0.0, 0.0]
    from rosbags.highlevel import AnyReader

    with AnyReader([out / "bag"]) as reader:
        conns = [c for c in reader.connections if c.topic == "/PhidgetMotor"]
        cmds = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
    assert cmds[-1].leftSpeed == 0 and cmds[-1].rightSpeed == 0
    assert any(c.leftSpeed != 0 for c in cmds)


# -- ROBOT.toml ----------------------------------------------------------------------------------
def test_shipped_robot_files_load_with_every_table():
    emulated, real = load_robot("emulated"), load_robot("corobot")
    assert emulated.emulation.scenario == "campus-easy:easy-test-037"
    assert emulated.lidar_params.mount_x_m == pytest.approx(0.15)
    assert real.devices.motors.backend == "phidget" and real.devices.gps.baudrate == 4800
    assert real.devices.lidar.url == "/dev/ttyACM0" and real.estimator.track_m == 0.238
    assert real.calibration.safety.watchdog_s == 0.5 and real.control.period_s == 0.1


DEV = {"lidar": {"url": "x"}, "ins": {"url": "y"}, "gps": {"url": "z"}}


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"devices": {"lidar": {"url": "x"}}, "colour": "red"}, "unknown top-level keys"),
        ({"devices": {"lidar": {"url": "x"}}}, r"\[devices.ins\] is required"),
        ({"devices": {"lidar": {"url": "x"}, "ins": {"url": "y"}}}, "gps_source = 'gps' needs"),
        ({"devices": {"lidar": {"url": "x", "baud": 9600}}}, r"unknown keys \['baud'\]"),
        ({"devices": {"lidar": {"url": 5}}}, "url must be a str, got 5"),
        ({"devices": {}}, r"\[devices.lidar\] is required"),
        ({"devices": {**DEV, "motors": {"backend": "can"}}}, "use phidget, ros"),
        ({"devices": {"lidar": {"url": "x"}, "sonar": {}}}, r"unknown devices \['sonar'\]"),
        ({"devices": DEV, "control": {"gps_source": "gnss"}}, "gps_source"),
        ({"devices": DEV, "rig": "no-such-rig"}, "cannot read rig file"),
        ({"devices": DEV, "rig": {"r_S_B_m": [1, 2]}}, "must be 3 numbers"),
        ({"devices": DEV, "drive": {"track_m": -1}}, "track_m must be"),
        ({"devices": DEV, "safety": {"resend_hz": 50}}, "5…10 Hz"),
        ({"devices": DEV, "emulation": {"speedup": 100}}, "speedup"),
        ({"devices": DEV, "estimator": {"gate": 1}}, "in \\[estimator\\]"),
    ],
)
def test_robot_files_are_strict(data, message):
    with pytest.raises(HardwareError, match=message):
        robot_from_dict(data)


def test_robot_file_errors_name_the_file(tmp_path):
    path = tmp_path / "r.toml"
    path.write_text("[devices.lidar\n")
    with pytest.raises(HardwareError, match=r"r\.toml: cannot read the robot file"):
        load_robot(path)
    path.write_text(
        '[devices.lidar]\nurl = "x"\n[encoders]\nticks_per_m_left = 100\n'
        '[devices.ins]\nurl = "y"\n[devices.gps]\nurl = "z"\n'
    )
    with pytest.raises(HardwareError, match=r"r\.toml: .*outside the Corobot's 9400–9750"):
        load_robot(path)


def test_emulated_backends_need_an_emulated_robot():
    with pytest.raises(HardwareError, match="needs an emulated robot"):
        open_devices(load_robot("emulated"), ManualClock())
