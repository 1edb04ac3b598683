"""Safety between a policy and the motors: clamps, watchdog, staleness, e-stop, stop on exit.

:class:`SafeMotors` wraps a :class:`~corobot_env.hardware.motors.MotorBackend`:

- wheel speeds are clamped in SI before any conversion: ``|v| ≤ max_wheel_speed_mps`` (both
  wheels scaled together, so the curvature is kept) and ``|Δv| ≤ max_wheel_accel_mps2 · dt``
  per resend period (a slew towards the requested speeds, direction of change kept);
- every command is sent with a 1 s duration and resent at 5–10 Hz, never with duration 0, so a
  killed process leaves the robot stopping within 1 s on the motor side;
- a watchdog stops the motors when no fresh command came for ``watchdog_s`` (0.5 s) — the
  stop happens at the deadline itself, not at the next resend;
- stale sensor data (per-stream max age) and a latched e-stop make every command a stop;
- the motors are stopped on exit of the ``with`` block, on an exception in it, on SIGINT (the
  handler stops them, then raises ``KeyboardInterrupt`` as usual) and at interpreter exit.

Stops are never acceleration-limited: a stop is the safe state. Time comes from an injectable
clock, so the watchdog tests are exact.
"""

from __future__ import annotations

import atexit
import contextlib
import math
import signal
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import FrameType
from typing import TYPE_CHECKING, Any

from corobot_env.core.records import require_numbers
from corobot_env.core.timebase import NS_PER_S
from corobot_env.hardware.clock import Clock, default_clock
from corobot_env.hardware.errors import HardwareError

if TYPE_CHECKING:
    from corobot_env.hardware.motors import MotorBackend


@dataclass(frozen=True)
class SafetyLimits:
    """Limits in SI units.

    Attributes:
        max_wheel_speed_mps: largest wheel ground speed, m/s (the env's 0.33).
        max_wheel_accel_mps2: largest change of a wheel speed per second, m/s².
        watchdog_s: stop when no fresh command came for this long, s.
        resend_hz: resend rate of the current command, Hz (5–10).
        command_duration_s: duration sent with every moving command, s (whole seconds, ≥ 1).
    """

    max_wheel_speed_mps: float = 0.33
    max_wheel_accel_mps2: float = 1.0
    watchdog_s: float = 0.5
    resend_hz: float = 10.0
    command_duration_s: float = 1.0

    def __post_init__(self) -> None:
        require_numbers(
            self,
            HardwareError,
            positive=(
                "max_wheel_speed_mps",
                "max_wheel_accel_mps2",
                "watchdog_s",
                "resend_hz",
                "command_duration_s",
            ),
            owner="safety",
        )
        if not 5.0 <= self.resend_hz <= 10.0:
            raise HardwareError(f"safety.resend_hz must be 5…10 Hz, got {self.resend_hz!r}")
        d = self.command_duration_s
        if not (d >= 1.0 and float(d).is_integer() and d > 2.0 / self.resend_hz):
            raise HardwareError(
                f"safety.command_duration_s must be a whole number of seconds ≥ 1 (MotorCommand "
                f"durations are whole seconds), got {d!r}"
            )
        if self.watchdog_s >= d:
            raise HardwareError(
                f"safety.watchdog_s ({self.watchdog_s} s) must be shorter than the command "
                f"duration ({d} s)"
            )


class Watchdog:
    """Expires ``timeout_s`` (s) after the last :meth:`feed`; starts expired."""

    def __init__(self, timeout_s: float, clock: Clock | None = None) -> None:
        self.timeout_ns = round(timeout_s * NS_PER_S)
        self.clock = default_clock(clock)
        self.fed_ns: int | None = None

    def feed(self, now_ns: int | None = None) -> None:
        """A fresh command arrived (at ``now_ns``, default the clock's now)."""
        self.fed_ns = self.clock.now_ns() if now_ns is None else now_ns

    def deadline_ns(self) -> int | None:
        """When it expires, ns (None if never fed)."""
        return None if self.fed_ns is None else self.fed_ns + self.timeout_ns

    def expired(self, now_ns: int | None = None) -> bool:
        """True from ``fed + timeout`` on (inclusive), and before the first feed."""
        deadline = self.deadline_ns()
        now = self.clock.now_ns() if now_ns is None else now_ns
        return deadline is None or now >= deadline


class Freshness:
    """Per-stream staleness: a stream is stale when its last sample is older than its max age."""

    def __init__(self, max_age_s: Mapping[str, float], clock: Clock | None = None) -> None:
        self.max_age_ns = {k: round(v * NS_PER_S) for k, v in max_age_s.items()}
        self.clock = default_clock(clock)
        self.last_ns: dict[str, int] = {}

    def mark(self, stream: str, t_ns: int | None = None) -> None:
        """A sample of ``stream`` stamped ``t_ns`` (default now) arrived."""
        if stream not in self.max_age_ns:
            raise HardwareError(f"unknown stream {stream!r}; known: {sorted(self.max_age_ns)}")
        self.last_ns[stream] = self.clock.now_ns() if t_ns is None else t_ns

    def stale(self, now_ns: int | None = None) -> list[str]:
        """One message per stale stream (never seen, or older than its max age)."""
        now = self.clock.now_ns() if now_ns is None else now_ns
        out = []
        for stream, max_ns in self.max_age_ns.items():
            last = self.last_ns.get(stream)
            if last is None:
                out.append(f"{stream}: no data yet")
            elif now - last > max_ns:
                out.append(f"{stream}: {(now - last) / NS_PER_S:.3f} s old > {max_ns / NS_PER_S} s")
        return out


class EStop:
    """A latched emergency stop: once triggered it stays active until :meth:`reset`."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.reason: str | None = None
        self._listeners: list[Callable[[str], None]] = []

    @property
    def active(self) -> bool:
        """True while latched."""
        return self.reason is not None

    def trigger(self, reason: str) -> None:
        """Latch (the first reason is kept) and tell the listeners (they stop the motors)."""
        with self._lock:
            if self.reason is None:
                self.reason = reason
            listeners = list(self._listeners)
        for listener in listeners:
            listener(reason)

    def reset(self) -> None:
        """Release the latch (an operator's decision)."""
        with self._lock:
            self.reason = None

    def subscribe(self, listener: Callable[[str], None]) -> None:
        """Call ``listener(reason)`` on every trigger."""
        with self._lock:
            self._listeners.append(listener)


@dataclass(frozen=True)
class CommandResult:
    """What :class:`SafeMotors` did with one command or tick.

    Attributes:
        t_ns: when, ns. requested, sent: (left, right) wheel speeds, m/s. status: ``ok``,
        ``clamped``, ``stale``, ``estop``, ``watchdog`` or ``stopped``. detail: why.
    """

    t_ns: int
    requested: tuple[float, float]
    sent: tuple[float, float]
    status: str
    detail: str = ""


def clamp_speed(left: float, right: float, vmax: float) -> tuple[float, float]:
    """Scale both wheel speeds (m/s) so neither exceeds ``vmax``, keeping the curvature."""
    peak = max(abs(left), abs(right))
    if peak <= vmax:
        return left, right
    k = vmax / peak
    return left * k, right * k


def slew(
    current: tuple[float, float], target: tuple[float, float], max_step: float
) -> tuple[float, float]:
    """Move ``current`` towards ``target`` by at most ``max_step`` per wheel (m/s).

    The direction of change is kept (both wheels move proportionally).
    """
    max_step = max(max_step, 0.0)
    dl, dr = target[0] - current[0], target[1] - current[1]
    peak = max(abs(dl), abs(dr))
    if peak <= max_step:
        return target
    k = max_step / peak
    return current[0] + dl * k, current[1] + dr * k


SendHook = Callable[[int, float, float, float, str], None]


class SafeMotors:
    """The safe way to drive a motor backend (see the module docstring), a context manager.

    ``with SafeMotors(backend, limits) as motors: motors.command(0.2, 0.2)``; call
    :meth:`tick` at the resend rate (or :meth:`start` a thread that does, waking exactly at the
    watchdog deadline). Entering enters the backend; leaving stops the motors and leaves it.

    Args:
        backend: the motors.
        limits: :class:`SafetyLimits`.
        clock: time source (inject a ``ManualClock`` in tests).
        freshness: stale sensor streams make every command a stop.
        estop: a shared latched e-stop (a new one by default).
        on_send: ``hook(t_ns, left, right, duration_s, status)`` after every backend call.
        handle_sigint: install the SIGINT handler (main thread only).
    """

    def __init__(
        self,
        backend: MotorBackend,
        limits: SafetyLimits | None = None,
        *,
        clock: Clock | None = None,
        freshness: Freshness | None = None,
        estop: EStop | None = None,
        on_send: SendHook | None = None,
        handle_sigint: bool = True,
    ) -> None:
        self.backend = backend
        self.limits = limits or SafetyLimits()
        self.clock = default_clock(clock)
        self.freshness = freshness
        self.estop = estop or EStop()
        self.estop.subscribe(lambda reason: self.stop_now(f"e-stop: {reason}"))
        self.watchdog = Watchdog(self.limits.watchdog_s, self.clock)
        self.on_send = on_send
        self.handle_sigint = handle_sigint
        self._lock = threading.RLock()
        self._target = self._sent = (0.0, 0.0)
        self._last_slew_ns: int | None = None
        self._prev_sigint: Any = None
        self._thread: threading.Thread | None = None
        self._halt = threading.Event()
        self._wake = threading.Event()
        self.open = False

    # -- lifetime -------------------------------------------------------------------------
    def __enter__(self) -> SafeMotors:
        self.backend.__enter__()
        self.open = True
        if self.handle_sigint and threading.current_thread() is threading.main_thread():
            self._prev_sigint = signal.signal(signal.SIGINT, self._on_sigint)
        atexit.register(self._at_exit)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the thread and the motors, restore SIGINT, leave the backend."""
        if not self.open:
            return
        self.stop_thread()
        try:
            self.stop_now("exit")
        finally:
            self.open = False
            atexit.unregister(self._at_exit)
            if self._prev_sigint is not None:
                signal.signal(signal.SIGINT, self._prev_sigint)
                self._prev_sigint = None
            self.backend.__exit__(None, None, None)

    def _on_sigint(self, signum: int, frame: FrameType | None) -> None:
        self.stop_now("SIGINT")
        prev = self._prev_sigint
        if callable(prev):
            prev(signum, frame)  # e.g. the control loop's clean stop, or KeyboardInterrupt
        else:
            # SIG_DFL or SIG_IGN (inherited by children of test runners and of nohup): a
            # SIGINT still ends the run, since resuming would let the caller command again.
            raise KeyboardInterrupt

    def _at_exit(self) -> None:
        if self.open:
            self.stop_now("interpreter exit")

    # -- commands -------------------------------------------------------------------------
    def command(self, left_mps: float, right_mps: float) -> CommandResult:
        """A fresh command from the policy: clamp, check, slew one step and send."""
        now = self.clock.now_ns()
        requested = (float(left_mps), float(right_mps))
        if not all(map(math.isfinite, requested)):
            self.stop_now("non-finite command")
            raise HardwareError(f"motor command {requested} is not finite; motors stopped")
        with self._lock:
            refusal = self._refusal(now)
            if refusal is not None:
                self._stop_locked(now, refusal[1])
                return CommandResult(now, requested, self._sent, *refusal)
            self._target = clamp_speed(*requested, self.limits.max_wheel_speed_mps)
            self.watchdog.feed(now)
            sent = self._slew_and_send(now)
        self._wake.set()
        status = "ok" if self._target == requested else "clamped"
        return CommandResult(now, requested, sent, status)

    def tick(self) -> CommandResult:
        """Periodic: stop, or slew on and resend the current command.

        It stops when the watchdog expired, sensor data went stale or the e-stop is latched.
        """
        now = self.clock.now_ns()
        with self._lock:
            refusal = self._refusal(now)
            if refusal is None and self.watchdog.expired(now):
                refusal = ("watchdog", f"no command for ≥ {self.limits.watchdog_s} s")
            if refusal is not None:
                if self._sent != (0.0, 0.0) or self._target != (0.0, 0.0):
                    self._stop_locked(now, refusal[1])
                return CommandResult(now, self._target, self._sent, *refusal)
            sent = self._slew_and_send(now)
            return CommandResult(now, self._target, sent, "ok")

    def stop_now(self, reason: str) -> None:
        """Zero the target and stop the backend at once."""
        with self._lock:
            self._stop_locked(self.clock.now_ns(), reason)

    @property
    def sent(self) -> tuple[float, float]:
        """The wheel speeds last sent, m/s."""
        return self._sent

    def _refusal(self, now: int) -> tuple[str, str] | None:
        if self.estop.active:
            return "estop", f"e-stop latched: {self.estop.reason}"
        if self.freshness is not None:
            stale = self.freshness.stale(now)
            if stale:
                return "stale", "stale sensor data: " + "; ".join(stale)
        return None

    def _slew_and_send(self, now: int) -> tuple[float, float]:
        period_ns = NS_PER_S / self.limits.resend_hz
        dt_ns = (
            period_ns if self._last_slew_ns is None else min(now - self._last_slew_ns, period_ns)
        )
        dt_ns = max(dt_ns, 0)  # a clock that steps back must never reverse the slew
        self._last_slew_ns = now
        step = self.limits.max_wheel_accel_mps2 * dt_ns / NS_PER_S
        sent = slew(self._sent, self._target, step)
        duration = self.limits.command_duration_s
        try:
            if sent == (0.0, 0.0):
                self.backend.stop()
            else:
                self.backend.send(sent[0], sent[1], duration)
        except Exception as exc:
            self._stop_locked(now, f"backend failed: {exc}")
            raise HardwareError(
                f"{self.backend.name}: send failed ({exc}); motors stopped"
            ) from exc
        self._sent = sent
        if self.on_send is not None:
            self.on_send(now, sent[0], sent[1], duration if sent != (0.0, 0.0) else 0.0, "ok")
        return sent

    def _stop_locked(self, now: int, reason: str) -> None:
        self._target = self._sent = (0.0, 0.0)
        self._last_slew_ns = None
        self.backend.stop()
        if self.on_send is not None:
            self.on_send(now, 0.0, 0.0, 0.0, reason)

    # -- real-time resend thread ----------------------------------------------------------
    def start(self) -> None:
        """Run :meth:`tick` in a thread at ``resend_hz``, and exactly at watchdog deadlines."""
        if self._thread is not None:
            return
        self._halt.clear()
        self._thread = threading.Thread(target=self._run, name="safe-motors", daemon=True)
        self._thread.start()

    def stop_thread(self) -> None:
        """Stop the resend thread (the motors keep their last command until :meth:`close`)."""
        if self._thread is not None:
            self._halt.set()
            self._wake.set()
            self._thread.join(timeout=2.0)
            self._thread = None

    def _run(self) -> None:
        period_ns = round(NS_PER_S / self.limits.resend_hz)
        next_ns = self.clock.now_ns() + period_ns
        while not self._halt.is_set():
            now = self.clock.now_ns()
            deadline = self.watchdog.deadline_ns()
            wake = next_ns if deadline is None or deadline <= now else min(next_ns, deadline)
            if self._wake.wait(max(0.0, (wake - now) / NS_PER_S)):
                self._wake.clear()
                continue
            with contextlib.suppress(HardwareError):  # tick stopped the motors; keep guarding
                self.tick()
            if self.clock.now_ns() >= next_ns:
                next_ns += period_ns * max(1, (self.clock.now_ns() - next_ns) // period_ns + 1)
