"""Benchmark outputs: ``episodes.csv`` (one row per episode), ``summary.csv`` and a table.

Floats are written with ``repr`` (shortest round-trip form), so the same results give the same
bytes. The summary has one row per (suite, policy): episode count, success / collision /
timeout / left-map rates (success with its Wilson 95 % interval), and mean and standard
deviation of every per-episode metric; ``path_ratio`` and ``time_s`` are also averaged over
successful episodes only (``*_success_mean``), where they mean what their names say.

>>> wilson_interval(9, 10)
(0.596, 0.982)
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.evaluation.episode import EpisodeResult

RATES = ("success", "collision", "timeout", "left_map")
METRICS = (
    "time_s",
    "path_length_m",
    "path_ratio",
    "spl",
    "barn_score",
    "min_clearance_m",
    "mean_clearance_m",
    "unsafe_time_frac",
    "mean_abs_accel",
    "mean_abs_ang_accel",
    "plan_ms_mean",
    "plan_ms_p95",
)
#: The columns of the printed table (a subset of the summary).
TABLE = (
    ("policy", "policy", "{}"),
    ("episodes", "n", "{}"),
    ("success_rate", "success", "{:.2f}"),
    ("collision_rate", "collide", "{:.2f}"),
    ("timeout_rate", "timeout", "{:.2f}"),
    ("spl_mean", "SPL", "{:.3f}"),
    ("barn_score_mean", "BARN", "{:.3f}"),
    ("path_ratio_success_mean", "path/ℓ", "{:.2f}"),
    ("time_s_success_mean", "time s", "{:.1f}"),
    ("min_clearance_m_mean", "min clr m", "{:.3f}"),
    ("unsafe_time_frac_mean", "unsafe", "{:.3f}"),
    ("mean_abs_accel_mean", "|a| m/s²", "{:.3f}"),
    ("plan_ms_mean_mean", "act ms", "{:.2f}"),
    ("plan_ms_p95_mean", "p95 ms", "{:.2f}"),
)


def _cell(value: Any) -> str:
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, float):
        return (
            repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else repr(value))
        )
    return str(value)


def write_csv(rows: Sequence[dict[str, Any]], path: str | os.PathLike[str]) -> Path:
    """Write dict rows (keys of the first row as header) as CSV; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = list(rows[0]) if rows else []
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(header)
        for row in rows:
            writer.writerow([_cell(row[k]) for k in header])
    return path


def write_episodes(results: Sequence[EpisodeResult], path: str | os.PathLike[str]) -> Path:
    """``episodes.csv``: one row per episode, :meth:`EpisodeResult.columns` in order."""
    if not results:
        return write_csv([dict.fromkeys(EpisodeResult.columns(), "")][:0], path)
    return write_csv([r.row() for r in results], path)


def _trace_key(r: EpisodeResult) -> str:
    return f"{r.policy}/{r.scenario}/{r.seed}"


def write_traces(results: Sequence[EpisodeResult], path: str | os.PathLike[str]) -> Path:
    """``traces.npz``: each episode's true and fused (T + 1, 3) poses [N m, E m, yaw rad].

    Keys ``"<policy>/<scenario>/<seed>/true"`` and ``".../fused"`` (for diagnosing episodes
    after the run without running them again; :func:`read_traces` reads them back).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, Any] = {}
    for r in results:
        arrays[f"{_trace_key(r)}/true"] = np.asarray(r.trajectory, dtype=np.float64)
        arrays[f"{_trace_key(r)}/fused"] = np.asarray(r.fused_trajectory, dtype=np.float64)
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return path


def read_traces(path: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """``{"<policy>/<scenario>/<seed>": {"true": (T+1, 3), "fused": (T+1, 3)}}`` from traces.npz."""
    out: dict[str, dict[str, Any]] = {}
    with np.load(path) as data:
        for key in data.files:
            episode, _, kind = key.rpartition("/")
            out.setdefault(episode, {})[kind] = data[key]
    return out


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default), rounded to 3 places."""
    if n == 0:
        return (math.nan, math.nan)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (round(centre - half, 3), round(centre + half, 3))


def _stats(values: Sequence[float]) -> tuple[float, float]:
    x = np.asarray([v for v in values if math.isfinite(v)], dtype=np.float64)
    if x.size == 0:
        return math.nan, math.nan
    return float(x.mean()), float(x.std(ddof=1)) if x.size > 1 else 0.0


def summarize(results: Sequence[EpisodeResult]) -> list[dict[str, Any]]:
    """One summary row per (suite, policy), in first-seen order (see the module docstring)."""
    groups: dict[tuple[str, str], list[EpisodeResult]] = {}
    for r in results:
        groups.setdefault((r.suite, r.policy), []).append(r)
    rows = []
    for (suite, policy), rs in groups.items():
        n = len(rs)
        row: dict[str, Any] = {"suite": suite, "policy": policy, "map_access": rs[0].map_access}
        row["episodes"] = n
        for name in RATES:
            row[f"{name}_rate"] = sum(bool(getattr(r, name)) for r in rs) / n
        row["success_ci95_lo"], row["success_ci95_hi"] = wilson_interval(
            sum(r.success for r in rs), n
        )
        for name in METRICS:
            row[f"{name}_mean"], row[f"{name}_std"] = _stats([getattr(r, name) for r in rs])
        ok = [r for r in rs if r.success]
        row["path_ratio_success_mean"] = _stats([r.path_ratio for r in ok])[0]
        row["time_s_success_mean"] = _stats([r.time_s for r in ok])[0]
        rows.append(row)
    return rows


def format_table(summary: Sequence[dict[str, Any]]) -> str:
    """A fixed-width text table of the main summary columns (one line per policy)."""
    header = [title for _, title, _ in TABLE]
    body = []
    for row in summary:
        cells = []
        for key, _, fmt in TABLE:
            value = row.get(key, "")
            ok = not (isinstance(value, float) and math.isnan(value))
            cells.append(fmt.format(value) if ok else "—")
        body.append(cells)
    widths = [max(len(h), *(len(c[k]) for c in body)) for k, h in enumerate(header)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    for cells in body:
        lines.append("  ".join(c.rjust(w) for c, w in zip(cells, widths, strict=True)))
    suites = sorted({str(r["suite"]) for r in summary})
    title = f"suite {', '.join(suites)}" if suites else "no episodes"
    return "\n".join([title, *lines])
