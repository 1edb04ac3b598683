"""The BARN comparison table of docs/barn.md: published Gazebo figures beside ``corobot bench``.

Reads the ``episodes.csv`` of one or more ``corobot bench --suite barn`` output folders (e.g.
a test-split and a train-split run), pools them per policy and prints a Markdown table in the
challenge's terms: success, collision and timeout rates, the average time of successful
episodes (``report_test.py`` averages each world's successful runs, then the worlds; with one
seed that is the plain mean over successes) and the mean BARN metric (success × OT /
clip(AT, 2·OT, 8·OT), OT = reference length / 2 m/s). Rows also say how many worlds, seeds and
which split the figures cover.

Run: ``python benchmarks/barn_table.py BENCH_DIR [BENCH_DIR ...] [--split test]`` (``--split``
keeps only the episodes of that split, read from each episode's ``split`` column).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

#: Published figures (Gazebo, the challenge's Jackal), with their sources.
PUBLISHED = (
    (
        "move_base DWA (Gazebo)",
        "50 × 10 runs",
        0.88,
        0.048,
        0.072,
        "33.47",
        0.1693,
        "README of Daffan/the-barn-challenge",
    ),
    (
        "DRL-VO, 2022 winner (Gazebo)",
        "50 × 10 runs",
        None,
        None,
        None,
        "—",
        0.2339,
        "Xiao et al., IEEE RA-M 2022, DOI 10.1109/MRA.2022.3213466",
    ),
)


def _rate(rows: list[dict[str, str]], key: str) -> float:
    return sum(int(r[key]) for r in rows) / len(rows)


def table(folders: list[Path], split: str | None = None) -> str:
    """The Markdown table (published rows first, then one row per policy).

    ``split`` keeps only the episodes whose ``split`` column is that split (``test``/``train``).
    """
    rows: list[dict[str, str]] = []
    splits: set[str] = set()
    for folder in folders:
        with open(folder / "episodes.csv", newline="") as fh:
            found = list(csv.DictReader(fh))
        if split is not None:
            found = [r for r in found if r.get("split") == split]
            if not found:
                raise SystemExit(f"barn_table: {folder / 'episodes.csv'} has no {split!r} episodes")
            splits.add(split)
        else:
            params = json.loads((folder / "params.json").read_text())
            splits.add(str(params.get("split", "?")))
        rows += found
    head = (
        "| policy | worlds × seeds | success | collision | timeout | avg time s (successes) "
        "| BARN metric | source |"
    )
    lines = [head, "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, n, s, c, t, time_s, metric, source in PUBLISHED:
        cells = ["—" if v is None else f"{v:.3f}" for v in (s, c, t)]
        lines.append(f"| {name} | {n} | {' | '.join(cells)} | {time_s} | {metric:.4f} | {source} |")
    for policy in dict.fromkeys(r["policy"] for r in rows):
        mine = [r for r in rows if r["policy"] == policy]
        worlds = len({r["scenario"] for r in mine})
        seeds = len({r["seed"] for r in mine})
        ok = [float(r["time_s"]) for r in mine if int(r["success"])]
        avg = f"{sum(ok) / len(ok):.2f}" if ok else "—"
        metric = sum(float(r["barn_score"]) for r in mine) / len(mine)
        lines.append(
            f"| {policy} (ours) | {worlds} × {seeds} ({'+'.join(sorted(splits))}) | "
            f"{_rate(mine, 'success'):.3f} | {_rate(mine, 'collision'):.3f} | "
            f"{_rate(mine, 'timeout'):.3f} | {avg} | {metric:.4f} | `corobot bench` |"
        )
    return "\n".join(lines)


def main() -> None:
    """Print the table for the given bench folders."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bench", nargs="+", type=Path, help="corobot bench --out folders")
    ap.add_argument("--split", choices=("test", "train"), help="only the episodes of this split")
    args = ap.parse_args()
    print(table(args.bench, args.split))


if __name__ == "__main__":
    main()
