"""``CorobotHardware``: the real Corobot behind exactly ``Corobot-RHC-v0``'s observation and action.

The observation is the env's dict (``scan``, ``scan_valid``, ``pose``, ``velocity``, ``goal``:
same keys, shapes, float32 dtypes and bounds, from the env's own ``observation_space``):

- ``scan``/``scan_valid``: the newest UTM-30LX scan mapped **by angle** onto the env's beams
  (:class:`BeamMap`); beams the sensor did not scan (outside its field, or a sector a driver
  did not request), error codes, returns below ``range_min`` or at/beyond the env's
  ``range_max`` are invalid and read ``range_max`` — never free space.
- ``pose``, ``velocity``, ``goal``: the state of :class:`~corobot_env.fusion.estimator.CorobotEkf`
  fed in the env's order: at each control tick the encoders are read and give the mean wheel
  speeds since the last tick; the INS and GPS samples of that interval are applied in time
  order (``predict_to(t)`` then the update), then ``predict_to(tick)``. INS angles become body
  yaw through the rig (mount and heading correction); GPS fixes become CM positions in NED
  (origin: ``[origin]``, a world's anchor, or the CM at the first fix) minus the antenna lever
  arm. :func:`build_observation` is the env's own (:mod:`corobot_env.envs.observation`).

The action is the env's ``Box(-1, 1, (2,), float32)``: scaled by
:func:`~corobot_env.envs.kinematics.action_to_wheel_speeds`, limited like the env
(:func:`~corobot_env.envs.kinematics.apply_wheel_limits`), then sent through
:class:`~corobot_env.hardware.safety.SafeMotors` (clamps, watchdog, staleness, e-stop, stop on
exit). Sensor streams arrive through :class:`RecordSource` objects
(:class:`~corobot_env.hardware.loop.ReaderThread` runs a blocking driver in a thread); each
record is written to the bag recorder when one is given.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Sequence
from contextlib import ExitStack
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from corobot_env.baselines.policy import PolicyContext
from corobot_env.core.timebase import NS_PER_S
from corobot_env.envs.kinematics import action_to_wheel_speeds, apply_wheel_limits
from corobot_env.envs.lidar import LidarParams, beam_angles
from corobot_env.envs.observation import build_observation, observation_bounds
from corobot_env.envs.observation import observation_space as env_observation_space
from corobot_env.fusion.estimator import CorobotEkf
from corobot_env.fusion.geodesy import geodetic_to_ned, ned_to_geodetic
from corobot_env.fusion.pipeline import body_attitude
from corobot_env.fusion.types import Attitude
from corobot_env.hardware.clock import Clock, default_clock
from corobot_env.hardware.encoders import EncoderCounts, EncoderOdometer, EncoderSource
from corobot_env.hardware.errors import HardwareError
from corobot_env.hardware.mip_codec import InsAttitude, InsGpsFix
from corobot_env.hardware.motors import MotorBackend
from corobot_env.hardware.nmea_device import GpsFix
from corobot_env.hardware.robot_config import RobotFile
from corobot_env.hardware.safety import CommandResult, EStop, Freshness, SafeMotors
from corobot_env.hardware.scip import UTM30LX, LidarScan, ScipParameters

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
DEFAULT_GPS_SIGMA_M = 5.0  # a fix without its own error estimate, m (1 σ per axis)


class RecordSource(Protocol):
    """A stream of device records: a context manager whose :meth:`drain` never blocks."""

    name: str

    def __enter__(self) -> Any:
        """Open the device and start reading."""
        ...

    def __exit__(self, *exc: object) -> Any:
        """Stop reading and close the device."""
        ...

    def drain(self) -> list[Any]:
        """Records that arrived since the last call (raises the reader's error, if any)."""
        ...


class BeamMap:
    """Map a device scan (its steps' ROS angles, rad) onto the env's beams by angle.

    Each env beam takes the device step nearest in angle, if one lies within half a step;
    otherwise (outside the sensor's field) the beam is invalid.
    """

    def __init__(self, device_angles: npt.ArrayLike, params: LidarParams) -> None:
        dev = np.asarray(device_angles, dtype=np.float64)
        if dev.ndim != 1 or dev.size < 2 or not np.all(np.diff(dev) > 0):
            raise HardwareError("BeamMap: device angles must be increasing (ROS order)")
        step = float(np.median(np.diff(dev)))
        target = beam_angles(params)
        idx = np.clip(np.rint((target - dev[0]) / step).astype(np.int64), 0, dev.size - 1)
        self.index = idx
        self.covered = np.abs(dev[idx] - target) <= 0.5 * step + 1e-9
        self.params = params
        self.n_device = dev.size

    def __call__(self, ranges_m: npt.ArrayLike, valid: npt.ArrayLike) -> tuple[F32, F32]:
        """(ranges m, valid 0/1) float32 in the env's scan order and semantics."""
        r = np.asarray(ranges_m, dtype=np.float64)
        v = np.asarray(valid, dtype=bool)
        if r.shape != (self.n_device,) or v.shape != r.shape:
            raise HardwareError(f"scan has {r.shape} ranges; the device has {self.n_device} steps")
        p = self.params
        rr, vv = r[self.index], v[self.index] & self.covered
        vv &= np.isfinite(rr) & (rr >= p.range_min_m) & (rr < p.range_max_m)
        out = np.clip(np.where(vv, rr, p.range_max_m), 0.0, p.range_max_m)
        return out.astype(np.float32), vv.astype(np.float32)


def observation_space(robot: RobotFile) -> spaces.Dict:
    """The env's observation space for this robot's drive and observation LIDAR."""
    return env_observation_space(robot.drive, robot.lidar_params)


class CorobotHardware:
    """The robot as the env's observation/action pair (see the module docstring).

    ``with CorobotHardware(robot, sources=…, encoders=…, motors=…, goal_ne=…) as hw:
    obs, info = hw.reset(); hw.apply(action); obs, info = hw.observe()``. Leaving the block
    (normally, by an exception or SIGINT) zeroes the motors first, then closes the devices.

    Args:
        robot: the robot file (drive, observation LIDAR, rig, calibration, limits, control).
        sources: LIDAR, INS and GPS :class:`RecordSource` objects (records dispatched by type).
        encoders: the wheel encoders (read once per control tick).
        motors: the motor backend (wrapped in :class:`SafeMotors` here).
        goal_ne: the goal ``[N, E]``, m, in the run's NED frame.
        clock: shared time source.
        origin: NED origin ``(lat deg, lon deg, alt m)``; None = ``robot.origin`` or the CM at
            the first GPS fix.
        recorder: a :class:`~corobot_env.hardware.recorder.BagRecorder` (or None).
        scanner: the LIDAR's ``PP`` geometry (the UTM-30LX's by default).
        handle_sigint: let :class:`SafeMotors` stop the motors on SIGINT.
    """

    def __init__(
        self,
        robot: RobotFile,
        *,
        sources: Sequence[RecordSource],
        encoders: EncoderSource,
        motors: MotorBackend,
        goal_ne: npt.ArrayLike,
        clock: Clock | None = None,
        origin: tuple[float, float, float] | None = None,
        recorder: Any = None,
        scanner: ScipParameters = UTM30LX,
        handle_sigint: bool = True,
    ) -> None:
        self.robot, self.clock, self.recorder = robot, default_clock(clock), recorder
        self.sources, self.encoders = list(sources), encoders
        self.goal_ne = _goal(goal_ne)
        self.lidar = robot.lidar_params
        self.observation_space = observation_space(robot)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._limits = observation_bounds(self.observation_space)
        self.beams = BeamMap(scanner.step_angles(), self.lidar)
        self.gps_kind = {"gps": GpsFix, "ins": InsGpsFix}.get(robot.control.gps_source)
        self._no_bu353 = robot.devices.gps is None
        ages = robot.calibration.max_age_s
        streams = ["scan", "encoders"] + (["attitude"] if "attitude" in ages else [])
        streams += ["gps"] if self.gps_kind is not None else []
        self.freshness = Freshness({s: ages[s] for s in streams if s in ages}, self.clock)
        self.estop = EStop()
        on_send = recorder.command if recorder is not None else None
        self.motors = SafeMotors(
            motors,
            robot.calibration.safety,
            clock=self.clock,
            freshness=self.freshness,
            estop=self.estop,
            on_send=on_send,
            handle_sigint=handle_sigint,
        )
        self.origin = origin or (_lla(robot.origin) if robot.origin is not None else None)
        self.odometer = EncoderOdometer(robot.calibration.encoders)
        self.ekf: CorobotEkf | None = None
        self._stack: ExitStack | None = None
        self._scan: tuple[F32, F32] | None = None
        self._scan_t = 0
        self._nav: list[Any] = []
        self._wheels = self._cmd = np.zeros(2)
        self._dead_reckoned = np.zeros(3)
        _warm_up(robot)
        self.stats = {
            "scans": 0,
            "attitude": 0,
            "gps": 0,
            "late": 0,
            "glitches": 0,
            "rejected_ins": 0,
            "rejected_gps": 0,
        }

    # -- lifetime -------------------------------------------------------------------------
    def __enter__(self) -> CorobotHardware:
        with ExitStack() as stack:
            for source in self.sources:
                stack.enter_context(source)
            if hasattr(self.encoders, "__enter__") and self.encoders is not self.motors.backend:
                stack.enter_context(self.encoders)  # type: ignore[arg-type]
            stack.enter_context(self.motors)
            self._stack = stack.pop_all()
        return self

    def __exit__(self, *exc: object) -> None:
        stack, self._stack = self._stack, None
        if stack is not None:
            stack.close()  # SafeMotors first (motors zeroed), then encoders and sources

    # -- the env's interface --------------------------------------------------------------
    def reset(self, timeout_s: float | None = None) -> tuple[dict[str, F32], dict[str, Any]]:
        """Wait for every stream's first sample, start the EKF there, return the observation.

        Raises:
            HardwareError: a stream gave nothing within ``timeout_s`` (default
                ``[control] startup_timeout_s``), named in the message.
        """
        wait = self.robot.control.startup_timeout_s if timeout_s is None else timeout_s
        deadline = self.clock.now_ns() + round(wait * NS_PER_S)
        while True:
            counts = self._read_encoders()
            self.odometer.update(counts)
            self.freshness.mark("encoders", counts.t_ns)
            self._collect()
            missing = [s for s in self.freshness.max_age_ns if s not in self.freshness.last_ns]
            if not missing:
                break
            if self.clock.now_ns() >= deadline:
                raise HardwareError(f"no data from {', '.join(missing)} within {wait} s of start")
            self.clock.sleep(self.robot.control.period_s / 4)
        self._start_ekf(counts.t_ns)
        self._event(counts.t_ns, "started")
        return self._observation(counts.t_ns)

    def observe(self) -> tuple[dict[str, F32], dict[str, Any]]:
        """Read the encoders, take every new record, step the EKF; the env's observation."""
        ekf = self._require_ekf()
        counts = self._read_encoders()
        odo = self.odometer.update(counts)
        if odo is not None and odo.valid:
            self._wheels = np.array([odo.left_mps, odo.right_mps])
            self.freshness.mark("encoders", counts.t_ns)
        elif odo is not None:
            self.stats["glitches"] += 1
            self._event(counts.t_ns, f"encoder glitch: {odo.problem}")
        if self.recorder is not None:
            self.recorder.record(counts)
        self._collect()
        wl, wr = (float(v) for v in self._wheels)
        due = sorted((r for r in self._nav if r.t_ns <= counts.t_ns), key=lambda r: r.t_ns)
        self._nav = [r for r in self._nav if r.t_ns > counts.t_ns]
        for rec in due:
            if rec.t_ns < ekf.t_ns:
                self.stats["late"] += 1
            ekf.predict_to(max(rec.t_ns, ekf.t_ns), wl, wr)
            self._update(ekf, rec)
        if counts.t_ns != ekf.t_ns:  # as the env: no zero-length prediction (it resets v, ω)
            ekf.predict_to(counts.t_ns, wl, wr)
        if odo is not None:
            self._dead_reckon(odo.dt_s, wl, wr, counts.t_ns)
        return self._observation(counts.t_ns)

    def behind(self) -> list[str]:
        """Threaded streams (not the encoders) older than half their max age, or without data.

        Ages are taken by the clock now.
        """
        now = self.clock.now_ns()
        last = self.freshness.last_ns
        return [
            stream
            for stream, max_ns in self.freshness.max_age_ns.items()
            if stream != "encoders" and (stream not in last or now - last[stream] > max_ns // 2)
        ]

    def catch_up(self, real_timeout_s: float) -> list[str]:
        """Take records until no stream is :meth:`behind`; the streams still behind after that.

        Waits at most ``real_timeout_s`` real seconds.
        For emulation at a speed-up, called with the clock held: the emulated devices then
        deliver what is due at the held time, so a host too loaded to keep their pace slows
        the run in real time instead of starving the policy of data in clock time.
        """
        deadline = time.monotonic() + real_timeout_s
        while True:
            self._collect()
            late = self.behind()
            if not late or time.monotonic() >= deadline:
                return late
            time.sleep(0.001)

    def apply(self, action: npt.ArrayLike) -> CommandResult:
        """Send the env's action: float32 (2,) in [-1, 1] → wheel speeds → :class:`SafeMotors`.

        A non-finite or mis-shaped action stops the motors and raises :class:`HardwareError`.
        """
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,) or not np.all(np.isfinite(a)):
            self.motors.stop_now("bad action")
            raise HardwareError(f"action {a.tolist()} must be 2 finite numbers; motors stopped")
        drive = self.robot.drive
        cmd = action_to_wheel_speeds(np.clip(a, -1.0, 1.0), drive)
        self._cmd = apply_wheel_limits(cmd, self._cmd, self.robot.control.period_s, drive)
        result = self.motors.command(float(self._cmd[0]), float(self._cmd[1]))
        if result.status not in ("ok", "clamped"):
            self._cmd = np.zeros(2)
        if self.recorder is not None:
            self.recorder.action(result.t_ns, a)
        return result

    def policy_context(self, map_access: str = "online", prior_map: Any = None) -> PolicyContext:
        """What a policy may know: the env's beams, limits, period, this goal, a prior map."""
        d, lp = self.robot.drive, self.lidar
        return PolicyContext(
            beam_angles_rad=beam_angles(lp),
            v_max_mps=d.max_wheel_speed_mps,
            track_m=d.effective_track_m,
            omega_max_rps=d.max_yaw_rate_rps,
            footprint_radius_m=d.footprint_radius_m,
            control_period_s=self.robot.control.period_s,
            goal_ned=(float(self.goal_ne[0]), float(self.goal_ne[1]), 0.0),
            prior_map=prior_map,
            map_access=map_access,  # type: ignore[arg-type]
            range_min_m=lp.range_min_m,
            range_max_m=lp.range_max_m,
            lidar_mount=(lp.mount_x_m, lp.mount_y_m, lp.mount_yaw_rad),
        )

    # -- records --------------------------------------------------------------------------
    def _collect(self) -> None:
        """Drain every source: record, mark freshness, keep the newest scan and nav samples."""
        for source in self.sources:
            for rec in source.drain():
                if self.recorder is not None:
                    self.recorder.record(rec)
                self._take(rec)

    def _take(self, rec: Any) -> None:
        if isinstance(rec, LidarScan):
            self.stats["scans"] += 1
            if rec.t_ns >= self._scan_t:
                self._scan, self._scan_t = self.beams(rec.ranges_m, rec.valid), rec.t_ns
            self.freshness.mark("scan", rec.t_ns)
        elif isinstance(rec, InsAttitude):
            if rec.valid and "attitude" in self.freshness.max_age_ns:
                self.stats["attitude"] += 1
                self.freshness.mark("attitude", rec.t_ns)
                self._nav.append(rec)
        elif isinstance(rec, GpsFix | InsGpsFix) and self._fused_gps(rec):
            self.stats["gps"] += 1
            self.freshness.mark("gps", rec.t_ns)
            self._nav.append(rec)
            if isinstance(rec, InsGpsFix) and self.recorder is not None and self._no_bu353:
                lat, lon, alt, std = self._fix_lla(rec)
                self.recorder.gps_fix(rec.t_ns, lat, lon, alt, std)  # fuse reads /gps/fix

    def _fused_gps(self, rec: GpsFix | InsGpsFix) -> bool:
        """Whether this fix feeds the estimator (the configured source, with a position)."""
        if self.gps_kind is None or not isinstance(rec, self.gps_kind):
            return False
        return isinstance(rec, GpsFix) or rec.has_position

    # -- estimator ------------------------------------------------------------------------
    def _start_ekf(self, t_ns: int) -> None:
        att = [r for r in self._nav if isinstance(r, InsAttitude)]
        yaw = self._body_yaw(att[-1]) if att else 0.0
        fixes = [r for r in self._nav if self.gps_kind is not None and isinstance(r, self.gps_kind)]
        ne, sigma_ne = np.zeros(2), self.robot.estimator.initial_sigma_ne_m
        if fixes:
            if self.origin is None:
                self.origin = self._origin_at(fixes[-1], yaw)
            ne, sigma_ne = self._gps_ne(fixes[-1], yaw)
        sigma_yaw = math.radians(self.robot.fusion.ins_yaw_sigma_deg)
        pose = np.array([ne[0], ne[1], yaw])
        self.ekf = CorobotEkf(self.robot.estimator, pose, [sigma_ne, sigma_ne, sigma_yaw])
        self.ekf.reset(pose, [sigma_ne, sigma_ne, sigma_yaw], t_ns=t_ns)
        self._dead_reckoned = pose.copy()
        self._nav = []

    def _update(self, ekf: CorobotEkf, rec: Any) -> None:
        if isinstance(rec, InsAttitude):
            sigma = math.radians(self.robot.fusion.ins_yaw_sigma_deg)
            if not ekf.update_ins_yaw(self._body_yaw(rec), sigma).accepted:
                self.stats["rejected_ins"] += 1
            return
        ne, sigma = self._gps_ne(rec, float(ekf.x[2]))
        if not ekf.update_gps(ne, sigma).accepted:
            self.stats["rejected_gps"] += 1

    def _body_yaw(self, rec: InsAttitude) -> float:
        rpy = np.asarray(rec.rpy, dtype=np.float64).reshape(1, 3)
        att = Attitude(np.array([rec.t_ns], dtype=np.int64), rpy, np.full((1, 3), np.nan))
        return float(body_attitude(att, self.robot.rig)[0, 2])

    def _fix_lla(self, rec: GpsFix | InsGpsFix) -> tuple[float, float, float, float]:
        if isinstance(rec, GpsFix):
            return rec.lat_deg, rec.lon_deg, rec.alt_m, rec.std_m
        return (rec.lat_deg, rec.lon_deg, rec.ellipsoid_height_m, rec.horizontal_accuracy_m)

    def _lever_ne(self, yaw: float) -> F64:
        x, y = self.robot.rig.antenna_from_cm_body_m[:2]
        c, s = math.cos(yaw), math.sin(yaw)
        return np.array([c * x - s * y, s * x + c * y])

    def _origin_at(self, rec: Any, yaw: float) -> tuple[float, float, float]:
        lat, lon, alt, _ = self._fix_lla(rec)
        cm = -self._lever_ne(yaw)
        lla = ned_to_geodetic([cm[0], cm[1], 0.0], lat, lon, alt)
        return (float(lla[0]), float(lla[1]), float(lla[2]))

    def _gps_ne(self, rec: Any, yaw: float) -> tuple[F64, float]:
        """CM ``[N, E]`` (m) of a fix at body yaw ``yaw`` and its white σ (m)."""
        assert self.origin is not None
        lat, lon, alt, std = self._fix_lla(rec)
        ant = geodetic_to_ned(lat, lon, alt, *self.origin)[:2]
        sigma = self.robot.fusion.gps_sigma_m or std
        if not (math.isfinite(sigma) and sigma > 0):
            sigma = DEFAULT_GPS_SIGMA_M
        return ant - self._lever_ne(yaw), float(sigma)

    def _dead_reckon(self, dt: float, wl: float, wr: float, t_ns: int) -> None:
        from corobot_env.envs.kinematics import body_twist, diff_drive_step

        if not dt > 0:
            return
        self._dead_reckoned = diff_drive_step(self._dead_reckoned, wl, wr, dt, self.robot.drive)
        if self.recorder is not None:
            v, omega = body_twist(wl, wr, self.robot.drive)
            self.recorder.wheel_odometry(t_ns, self._dead_reckoned, float(v), float(omega))

    # -- output ---------------------------------------------------------------------------
    def _observation(self, t_ns: int) -> tuple[dict[str, F32], dict[str, Any]]:
        ekf = self._require_ekf()
        if self._scan is None:
            raise HardwareError("no LIDAR scan received yet")
        obs = build_observation(ekf.x, self.goal_ne, *self._scan, self._limits)
        if self.recorder is not None:
            self.recorder.fused(t_ns, ekf.pose, ekf.pose_covariance)
        info = {
            "pose_fused": ekf.pose,
            "pose_cov": ekf.pose_covariance,
            "wheel_speeds": self._wheels.copy(),
            "goal_ne": self.goal_ne.copy(),
            "distance_to_goal_m": float(np.hypot(*(self.goal_ne - ekf.x[:2]))),
            "time_ns": t_ns,
            "scan_age_s": (t_ns - self._scan_t) / NS_PER_S,
            "stale": self.freshness.stale(t_ns),
            "origin_lla": self.origin,
        }
        return obs, info

    def _read_encoders(self) -> EncoderCounts:
        counts = self.encoders.read()
        if counts is None:
            raise HardwareError("the wheel encoders gave no reading")
        return counts

    def _require_ekf(self) -> CorobotEkf:
        if self.ekf is None:
            raise HardwareError("observe() before reset(): the estimator has not started")
        return self.ekf

    def _event(self, t_ns: int, text: str) -> None:
        if self.recorder is not None:
            with contextlib.suppress(HardwareError):
                self.recorder.event(t_ns, text)


def _warm_up(robot: RobotFile) -> None:
    """Run the EKF's compiled kernels once, so loading them does not stall the first tick."""
    ekf = CorobotEkf(robot.estimator)
    ekf.predict(0.01, 0.1, 0.1)
    ekf.update_ins_yaw(0.0, 0.01)
    ekf.update_gps([0.0, 0.0], 1.0)


def _goal(goal_ne: npt.ArrayLike) -> F64:
    g = np.asarray(goal_ne, dtype=np.float64).reshape(-1)
    if g.shape != (2,) or not np.all(np.isfinite(g)):
        raise HardwareError(f"goal must be 2 finite numbers [N, E] m, got {goal_ne!r}")
    return g


def _lla(origin: Any) -> tuple[float, float, float]:
    return (float(origin.lat_deg), float(origin.lon_deg), float(origin.alt_m))


__all__ = ["BeamMap", "CorobotHardware", "RecordSource", "build_observation"]
