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
    seconds. Every device, emulator and the loop must share it. With ``pause_for_policy``
    the loop stops the clock while the policy computes (:meth:`hold`), as the env does: at a
    speed-up the policy's real computing time would otherwise count ``speed`` times over.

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
        self._state: tuple[int, int, int | None] = (m0, m0, None)  # base, m0, frozen at
        self._last = m0
        self._lock = threading.Lock()

    def now_ns(self) -> int:
        """Clock time, ns: constant while held, never decreasing.

        One lock orders readers and :meth:`hold`, so no reader sees the clock past a hold it
        raced with (``SafeMotors`` and the drivers assume a monotonic clock).
        """
        with self._lock:
            base, m0, frozen = self._state
            if frozen is not None:
                return frozen
            t = max(base + round((time.monotonic_ns() - m0) * self.speed), self._last)
            self._last = t
            return t

    def sleep(self, seconds: float) -> None:
        """Wait ``seconds`` of clock time (``seconds / speed`` real)."""
        if seconds > 0:
            time.sleep(seconds / self.speed)

    @contextlib.contextmanager
    def hold(self) -> Iterator[None]:
        """Stop the clock for the block (if ``pause_for_policy``); it resumes where it stood."""
        if not self.pause_for_policy:
            yield
            return
        frozen = self.now_ns()
        with self._lock:
            frozen = max(frozen, self._last)
            self._state = (frozen, 0, frozen)
        try:
            yield
        finally:
            with self._lock:
                self._state = (frozen, time.monotonic_ns(), None)


def real_seconds(clock: Clock, seconds: float) -> float:
    """Real time that ``seconds`` of ``clock`` take (a :class:`ScaledClock` runs faster)."""
    return seconds / getattr(clock, "speed", 1.0)
