"""The training curve of a run folder: episode return and success vs env steps (PNG).

Reads ``monitor/*.monitor.csv`` (every training episode: return ``r``, length ``l``,
``is_success``) and, when present, ``eval/evaluations.npz`` (the periodic evaluations on the
validation pool); needs matplotlib (headless Agg backend).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.rl.errors import RLError
from corobot_env.core.figures import new_figure

F64 = npt.NDArray[np.float64]


def read_monitor(folder: Path) -> tuple[F64, F64, F64]:
    """(cumulative env steps, return, success 0/1) of every training episode, in wall order.

    Episodes of all envs are merged by their wall time ``t``; steps accumulate episode lengths.
    """
    rows: list[tuple[float, float, float, float]] = []
    for path in sorted(folder.glob("*.monitor.csv")):
        with open(path) as fh:
            lines = [ln for ln in fh if not ln.startswith("#")]
        for row in csv.DictReader(lines):
            ok = row.get("is_success", "")
            success = 1.0 if ok in ("True", "1", "1.0") else 0.0
            rows.append((float(row["t"]), float(row["l"]), float(row["r"]), success))
    rows.sort()
    if not rows:
        empty = np.empty(0)
        return empty, empty, empty
    arr = np.asarray(rows)
    return np.cumsum(arr[:, 1]), arr[:, 2], arr[:, 3]


def _rolling(x: F64, n: int) -> F64:
    if x.size == 0:
        return x
    n = max(1, min(n, x.size))
    c = np.cumsum(np.insert(x, 0, 0.0))
    out = np.empty_like(x)
    out[n - 1 :] = (c[n:] - c[:-n]) / n
    out[: n - 1] = c[1:n] / np.arange(1, n)
    return out


def _title(run: Path) -> str:
    """``algo on suite, seed s`` from the run's ``config.json``, else the folder name."""
    try:
        cfg = json.loads((run / "config.json").read_text())
        return f"{cfg['algo']} on {cfg['suite']} (train split), seed {cfg['seed']}"
    except (OSError, ValueError, KeyError, TypeError):
        return run.name


def plot_training_curve(run: str | Path, png: str | Path, window: int = 50) -> Path:
    """Draw the run's curve to ``png`` (return, success rate; periodic eval success dots)."""
    run, png = Path(run), Path(png)
    steps, ret, ok = read_monitor(run / "monitor")
    fig = new_figure(RLError, "training curves", figsize=(7, 5.5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(steps, ret, ".", ms=2, alpha=0.3, color="tab:blue")
    ax1.plot(steps, _rolling(ret, window), color="tab:blue", label=f"mean of {window}")
    ax1.set_ylabel("episode return")
    ax1.legend(loc="lower right")
    ax2.plot(steps, _rolling(ok, window), color="tab:green", label=f"training, mean of {window}")
    ev = run / "eval" / "evaluations.npz"
    if ev.is_file():
        data = np.load(ev)
        if "successes" in data and data["successes"].size:
            rate = data["successes"].mean(axis=1)
            ax2.plot(data["timesteps"], rate, "o-", color="tab:red", label="validation (det.)")
    ax2.set_ylim(-0.05, 1.05)
    ax2.set_ylabel("success rate")
    ax2.set_xlabel("env steps")
    ax2.legend(loc="upper left")
    fig.suptitle(f"training curve: {_title(run)}")
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=90)
    return png
