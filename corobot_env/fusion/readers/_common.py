"""Shared machinery of the log readers: issue collection, robust line input, time-order checks.

Every reader follows one policy (``docs/fusion-readers.md``): a bad record is recorded as a
:class:`~corobot_env.fusion.types.LogIssue` naming the file and line (or topic and message) and
skipped; good records around it are kept; :class:`~corobot_env.fusion.errors.LogError` is raised
only when nothing usable remains (or at the first issue when ``strict=True``).
"""

from __future__ import annotations

import bisect
import gzip
import zlib
from collections import Counter
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from corobot_env.fusion.errors import LogError
from corobot_env.fusion.types import LogIssue

#: At most this many issues are listed one by one; the rest are only counted.
MAX_LISTED_ISSUES = 1000

GZIP_MAGIC = b"\x1f\x8b"


class Issues:
    """Collector of the issues and skip counts of one log.

    Args:
        source: the file (or folder) name used in every message.
        strict: raise :class:`LogError` at the first issue instead of recording it.
    """

    def __init__(self, source: str, *, strict: bool = False) -> None:
        self.source = source
        self.strict = strict
        self.listed: list[LogIssue] = []
        self.skipped: Counter[str] = Counter()
        self.unlisted = 0

    def add(self, location: str, problem: str, kind: str = "bad_record") -> None:
        """Record one bad record at ``location`` (e.g. ``"line 12"``), counted under ``kind``."""
        self.skipped[kind] += 1
        if self.strict:
            raise LogError(f"{self.source}: {location}: {problem}")
        if len(self.listed) < MAX_LISTED_ISSUES:
            self.listed.append(LogIssue(self.source, location, problem))
        else:
            self.unlisted += 1

    def note(self, location: str, problem: str) -> None:
        """List a fact about the whole log (e.g. its clock) that drops no record."""
        if len(self.listed) < MAX_LISTED_ISSUES:
            self.listed.append(LogIssue(self.source, location, problem))
        else:
            self.unlisted += 1

    def skip(self, kind: str, n: int = 1) -> None:
        """Count ``n`` records that were skipped on purpose (unknown types, no-fix epochs)."""
        self.skipped[kind] += n

    def fail(self, problem: str, location: str | None = None) -> LogError:
        """A :class:`LogError` for this source, naming the first recorded issues as context."""
        where = f"{self.source}: {location}: " if location else f"{self.source}: "
        msg = where + problem
        if self.listed:
            firsts = "; ".join(f"{i.location}: {i.problem}" for i in self.listed[:3])
            msg += f" (first issues: {firsts})"
        return LogError(msg)

    def issues(self) -> tuple[LogIssue, ...]:
        """The listed issues, plus one summary entry for those not listed."""
        out = list(self.listed)
        if self.unlisted:
            out.append(LogIssue(self.source, "-", f"{self.unlisted} more issues not listed"))
        return tuple(out)

    def counts(self) -> dict[str, int]:
        """Skip counts by kind, as a plain dict."""
        return dict(self.skipped)


def check_file(path: Path) -> None:
    """Raise :class:`LogError` unless ``path`` is an existing, readable, non-empty file."""
    if not path.exists():
        raise LogError(f"{path}: no such file")
    if not path.is_file():
        raise LogError(f"{path}: not a file")
    if path.stat().st_size == 0:
        raise LogError(f"{path}: empty file")


def is_gzip(path: Path) -> bool:
    """True if the file starts with the gzip magic bytes."""
    try:
        with path.open("rb") as fh:
            return fh.read(2) == GZIP_MAGIC
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc}") from exc


def read_lines(path: Path, issues: Issues) -> Iterator[tuple[int, str]]:
    """Yield ``(line_number, text)`` of a text file (gzip-compressed or not), 1-based.

    Bytes that are not UTF-8 are replaced (so such lines fail to parse, as they should). A
    truncated or corrupt gzip stream ends the iteration with an issue; the lines read before
    it are kept. A last line without a line end is a record cut mid-write (a killed logger, a
    full disk): it is dropped with a ``truncated`` issue rather than read as a shorter value
    (``5.5`` cut to ``5``).
    """
    check_file(path)
    lineno = 0
    try:
        opener = gzip.open if is_gzip(path) else open
        with opener(path, "rt", encoding="utf-8", errors="replace") as fh:
            for lineno, text in enumerate(fh, start=1):
                if not text.endswith(("\n", "\r")):
                    issues.add(f"line {lineno}", "last line has no line end (cut?)", "truncated")
                    return
                yield lineno, text
    except (EOFError, gzip.BadGzipFile, zlib.error) as exc:
        issues.add(f"line {lineno + 1}", f"file truncated or corrupt ({exc})", "truncated")
    except OSError as exc:
        raise LogError(f"{path}: cannot read after line {lineno}: {exc}") from exc


def increasing_subset(t_ns: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """Mask of a longest strictly increasing subsequence of ``t_ns``.

    The rows outside it are the fewest that must go to leave the stamps strictly increasing: a
    single row stamped too late, or too early, costs only that row. Among equally long choices
    the earlier rows win: of two equal stamps the second goes, and a row that steps back
    goes rather than the one before it.
    """
    t = np.asarray(t_ns, dtype=np.int64)
    n = t.shape[0]
    if n < 2 or bool(np.all(np.diff(t) > 0)):
        return np.ones(n, dtype=bool)
    # Patience sorting on the reversed, negated stamps keeps, on ties, the row seen last there,
    # i.e. the earliest row of the file.
    rev = (-t[::-1]).tolist()
    tails: list[int] = []  # smallest last value of a chain of each length
    tail_idx: list[int] = []
    parent = np.full(n, -1, dtype=np.int64)
    for i, ti in enumerate(rev):
        k = bisect.bisect_left(tails, ti)
        if k > 0:
            parent[i] = tail_idx[k - 1]
        if k == len(tails):
            tails.append(ti)
            tail_idx.append(i)
        else:
            tails[k] = ti
            tail_idx[k] = i
    keep = np.zeros(n, dtype=bool)
    j = tail_idx[-1]
    while j >= 0:
        keep[j] = True
        j = int(parent[j])
    return keep[::-1].copy()


def drop_unsorted(
    t_ns: npt.NDArray[np.int64], locations: Sequence[str], issues: Issues, stream: str
) -> npt.NDArray[np.bool_]:
    """Keep-mask of rows in time order; each dropped row becomes an issue at its location.

    Used only for logs with real clocks: a duplicate or backwards stamp is a bad row.
    """
    keep = increasing_subset(t_ns)
    for i in np.flatnonzero(~keep).tolist():
        issues.add(
            locations[i],
            f"{stream} time stamp {int(t_ns[i])} ns is duplicate or out of order",
            "unsorted_stamp",
        )
    return keep
