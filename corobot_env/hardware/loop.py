"""The real-time control loop: a :class:`~corobot_env.baselines.policy.Policy` drives the robot.

Every control period (0.1 s): ``action = policy.act(obs)``, ``hardware.apply(action)``, wait
for the next tick, ``obs = hardware.observe()`` — the env's ``obs → act → step → obs`` order.
The run ends when the fused position is within ``[control] goal_tolerance_m`` of the goal
(``goal``), at ``max_time_s`` (``max-time``), on SIGINT, SIGTERM or SIGHUP (``interrupted``:
the e-stop latches in the signal handler, so the stop is sent at once) or on a
:class:`~corobot_env.core.errors.CorobotError` (``error``: a frozen or lost sensor, sensor
data stale for ``[control] stale_abort_s``, a device that failed); any other exception is
raised after the motors stopped. The motors are zeroed in every case: leaving the hardware's
``with`` block stops them, a stale stream or the e-stop refuses every command, and between
commands a resend thread keeps :class:`~corobot_env.hardware.safety.SafeMotors` ticking
(resends at ``resend_hz``; the watchdog stop at its deadline) — so a policy that stops
answering leaves the motors at zero ``watchdog_s`` (0.5 s) after its last action.

Time comes from one injected clock: the host's monotonic clock on the robot, a
:class:`~corobot_env.hardware.clock.ManualClock` in tests (then ``sleep`` advances it, so a run
is exact and instant), or a :class:`~corobot_env.hardware.clock.ScaledClock` that runs emulated
time faster than real time. At a speed-up the clock stands still while the policy computes
and, before each observation, while the emulated devices deliver what is due by then
(:meth:`ControlLoop._catch_up`): a loaded host then slows the run in real time instead of
handing the policy stale data in clock time.
"""

from __future__ import annotations

import contextlib
import math
import os
import signal
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import FrameType
from typing import Any

from corobot_env.baselines.policy import Policy, PolicyContext
from corobot_env.core.errors import CorobotError
from corobot_env.core.timebase import NS_PER_S
from corobot_env.hardware.clock import Clock, default_clock, real_seconds
from corobot_env.hardware.errors import HardwareError
from corobot_env.hardware.robot_config import RobotFile


class ReaderThread:
    """Run a blocking driver (``read(timeout_s)`` → record | None) in a daemon thread.

    Entering enters the driver and calls ``start`` (e.g. ``Utm30lx.start``); leaving stops the
    thread, then leaves the driver. A :class:`HardwareError` in the thread ends it and is
    raised by the next :meth:`drain` (a frozen sensor, a lost device).
    """

    def __init__(
        self,
        name: str,
        device: Any,
        *,
        start: Callable[[], None] | None = None,
        read_timeout_s: float = 0.2,
    ) -> None:
        self.name = name
        self.device = device
        self._start = start
        self.read_timeout_s = read_timeout_s
        self._records: list[Any] = []
        self._lock = threading.Lock()
        self._halt = threading.Event()
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None

    def __enter__(self) -> ReaderThread:
        self.device.__enter__()
        try:
            if self._start is not None:
                self._start()
        except BaseException:
            self.device.__exit__(None, None, None)
            raise
        self._thread = threading.Thread(target=self._run, name=f"read-{self.name}", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._halt.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self.device.__exit__(None, None, None)

    def drain(self) -> list[Any]:
        """Records read since the last call; re-raises the thread's error once it ended."""
        with self._lock:
            out, self._records = self._records, []
            error = self._error
        if error is not None and not out:
            raise HardwareError(f"{self.name}: {error}") from error
        return out

    def _run(self) -> None:
        while not self._halt.is_set():
            try:
                rec = self.device.read(timeout_s=self.read_timeout_s)
            except Exception as exc:
                if not self._halt.is_set():
                    with self._lock:
                        self._error = exc
                return
            if rec is not None:
                with self._lock:
                    self._records.append(rec)


def open_devices(
    robot: RobotFile, clock: Clock, *, body: Any = None
) -> tuple[list[ReaderThread], Any, Any]:
    """The drivers of ``robot``'s devices, not yet opened: (sources, encoders, motors).

    ``body`` is the motor+encoder object for the ``emulated`` backends (an emulated robot).
    Optional libraries (phidget22, roslibpy) are imported only for their backend.
    """
    from corobot_env.hardware.mip import Gx345, MipConfig
    from corobot_env.hardware.nmea_device import Bu353, NmeaConfig
    from corobot_env.hardware.scip import ScipConfig, Utm30lx

    d = robot.devices
    lid = d.lidar
    scip = ScipConfig(
        baudrate=lid.baudrate,
        reply_timeout_s=lid.reply_timeout_s,
        first_step=None if lid.first_step < 0 else lid.first_step,
        last_step=None if lid.last_step < 0 else lid.last_step,
    )
    lidar = Utm30lx(lid.url, config=scip, clock=clock)
    sources = [ReaderThread("lidar", lidar, start=lidar.start)]
    mip = MipConfig(baudrate=d.ins.baudrate, reply_timeout_s=d.ins.reply_timeout_s)
    ins = Gx345(d.ins.url, config=mip, clock=clock)
    rates = (d.ins.ahrs_hz, d.ins.gps_hz)
    sources.append(ReaderThread("ins", ins, start=lambda: ins.configure(*rates)))
    if d.gps is not None:
        nmea = NmeaConfig(
            baudrate=d.gps.baudrate,
            reply_timeout_s=d.gps.reply_timeout_s,
            switch_to_nmea=d.gps.switch_to_nmea,
        )
        sources.append(ReaderThread("gps", Bu353(d.gps.url, config=nmea, clock=clock)))
    motors = _motors(robot, body)
    if d.encoders.backend == "emulated":
        encoders = _need_body(body, "encoders")
    else:
        from corobot_env.hardware.motors_phidget import PhidgetEncoders

        e = d.encoders
        hub = None if e.hub_port < 0 else e.hub_port
        encoders = PhidgetEncoders(
            serial_number=e.serial_number, channels=e.channels, hub_port=hub, clock=clock
        )
    return sources, encoders, motors


def _motors(robot: RobotFile, body: Any) -> Any:
    m, cal = robot.devices.motors, robot.calibration.motors
    if m.backend == "emulated":
        return _need_body(body, "motors")
    if m.backend == "phidget":
        from corobot_env.hardware.motors_phidget import PhidgetMotors

        return PhidgetMotors(
            cal,
            serial_number=m.serial_number,
            channels=m.channels,
            hub_port=None if m.hub_port < 0 else m.hub_port,
            failsafe_ms=m.failsafe_ms,
        )
    from corobot_env.hardware.motors_ros import RoslibpyTransport, RosMotorConfig, RosMotors

    config = RosMotorConfig(
        mode=m.mode,
        topic=m.topic or None,
        track_m=robot.drive.effective_track_m,
        frame_id=m.frame_id,
    )
    return RosMotors(RoslibpyTransport(m.host, m.port), cal, config)


def _need_body(body: Any, what: str) -> Any:
    if body is None:
        raise HardwareError(
            f"[devices.{what}] backend 'emulated' needs an emulated robot (corobot deploy "
            "--emulate); a real robot uses 'phidget' (or 'ros' for motors)"
        )
    return body


#: Signals that end a run cleanly: Ctrl-C, ``kill``/systemd/``docker stop``, a closed terminal.
STOP_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


@dataclass
class LoopResult:
    """How a run ended.

    Attributes:
        reason: ``goal``, ``max-time``, ``interrupted`` or ``error``.
        message: what happened (the error's text for ``error``).
        steps: control periods run; time_s: clock time from the first observation, s.
        overruns: periods whose work overran the next tick.
        stale_s: clock time the motors were held by stale data, s.
        statuses: command results by status (``ok``, ``clamped``, ``stale``, ``estop``, …).
        final_obs, final_info: the last observation and its info (None if none was made).
        signal: the number of the signal that interrupted the run (None otherwise).
        stop_wall_ns: wall clock (``time.time_ns``) when an interrupt had sent the stop.
    """

    reason: str
    message: str = ""
    steps: int = 0
    time_s: float = 0.0
    overruns: int = 0
    stale_s: float = 0.0
    statuses: dict[str, int] = field(default_factory=dict)
    final_obs: dict[str, Any] | None = None
    final_info: dict[str, Any] | None = None
    signal: int | None = None
    stop_wall_ns: int | None = None

    @property
    def reached_goal(self) -> bool:
        """True when the run ended at the goal."""
        return self.reason == "goal"


class ControlLoop:
    """Run ``policy`` on ``hardware`` (a :class:`~corobot_env.hardware.adapter.CorobotHardware`).

    Args:
        hardware: the robot (entered and left by :meth:`run`).
        policy: anything with the :class:`Policy` protocol.
        max_time_s: clock seconds before the run ends (None: no limit).
        resend_thread: keep the motors ticking from a thread between commands (watchdog,
            resends); tests with a ``ManualClock`` may turn it off for exact runs.
        handle_sigint: turn SIGINT, SIGTERM and SIGHUP (:data:`STOP_SIGNALS`) into a clean
            stop (main thread only).
        on_step: ``callback(step, obs, info, result)`` after every period (progress, tests).
    """

    #: Real seconds a period may wait, clock held, for emulated devices to catch up.
    catch_up_s = 0.5

    def __init__(
        self,
        hardware: Any,
        policy: Policy,
        *,
        max_time_s: float | None = None,
        resend_thread: bool = True,
        handle_sigint: bool = True,
        on_step: Any = None,
    ) -> None:
        if max_time_s is not None and not (math.isfinite(max_time_s) and max_time_s > 0):
            raise HardwareError(f"max_time_s must be > 0 s, got {max_time_s!r}")
        self.hw, self.policy = hardware, policy
        self.clock: Clock = default_clock(getattr(hardware, "clock", None))
        self.max_time_s = max_time_s
        self.resend_thread, self.handle_sigint, self.on_step = resend_thread, handle_sigint, on_step
        control = hardware.robot.control
        self.period_ns = round(control.period_s * NS_PER_S)
        self.goal_tolerance_m = control.goal_tolerance_m
        self.stale_abort_ns = round(control.stale_abort_s * NS_PER_S)
        self._interrupted = threading.Event()
        self._halt = threading.Event()
        self._ticker_error: BaseException | None = None
        self._prev_handlers: dict[int, Any] = {}
        self._signal: int | None = None
        self._stop_wall_ns: int | None = None
        self._handler_calls = 0
        self._wake: tuple[int, int] | None = None
        self._prev_wakeup_fd = -1
        self._watcher: threading.Thread | None = None
        self._paced = bool(getattr(self.clock, "pause_for_policy", False))
        self._gave_up = False

    def run(self, context: PolicyContext | None = None, seed: int | None = None) -> LoopResult:
        """Reset, drive until an end condition, stop; see the module docstring."""
        result = LoopResult("error")
        self._install_sigint()
        try:
            with self.hw:
                self._drive(result, context, seed)
        except CorobotError as exc:
            result.reason, result.message = "error", str(exc)
        except KeyboardInterrupt:
            result.reason, result.message = "interrupted", f"{self._signal_name()}: motors stopped"
        finally:
            self._restore_sigint()
        result.signal = self._signal if result.reason == "interrupted" else None
        result.stop_wall_ns = self._stop_wall_ns
        return result

    def _signal_name(self) -> str:
        return signal.Signals(self._signal).name if self._signal is not None else "SIGINT"

    def interrupt(self) -> None:
        """Stop the run at the next tick, as SIGINT does (latches the e-stop at once)."""
        self._interrupted.set()
        with contextlib.suppress(CorobotError):  # motors not open yet: nothing to stop
            self.hw.estop.trigger("interrupted")
        self._stop_wall_ns = time.time_ns()

    # -- the loop -------------------------------------------------------------------------
    def _drive(self, result: LoopResult, context: PolicyContext | None, seed: int | None) -> None:
        obs, info = self.hw.reset()
        self._gave_up = False
        result.final_obs, result.final_info = obs, info
        with self._paced_run():
            self._periods(result, obs, context, seed)

    def _paced_run(self) -> Any:
        """At a speed-up, hold the clock for the whole run.

        :meth:`_wait` then lets it run one period at a time
        (:meth:`~corobot_env.hardware.clock.ScaledClock.run_until`).
        """
        return self._thinking() if self._paced else contextlib.nullcontext()

    def _periods(
        self,
        result: LoopResult,
        obs: dict[str, Any],
        context: PolicyContext | None,
        seed: int | None,
    ) -> None:
        with self._thinking():
            self.policy.reset(seed, context=context or self.hw.policy_context())
        t0 = next_tick = self.clock.now_ns()
        ticker = self._start_ticker()
        stale_since: int | None = None
        try:
            while True:
                end = self._end(obs, t0)
                if end is not None:
                    result.reason, result.message = end
                    break
                with self._thinking():
                    action = self.policy.act(obs)
                if self._interrupted.is_set():
                    continue
                if self._ticker_error is not None:
                    raise HardwareError(f"motor resend thread: {self._ticker_error}")
                command = self.hw.apply(action)
                result.statuses[command.status] = result.statuses.get(command.status, 0) + 1
                stale_since = self._check_stale(command, stale_since, result)
                next_tick += self.period_ns
                next_tick = self._wait(next_tick, result)
                self._catch_up()
                obs, info = self.hw.observe()
                result.steps += 1
                result.time_s = (self.clock.now_ns() - t0) / NS_PER_S
                result.final_obs, result.final_info = obs, info
                if self.on_step is not None:
                    self.on_step(result.steps, obs, info, command)
        finally:
            self._stop_ticker(ticker)

    def _catch_up(self) -> None:
        """At a speed-up, hold the clock until the emulated devices have delivered what is due.

        Only with a clock that stops for the policy (``pause_for_policy``: a
        :class:`~corobot_env.hardware.clock.ScaledClock` above 1×). A stream still behind after
        :attr:`catch_up_s` real seconds (a frozen or lost device) is left to the staleness
        rules, and no period waits again until every stream has caught up.
        """
        if not (self._paced and hasattr(self.hw, "catch_up")):
            return
        if self._gave_up:
            self._gave_up = bool(self.hw.behind())
            return
        with self._thinking():
            self._gave_up = bool(self.hw.catch_up(self.catch_up_s))

    def _thinking(self) -> Any:
        """The clock's ``hold()`` (a simulated clock may stop while the policy computes)."""
        hold = getattr(self.clock, "hold", None)
        return hold() if callable(hold) else contextlib.nullcontext()

    def _end(self, obs: dict[str, Any], t0: int) -> tuple[str, str] | None:
        if self._interrupted.is_set():
            return "interrupted", f"{self._signal_name()}: motors stopped"
        distance = float(obs["goal"][0])
        if distance <= self.goal_tolerance_m:
            return "goal", f"at the goal: fused distance {distance:.3f} m"
        elapsed = (self.clock.now_ns() - t0) / NS_PER_S
        if self.max_time_s is not None and elapsed >= self.max_time_s:
            return "max-time", f"time limit {self.max_time_s} s reached, {distance:.2f} m to go"
        return None

    def _check_stale(self, command: Any, since: int | None, result: LoopResult) -> int | None:
        if command.status != "stale":
            return None
        if since is None:
            return int(command.t_ns)
        held = command.t_ns - since
        result.stale_s = held / NS_PER_S
        if held >= self.stale_abort_ns:
            raise HardwareError(
                f"stopped: {command.detail} for {held / NS_PER_S:.2f} s "
                f"(≥ {self.stale_abort_ns / NS_PER_S} s); motors at zero"
            )
        return since

    def _wait(self, next_tick: int, result: LoopResult) -> int:
        run_until = getattr(self.clock, "run_until", None)
        if self._paced and callable(run_until):
            run_until(next_tick)  # the clock stood still since the last tick: never late
            return next_tick
        now = self.clock.now_ns()
        if now >= next_tick:  # overran: skip to the next tick in the future
            result.overruns += 1
            return next_tick + self.period_ns * ((now - next_tick) // self.period_ns)
        self.clock.sleep((next_tick - now) / NS_PER_S)
        return next_tick

    # -- resend / watchdog thread ---------------------------------------------------------
    def _start_ticker(self) -> threading.Thread | None:
        if not self.resend_thread:
            return None
        self._halt.clear()
        thread = threading.Thread(target=self._tick_loop, name="motor-ticks", daemon=True)
        thread.start()
        return thread

    def _stop_ticker(self, thread: threading.Thread | None) -> None:
        if thread is not None:
            self._halt.set()
            thread.join(timeout=5.0)

    def _tick_loop(self) -> None:
        """Tick at ``resend_hz`` and exactly at the watchdog deadline (real waits, scaled)."""
        motors = self.hw.motors
        period_ns = round(NS_PER_S / motors.limits.resend_hz)
        last = None
        while not self._halt.is_set():
            now = self.clock.now_ns()
            deadline = motors.watchdog.deadline_ns()
            wake = now + period_ns
            if deadline is not None and now < deadline < wake:
                wake = deadline
            if self._halt.wait(real_seconds(self.clock, (wake - now) / NS_PER_S)):
                return
            if self.clock.now_ns() == last:
                continue  # the clock stands still (held, or a ManualClock): nothing is due
            last = self.clock.now_ns()
            try:
                motors.tick()
            except HardwareError:
                continue  # a failed send already stopped the motors; keep guarding
            except Exception as exc:  # keep the watchdog alive whatever a hook raised
                self._ticker_error = exc
                with contextlib.suppress(Exception):
                    motors.stop_now(f"resend failed: {exc}")

    # -- SIGINT, SIGTERM, SIGHUP ----------------------------------------------------------
    # Python runs a signal handler in the main thread between bytecodes, so while the main
    # thread is inside a long C call (a planner's NumPy work) the handler waits for it: under
    # load that measured > 0.1 s. The C-level handler also writes the signal number to a
    # wake-up pipe at once, whatever the main thread does; a watcher thread reading it sends
    # the stop. The Python handler still runs (a second signal there leaves the run at once).
    def _install_sigint(self) -> None:
        self._interrupted.clear()
        self._signal = self._stop_wall_ns = None
        self._handler_calls = 0
        if not (self.handle_sigint and threading.current_thread() is threading.main_thread()):
            return
        for sig in STOP_SIGNALS:
            self._prev_handlers[sig] = signal.signal(sig, self._on_sigint)
        r, w = os.pipe()
        os.set_blocking(w, False)
        self._wake = (r, w)
        self._prev_wakeup_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        self._watcher = threading.Thread(
            target=self._watch, args=(r,), name="stop-signals", daemon=True
        )
        self._watcher.start()

    def _watch(self, fd: int) -> None:
        """Send the stop as soon as a stop signal's number arrives on the wake-up pipe."""
        while True:
            try:
                data = os.read(fd, 64)
            except OSError:
                return
            if not data or 0 in data:
                return
            numbers = [b for b in data if b in STOP_SIGNALS]
            if numbers and not self._interrupted.is_set():
                self._signal = numbers[0]
                self.interrupt()

    def _restore_sigint(self) -> None:
        for sig, previous in self._prev_handlers.items():
            signal.signal(sig, previous)
        self._prev_handlers.clear()
        wake = getattr(self, "_wake", None)
        if wake is not None:
            signal.set_wakeup_fd(self._prev_wakeup_fd)
            with contextlib.suppress(OSError):
                os.write(wake[1], b"\0")  # ends the watcher
            if self._watcher is not None:
                self._watcher.join(timeout=1.0)
            for fd in wake:
                os.close(fd)
            self._wake = None

    def _on_sigint(self, signum: int, frame: FrameType | None) -> None:
        self._handler_calls += 1
        if self._handler_calls > 1:
            raise KeyboardInterrupt  # a second signal: leave now (the motors still stop)
        if not self._interrupted.is_set():
            self._signal = signum
            self.interrupt()
