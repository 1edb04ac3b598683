"""benchmarks/barn_table.py pools bench folders per policy and can keep one split."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("barn_table", ROOT / "benchmarks/barn_table.py")
assert _spec is not None and _spec.loader is not None
barn_table = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(barn_table)

FIELDS = ("policy", "scenario", "seed", "split", "success", "collision", "timeout", "time_s")


def _bench(folder: Path, rows: list[tuple[str, str, str, int, int, float, float]]) -> Path:
    folder.mkdir()
    with open(folder / "episodes.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow((*FIELDS, "barn_score"))
        for policy, scenario, split, success, collision, time_s, score in rows:
            w.writerow(
                (
                    policy,
                    scenario,
                    0,
                    split,
                    success,
                    collision,
                    1 - success - collision,
                    time_s,
                    score,
                )
            )
    (folder / "params.json").write_text(json.dumps({"split": "all"}))
    return folder


def test_the_split_option_keeps_only_that_splits_episodes(tmp_path: Path) -> None:
    bench = _bench(
        tmp_path / "b",
        [
            ("rhc", "barn-0", "test", 1, 0, 10.0, 0.4),
            ("rhc", "barn-1", "train", 0, 1, 5.0, 0.0),
            ("rhc", "barn-6", "test", 0, 0, 100.0, 0.0),
        ],
    )
    row = "| rhc (ours) | {} | {} | `corobot bench` |"
    every = barn_table.table([bench]).splitlines()[-1]
    assert every == row.format("3 × 1 (all)", "0.333 | 0.333 | 0.333 | 10.00 | 0.1333")
    test = barn_table.table([bench], "test").splitlines()[-1]
    assert test == row.format("2 × 1 (test)", "0.500 | 0.000 | 0.500 | 10.00 | 0.2000")
    with pytest.raises(SystemExit, match="no 'train' episodes"):
        barn_table.table(
            [_bench(tmp_path / "c", [("rhc", "barn-0", "test", 1, 0, 9.0, 0.4)])], "train"
        )
