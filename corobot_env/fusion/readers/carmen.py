"""CARMEN log reader: ``FLASER``, ``ROBOTLASER1`` and ``ODOM`` lines (plain or gzip).

Message layouts (whitespace-separated tokens; ``#`` starts a comment line)::

    FLASER n r_1 … r_n  x y theta  odom_x odom_y odom_theta  timestamp host logger_timestamp
    ROBOTLASER1 type start_angle fov resolution max_range accuracy remission_mode
                n r_1 … r_n  m rem_1 … rem_m  laser_x laser_y laser_theta
                robot_x robot_y robot_theta tv rv forward_safety side_safety turn_axis
                timestamp host logger_timestamp
    ODOM x y theta tv rv accel timestamp host logger_timestamp
    PARAM name value timestamp host logger_timestamp

Conventions: ranges m; FLASER bearings from CARMEN's own ``carmen_laser_get_fov`` /
``carmen_laser_get_angle_increment`` (:func:`flaser_geometry`: 180/360 beams 1°/0.5° from
−90°, 181/361 the same steps to +90° inclusive, 400/401 0.25° over a centred 100°, any other
count the log's ``PARAM laser_front_laser_resolution`` or π over n − 1), ROBOTLASER1
``start_angle + i·resolution``, both counter-clockwise (ROS convention, left positive). Poses
are the laser pose in the log's own planar map frame (x, y m; theta rad CCW from +x) →
``PlanarPoses``; ``ODOM`` → ``Odometry`` (omega = −rv, NED sense). Unknown message types
(e.g. ``NEFF``) are skipped and counted in ``SensorLog.skipped``.

Quirks are learnt from the data, never from a table of files: the no-return code from the
readings (:mod:`._no_return`; ``PARAM robot_front_laser_max`` is only a hint, ``max_range_m``
overrides), and the clock from the stamps. A clock that is no clock (all zero, as in the
Freiburg campus log; or far fewer distinct stamps than records, e.g. ``1.13486e+09`` printed to
six digits, or a constant) gives way to line order: placeholder stamps = line number (ns),
``stamps_synthetic=True`` (fusion then spaces the scans along the path), recorded as an issue.
Every reading's fate is counted by reason in ``metadata["readings"]``.
"""

from __future__ import annotations

import math
import re
import warnings
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.core.timebase import seconds_to_ns
from corobot_env.fusion.errors import LogError
from corobot_env.fusion.readers._common import Issues, drop_unsorted, read_lines
from corobot_env.fusion.readers._no_return import NoReturnCode, detect_no_return, reading_fates
from corobot_env.fusion.types import LaserScans, Odometry, PlanarPoses, SensorLog

#: A clock with fewer distinct stamps than this fraction of its records is no clock.
MIN_DISTINCT_STAMP_FRACTION = 0.5
#: ``PARAM`` names that configure the front laser's maximum range (a hint only).
MAX_RANGE_PARAMS = ("robot_front_laser_max", "laser_front_laser_max_range")
LASER_TYPES = ("FLASER", "ROBOTLASER1")
_MSG_NAME = re.compile(r"[A-Z][A-Z0-9_]*\Z")
_MAX_BEAMS = 100_000


class _BadLineError(Exception):
    """A malformed line (message = the problem)."""


@dataclass
class _Scan:
    lineno: int
    stamps: tuple[float, float]  # (timestamp, logger_timestamp), s
    ranges: npt.NDArray[np.float64]
    laser_pose: npt.NDArray[np.float64]  # x, y, theta
    robot_pose: npt.NDArray[np.float64]
    geometry: tuple[float, float, float]  # angle_min rad, increment rad, max range m (NaN: none)


@dataclass
class _Acc:
    scans: dict[str, list[_Scan]] = field(default_factory=lambda: {k: [] for k in LASER_TYPES})
    odom: list[tuple[int, tuple[float, float], npt.NDArray[np.float64]]] = field(
        default_factory=list
    )
    params: dict[str, str] = field(default_factory=dict)
    hosts: set[str] = field(default_factory=set)
    laser_type: str | None = None


def _floats(tokens: list[str], what: str) -> npt.NDArray[np.float64]:
    try:
        return np.array(tokens, dtype=np.float64)
    except ValueError as exc:
        raise _BadLineError(f"{what}: not a number ({exc})") from None


def _stamps(tokens: list[str], i: int) -> tuple[float, float]:
    """(timestamp, logger_timestamp) from tokens[i] and tokens[i + 2] (the latter optional)."""
    ts = _floats(tokens[i : i + 1], "timestamp")[0]
    lts = _floats(tokens[i + 2 : i + 3], "logger timestamp") if len(tokens) > i + 2 else [0.0]
    return float(ts), float(lts[0])


def _count(tokens: list[str], i: int, what: str) -> int:
    try:
        n = int(tokens[i])
    except (ValueError, IndexError):
        raise _BadLineError(f"{what} count missing or not an integer") from None
    if not 0 < n <= _MAX_BEAMS and not (what == "remission" and n == 0):
        raise _BadLineError(f"implausible {what} count {n}")
    return n


def _parse_flaser(tok: list[str], lineno: int) -> _Scan:
    n = _count(tok, 1, "beam")
    if len(tok) < n + 9:
        raise _BadLineError(f"FLASER with {n} beams needs at least {n + 9} fields, got {len(tok)}")
    vals = _floats(tok[2 : n + 8], "FLASER ranges/poses")
    geometry = (math.nan, math.nan, math.nan)  # set from the beam count by flaser_geometry
    return _Scan(lineno, _stamps(tok, n + 8), vals[:n], vals[n : n + 3], vals[n + 3 :], geometry)


def _parse_robotlaser(tok: list[str], lineno: int) -> _Scan:
    n = _count(tok, 8, "beam")
    m = _count(tok, 9 + n, "remission")
    base = 10 + n + m
    if len(tok) < base + 12:
        raise _BadLineError(f"ROBOTLASER1 needs at least {base + 12} fields, got {len(tok)}")
    head = _floats(tok[2:6], "ROBOTLASER1 geometry")  # start, fov, resolution, max range
    ranges = _floats(tok[9 : 9 + n], "ROBOTLASER1 ranges")
    poses = _floats(tok[base : base + 6], "ROBOTLASER1 poses")
    if not (np.all(np.isfinite(head)) and head[2] > 0 and head[3] > 0):
        raise _BadLineError("ROBOTLASER1 beam geometry is not finite and positive")
    geometry = (float(head[0]), float(head[2]), float(head[3]))
    return _Scan(lineno, _stamps(tok, base + 11), ranges, poses[:3], poses[3:], geometry)


def _parse_line(tok: list[str], lineno: int, acc: _Acc, issues: Issues) -> None:
    kind = tok[0]
    if kind == "FLASER":
        acc.scans[kind].append(_parse_flaser(tok, lineno))
    elif kind == "ROBOTLASER1":
        acc.scans[kind].append(_parse_robotlaser(tok, lineno))
        acc.laser_type = acc.laser_type or tok[1]
    elif kind == "ODOM":
        if len(tok) < 8:
            raise _BadLineError(f"ODOM needs at least 8 fields, got {len(tok)}")
        acc.odom.append((lineno, _stamps(tok, 7), _floats(tok[1:6], "ODOM values")))
    elif kind == "PARAM":
        if len(tok) < 3:
            raise _BadLineError("PARAM without a value")
        acc.params[tok[1]] = tok[2]
    elif _MSG_NAME.match(kind):
        issues.skip(kind)
        return
    else:
        raise _BadLineError(f"not a CARMEN message (starts with {kind[:20]!r})")
    if kind != "PARAM" and len(tok) > 2:
        acc.hosts.add(tok[-2])


def _scan_file(path: Path, issues: Issues) -> _Acc:
    acc = _Acc()
    for lineno, text in read_lines(path, issues):
        tok = text.split()
        if not tok or tok[0].startswith("#"):
            continue
        try:
            _parse_line(tok, lineno, acc, issues)
        except _BadLineError as exc:
            issues.add(f"line {lineno}", str(exc), "malformed")
    return acc


def flaser_geometry(n: int, resolution_deg: float | None = None) -> tuple[float, float]:
    """(first bearing rad, increment rad) of an ``n``-beam FLASER, ROS convention (CCW).

    CARMEN's ``carmen_laser_get_fov`` / ``carmen_laser_get_angle_increment``: 180 and 181
    beams step 1°, 360 and 361 beams 0.5°, all from −90° (181 and 361 span π over n − 1
    intervals; 180 and 360 end one step short of +90°); 400 and 401 beams step 0.25° over a
    100° field centred ahead. Any other count: the log's configured resolution (deg, centred)
    if given, else π over n − 1 from −90° (CARMEN's default).

    >>> [round(math.degrees(a), 2) for a in flaser_geometry(181)]
    [-90.0, 1.0]
    >>> [round(math.degrees(a), 2) for a in flaser_geometry(360)]
    [-90.0, 0.5]
    """
    half_pi = math.pi / 2
    if n in (180, 181):
        return -half_pi, math.pi / 180
    if n in (360, 361):
        return -half_pi, math.pi / 360
    if n in (400, 401):
        return -math.radians(50.0), math.pi / 720
    if resolution_deg is not None and 0 < resolution_deg * (n - 1) <= 360:
        inc = math.radians(resolution_deg)
        return -0.5 * inc * (n - 1), inc
    return -half_pi, math.pi / max(n - 1, 1)


def _param_float(params: dict[str, str], name: str) -> float | None:
    try:
        value = float(params[name])
    except (KeyError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _range_hint(params: dict[str, str]) -> float | None:
    """The log's configured front-laser maximum, m (a hint for the no-return code)."""
    for name in MAX_RANGE_PARAMS:
        value = _param_float(params, name)
        if value is not None and value > 0:
            return value
    return None


class _Clock:
    """Which stamp field the log uses, or synthetic line-number stamps (line order).

    A field counts as a clock when at least half of the records carry a finite, positive stamp
    in it, and it has at least :data:`MIN_DISTINCT_STAMP_FRACTION` as many distinct values as
    records. The Freiburg campus log has zeros in every FLASER (no clock); the MIT CSAIL log
    prints ``1.13486e+09`` (six digits: a 10,000 s step) so 406 scans share 2 stamps, coarser
    than the scan period (no clock either). Without a clock, only the line order is meaningful:
    the stamps are the line numbers (ns), no record is dropped as a duplicate, and the fact is
    recorded as an issue and a warning.
    """

    def __init__(self, acc: _Acc, path: Path, issues: Issues) -> None:
        stamps = [s.stamps for k in LASER_TYPES for s in acc.scans[k]]
        stamps += [o[1] for o in acc.odom]
        arr = np.array(stamps, dtype=np.float64).reshape(-1, 2)
        n = arr.shape[0]
        frac = (np.isfinite(arr) & (arr > 0)).mean(axis=0) if n else np.zeros(2)
        self.column = 0 if frac[0] >= 0.5 else 1 if frac[1] >= 0.5 else -1
        self.reason = ""
        if self.column < 0:
            zeros = int(np.count_nonzero(arr[:, 0] == 0)) if n else 0
            self.reason = f"{zeros} of {n} time stamps are zero"
        else:
            distinct = self._distinct_scan_stamps(acc)
            records = sum(len(acc.scans[k]) for k in LASER_TYPES)
            if records >= 2 and distinct < MIN_DISTINCT_STAMP_FRACTION * records:
                self.reason = (
                    f"{records} scans share {distinct} distinct time stamps (a clock coarser "
                    "than the scan period, or a constant)"
                )
                self.column = -1
        self.synthetic = self.column < 0
        self.ignored = int(np.count_nonzero(arr[:, 0] != 0)) if self.synthetic else 0
        if self.synthetic and n:
            note = (
                f"no usable clock ({self.reason}); using line order: placeholder stamps (line "
                "number in ns), flagged synthetic (stamps_synthetic=True), no scan dropped"
            )
            issues.note("clock", note)
            warnings.warn(f"{path}: {note}", stacklevel=4)

    def _distinct_scan_stamps(self, acc: _Acc) -> int:
        values = {s.stamps[self.column] for k in LASER_TYPES for s in acc.scans[k]}
        return len(values)

    @property
    def name(self) -> str:
        """The stamp source, for metadata."""
        return ("timestamp", "logger_timestamp", "synthetic (line number as ns)")[self.column]

    def times(
        self, linenos: list[int], stamps: list[tuple[float, float]], issues: Issues, stream: str
    ) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.int64]]:
        """(keep mask, t_ns) of one stream; real clocks drop zero, duplicate or unsorted rows."""
        lines = np.array(linenos, dtype=np.int64)
        if self.synthetic:
            return np.ones(lines.shape[0], dtype=bool), lines
        raw = np.array([s[self.column] for s in stamps], dtype=np.float64)
        ok = np.isfinite(raw) & (raw > 0) & (np.abs(raw) < 9e9)
        for i in np.flatnonzero(~ok).tolist():
            issues.add(f"line {linenos[i]}", f"{stream} time stamp {raw[i]!r} is unusable", "stamp")
        t = np.zeros(raw.shape[0], dtype=np.int64)
        t[ok] = seconds_to_ns(raw[ok])
        idx = np.flatnonzero(ok)
        keep = np.zeros(raw.shape[0], dtype=bool)
        keep[idx] = drop_unsorted(t[idx], [f"line {linenos[i]}" for i in idx], issues, stream)
        return keep, t


def _pick_laser(acc: _Acc, laser: str | None, issues: Issues) -> str | None:
    if laser is not None and laser not in LASER_TYPES:
        raise LogError(f"{issues.source}: laser must be one of {LASER_TYPES}, got {laser!r}")
    counts = {k: len(v) for k, v in acc.scans.items()}
    chosen = laser or max(LASER_TYPES, key=lambda k: counts[k])
    if counts[chosen] == 0:
        return None
    for k in LASER_TYPES:
        if k != chosen and counts[k]:
            issues.skip(k, counts[k])
    return chosen


def _build_scans(
    recs: list[_Scan],
    clock: _Clock,
    issues: Issues,
    params: dict[str, str],
    max_range_m: float | None,
    range_min: float,
) -> tuple[LaserScans, PlanarPoses, npt.NDArray[np.float64], dict[str, Any]] | None:
    shapes = Counter((r.geometry, r.ranges.shape[0]) for r in recs)
    geom, n_beams = shapes.most_common(1)[0][0]
    same = [r for r in recs if (r.geometry, r.ranges.shape[0]) == (geom, n_beams)]
    for r in recs:
        if (r.geometry, r.ranges.shape[0]) != (geom, n_beams):
            issues.add(f"line {r.lineno}", "beam geometry differs from most scans'", "geometry")
    good = [r for r in same if np.all(np.isfinite(r.laser_pose))]
    for r in same:
        if not np.all(np.isfinite(r.laser_pose)):
            issues.add(f"line {r.lineno}", "scan pose is not finite", "bad_value")
    keep, t_ns = clock.times([r.lineno for r in good], [r.stamps for r in good], issues, "scan")
    good = [r for r, k in zip(good, keep.tolist(), strict=True) if k]
    if not good:
        return None
    raw = np.stack([r.ranges for r in good])
    own_max = None if math.isnan(geom[2]) else geom[2]  # ROBOTLASER1 carries its maximum
    code = detect_no_return(raw, hint_m=own_max or _range_hint(params), override_m=max_range_m)
    valid, counts, lines = reading_fates(raw, range_min, code.threshold_m, code)
    rmax = code.threshold_m
    ranges = np.where(valid, raw, rmax)
    if math.isnan(geom[0]):  # FLASER: CARMEN's geometry for the beam count
        start, inc = flaser_geometry(n_beams, _param_float(params, "laser_front_laser_resolution"))
    else:
        start, inc = geom[0], geom[1]
    angles = start + np.arange(n_beams, dtype=np.float64) * inc
    t = t_ns[keep]
    scans = LaserScans(t, ranges, valid, angles, float(range_min), float(rmax))
    lp = np.stack([r.laser_pose for r in good])
    poses = PlanarPoses(t, lp[:, :2].copy(), lp[:, 2].copy())
    readings = _readings_meta(code, counts, lines)
    return scans, poses, np.stack([r.robot_pose for r in good]), readings


def _readings_meta(code: NoReturnCode, counts: dict[str, int], lines: list[str]) -> dict[str, Any]:
    """``metadata["readings"]``: the no-return rule and every reading's fate by reason."""
    return {
        "no_return_threshold_m": code.threshold_m,
        "no_return_code_m": None if math.isnan(code.code_m) else code.code_m,
        "no_return_codes_m": list(code.codes_m),
        "no_return_source": code.source,
        "no_return_rule": code.describe(),
        "counts": counts,
        "lines": lines,
    }


def _build_odom(acc: _Acc, clock: _Clock, issues: Issues) -> Odometry | None:
    recs = [o for o in acc.odom if np.all(np.isfinite(o[2]))]
    for o in acc.odom:
        if not np.all(np.isfinite(o[2])):
            issues.add(f"line {o[0]}", "ODOM value is not finite", "bad_value")
    keep, t_ns = clock.times([o[0] for o in recs], [o[1] for o in recs], issues, "odom")
    if not keep.any():
        return None
    v = np.stack([o[2] for o, k in zip(recs, keep.tolist(), strict=True) if k])
    return Odometry(t_ns[keep], v[:, :2].copy(), v[:, 2].copy(), v[:, 3].copy(), -v[:, 4])


def read_carmen(
    path: str | Path,
    *,
    max_range_m: float | None = None,
    range_min_m: float = 0.0,
    laser: str | None = None,
    strict: bool = False,
) -> SensorLog:
    """Read a CARMEN log (``.log``, ``.clf``, optionally gzip-compressed).

    Args:
        path: the log file.
        max_range_m: no-return threshold, m: readings at or above it are no return. Default:
            learnt from the readings (a value recurring as the per-scan maximum, see
            :mod:`._no_return`); the configured maximum (``PARAM robot_front_laser_max``, or a
            ROBOTLASER1's own) is used only when the readings show no code.
        range_min_m: readings below this (m) are invalid; zero and negative never are valid.
        laser: ``"FLASER"`` or ``"ROBOTLASER1"``; default the type with more messages.
        strict: raise :class:`LogError` at the first bad line instead of skipping it.

    Returns:
        A :class:`SensorLog` with ``scans`` + ``poses`` (laser pose, map frame) and ``odometry``.

    Raises:
        LogError: unreadable file, or no usable scan or odometry at all.
    """
    path = Path(path)
    issues = Issues(str(path), strict=strict)
    acc = _scan_file(path, issues)
    clock = _Clock(acc, path, issues)
    chosen = _pick_laser(acc, laser, issues)
    built = None
    if chosen is not None:
        built = _build_scans(acc.scans[chosen], clock, issues, acc.params, max_range_m, range_min_m)
    odometry = _build_odom(acc, clock, issues) if acc.odom else None
    if built is None and odometry is None:
        raise issues.fail("no usable FLASER, ROBOTLASER1 or ODOM message")
    meta = _metadata(acc, chosen, clock)
    if built is not None:
        meta["scan_robot_pose"] = built[2]
        meta["readings"] = built[3]
        meta["no_return_threshold_m"] = built[3]["no_return_threshold_m"]
    return SensorLog(
        source=str(path),
        format="carmen",
        scans=built[0] if built else None,
        poses=built[1] if built else None,
        odometry=odometry,
        issues=issues.issues(),
        skipped=issues.counts(),
        stamps_synthetic=clock.synthetic,
        metadata=meta,
    )


def _metadata(acc: _Acc, chosen: str | None, clock: _Clock) -> dict[str, Any]:
    p = acc.params
    sensor = p.get("laser_front_laser_type") if chosen == "FLASER" else acc.laser_type
    return {
        "params": dict(p),
        "laser_message": chosen,
        "sensor": sensor,
        "laser_offset_m": _param_float(p, "robot_frontlaser_offset"),
        "laser_max_param_m": _range_hint(p),
        "pose_is_laser_pose": True,
        "pose_frame": "log map frame: x, y m; theta rad CCW from +x (not geo-referenced)",
        "clock": clock.name,
        "clock_problem": clock.reason or None,
        "ignored_nonzero_stamps": clock.ignored,
        "hosts": sorted(acc.hosts),
    }
