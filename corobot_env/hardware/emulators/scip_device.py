"""An emulated Hokuyo UTM-30LX answering SCIP 2.0 byte for byte, scans from a range function.

``ranges_for_time(t_s) -> (1081,)`` ranges (m) in DESIGN.md's scan order supplies what the
sensor sees (the world ray-caster plugs in here); the default sees a 5 m circle. Commands: VV,
PP, II, BM, QT, RS, MD/MS, GD/GS; unknown ones get status ``0E``. Faults
(:class:`ScipFaults`): corrupted checksums, garbage before blocks, a frozen sensor (time stamp
stops), a dropped link.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from corobot_env.hardware.errors import HardwareError
from corobot_env.hardware.scip import UTM30LX, WRAP_MS, ScipParameters
from corobot_env.hardware.scip_codec import (
    ScanRequest,
    data_lines,
    encode_values,
    info_lines,
    mm_from_ranges,
    parse_scan_request,
    with_checksum,
)

RangeFunction = Callable[[float], np.ndarray]

#: Seconds of missed scans a late poll still receives (older ones are skipped).
MAX_BACKLOG_S = 0.5

VERSION = {
    "VEND": "Hokuyo Automatic Co.,Ltd.",
    "PROD": "SOKUIKI Sensor TOP-URG UTM-30LX",
    "FIRM": "1.1.3(emulated)",
    "PROT": "SCIP 2.0",
    "SERI": "H0000000",
}


@dataclass(frozen=True)
class ScipFaults:
    """Protocol-level faults.

    Attributes:
        bad_checksum_every: every N-th scan (0 = never) has a corrupted data-line checksum.
        garbage_every: every N-th scan (0 = never) is preceded by random bytes.
        freeze_after: after this many scans the time stamp and ranges stop changing.
        disconnect_after: after this many scans the link drops once.
        seed: random seed.
    """

    bad_checksum_every: int = 0
    garbage_every: int = 0
    freeze_after: int | None = None
    disconnect_after: int | None = None
    seed: int = 0


def circle_ranges(radius_m: float = 5.0) -> RangeFunction:
    """A range function for a robot at the centre of a circular wall (m)."""
    return lambda t_s: np.full(UTM30LX.n_steps, radius_m)


class ScipDevice:
    """The emulated sensor's state machine (no I/O; see ``transport.EmulatorServer``).

    Args:
        ranges_for_time: ``t_s -> (1081,)`` ranges, m (NaN/inf = no return).
        parameters: what ``PP`` reports.
        faults: :class:`ScipFaults`.
        start_ms: sensor timer at t = 0, ms (set near 2^24 to test the wrap).
    """

    def __init__(
        self,
        ranges_for_time: RangeFunction | None = None,
        *,
        parameters: ScipParameters = UTM30LX,
        faults: ScipFaults | None = None,
        start_ms: int = 0,
    ) -> None:
        self.ranges_for_time = ranges_for_time or circle_ranges()
        self.p = parameters
        self.faults = faults or ScipFaults()
        self.start_ms = start_ms
        self._rng = np.random.default_rng(self.faults.seed)
        self._inbox = bytearray()
        self.laser_on = False
        self._stream: ScanRequest | None = None
        self._remaining = 0
        self._next_scan_s = 0.0
        self.scans_sent = 0
        self._frozen: tuple[int, np.ndarray] | None = None
        self._drop = False
        self._dropped_once = False
        self.commands: list[bytes] = []

    # -- EmulatedDevice -------------------------------------------------------------------
    def receive(self, data: bytes, now_s: float) -> bytes:
        """Handle complete command lines in ``data``; return the replies."""
        self._inbox += data.replace(b"\r", b"\n")
        out = bytearray()
        while (end := self._inbox.find(b"\n")) >= 0:
            line = bytes(self._inbox[:end])
            del self._inbox[: end + 1]
            if line:
                self.commands.append(line)
                out += self._command(line, now_s)
        return bytes(out)

    def poll(self, now_s: float) -> bytes:
        """Every scan block due by ``now_s``, if streaming, each stamped at its own due time.

        A late poll gets the scans it missed, as a host reading a real UTM-30LX late finds
        them in its buffer; at most :data:`MAX_BACKLOG_S` of them, beyond which the stream
        resumes at ``now_s`` (an overflowed buffer).
        """
        out = b""
        while self._stream is not None and now_s >= self._next_scan_s:
            period = self.p.scan_period_s * (self._stream.interval + 1)
            due = self._next_scan_s if now_s - self._next_scan_s <= MAX_BACKLOG_S else now_s
            self._next_scan_s = due + period
            if self._stream.count:
                self._remaining -= 1
            out += self._scan_block(self._stream, due, remaining=self._remaining)
            if self._stream.count and self._remaining <= 0:
                self._stream = None
        return out

    def wants_disconnect(self) -> bool:
        """True once, after ``faults.disconnect_after`` scans."""
        if self._drop:
            self._drop = False
            return True
        return False

    def on_disconnect(self) -> None:
        """Host gone: stop the stream and the laser."""
        self._stream = None
        self.laser_on = False

    # -- commands -------------------------------------------------------------------------
    def _reply(self, echo: bytes, status: str, body: list[bytes] | None = None) -> bytes:
        lines = [echo, with_checksum(status.encode()), *(body or [])]
        return b"".join(line + b"\n" for line in lines) + b"\n"

    def _command(self, line: bytes, now_s: float) -> bytes:
        head = line.partition(b";")[0]
        if head == b"VV":
            return self._reply(line, "00", info_lines(VERSION))
        if head == b"PP":
            return self._reply(line, "00", info_lines(self._pp()))
        if head == b"II":
            return self._reply(line, "00", info_lines(self._ii(now_s)))
        if head == b"BM":
            was_on, self.laser_on = self.laser_on, True
            return self._reply(line, "02" if was_on else "00")
        if head in (b"QT", b"RS"):
            self._stream, self.laser_on = None, False
            return self._reply(line, "00")
        if head[:2] in (b"MD", b"MS", b"GD", b"GS"):
            return self._scan_command(line, now_s)
        return self._reply(line, "0E")

    def _scan_command(self, line: bytes, now_s: float) -> bytes:
        request = parse_scan_request(line)
        if request is None:
            return self._reply(line, "0C")
        if request.end > self.p.amax:
            return self._reply(line, "04")
        if request.end < request.start or request.start < self.p.amin:
            return self._reply(line, "05")
        if request.kind[:1] == b"G":
            if not self.laser_on:
                return self._reply(line, "10")
            return self._scan_block(request, now_s, remaining=None, status="00")
        self.laser_on = True
        self._stream, self._remaining = request, request.count
        self._next_scan_s = now_s + self.p.scan_period_s
        return self._reply(line, "00")

    def _pp(self) -> dict[str, str]:
        p = self.p
        return {
            "MODL": p.model,
            "DMIN": str(p.dmin_mm),
            "DMAX": str(p.dmax_mm),
            "ARES": str(p.ares),
            "AMIN": str(p.amin),
            "AMAX": str(p.amax),
            "AFRT": str(p.afrt),
            "SCAN": str(p.scan_rpm),
        }

    def _ii(self, now_s: float) -> dict[str, str]:
        stamp = encode_values([self._stamp_ms(now_s)], 4).decode()
        return {
            "MODL": self.p.model,
            "LASR": "ON" if self.laser_on else "OFF",
            "SCSP": f"Initial({self.p.scan_rpm}[rpm])",
            "MESM": "Measuring",
            "SBPS": "USB only",
            "TIME": stamp,
            "STAT": "Stable 000 no error.",
        }

    # -- scans ----------------------------------------------------------------------------
    def _stamp_ms(self, now_s: float) -> int:
        return (self.start_ms + round(now_s * 1000)) % WRAP_MS

    def _values(self, request: ScanRequest, now_s: float) -> np.ndarray:
        ranges = np.asarray(self.ranges_for_time(now_s), dtype=np.float64)
        if ranges.shape != (self.p.n_steps,):
            raise HardwareError(
                f"emulated UTM-30LX: ranges_for_time returned shape {ranges.shape}, "
                f"expected ({self.p.n_steps},)"
            )
        mm = mm_from_ranges(ranges, self.p.dmin_mm, self.p.dmax_mm)
        sector = mm[request.start - self.p.amin : request.end - self.p.amin + 1]
        c = max(1, request.cluster)
        padded = np.pad(sector, (0, (-len(sector)) % c), mode="edge")
        grouped = padded.reshape(-1, c)
        hits = np.where(grouped >= 20, grouped, np.iinfo(np.int64).max).min(axis=1)
        values = np.where(hits == np.iinfo(np.int64).max, grouped[:, 0], hits)
        return np.minimum(values, (1 << 6 * request.n_chars) - 1)

    def _scan_block(
        self, request: ScanRequest, now_s: float, remaining: int | None, status: str = "99"
    ) -> bytes:
        self.scans_sent += 1
        n, f = self.scans_sent, self.faults
        stamp, values = self._stamp_ms(now_s), self._values(request, now_s)
        if f.freeze_after is not None and n > f.freeze_after:
            if self._frozen is None:
                self._frozen = (stamp, values)
            stamp, values = self._frozen
        echo = request.encode()[:-1]
        if remaining is not None:
            echo = dataclasses.replace(request, count=max(remaining, 0)).encode()[:-1]
        lines = [with_checksum(encode_values([stamp], 4))]
        lines += data_lines(encode_values(values, request.n_chars))
        if f.bad_checksum_every and n % f.bad_checksum_every == 0:
            k = 1 + int(self._rng.integers(0, len(lines) - 1))
            bad = lines[k][-1] + 1 if lines[k][-1] < 0x6F else 0x30
            lines[k] = lines[k][:-1] + bytes([bad])
        block = self._reply(echo, status, lines)
        if f.garbage_every and n % f.garbage_every == 0:
            block = (
                self._rng.integers(0, 256, int(self._rng.integers(1, 40)), dtype=np.uint8).tobytes()
                + block
            )
        if f.disconnect_after is not None and n == f.disconnect_after and not self._dropped_once:
            self._drop = self._dropped_once = True
        return block
