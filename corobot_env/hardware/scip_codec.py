"""SCIP 2.0 (Hokuyo URG/UTM) framing and decoding: pure functions on bytes, no I/O.

A reply is a block of LF-terminated lines ended by an empty line: the echo of the command,
a status line (two characters plus checksum, ``00P``, ``99b``), then body lines that each end
in a checksum character ``(sum of the line's bytes & 0x3F) + 0x30``. Values are encoded in 2,
3 or 4 characters of 6 bits each (character − 0x30), most significant first; scan data lines
carry 64 characters and a value may straddle two lines. Sources: Hokuyo, *Communication
Protocol Specification for SCIP2.0* (C-42-03320B) and its urg_library implementation
(``urg_sensor.c``); see ``docs/hardware.md``.

>>> checksum(b"00") == ord("P"), checksum(b"99") == ord("b")
(True, True)
>>> int(decode_values(b"1Dh", 3)[0])  # the spec's 3-character example
5432
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from corobot_env.hardware.errors import HardwareError

I64 = npt.NDArray[np.int64]
F64 = npt.NDArray[np.float64]
Bool = npt.NDArray[np.bool_]

CHAR_OFFSET = 0x30
CHAR_MAX = CHAR_OFFSET + 0x3F
DATA_LINE = 64  # characters of payload per data line
#: Range values below this are error codes (UTM-30LX: 1 no object, 2 too near, 3 measurement
#: error, 4 out of range near end, 5 other; URG family up to 19), never distances (mm).
MIN_VALID_MM = 20
#: Status of a Mx data block and of an accepted command.
STATUS_DATA, STATUS_OK = "99", "00"
SCAN_KINDS = {b"MD": 3, b"MS": 2, b"GD": 3, b"GS": 2, b"ME": 3}

STATUS_TEXT = {
    "00": "command accepted",
    "01": "starting step non-numeric (BM: laser malfunction)",
    "02": "end step non-numeric (BM: laser already on)",
    "03": "cluster count non-numeric",
    "04": "end step out of range",
    "05": "end step smaller than starting step",
    "06": "scan interval non-numeric",
    "07": "number of scans non-numeric",
    "10": "laser is off",
    "0A": "cannot create transmission data",
    "0B": "buffer shortage or command repeated",
    "0C": "insufficient parameters",
    "0D": "undefined command",
    "0E": "undefined command",
    "0F": "insufficient parameters",
    "0G": "string longer than 16 characters",
    "0H": "string has invalid characters",
    "98": "resumed after confirming normal laser operation",
    "99": "scan data follow",
}


def status_text(code: str) -> str:
    """Meaning of a SCIP 2.0 status code (ranges 21–49 and 50–97 are sensor faults)."""
    if code in STATUS_TEXT:
        return STATUS_TEXT[code]
    if code.isdigit() and 21 <= int(code) <= 49:
        return "processing stopped to verify an error"
    if code.isdigit() and 50 <= int(code) <= 97:
        return "hardware trouble (laser or motor malfunction)"
    return "unknown status"


def checksum(content: bytes) -> int:
    """SCIP checksum byte of a line's content: ``(sum & 0x3F) + 0x30``."""
    return (sum(content) & 0x3F) + CHAR_OFFSET


def with_checksum(content: bytes) -> bytes:
    """``content`` followed by its checksum character (no line feed)."""
    return content + bytes([checksum(content)])


def check_line(line: bytes, what: str) -> bytes:
    """The content of a checksummed line; :class:`HardwareError` naming ``what`` if corrupt."""
    if len(line) < 2:
        raise HardwareError(f"SCIP {what}: line {line!r} too short for a checksum")
    content, got = line[:-1], line[-1]
    if checksum(content) != got:
        raise HardwareError(
            f"SCIP {what}: bad checksum in {line!r} (expected {chr(checksum(content))!r})"
        )
    return content


def encode_values(values: npt.ArrayLike, n_chars: int) -> bytes:
    """Encode non-negative integers in ``n_chars`` 6-bit characters each, MSB first."""
    v = np.asarray(values, dtype=np.int64).ravel()
    if v.size and (v.min() < 0 or v.max() >= 1 << (6 * n_chars)):
        raise HardwareError(f"SCIP: values outside 0…{(1 << 6 * n_chars) - 1} for {n_chars} chars")
    shifts = 6 * np.arange(n_chars - 1, -1, -1, dtype=np.int64)
    chars = ((v[:, None] >> shifts[None, :]) & 0x3F) + CHAR_OFFSET
    return chars.astype(np.uint8).tobytes()


def decode_values(payload: bytes, n_chars: int) -> I64:
    """Decode a run of ``n_chars``-character values; :class:`HardwareError` on bad bytes."""
    if n_chars not in (2, 3, 4):
        raise HardwareError(f"SCIP: {n_chars}-character encoding does not exist")
    if len(payload) % n_chars:
        raise HardwareError(f"SCIP: {len(payload)} data characters is not a multiple of {n_chars}")
    raw = np.frombuffer(payload, dtype=np.uint8).astype(np.int64)
    if raw.size and (raw.min() < CHAR_OFFSET or raw.max() > CHAR_MAX):
        raise HardwareError("SCIP: data character outside 0x30…0x6F")
    digits = (raw - CHAR_OFFSET).reshape(-1, n_chars)
    shifts = 6 * np.arange(n_chars - 1, -1, -1, dtype=np.int64)
    return (digits << shifts[None, :]).sum(axis=1)


def data_lines(payload: bytes) -> list[bytes]:
    """Split encoded data into checksummed lines of at most 64 characters (no LF)."""
    return [with_checksum(payload[i : i + DATA_LINE]) for i in range(0, len(payload), DATA_LINE)]


class ScipReply(NamedTuple):
    """One reply block: the echoed command, the status code and the body lines (raw)."""

    echo: bytes
    status: str
    body: tuple[bytes, ...]


def parse_reply(lines: list[bytes] | tuple[bytes, ...]) -> ScipReply:
    """Split a block (lines before the empty line) into echo, status and body."""
    if len(lines) < 2:
        raise HardwareError(f"SCIP: reply {list(lines)!r} has no status line")
    echo, status_line = lines[0], lines[1]
    if len(status_line) != 3:
        raise HardwareError(f"SCIP: status line {status_line!r} is not 2 characters + checksum")
    status = check_line(status_line, "status").decode("ascii", "replace")
    return ScipReply(echo, status, tuple(lines[2:]))


def parse_info(body: tuple[bytes, ...]) -> dict[str, str]:
    """``KEY:value;sum`` lines of a VV/PP/II reply as a dict (checksum covers ``KEY:value``)."""
    info: dict[str, str] = {}
    for line in body:
        sep = len(line) - 2  # the checksum character itself may be ';' (0x3B)
        if sep < 1 or line[sep : sep + 1] != b";":
            raise HardwareError(f"SCIP: parameter line {line!r} is not KEY:value;sum")
        content = line[:sep]
        if checksum(content) != line[-1]:
            raise HardwareError(f"SCIP: bad checksum in parameter line {line!r}")
        key, colon, value = content.decode("ascii", "replace").partition(":")
        if not colon:
            raise HardwareError(f"SCIP: parameter line {line!r} has no ':'")
        info[key] = value
    return info


def info_lines(pairs: dict[str, str]) -> list[bytes]:
    """The body lines of a VV/PP/II reply for ``pairs`` (emulator side)."""
    out = []
    for key, value in pairs.items():
        content = f"{key}:{value}".encode("ascii")
        out.append(content + b";" + bytes([checksum(content)]))
    return out


@dataclass(frozen=True)
class ScanRequest:
    """A decoded MD/MS/GD/GS/ME command (or its echo).

    Attributes:
        kind: ``b"MD"``, ``b"GD"``, …; start, end: first and last step; cluster: steps merged
        per value (0 means 1); interval: scans skipped between sent scans (Mx only); count:
        scans requested or, in data echoes, scans remaining (Mx only; 0 = unlimited); tag: the
        optional string after ``;``.
    """

    kind: bytes
    start: int
    end: int
    cluster: int
    interval: int = 0
    count: int = 0
    tag: bytes = b""

    @property
    def n_chars(self) -> int:
        """Characters per value (3 for MD/GD, 2 for MS/GS)."""
        return SCAN_KINDS[self.kind]

    @property
    def n_values(self) -> int:
        """Values in one scan of this request."""
        return math.ceil((self.end - self.start + 1) / max(1, self.cluster))

    def encode(self) -> bytes:
        """The command bytes including the terminating LF."""
        body = b"%s%04d%04d%02d" % (self.kind, self.start, self.end, self.cluster)
        if self.kind[:1] == b"M":
            body += b"%01d%02d" % (self.interval, self.count)
        return body + (b";" + self.tag if self.tag else b"") + b"\n"


def parse_scan_request(line: bytes) -> ScanRequest | None:
    """A scan command or echo parsed, or None when ``line`` is not one (or is malformed)."""
    head, _, tag = line.partition(b";")
    kind = head[:2]
    if kind not in SCAN_KINDS:
        return None
    digits = head[2:]
    size = 15 if kind[:1] == b"M" else 12
    if len(head) != size or not digits.isdigit():
        return None
    start, end, cluster = int(digits[0:4]), int(digits[4:8]), int(digits[8:10])
    interval = int(digits[10:11]) if size == 15 else 0
    count = int(digits[11:13]) if size == 15 else 0
    return ScanRequest(kind, start, end, cluster, interval, count, tag)


def decode_scan(request: ScanRequest, body: tuple[bytes, ...]) -> tuple[int, I64]:
    """Time stamp (device ms, 24 bit) and the values of one scan data block."""
    if not body:
        raise HardwareError("SCIP: scan block without a time stamp line")
    stamp = check_line(body[0], "time stamp")
    if len(stamp) != 4:
        raise HardwareError(f"SCIP: time stamp {body[0]!r} is not 4 characters")
    t_ms = int(decode_values(stamp, 4)[0])
    payload = b"".join(check_line(line, "scan data") for line in body[1:])
    values = decode_values(payload, request.n_chars)
    if request.kind == b"ME":
        values = values[0::2]  # range, intensity pairs
    if values.shape[0] != request.n_values:
        raise HardwareError(
            f"SCIP: scan has {values.shape[0]} values, {request.n_values} expected "
            f"for steps {request.start}…{request.end} cluster {request.cluster}"
        )
    return t_ms, values


def ranges_from_mm(values_mm: I64, range_max_m: float) -> tuple[F64, Bool]:
    """Ranges (m) and validity: error codes (< 20 mm) and ≥ ``range_max_m`` are invalid.

    Invalid beams hold ``range_max_m`` (DESIGN.md: no return reads as range_max, masked).
    """
    mm = np.asarray(values_mm, dtype=np.int64)
    valid = (mm >= MIN_VALID_MM) & (mm < round(range_max_m * 1000))
    ranges = np.where(valid, mm / 1000.0, range_max_m)
    return ranges.astype(np.float64), valid


def mm_from_ranges(ranges_m: npt.ArrayLike, dmin_mm: int, dmax_mm: int) -> I64:
    """Encode ranges (m) as a UTM-30LX would: no return → code 1, too near → code 4 (mm)."""
    r = np.asarray(ranges_m, dtype=np.float64)
    mm = np.rint(np.nan_to_num(r, nan=0.0, posinf=0.0, neginf=0.0) * 1000.0).astype(np.int64)
    far = ~np.isfinite(r) | (mm >= dmax_mm)
    near = ~far & (mm < dmin_mm)
    return np.where(far, 1, np.where(near, 4, mm))
