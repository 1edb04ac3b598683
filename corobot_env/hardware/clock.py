"""Injectable clocks: every device, the watchdog and the emulators read time through one.

Time is int64 nanoseconds on a monotonic clock (never wall time, which can jump). Tests inject
a :class:`ManualClock` so timing rules (the 0.5 s watchdog) are checked exactly; emulation can
run faster than real time on a :class:`ScaledClock`.

>>> clock = ManualClock(start_s=2.0)
>>> clock.advance(0.25)
>>> clock.now_ns()
2250000000
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Iterator
from typing import Protocol, runtime_checkable

from corobot_env.core.timebase import NS_PER_S
from corobot_env.hardware.errors import HardwareError


@runtime_checkable
class Clock(Protocol):
    """A monotonic time source: ``now_ns()`` in int nanoseconds, ``sleep(seconds)``."""

    def now_ns(self) -> int:
        """Current time, ns, monotonic."""
        ...

    def sleep(self, seconds: float) -> None:
        """Wait ``seconds`` (s) of this clock's time."""
        ...


class MonotonicClock:
    """The host's monotonic clock (``time.monotonic_ns``), real sleeps."""

    def now_ns(self) -> int:
        """Current monotonic time, ns."""
        return time.monotonic_ns()

    def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` (s) of real time; non-positive values return at once."""
        if seconds > 0:
            time.sleep(seconds)


class ManualClock:
    """A clock that only moves when told (tests); thread-safe.

    Args:
        start_s: initial time, s.
    """

    def __init__(self, start_s: float = 0.0) -> None:
        self._t_ns = round(start_s * NS_PER_S)
        self._lock = threading.Lock()

    def now_ns(self) -> int:
        """Current time, ns."""
        with self._lock:
            return self._t_ns

    def advance(self, seconds: float) -> None:
        """Move time forward by ``seconds`` (s, ≥ 0)."""
        if seconds < 0:
            raise ValueError(f"ManualClock cannot go backwards ({seconds} s)")
        with self._lock:
            self._t_ns += round(seconds * NS_PER_S)

    def sleep(self, seconds: float) -> None:
        """Advance by ``seconds`` instead of waiting (non-positive values do nothing)."""
        if seconds > 0:
            self.advance(seconds)


def default_clock(clock: Clock | None) -> Clock:
    """``clock`` itself, or a :class:`MonotonicClock` when None."""
    return MonotonicClock() if clock is None else clock


class ScaledClock:
    """Monotonic time running ``speed`` times faster than real time (emulation only).

    ``now_ns`` starts at the host's monotonic time; ``sleep(s)`` sleeps ``s / speed`` real
    seconds. Every device, emulator and the loop must share it. With ``pause_for_policy`` the
    clock can be stopped (:meth:`hold`, nestable) and, while held, let run to a given time and
    no further (:meth:`run_until`): the control loop holds it for a whole run and lets it run
    one control period at a time, so the clock advances by exactly the period however long the
    host takes for the loop's own work (the env's stepping, at a speed-up).

    Args:
        speed: clock seconds per real second (> 0).
        pause_for_policy: let :meth:`hold` stop the clock (default: when ``speed != 1``).
    """

    def __init__(self, speed: float = 1.0, *, pause_for_policy: bool | None = None) -> None:
        if not (math.isfinite(speed) and speed > 0):
            raise HardwareError(f"ScaledClock speed must be > 0, got {speed!r}")
        self.speed = float(speed)
        self.pause_for_policy = speed != 1.0 if pause_for_policy is None else pause_for_policy
        m0 = time.monotonic_ns()
        # clock = min(base + (monotonic - m0) * speed, cap); cap None while running freely
        self._state: tuple[int, int, int | None] = (m0, m0, None)
        self._last = m0
        self._holds = 0
        self._lock = threading.Lock()

    def now_ns(self) -> int:
        """Clock time, ns: constant while held, never decreasing.

        One lock orders readers and :meth:`hold`, so no reader sees the clock past a hold it
        raced with (``SafeMotors`` and the drivers assume a monotonic clock).
        """
        with self._lock:
            return self._now_locked()

    def _now_locked(self) -> int:
        base, m0, cap = self._state
        t = base + round((time.monotonic_ns() - m0) * self.speed)
        if cap is not None:
            t = min(t, cap)
        t = max(t, self._last)
        self._last = t
        return t

    def sleep(self, seconds: float) -> None:
        """Wait ``seconds`` of clock time (``seconds / speed`` real)."""
        if seconds > 0:
            time.sleep(seconds / self.speed)

    @contextlib.contextmanager
    def hold(self) -> Iterator[None]:
        """Stop the clock for the block (if ``pause_for_policy``).

        Holds nest: the clock resumes where it stood when the outermost one ends.
        """
        if not self.pause_for_policy:
            yield
            return
        with self._lock:
            t = self._now_locked()
            self._holds += 1
            self._state = (t, time.monotonic_ns(), t)
        try:
            yield
        finally:
            with self._lock:
                self._holds -= 1
                if self._holds == 0:
                    t = self._now_locked()
                    self._state = (t, time.monotonic_ns(), None)

    def run_until(self, t_ns: int) -> None:
        """Inside :meth:`hold`: let the clock run at its speed up to ``t_ns`` and stand there.

        Returns once the clock reads ``t_ns`` (at once if it is there already).
        """
        with self._lock:
            if self._holds == 0:
                raise HardwareError("ScaledClock.run_until needs the clock held")
            now = self._now_locked()
            if t_ns <= now:
                return
            self._state = (now, time.monotonic_ns(), int(t_ns))
        time.sleep((t_ns - now) / NS_PER_S / self.speed)
        while self.now_ns() < t_ns:
            time.sleep(0.0005)


def real_seconds(clock: Clock, seconds: float) -> float:
    """Real time that ``seconds`` of ``clock`` take (a :class:`ScaledClock` runs faster)."""
    return seconds / getattr(clock, "speed", 1.0)
