"""Why each failed episode of a ``corobot bench`` run failed: a plot and a one-line reason.

Run: ``python benchmarks/failures.py DIR [--policies rhc,dwa] [--out DIR/failures]`` on the
output folder of ``corobot bench`` (``episodes.csv``, ``params.json``, ``traces.npz``). For each
episode that did not succeed it draws the true path (solid) and the fused pose the policy was
handed (dashed) over the truth map (and, for a prior-map suite, the prior map's surface, what
the policies plan around), with start, goal and the env's 0.3 m success circle, and prints a
classification from the traces:

- ``collision`` / ``left map``: as the env ended it;
- ``stopped short, believed at goal``: it stands still at the end, the fused pose is within the
  success radius of the goal but the truth is not (a pose error, not a planning one);
- ``stuck``: it stands still far from the goal (no path found, a local minimum);
- ``moving, not arriving``: still driving at the time limit (detours, oscillation, circling).
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

STILL_S = 20.0  # "stands still": moved less than STILL_M over the last STILL_S seconds
STILL_M = 0.1
SUCCESS_RADIUS_M = 0.3  # the env's goal tolerance on the truth


def classify(row: dict[str, str], true: np.ndarray, fused: np.ndarray, goal: np.ndarray) -> str:
    """One-line reason for a failed episode from its row and its (T + 1, 3) traces."""
    if row["collision"] == "1":
        return f"collision at N {true[-1, 0]:.2f}, E {true[-1, 1]:.2f}"
    if row["left_map"] == "1":
        return "left the observed free space"
    k = max(1, round(STILL_S / 0.1))
    tail = true[-k:, :2]
    moved = float(np.hypot(*(tail.max(axis=0) - tail.min(axis=0))))
    d_true = float(np.hypot(*(true[-1, :2] - goal)))
    d_fused = float(np.hypot(*(fused[-1, :2] - goal)))
    err = float(np.hypot(*(fused[-1, :2] - true[-1, :2])))
    facts = f"true {d_true:.2f} m / fused {d_fused:.2f} m from the goal, fused error {err:.2f} m"
    if moved < STILL_M and d_fused <= SUCCESS_RADIUS_M < d_true:
        return f"stopped short, believed at goal ({facts})"
    if moved < STILL_M:
        return f"stuck ({facts}; moved {moved:.2f} m in the last {STILL_S:.0f} s)"
    return f"moving, not arriving ({facts}; moved {moved:.2f} m in the last {STILL_S:.0f} s)"


def plot(
    truth: Any, prior: Any, sc: Any, traces: tuple[np.ndarray, np.ndarray], title: str, path: Path
) -> None:
    """True (solid) and fused (dashed) path over the truth map (and the prior map's surface)."""
    true, fused = traces
    from corobot_env.core.figures import new_figure
    from corobot_env.evaluation.errors import EvaluationError
    from corobot_env.evaluation.plots import _draw_truth

    pts = np.vstack([true[:, :2], fused[:, :2], [sc.start[:2], sc.goal[:2]]])
    lo, hi = pts.min(axis=0) - 2.0, pts.max(axis=0) + 2.0
    fig = new_figure(EvaluationError, "failure plots", figsize=(7, 7))
    ax = fig.add_subplot()
    _draw_truth(ax, truth, lo, hi)
    if prior is not None:  # the prior map's surface: what the policies plan around
        n, e = np.meshgrid(
            np.arange(lo[0], hi[0], 0.05), np.arange(lo[1], hi[1], 0.05), indexing="ij"
        )
        q = np.stack([n, e, np.zeros_like(n)], axis=-1)
        d = np.asarray(prior.distance(q.reshape(-1, 3))).reshape(n.shape)
        ax.contour(e, n, d, levels=[0.0], colors="orange", linewidths=0.8)
        ax.plot([], [], "-", color="orange", lw=0.8, label="prior map surface")
    ax.plot(true[:, 1], true[:, 0], "-", color="C0", lw=1.5, label="true")
    ax.plot(fused[:, 1], fused[:, 0], "--", color="C3", lw=1.0, label="fused (EKF)")
    ax.plot(sc.start[1], sc.start[0], "go", ms=9, label="start")
    ax.plot(sc.goal[1], sc.goal[0], "r*", ms=14, label="goal")
    ang = np.linspace(0, 2 * np.pi, 60)
    ax.plot(sc.goal[1] + 0.3 * np.sin(ang), sc.goal[0] + 0.3 * np.cos(ang), "r:", lw=1)
    ax.set_xlim(lo[1], hi[1])
    ax.set_ylim(lo[0], hi[0])
    ax.set_aspect("equal")
    ax.set_xlabel("East (m)")
    ax.set_ylabel("North (m)")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="best", fontsize=8)
    fig.savefig(path, dpi=100)


def main(argv: list[str] | None = None) -> None:
    """Print one reason per failed episode and write one PNG each."""
    from corobot_env.evaluation.report import read_traces
    from corobot_env.worlds import load_suite, load_world

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bench", type=Path, help="a corobot bench --out folder")
    ap.add_argument("--policies", default=None, help="comma-separated (default: all)")
    ap.add_argument("--suite", default=None, help="suite name or JSON (default: params.json's)")
    ap.add_argument("--out", type=Path, default=None, help="PNG folder (default DIR/failures)")
    args = ap.parse_args(argv)
    with open(args.bench / "episodes.csv", newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["success"] != "1"]
    if args.policies:
        rows = [r for r in rows if r["policy"] in args.policies.split(",")]
    meta = json.loads((args.bench / "params.json").read_text())
    suite = load_suite(args.suite or meta.get("suite_arg", meta["suite"]))
    world = load_world(suite.world)
    truth = world.truth
    prior = world.prior() if suite.map_access == "prior" else None
    traces = read_traces(args.bench / "traces.npz")
    out = args.out or args.bench / "failures"
    out.mkdir(parents=True, exist_ok=True)
    print(f"{len(rows)} failed episodes in {args.bench}")
    for r in rows:
        key = f"{r['policy']}/{r['scenario']}/{r['seed']}"
        t = traces[key]
        sc = suite.scenario(r["scenario"])
        reason = classify(r, t["true"], t["fused"], np.asarray(sc.goal[:2], dtype=np.float64))
        print(f"- {key}: {reason}")
        name = key.replace("/", "_") + ".png"
        title = f"{key}\n{reason}"
        plot(truth, prior, sc, (t["true"], t["fused"]), title, out / name)


if __name__ == "__main__":
    main()
