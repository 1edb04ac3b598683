"""scripts/check_doc_figures.py: an outcome figure needs a command or RESULTS.md near it."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "check_doc_figures", ROOT / "scripts" / "check_doc_figures.py"
)
assert _spec is not None and _spec.loader is not None
check = importlib.util.module_from_spec(_spec)
sys.modules["check_doc_figures"] = check  # dataclasses look their module up by name
_spec.loader.exec_module(check)


def test_a_measured_figure_without_a_command_is_listed(tmp_path: Path) -> None:
    doc = tmp_path / "x.md"
    doc.write_text(
        "# Speed\n\nThe bench took 72 s at load 3.\n\n"
        "## Traced\n\n`python benchmarks/bench_env.py` measured 41.9 ms at load 1.5.\n\n"
        "The success rate is in `benchmarks/RESULTS.md` (8/10).\n\n"
        "## Parameters\n\nThe watchdog fires after 0.5 s.\n"
    )
    found = check.untraced(doc)
    assert [(u.line, u.figure) for u in found] == [(3, "72 s"), (3, "load 3")]
    assert check.main([str(doc)]) == 1


def test_code_blocks_are_not_read_as_prose(tmp_path: Path) -> None:
    doc = tmp_path / "y.md"
    doc.write_text("# Out\n\n```\nwall 12.5 s, success 3/4\n```\n")
    assert check.untraced(doc) == [] and check.main([str(doc)]) == 0
    assert check.main([str(tmp_path / "missing.md")]) == 2
