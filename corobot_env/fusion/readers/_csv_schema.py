"""The thesis CSV log's vocabulary: stream files, column names, units, exact times, beam lines.

A column name carries its unit as a suffix (``t_ms``, ``yaw_deg``, ``p_deg_s``); ``t [ms]`` and
``t (ms)`` are read the same way. See ``docs/fusion-readers.md`` for the full format.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from corobot_env.fusion.types import Attitude, LaserScans

#: Stream files of a CSV log, in the order they are read and written.
STREAMS = ("gps", "ins", "lidar", "poses", "odom")
FILE_ALIASES = {"imu": "ins", "laser": "lidar", "scan": "lidar", "fix": "gps"}

#: unit kind → {unit suffix: factor to SI (time: to ns, an int)}.
UNITS: dict[str, dict[str, float]] = {
    "time": {"ms": 1e6, "s": 1e9, "us": 1e3, "ns": 1.0},
    "angle": {"deg": math.pi / 180.0, "rad": 1.0},
    "rate": {"deg_s": math.pi / 180.0, "dps": math.pi / 180.0, "rad_s": 1.0, "rads": 1.0},
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "speed": {"m_s": 1.0, "mps": 1.0},
}
DEFAULT_UNIT = {"time": "ms", "angle": "deg", "rate": "deg_s", "length": "m", "speed": "m_s"}


@dataclass(frozen=True)
class Column:
    """One named column of a stream file: its unit kind and whether it must be present."""

    name: str
    kind: str
    required: bool = True
    aliases: tuple[str, ...] = ()
    nan_ok: bool = False  # NaN means "unknown" here (optional columns), not a bad row


#: stream → its fixed columns (the LIDAR file has ``t`` and then one column per beam).
COLUMNS: dict[str, tuple[Column, ...]] = {
    "gps": (
        Column("t", "time", aliases=("time", "stamp", "timestamp")),
        Column("lat", "angle", aliases=("latitude",)),
        Column("lon", "angle", aliases=("longitude", "lng")),
        Column("alt", "length", aliases=("altitude", "height", "h")),
        Column("std", "length", required=False, aliases=("sigma",), nan_ok=True),
    ),
    "ins": (
        Column("t", "time", aliases=("time", "stamp", "timestamp")),
        Column("roll", "angle", aliases=("phi",)),
        Column("pitch", "angle"),
        Column("yaw", "angle", aliases=("psi", "heading")),
        Column("p", "rate", required=False, aliases=("roll_rate",), nan_ok=True),
        Column("q", "rate", required=False, aliases=("pitch_rate",), nan_ok=True),
        Column("r", "rate", required=False, aliases=("yaw_rate",), nan_ok=True),
    ),
    "lidar": (Column("t", "time", aliases=("time", "stamp", "timestamp")),),
    "poses": (
        Column("t", "time", aliases=("time",)),
        Column("x", "length"),
        Column("y", "length"),
        Column("theta", "angle"),
    ),
    "odom": (
        Column("t", "time", aliases=("time",)),
        Column("x", "length"),
        Column("y", "length"),
        Column("yaw", "angle"),
        Column("v", "speed"),
        Column("omega", "rate"),
    ),
}
#: Units the writer uses (the thesis's: ms and degrees).
WRITE_UNITS = {"time": "ms", "angle": "deg", "rate": "deg_s", "length": "m", "speed": "m_s"}

_ALL_UNITS = sorted({u for units in UNITS.values() for u in units}, key=len, reverse=True)
_SEPARATORS = re.compile(r"[\s\[\]()/]+")


def split_name(raw: str) -> tuple[str, str | None]:
    """``"t [ms]"`` → ``("t", "ms")``; ``"range_12_m"`` → ``("range_12", "m")``; no unit → None."""
    name = _SEPARATORS.sub("_", raw.strip().lower()).strip("_")
    name = re.sub("_+", "_", name)
    for unit in _ALL_UNITS:
        if name.endswith("_" + unit) and len(name) > len(unit) + 1:
            return name[: -len(unit) - 1], unit
    return name, None


def unit_factor(kind: str, unit: str | None) -> float:
    """SI factor of ``unit`` for a column kind; raises KeyError if the unit does not fit it."""
    return UNITS[kind][unit or DEFAULT_UNIT[kind]]


def column_header(col: Column) -> str:
    """The header name the writer uses for a column (name + the writer's unit)."""
    return f"{col.name}_{WRITE_UNITS[col.kind]}"


def time_to_ns(text: str, ns_per_unit: int) -> int:
    """A decimal time string in some unit → int ns, exactly (no float rounding) when plain.

    Raises:
        ValueError: not a finite number.
    """
    s = text.strip()
    neg = s.startswith("-")
    body = s.lstrip("+-")
    ip, _, fp = body.partition(".")
    plain = (ip.isdigit() or ip == "") and (fp.isdigit() or fp == "") and (ip or fp)
    if not plain or len(s) - len(body) > 1:
        value = float(s)
        if not math.isfinite(value):
            raise ValueError(f"time {text!r} is not finite")
        if abs(value) * ns_per_unit >= 2.0**63:
            raise ValueError(f"time {text!r} is outside the int64 ns range")
        return _int64(round(value * ns_per_unit), text)
    digits = len(str(ns_per_unit)) - 1
    frac = (fp + "0" * digits)[:digits]
    carry = 1 if fp[digits : digits + 1] >= "5" else 0
    ns = int(ip or "0") * ns_per_unit + int(frac or "0") + carry
    return _int64(-ns if neg else ns, text)


def _int64(ns: int, text: str) -> int:
    if not -(2**63) < ns < 2**63:
        raise ValueError(f"time {text!r} is outside the int64 ns range")
    return ns


def ns_to_ms_text(t_ns: int) -> str:
    """Int ns → the shortest exact decimal string in ms (``1500000`` → ``"1.5"``)."""
    q, r = divmod(abs(int(t_ns)), 1_000_000)
    sign = "-" if t_ns < 0 else ""
    return f"{sign}{q}" if r == 0 else f"{sign}{q}.{r:06d}".rstrip("0")


def format_beams(angle_min: float, increment: float, range_min: float, range_max: float) -> str:
    """The LIDAR file's beam-geometry comment line (radians and metres, exact repr)."""
    return (
        f"# beams: angle_min_rad={angle_min!r} angle_increment_rad={increment!r} "
        f"range_min_m={range_min!r} range_max_m={range_max!r}"
    )


def parse_beams(text: str) -> dict[str, float]:
    """``key=value`` pairs of a beam line → angle_min, angle_increment (rad), range_min/max (m).

    Raises:
        ValueError: a value is not a finite number, a key is unknown, or one is missing.
    """
    out: dict[str, float] = {}
    for item in text.replace(",", " ").split():
        key, _, value = item.partition("=")
        name, unit = split_name(key)
        kind = "angle" if name.startswith("angle") else "length"
        if name not in ("angle_min", "angle_increment", "range_min", "range_max"):
            raise ValueError(f"unknown beam key {key!r}")
        number = float(value)
        if not math.isfinite(number):
            raise ValueError(f"beam value {item!r} is not finite")
        out[name] = number * unit_factor(kind, unit or ("rad" if kind == "angle" else "m"))
    missing = {"angle_min", "angle_increment", "range_min", "range_max"} - set(out)
    if missing:
        raise ValueError(f"beam line lacks {sorted(missing)}")
    return out


def unit_warnings(stream: Any, factor: dict[str, float], synthetic: bool) -> list[str]:
    """Why a stream's values look like another unit than its header's (warn, never reject)."""
    msgs = []
    if isinstance(stream, Attitude) and len(stream) >= 10 and factor.get("yaw", 1.0) != 1.0:
        yaw = stream.rpy[:, 2] / factor["yaw"]
        if np.ptp(yaw) > 1.0 and np.abs(yaw).max() <= math.pi + 0.01:
            msgs.append("yaw column is labelled degrees but looks like radians")
    if len(stream) >= 3 and int(factor["t"]) == 1_000_000 and not synthetic:
        step_ms = float(np.median(np.diff(stream.t_ns))) / 1e6
        if step_ms < 0.1:
            msgs.append(f"time column is labelled ms but steps by {step_ms:g} ms (seconds?)")
    valid = stream.valid if isinstance(stream, LaserScans) else None
    if valid is not None and valid.any() and float(np.median(stream.ranges[valid])) > 100.0:
        msgs.append("ranges are labelled metres but look like millimetres")
    return msgs
