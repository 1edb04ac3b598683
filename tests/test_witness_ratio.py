"""scripts/witness_ratio.py prints the witness/shortest ratios docs/benchmarks.md quotes."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("witness_ratio", ROOT / "scripts/witness_ratio.py")
assert _spec is not None and _spec.loader is not None
script = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(script)


def test_campus_hard_test_ratios(capsys: pytest.CaptureFixture[str]) -> None:
    assert script.main(["campus-hard"]) == 0
    ratios = dict(line.split() for line in capsys.readouterr().out.splitlines())
    assert len(ratios) == 10 and all(k.startswith("hard-test-") for k in ratios)
    # The figures docs/benchmarks.md quotes ("The prior is narrower than the truth").
    assert ratios["hard-test-035"] == "2.31" and ratios["hard-test-037"] == "1.25"
    others = [float(v) for k, v in ratios.items() if k not in ("hard-test-035", "hard-test-037")]
    assert min(others) == 0.94 and max(others) == 1.15
