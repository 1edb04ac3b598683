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


def test_settings_are_not_read_as_outcomes(tmp_path: Path) -> None:
    doc = tmp_path / "z.md"
    doc.write_text(
        "# Rules\n\nSuccess: within 1 m of the goal before 100 s; the limit is 3000 = 300 s.\n\n"
        "The median is taken over a 30 s moving average; at 3× the loop is paced (load 2).\n\n"
        "A measured table:\n\n| grid | wall |\n| --- | --- |\n| 7 × 21 | 4.5 s |\n"
    )
    # Only the outcomes are left: the load figure and the table's measured wall time.
    assert [u.figure for u in check.untraced(doc)] == ["load 2", "4.5 s"]


def test_a_command_above_in_the_section_traces_a_figure(tmp_path: Path) -> None:
    doc = tmp_path / "w.md"
    doc.write_text(
        "# Speed\n\nCommand: `benchmarks/bench_x.py --reps 5`.\n\nIntro.\n\n"
        "It took 3.2 s at load 1.\n\n# Other\n\nIt took 9.9 s.\n"
    )
    assert [(u.line, u.figure) for u in check.untraced(doc)] == [(11, "9.9 s")]


def test_the_shipped_docs_have_no_untraced_figure() -> None:
    found = [u for p in check.default_files() for u in check.untraced(p)]
    assert found == [], "\n".join(f"{u.path.name}:{u.line}: {u.figure}: {u.text}" for u in found)
