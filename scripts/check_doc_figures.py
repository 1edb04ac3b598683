"""List the measured figures in README.md and docs/*.md that have no command beside them.

Usage::

    python scripts/check_doc_figures.py [FILE ...]      # default: README.md docs/*.md

A *measured figure* is a number read as an outcome: a load average, a time or rate with its
unit (``12.3 s``, ``45 ms``, ``1,353 env steps/s``), a success count (``8/10``) or a share in
per cent, in a sentence (or a table column) that also says it was measured (``measured``,
``load``, ``wall``, ``took``, ``success`` ...). Settings are not outcomes, by rule: a figure
right after ``before``, ``within``, ``every``, ``up to``, ``for``, ``than``, ``=``, ``≥`` ...
(``before 100 s``, ``3000 = 300 s``), right before ``moving``, ``window``, ``budget``,
``goal`` ... (``a 30 s moving average``), a product of sizes (``7 × 21``) or a speed-up
setting (``at 3×``). A figure is *traced* when its block, or a block above it in its section,
or the section heading names a command (a backticked ``corobot …``, ``python …``,
``bash …``, ``pytest …`` or a shipped script ``benchmarks/….py`` / ``scripts/….py``) or
points at ``benchmarks/RESULTS.md`` (whose every section names the command that wrote it).
Everything else is printed as ``FILE:LINE: figure: text``; the exit status is 1 when anything
is printed.

This is a reviewer's aid, not a proof: that the named command's output contains the figure is
for the reader to check (rerun it), and a measured figure phrased without any outcome word is
missed. Read what it prints.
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
    r"\b(measured|measures|load|wall|took|takes|success|succeeds|solves|fails|collisions|"
    r"timeouts|throughput|speed-?up|faster|slower|median|mean|p95|SPL|CPU)\b",
    re.IGNORECASE,
)
_COMMAND = re.compile(
    r"`[^`]*\b(corobot|python|python3|bash|pytest|\.venv/bin/\w+)\s[^`]*`|RESULTS\.md"
    r"|`(?:benchmarks|scripts)/[\w/.-]+\.(?:py|sh)\b[^`]*`"
)
# Where a sentence (or a table cell) ends: . ; : ! ? before white space, or a cell's bar.
_SENTENCE_END = re.compile(r"[.;:!?](?=\s|$)|\|")
# A figure right after these words (or after "=", or a "N ×" product) states a setting,
# threshold or conversion, not an outcome: "before 100 s", "every 1 s", "3000 = 300 s", "7 × 21".
_SETTING_BEFORE = re.compile(
    r"(?:\b(?:before|within|after|every|up\s+to|at\s+most|at\s+least|over|for|limit|default|"
    r"period|timeout|lookahead|under|below|above|beyond|than)|[=≥≤<>≲])\s*~?$",
    re.IGNORECASE,
)
# ... and so does one right before these words: "a 30 s moving average", "the 1 ms budget".
_SETTING_AFTER = re.compile(
    r"^\s*(?:moving|window|baseline|limit|period|timeout|budget|goal|cap|horizon)\b",
    re.IGNORECASE,
)
# A speed-up factor after "at" ("at 3×") is a setting too.
_FACTOR_SETTING = re.compile(r"\bat\s*$", re.IGNORECASE)
_PRODUCT = re.compile(r"^\s?\d")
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
    """Every measured figure in ``path`` with no command in its block or above it in its section."""
    found: list[Untraced] = []
    heading, section = "", ""
    for block in blocks(path.read_text(encoding="utf-8")):
        if block.heading != heading:
            heading, section = block.heading, ""
        section += "\n" + block.text
        context = "\n".join((block.heading, section))
        if not _OUTCOME.search(block.text) or _COMMAND.search(context):
            continue
        for match in _FIGURE.finditer(block.text):
            figure = match.group(1)
            if _NOT_A_RESULT.match(figure.replace(" ", "")) or not _is_outcome(block, match):
                continue
            line = block.line + block.text.count("\n", 0, match.start())
            snippet = block.text.splitlines()[line - block.line].strip()
            found.append(Untraced(path, line, figure, snippet))
    return found


def _sentence(text: str, start: int, end: int) -> str:
    """The sentence (or table cell) of ``text`` that holds ``text[start:end]``."""
    left = max((m.end() for m in _SENTENCE_END.finditer(text, 0, start)), default=0)
    right = _SENTENCE_END.search(text, end)
    return text[left : right.start() if right else len(text)]


def _column_header(block: Block, start: int) -> str:
    """For a table, the header cell above the cell at ``start`` (else "")."""
    if not _is_table(block.text.splitlines()):
        return ""
    line_start = block.text.rfind("\n", 0, start) + 1
    column = block.text.count("|", line_start, start)
    cells = block.text.splitlines()[0].split("|")
    return cells[column] if column < len(cells) else ""


def _is_outcome(block: Block, match: re.Match[str]) -> bool:
    """Whether the figure at ``match`` reads as an outcome rather than a setting.

    An outcome has an outcome word in its sentence (or its table column's header) and is no
    threshold, conversion or product of sizes (see ``_SETTING_BEFORE`` and ``_SETTING_AFTER``).
    """
    text, figure = block.text, match.group(1)
    if figure.startswith("load"):
        return True
    sentence = _sentence(text, match.start(), match.end())
    if not (_OUTCOME.search(sentence) or _OUTCOME.search(_column_header(block, match.start()))):
        return False
    if _SETTING_BEFORE.search(text[: match.start()]) or _SETTING_AFTER.match(text[match.end() :]):
        return False
    if figure.rstrip().endswith(("×", "x")):
        before, after = text[: match.start()], text[match.end() :]
        return not (_PRODUCT.match(after) or _FACTOR_SETTING.search(before))
    return True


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
