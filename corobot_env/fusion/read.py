"""One entry point for every log format: :func:`read_log` detects the format and dispatches.

Formats and their conventions are described in ``docs/fusion-readers.md``.
"""

from __future__ import annotations

import importlib
import inspect
import re
import zlib
from pathlib import Path
from typing import Any

from corobot_env.core.errors import CorobotError
from corobot_env.fusion.errors import LogError
from corobot_env.fusion.readers._common import GZIP_MAGIC
from corobot_env.fusion.readers.bounds import enforce_bounds
from corobot_env.fusion.types import SensorLog

#: format → (module, reader function).
READERS: dict[str, tuple[str, str]] = {
    "carmen": ("corobot_env.fusion.readers.carmen", "read_carmen"),
    "nmea": ("corobot_env.fusion.readers.nmea", "read_nmea"),
    "rosbag": ("corobot_env.fusion.readers.rosbag", "read_rosbag"),
    "csv": ("corobot_env.fusion.readers.csv_log", "read_csv_log"),
}
FORMAT_ALIASES = {"clf": "carmen", "bag": "rosbag", "rosbag1": "rosbag", "rosbag2": "rosbag"}

_SUFFIX_FORMAT = {
    ".bag": "rosbag",
    ".db3": "rosbag",
    ".mcap": "rosbag",
    ".csv": "csv",
    ".nmea": "nmea",
    ".clf": "carmen",
}
_SNIFF_BYTES = 65536
_NMEA_LINE = re.compile(rb"^[$!][A-Z]{2}[A-Z0-9]{1,6},", re.MULTILINE)
_CARMEN_LINE = re.compile(
    rb"^(FLASER|ROBOTLASER1|ODOM|PARAM|RAWLASER[1-4]|TRUEPOS|NEFF|SYNC|RLASER)\s", re.MULTILINE
)


def read_log(path: str | Path, format: str | None = None, **options: Any) -> SensorLog:
    """Read a sensor log of any supported format into typed streams.

    Args:
        path: a log file or folder, a CSV log's common stem, or a shipped log name
            (``freiburg-campus``, ``bu353s4``, ``husky-test1``).
        format: ``carmen``, ``nmea``, ``rosbag`` or ``csv``; detected from the name and the
            content when None.
        **options: passed to the format's reader (e.g. ``topics=`` for bags, ``uere_m=`` for
            NMEA, ``max_range_m=`` for CARMEN, ``strict=True`` for any).

    Returns:
        The :class:`SensorLog`: stamps int64 ns sorted, SI units, radians, NED/FRD conventions,
        every value within physical bounds (:mod:`.readers.bounds`: a record outside them is
        dropped and counted under ``skipped["out_of_bounds"]``).

    Raises:
        LogError: the path does not exist, the format is unknown, an option is not the
            reader's, or the reader found nothing usable (the message names file and problem).

    >>> log = read_log("bu353s4")
    >>> log.format, log.streams(), log.skipped["PSRF156"]
    ('nmea', {'gps': 771}, 1)
    >>> print(log.issues[0])  # doctest: +ELLIPSIS
    /...bu353s4.log: line 298: fix time stamp 1419995319000000000 ns is duplicate or out of order
    """
    resolved, shipped_format = _resolve(path)
    fmt = _normalise(format) if format is not None else shipped_format or detect_format(resolved)
    module_name, func_name = READERS[fmt]
    reader = getattr(importlib.import_module(module_name), func_name)
    try:
        inspect.signature(reader).bind(resolved, **options)
    except TypeError as exc:
        raise LogError(f"{resolved}: bad option for the {fmt} reader: {exc}") from exc
    log: SensorLog = reader(resolved, **options)
    return enforce_bounds(log, strict=bool(options.get("strict", False)))


def _normalise(fmt: str) -> str:
    key = FORMAT_ALIASES.get(fmt.lower(), fmt.lower())
    if key not in READERS:
        raise LogError(f"unknown log format {fmt!r}; formats are {', '.join(sorted(READERS))}")
    return key


def _resolve(path: str | Path) -> tuple[Path, str | None]:
    """The file to read and, for a shipped log name, its format."""
    p = Path(path)
    if p.exists() or _csv_members(p):
        return p, None
    from corobot_env.data import SHIPPED_LOGS, shipped_log_path

    if isinstance(path, str) and path in SHIPPED_LOGS:
        try:
            return shipped_log_path(path), SHIPPED_LOGS[path][1]
        except CorobotError as exc:  # pragma: no cover - names come from the same table
            raise LogError(str(exc)) from exc
    raise LogError(f"{p}: no such file or folder (nor a shipped log: {', '.join(SHIPPED_LOGS)})")


def _csv_members(p: Path) -> dict[str, Path]:
    """CSV stream files of a folder or a common stem (``run1`` → ``run1_gps.csv`` …)."""
    from corobot_env.fusion.readers.csv_log import stream_files

    if p.is_file():
        return {}
    return stream_files(p)


def detect_format(path: Path) -> str:
    """Guess the format of ``path`` from its name, then from its first bytes.

    Raises:
        LogError: the format cannot be recognised.
    """
    if path.is_dir():
        if (
            (path / "metadata.yaml").is_file()
            or any(path.glob("*.db3"))
            or any(path.glob("*.mcap"))
        ):
            return "rosbag"
        if _csv_members(path):
            return "csv"
        raise LogError(f"{path}: folder is neither a ROS 2 bag nor a CSV log (gps.csv, …)")
    if not path.exists():
        return "csv"  # a common stem, found by _csv_members
    by_suffix = _SUFFIX_FORMAT.get(path.suffix.lower())
    return by_suffix or _sniff(path)


def _head(path: Path) -> bytes:
    """The first bytes of the file, decompressed if gzip (a truncated stream is fine here)."""
    try:
        with path.open("rb") as fh:
            head = fh.read(_SNIFF_BYTES)
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc}") from exc
    if head[:2] == GZIP_MAGIC:
        try:
            head = zlib.decompressobj(wbits=31).decompress(head, _SNIFF_BYTES)
        except zlib.error as exc:
            raise LogError(f"{path}: corrupt gzip data: {exc}") from exc
    return head


def _sniff(path: Path) -> str:
    head = _head(path)
    if not head:
        raise LogError(f"{path}: empty file")
    if head.startswith(b"#ROSBAG") or head.startswith(b"\x89MCAP") or head.startswith(b"SQLite"):
        return "rosbag"
    nmea = len(_NMEA_LINE.findall(head))
    carmen = len(_CARMEN_LINE.findall(head))
    if nmea or carmen:
        return "nmea" if nmea > carmen else "carmen"
    raise LogError(
        f"{path}: unknown log format (not a bag, CARMEN or NMEA log); pass format= one of "
        f"{', '.join(sorted(READERS))}"
    )
