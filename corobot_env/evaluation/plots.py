"""Benchmark figures (matplotlib, the ``viz`` extra; headless Agg backend).

- :func:`plot_metrics`: one panel per metric, a bar per policy at the mean over episodes, an
  error bar of ± one standard deviation, and every episode as a dot (the spread).
- :func:`plot_trajectories`: per scenario, the truth occupancy (top view, East right, North up)
  with every policy's true trajectories over all seeds, the start and the goal.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from corobot_env.core.figures import new_figure
from corobot_env.evaluation.episode import EpisodeResult
from corobot_env.evaluation.errors import EvaluationError

if TYPE_CHECKING:
    from corobot_env.worlds.scenarios import Scenario


PANELS = (
    ("success", "success rate"),
    ("spl", "SPL"),
    ("barn_score", "BARN score"),
    ("path_ratio", "path / shortest (successes)"),
    ("min_clearance_m", "min clearance (m)"),
    ("unsafe_time_frac", "unsafe time fraction"),
    ("mean_abs_accel", "mean |accel| (m/s²)"),
    ("plan_ms_mean", "act time (ms)"),
)


def _policies(results: Sequence[EpisodeResult]) -> list[str]:
    return list(dict.fromkeys(r.policy for r in results))


def plot_metrics(results: Sequence[EpisodeResult], path: str | os.PathLike[str]) -> Path:
    """Bars (mean ± std) with every episode's value as a dot, one panel per metric."""
    policies = _policies(results)
    fig = new_figure(EvaluationError, "plots", figsize=(16, 7), constrained_layout=True)
    axes = fig.subplots(2, 4)
    rng = np.random.default_rng(0)  # jitter of the dots only
    for ax, (name, title) in zip(axes.ravel(), PANELS, strict=True):
        for k, pol in enumerate(policies):
            rs = [r for r in results if r.policy == pol and (r.success or name != "path_ratio")]
            vals = np.array([float(getattr(r, name)) for r in rs])
            vals = vals[np.isfinite(vals)]
            if vals.size == 0:
                continue
            std = vals.std(ddof=1) if vals.size > 1 else 0.0
            ax.bar(k, vals.mean(), yerr=std, capsize=4, color=f"C{k}", alpha=0.6)
            ax.plot(k + rng.uniform(-0.2, 0.2, vals.size), vals, "k.", ms=4, alpha=0.7)
        ax.set_xticks(range(len(policies)), policies, rotation=20)
        ax.set_title(title)
        ax.grid(axis="y", alpha=0.3)
    suites = ", ".join(sorted({r.suite for r in results}))
    fig.suptitle(f"{suites}: mean ± std over episodes (dots: episodes)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def _extent(results: Sequence[EpisodeResult], scenario: Scenario, margin_m: float) -> np.ndarray:
    pts = [np.asarray(r.trajectory)[:, :2] for r in results if len(r.trajectory)]
    pts.append(np.array([scenario.start[:2], scenario.goal[:2]], dtype=np.float64))
    allp = np.concatenate(pts)
    return np.array([allp.min(axis=0) - margin_m, allp.max(axis=0) + margin_m])


def plot_trajectories(
    results: Sequence[EpisodeResult],
    truth: Any,
    scenarios: Sequence[Any],
    out_dir: str | os.PathLike[str],
    *,
    margin_m: float = 3.0,
) -> list[Path]:
    """One PNG per scenario: every policy's true trajectories over the truth occupancy."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    policies = _policies(results)
    paths = []
    for sc in scenarios:
        rs = [r for r in results if r.scenario == sc.id]
        if not rs:
            continue
        lo, hi = _extent(rs, sc, margin_m)
        fig = new_figure(EvaluationError, "plots", figsize=(7, 7), constrained_layout=True)
        ax = fig.subplots()
        _draw_truth(ax, truth, lo, hi)
        for k, pol in enumerate(policies):
            for j, r in enumerate(x for x in rs if x.policy == pol):
                t = np.asarray(r.trajectory)
                mark = "x" if r.collision else ("" if r.success else "s")
                label = pol if j == 0 else None
                ax.plot(t[:, 1], t[:, 0], "-", color=f"C{k}", lw=1.2, alpha=0.8, label=label)
                if mark:
                    ax.plot(t[-1, 1], t[-1, 0], mark, color=f"C{k}", ms=8)
        ax.plot(sc.start[1], sc.start[0], "go", ms=9, label="start")
        ax.plot(sc.goal[1], sc.goal[0], "r*", ms=14, label="goal")
        ax.set_xlim(lo[1], hi[1])
        ax.set_ylim(lo[0], hi[0])
        ax.set_aspect("equal")
        ax.set_xlabel("East (m)")
        ax.set_ylabel("North (m)")
        ax.set_title(f"{rs[0].suite} / {sc.id}  (x: collision, □: not reached)")
        ax.legend(loc="best", fontsize=8)
        path = out / f"trajectories_{sc.id}.png"
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths


def _draw_truth(ax: Any, truth: Any, lo: np.ndarray, hi: np.ndarray) -> None:
    """Occupied cells black, observed free white, unobserved grey, inside [lo, hi] (N-E m)."""
    res = float(truth.resolution_m)
    i0, j0 = np.floor((lo - truth.origin_ne) / res).astype(int)
    i1, j1 = np.ceil((hi - truth.origin_ne) / res).astype(int)
    h, w = truth.occupied.shape
    i0, j0, i1, j1 = max(i0, 0), max(j0, 0), min(i1, h), min(j1, w)
    if i1 <= i0 or j1 <= j0:
        return
    img = np.full((i1 - i0, j1 - j0), 0.75)
    free = truth.known_free
    if free is not None:
        img[free[i0:i1, j0:j1]] = 1.0
    else:
        img[:] = 1.0
    img[truth.occupied[i0:i1, j0:j1]] = 0.0
    n0, e0 = truth.origin_ne
    ext = (e0 + j0 * res, e0 + j1 * res, n0 + i0 * res, n0 + i1 * res)
    ax.imshow(img, origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1, interpolation="none")
