"""How fast runs learn, side by side: training and validation success against env steps.

    PYTHONPATH=. python benchmarks/rl_learning_speed.py RUN [RUN …] [--bin 40000]

For each ``corobot train`` run folder: per bin of env steps, the training episodes' success rate
and the share that ended early without success (collision or leaving the map: the training
monitors do not record the cause), from ``monitor/*.monitor.csv``; then every periodic
validation (held-out train pairs, deterministic: ``eval/evaluations.npz``) with its success and
collision rate and the steps/s of learning (``ppo.json`` when the run has finished). Runs of
one config but for one option (e.g. ``[plan]``) compare at equal env steps.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def _training_table(run: Path, bin_steps: int) -> list[str]:
    from corobot_env.baselines.rl.curve import read_lengths, read_monitor

    steps, _, success = read_monitor(run / "monitor")
    lengths = read_lengths(run / "monitor")
    if steps.size == 0:
        return ["  no training episodes yet"]
    cfg = json.loads((run / "config.json").read_text())
    limit = int(cfg.get("max_episode_steps") or 0)
    early = (success < 0.5) & (lengths < limit) if limit else np.zeros_like(success, bool)
    out = [f"  {'env steps':>17}  episodes  success  ended early"]
    for lo in range(0, int(steps[-1]) + 1, bin_steps):
        m = (steps > lo) & (steps <= lo + bin_steps)
        if m.any():
            out.append(
                f"  {lo:>8,}–{lo + bin_steps:<8,} {int(m.sum()):>8}  {success[m].mean():7.2f}"
                f"  {early[m].mean():11.2f}"
            )
    return out


def _validation_table(run: Path) -> list[str]:
    from corobot_env.baselines.rl.curve import validation_collisions

    ev = run / "eval" / "evaluations.npz"
    if not ev.is_file():
        return ["  no validation yet"]
    data = np.load(ev)
    coll = validation_collisions(run)
    rates = dict(zip(coll[0].tolist(), coll[1].tolist(), strict=True)) if coll else {}
    out = ["  validation   env steps  success  collision"]
    for t, s in zip(data["timesteps"].tolist(), data["successes"].mean(axis=1), strict=True):
        c = rates.get(float(t))
        out.append(f"  {'':10} {t:>10,}  {s:7.2f}  {'—' if c is None else f'{c:9.2f}'}")
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the tables; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--bin", type=int, default=40_000, help="env steps per training bin")
    args = ap.parse_args(argv)
    for run in args.runs:
        cfg = json.loads((run / "config.json").read_text())
        side = run / f"{cfg.get('algo', 'ppo')}.json"
        rate = ""
        if side.is_file():
            tr = json.loads(side.read_text()).get("training", {})
            rate = f", {tr.get('steps_per_s')} env steps/s over {tr.get('wall_s')} s of learning"
        plan = cfg.get("plan", {}).get("enabled", False)
        print(f"{run}: plan observation {'on' if plan else 'off'}{rate}")
        print("\n".join(_training_table(run, args.bin) + _validation_table(run)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
