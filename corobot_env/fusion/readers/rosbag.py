"""ROS 1 and ROS 2 bag reader through ``rosbags`` (``AnyReader`` reads both).

Streams and the message types they come from: ``gps`` ← ``sensor_msgs/NavSatFix``, ``imu`` ←
``sensor_msgs/Imu``, ``scan`` ← ``sensor_msgs/LaserScan``, ``odom`` ← ``nav_msgs/Odometry``.
Topics default to the topic of each type with the most messages; ``topics={"gps": "/fix"}``
picks one (``None`` leaves a stream out). Time stamps are the header stamps (int ns), not the
receive times; a topic whose header stamps are all zero falls back to receive times, with a
warning. Orientation is converted ENU/FLU → NED/FRD; the IMU's mounting rotation is the
rig's job and is not applied here (its ``frame_id`` is kept in ``metadata["frame_ids"]``).
A ROS 2 bag that was never closed (no ``metadata.yaml``, an MCAP file without its summary or
cut anywhere) is read up to its last committed record (:mod:`.bag_salvage`), with a warning
and a ``truncated`` issue saying what was read and what was lost.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.fusion.errors import LogError
from corobot_env.fusion.readers import _rosmsgs as rm
from corobot_env.fusion.readers._common import Issues, drop_unsorted
from corobot_env.fusion.readers._no_return import reading_fates
from corobot_env.fusion.readers.bag_salvage import SalvagedBag, open_salvaged, storage_file
from corobot_env.fusion.types import SensorLog

_ROWS: dict[str, Callable[[Any], tuple[float, ...] | None]] = {
    "gps": rm.gps_row,
    "imu": rm.imu_row,
    "odom": rm.odom_row,
}
_NO_DATA_KIND = {"gps": "no_fix", "imu": "no_orientation"}


@dataclass
class _Acc:
    """Rows of one stream as they are read."""

    topic: str
    t: list[int] = field(default_factory=list)
    recv: list[int] = field(default_factory=list)
    where: list[str] = field(default_factory=list)
    rows: list[Any] = field(default_factory=list)
    geometry: list[tuple[float, float, int, float, float]] = field(default_factory=list)
    frame_id: str | None = None
    child_frame_id: str | None = None
    count: int = 0


def _bag_paths(path: Path) -> list[Path]:
    if not path.exists():
        raise LogError(f"{path}: no such file or folder")
    if path.is_file() and path.stat().st_size == 0:
        raise LogError(f"{path}: empty file")
    return [path]


def _open(path: Path) -> Any:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise LogError(
            f"{path}: reading ROS bags needs rosbags, the 'logs' extra: "
            "pip install 'corobot-env[logs]'"
        ) from exc

    paths = _bag_paths(path)
    try:
        reader = AnyReader(paths, default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    except Exception as exc:  # rosbags raises many types for damaged files
        storage = storage_file(path)
        if storage is not None:  # an unclosed or cut ROS 2 bag: read its committed part
            salvaged = open_salvaged(storage)
            warnings.warn(salvaged.loss, stacklevel=3)
            return salvaged
        raise LogError(
            f"{path}: cannot open the bag, truncated or corrupt ({exc}); a truncated ROS 1 bag "
            "may be recovered with `rosbag reindex`"
        ) from exc
    return reader


def _msgcount(conn: Any) -> int:
    """A connection's message count as the bag's metadata states it (0 when not a count).

    Only used to rank topics of one type; a ``metadata.yaml`` with ``message_count: lots`` or
    ``1e3`` must not end the read.
    """
    value = getattr(conn, "msgcount", 0)
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        return 0
    try:
        count = int(value)
    except (TypeError, ValueError, OverflowError):
        return 0
    return max(count, 0)


def _choose_topics(
    reader: Any, topics: Mapping[str, str | None] | None, source: str
) -> tuple[dict[str, str], dict[str, list[str]]]:
    """Stream → topic, and the other topics of each stream's type that were not used."""
    conns = list(reader.connections)
    count: dict[str, int] = {}
    types: dict[str, str] = {}
    for c in conns:
        count[c.topic] = count.get(c.topic, 0) + _msgcount(c)
        types[c.topic] = c.msgtype
    present = ", ".join(f"{t} ({types[t]})" for t in sorted(types)) or "none"
    asked = dict(topics or {})
    unknown = set(asked) - set(rm.STREAM_TYPES)
    if unknown:
        raise LogError(
            f"{source}: unknown stream(s) {sorted(unknown)} in topics=; streams are "
            f"{sorted(rm.STREAM_TYPES)}"
        )
    chosen: dict[str, str] = {}
    others: dict[str, list[str]] = {}
    for stream, msgtype in rm.STREAM_TYPES.items():
        cands = sorted((t for t in types if types[t] == msgtype), key=lambda t: -count[t])
        if stream in asked:
            topic = asked[stream]
            if topic is None:
                continue
            if topic not in types:
                raise LogError(f"{source}: topic {topic!r} not in the bag; topics: {present}")
            if types[topic] != msgtype:
                raise LogError(f"{source}: topic {topic!r} is {types[topic]}, not {msgtype}")
            chosen[stream] = topic
        elif cands:
            chosen[stream] = cands[0]
        others[stream] = [t for t in cands if t != chosen.get(stream)]
    if not chosen:
        raise LogError(
            f"{source}: no NavSatFix, Imu, LaserScan or Odometry topic; topics: {present}"
        )
    return chosen, {k: v for k, v in others.items() if v}


def _add(acc: _Acc, stream: str, msg: Any, recv_ns: int, issues: Issues) -> None:
    where = f"message {acc.count} on {acc.topic}"
    if acc.frame_id is None:
        acc.frame_id = str(msg.header.frame_id)
        acc.child_frame_id = str(getattr(msg, "child_frame_id", "")) or None
    if stream == "scan":
        geometry = rm.scan_geometry(msg)
        row: Any = np.asarray(msg.ranges, dtype=np.float64)
        acc.geometry.append(geometry)
    else:
        row = _ROWS[stream](msg)
        if row is None:
            issues.skip(_NO_DATA_KIND.get(stream, "no_data"))
            return
    acc.t.append(rm.header_stamp_ns(msg))
    acc.recv.append(recv_ns)
    acc.where.append(where)
    acc.rows.append(row)


def _read_all(reader: Any, chosen: dict[str, str], issues: Issues) -> dict[str, _Acc]:
    accs = {s: _Acc(t) for s, t in chosen.items()}
    by_topic = {t: s for s, t in chosen.items()}
    conns = [c for c in reader.connections if c.topic in by_topic]
    done = 0
    try:
        for conn, recv_ns, raw in reader.messages(connections=conns):
            stream = by_topic[conn.topic]
            acc = accs[stream]
            try:
                _add(acc, stream, reader.deserialize(raw, conn.msgtype), int(recv_ns), issues)
            except LogError:
                raise
            except Exception as exc:  # a message that does not deserialise or convert
                issues.add(f"message {acc.count} on {acc.topic}", f"unusable message: {exc}"[:200])
            acc.count += 1
            done += 1
    except LogError:
        raise
    except Exception as exc:
        issues.add(f"after message {done}", f"bag truncated or corrupt ({exc})"[:200], "truncated")
    return accs


def _times(acc: _Acc, stream: str, issues: Issues, meta: dict[str, Any]) -> np.ndarray:
    """Keep-mask of rows with usable, strictly increasing stamps (header, else receive time)."""
    t = np.array(acc.t, dtype=np.int64)
    meta["stamp_source"][stream] = "header"
    if t.size and not t.any():
        warnings.warn(
            f"{issues.source}: {acc.topic} has all-zero header stamps; using receive times",
            stacklevel=5,
        )
        t = np.array(acc.recv, dtype=np.int64)
        meta["stamp_source"][stream] = "receive time"
    ok = t > 0
    for i in np.flatnonzero(~ok).tolist():
        issues.add(acc.where[i], f"{stream} header stamp is zero or negative", "stamp")
    keep = np.zeros(t.shape[0], dtype=bool)
    idx = np.flatnonzero(ok)
    keep[idx] = drop_unsorted(t[idx], [acc.where[i] for i in idx], issues, stream)
    acc.t = t.tolist()
    return keep


def _scan_stream(acc: _Acc, keep: np.ndarray, issues: Issues, meta: dict[str, Any]) -> Any:
    if not keep.any():
        return None
    geoms = [g for g, k in zip(acc.geometry, keep.tolist(), strict=True) if k]
    common = max(set(geoms), key=geoms.count)
    for i in np.flatnonzero(keep).tolist():
        if acc.geometry[i] != common:
            keep[i] = False
            issues.add(acc.where[i], "scan geometry differs from most scans'", "geometry")
    t = np.array(acc.t, dtype=np.int64)[keep]
    ranges = [r for r, k in zip(acc.rows, keep.tolist(), strict=True) if k]
    meta["readings"] = scan_readings(np.stack(ranges).astype(np.float64), common[3], common[4])
    return rm.scan_stream(t, ranges, common)


def scan_readings(raw: np.ndarray, range_min: float, range_max: float) -> dict[str, Any]:
    """``metadata["readings"]`` of (S, B) LaserScan ranges (m), counted by reason.

    The message's ``range_max`` is the no-return threshold; NaN and ±inf (REP 117: no return)
    and readings outside [``range_min``, ``range_max``) are not returns.
    """
    _, counts, lines = reading_fates(raw, range_min, range_max)
    return {
        "no_return_threshold_m": float(range_max),
        "no_return_source": "range_max",
        "no_return_rule": f"readings at or above the scans' range_max {range_max:g} m, NaN or "
        "infinite are no return",
        "counts": counts,
        "lines": lines,
    }


_BUILD = {"gps": rm.gps_stream, "imu": rm.imu_stream, "odom": rm.odom_stream}


def _build(accs: dict[str, _Acc], issues: Issues, meta: dict[str, Any]) -> dict[str, Any]:
    streams: dict[str, Any] = {}
    for stream, acc in accs.items():
        keep = _times(acc, stream, issues, meta)
        meta["frame_ids"][stream] = acc.frame_id
        if stream == "odom":
            meta["odom_child_frame_id"] = acc.child_frame_id
        if stream == "scan":
            streams[stream] = _scan_stream(acc, keep, issues, meta)
        elif keep.any():
            rows = np.array([r for r, k in zip(acc.rows, keep.tolist(), strict=True) if k])
            t = np.array(acc.t, dtype=np.int64)[keep]
            streams[stream] = _BUILD[stream](t, rows.astype(np.float64))
            if stream == "gps":
                meta["gps_status"] = rows[:, 4].astype(np.int64)
    return streams


def read_rosbag(
    path: str | Path,
    *,
    topics: Mapping[str, str | None] | None = None,
    strict: bool = False,
) -> SensorLog:
    """Read a ROS 1 bag (``.bag``) or a ROS 2 bag (folder, ``.db3`` or ``.mcap``).

    Args:
        path: the bag file or ROS 2 bag folder.
        topics: stream (``gps``, ``imu``, ``scan``, ``odom``) → topic; ``None`` skips a stream.
            Streams not named use the topic of their message type with the most messages.
        strict: raise :class:`LogError` at the first unusable message.

    Returns:
        A :class:`SensorLog` with ``gps``, ``attitude`` (IMU frame in NED, FRD rates),
        ``scans`` and ``odometry`` as present; ``metadata`` names topics and frame ids.

    Raises:
        LogError: the bag cannot be opened (truncated, corrupt), a requested topic is missing
            (the message lists the topics present), or no usable message was read.
    """
    path = Path(path)
    issues = Issues(str(path), strict=strict)
    reader = _open(path)
    if isinstance(reader, SalvagedBag):
        issues.add("end of bag", reader.loss.split(": ", 1)[-1], "truncated")
    try:
        chosen, others = _choose_topics(reader, topics, str(path))
        accs = _read_all(reader, chosen, issues)
    finally:
        reader.close()
    meta: dict[str, Any] = {
        "topics": chosen,
        "other_topics": others,
        "frame_ids": {},
        "stamp_source": {},
    }
    streams = _build(accs, issues, meta)
    if not any(v is not None for v in streams.values()):
        raise issues.fail(f"no usable message on {', '.join(chosen.values())}")
    meta["imu_frame_id"] = meta["frame_ids"].get("imu")
    return SensorLog(
        source=str(path),
        format="rosbag",
        gps=streams.get("gps"),
        attitude=streams.get("imu"),
        scans=streams.get("scan"),
        odometry=streams.get("odom"),
        issues=issues.issues(),
        skipped=issues.counts(),
        metadata=meta,
    )
