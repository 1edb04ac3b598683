"""List the measured figures in README.md and docs/*.md that have no command beside them.

Usage::

    python scripts/check_doc_figures.py [FILE ...]      # default: README.md docs/*.md

A *measured figure* is a number read as an outcome: a load average, a time or rate with its
unit (``12.3 s``, ``45 ms``, ``1,353 env steps/s``), a success count (``8/10``) or a share in
per cent, in a block (a paragraph, a list item or a table) that also says it was measured
(``measured``, ``load``, ``wall``, ``success``, ``took`` ...). A figure is *traced* when its
block, the block before it or the section heading it sits under names a command (a
backticked ``corobot …``, ``python …``, ``bash …`` or ``pytest …``) or points at
``benchmarks/RESULTS.md`` (whose every section names the command that wrote it). Everything
else is printed as ``FILE:LINE: figure: text``; the exit status is 1 when anything is printed.

This is a reviewer's aid, not a proof: a parameter quoted with its unit (a 0.25 s commit period)
sits in a block without outcome words and is not listed; a measured figure phrased without any
of them would be missed. Read what it prints.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_FIGURE = re.compile(
    r"(?<![\w.])("
    r"\d[\d,]*(?:\.\d+)?\s?(?:ms|s|min|h|µs|us|ns|steps/s|env steps/s|Hz|%|×|x)(?![\w/])"
    r"|\d+\s?/\s?\d+(?![\d.\w])"
    r"|load(?: average)? ~?\d+(?:\.\d+)?"
    r")"
)
_OUTCOME = re.compile(
    r"\b(measured|measures|load|wall|took|takes|success|succeeds|solves|fails|collisions?|"
    r"timeouts?|throughput|speed-?up|faster|slower|median|mean|p95|SPL|CPU)\b",
    re.IGNORECASE,
)
_COMMAND = re.compile(
    r"`[^`]*\b(corobot|python|python3|bash|pytest|\.venv/bin/\w+)\s[^`]*`|RESULTS\.md"
)
# Figures that are not outcomes even in an outcome block: dates, versions, thesis figures.
_NOT_A_RESULT = re.compile(r"^(?:\d{1,2}/\d{1,2}|24/7|1/\d)$")


@dataclass(frozen=True)
class Block:
    """A paragraph, list item or table of a Markdown file: first line (1-based) and text."""

    line: int
    text: str
    heading: str


@dataclass(frozen=True)
class Untraced:
    """A measured figure with no command near it."""

    path: Path
    line: int
    figure: str
    text: str


def blocks(text: str) -> Iterator[Block]:
    """Split Markdown into blocks at blank lines, list items and headings; skip code fences."""
    heading = ""
    start, lines = 0, []
    in_code = False
    for n, raw in enumerate([*text.splitlines(), ""], start=1):
        line = raw.rstrip()
        if line.startswith("```"):
            in_code = not in_code
            if lines:
                yield Block(start, "\n".join(lines), heading)
            start, lines = 0, []
            continue
        if in_code:
            continue
        new_item = re.match(r"^\s*(?:[-*]|\d+\.)\s", line) is not None
        if not line or line.startswith("#") or (new_item and lines and not _is_table(lines)):
            if lines:
                yield Block(start, "\n".join(lines), heading)
            start, lines = 0, []
            if line.startswith("#"):
                heading = line
                continue
            if not line:
                continue
        if not lines:
            start = n
        lines.append(line)


def _is_table(lines: list[str]) -> bool:
    return lines[0].lstrip().startswith("|")


def untraced(path: Path) -> list[Untraced]:
    """Every measured figure in ``path`` whose block, previous block or heading names no command."""
    found: list[Untraced] = []
    previous = ""
    for block in blocks(path.read_text(encoding="utf-8")):
        context = "\n".join((block.heading, previous, block.text))
        previous = block.text
        if not _OUTCOME.search(block.text) or _COMMAND.search(context):
            continue
        for match in _FIGURE.finditer(block.text):
            figure = match.group(1)
            if _NOT_A_RESULT.match(figure.replace(" ", "")):
                continue
            line = block.line + block.text.count("\n", 0, match.start())
            snippet = block.text.splitlines()[line - block.line].strip()
            found.append(Untraced(path, line, figure, snippet))
    return found


def default_files() -> list[Path]:
    """README.md and every docs/*.md."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def main(argv: list[str]) -> int:
    """Print the untraced figures of ``argv`` (or the default files); 1 if there are any."""
    paths = [Path(a) for a in argv] or default_files()
    missing = [p for p in paths if not p.is_file()]
    if missing:
        print(f"check_doc_figures: error: no such file: {missing[0]}", file=sys.stderr)
        return 2
    found = [u for p in paths for u in untraced(p)]
    for u in found:
        path = u.path.resolve()
        rel = path.relative_to(ROOT) if path.is_relative_to(ROOT) else u.path
        print(f"{rel}:{u.line}: {u.figure}: {u.text}")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
