"""Physical bounds on every field a reader returns: an absurd value drops its record.

A checksum-valid NMEA sentence, a CSV row or a bit-flipped bag message can still carry a value
no ground robot produces (an altitude of 1e300 m): passed on, one such fix puts every fused
point at ~1e292 m. :func:`enforce_bounds` runs on every log :func:`~corobot_env.fusion.read_log`
returns, whatever its format, so no reader can forget a field: each record with a value outside
:data:`BOUNDS` is dropped, counted under ``skipped["out_of_bounds"]`` and listed as an issue
naming the stream, the record's time and the value; the other records are kept. A stream left
empty becomes absent; a log left with no stream raises :class:`LogError`.

The limits are generous physical envelopes (not the Corobot's own limits, which a log of
another vehicle may exceed): anything outside one is a corrupt record, never a measurement.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.fusion.errors import LogError
from corobot_env.fusion.readers._common import Issues
from corobot_env.fusion.types import (
    Attitude,
    GpsFixes,
    LaserScans,
    LogIssue,
    Odometry,
    PlanarPoses,
    SensorLog,
)

Bool = npt.NDArray[np.bool_]

#: Time stamps, ns: from the Unix epoch (or a log's own zero) to 2100-01-01.
T_MAX_NS = 4_102_444_800 * 10**9
#: (low, high) of each bounded quantity, SI units.
BOUNDS: dict[str, tuple[float, float]] = {
    "lat_deg": (-90.0, 90.0),
    "lon_deg": (-180.0, 180.0),
    "alt_m": (-1_000.0, 20_000.0),  # Dead Sea shore to far above any road, ellipsoidal m
    "std_m": (0.0, 100_000.0),  # 1-σ horizontal error, m (NaN: not given)
    "angle_rad": (-4.0 * math.pi, 4.0 * math.pi),  # roll, pitch, yaw, headings
    "rate_rps": (-35.0, 35.0),  # 2000 °/s, beyond any MEMS gyro's range
    "speed_mps": (-20.0, 20.0),  # 72 km/h: no small ground robot
    "position_m": (-1.0e6, 1.0e6),  # map/odometry frame coordinates
    "range_m": (0.0, 1_000.0),  # a LIDAR range (the UTM-30LX's limit is 60 m)
}


def _inside(values: Any, key: str, *, nan_ok: bool = False) -> Bool:
    """Row mask: every value of the row within ``BOUNDS[key]`` (NaN allowed if ``nan_ok``)."""
    lo, hi = BOUNDS[key]
    v = np.asarray(values, dtype=np.float64)
    ok = (v >= lo) & (v <= hi)
    if nan_ok:
        ok |= np.isnan(v)
    out = ok.reshape(v.shape[0], -1).all(axis=1) if v.ndim > 1 else ok
    return np.asarray(out, dtype=bool)


def _time_ok(t_ns: Any) -> Bool:
    t = np.asarray(t_ns, dtype=np.int64)
    return (t >= 0) & (t <= T_MAX_NS)


def _gps(s: GpsFixes) -> dict[str, Bool]:
    return {
        "latitude": _inside(s.lat_deg, "lat_deg"),
        "longitude": _inside(s.lon_deg, "lon_deg"),
        "altitude": _inside(s.alt_m, "alt_m"),
        "std": _inside(s.std_m, "std_m", nan_ok=True),
    }


def _attitude(s: Attitude) -> dict[str, Bool]:
    return {
        "roll/pitch/yaw": _inside(s.rpy, "angle_rad"),
        "angular rate": _inside(s.rate_frd, "rate_rps", nan_ok=True),
    }


def _scans(s: LaserScans) -> dict[str, Bool]:
    lo, hi = BOUNDS["range_m"]
    limits_ok = lo <= s.range_min < s.range_max <= hi
    r = np.where(s.valid, s.ranges, 0.0)
    rows: Bool = np.asarray((np.isfinite(r) & (r >= lo) & (r <= hi)).all(axis=1) & limits_ok)
    return {"range": rows}


def _poses(s: PlanarPoses) -> dict[str, Bool]:
    return {"position": _inside(s.xy, "position_m"), "heading": _inside(s.theta, "angle_rad")}


def _odometry(s: Odometry) -> dict[str, Bool]:
    return {
        "position": _inside(s.xy, "position_m"),
        "heading": _inside(s.yaw, "angle_rad"),
        "speed": _inside(s.v, "speed_mps"),
        "yaw rate": _inside(s.omega, "rate_rps"),
    }


_CHECKS: dict[str, Any] = {
    "gps": _gps,
    "attitude": _attitude,
    "scans": _scans,
    "poses": _poses,
    "odometry": _odometry,
}


def _subset(stream: Any, keep: Bool) -> Any:
    """The stream with only the rows of ``keep`` (per-row arrays sliced, the rest kept)."""
    n = len(stream)
    changes = {
        f.name: getattr(stream, f.name)[keep]
        for f in dataclasses.fields(stream)
        if isinstance(getattr(stream, f.name), np.ndarray)
        and getattr(stream, f.name).ndim >= 1
        and getattr(stream, f.name).shape[0] == n
        and f.name != "beam_angles"
    }
    return dataclasses.replace(stream, **changes)


def enforce_bounds(log: SensorLog, *, strict: bool = False) -> SensorLog:
    """``log`` without the records holding a value outside :data:`BOUNDS` (see the module).

    Raises:
        LogError: ``strict`` and a record is out of bounds, or no record of any stream is left.
    """
    issues = Issues(log.source, strict=strict)
    changes: dict[str, Any] = {}
    for name, check in _CHECKS.items():
        stream = getattr(log, name)
        if stream is None or len(stream) == 0:
            continue
        masks = {"time": _time_ok(stream.t_ns), **check(stream)}
        keep = np.logical_and.reduce(list(masks.values()))
        if keep.all():
            continue
        for i in np.flatnonzero(~keep).tolist():
            bad = [field for field, m in masks.items() if not m[i]]
            where = f"{name} record {i} (t {int(stream.t_ns[i])} ns)"
            issues.add(where, f"{', '.join(bad)} outside physical bounds", "out_of_bounds")
        changes[name] = _subset(stream, keep) if keep.any() else None
    if not changes:
        return log
    out = dataclasses.replace(
        log,
        **changes,
        issues=(*log.issues, *issues.issues()),
        skipped=_merge(log.skipped, issues.counts()),
    )
    if not out.streams():
        first: LogIssue = issues.listed[0]
        raise LogError(f"{log.source}: every record is outside physical bounds ({first})")
    return out


def _merge(a: dict[str, int], b: dict[str, int]) -> dict[str, int]:
    out = dict(a)
    for k, v in b.items():
        out[k] = out.get(k, 0) + v
    return out
