"""PPO training throughput of a shipped config and of variants of it, in one process, in turn.

    PYTHONPATH=. python benchmarks/bench_rl_train.py [--config ppo-corpus] [--steps 20480]
        [--variant '{"n_envs": 20, "ppo": {"n_steps": 128, "n_epochs": 10, "batch_size": 256}}' …]

Each run is ``train()`` of ``corobot_env/data/policies/CONFIG.train.toml`` cut to ``--steps``
env steps (no evaluation, checkpoints or TensorBoard), first as shipped, then with each
``--variant`` (JSON: top-level config keys, and ``ppo`` for PPO keys). Printed per run: env steps
of ``learn`` over its wall time (the throughput callback's figure: the PPO updates included,
the first reset not), the CPU seconds of the process (set-up included) and the load average
before and after, so a before/after comparison is made at one load. An unreported ``--warmup``
run first compiles and loads what every run shares, so the first reported run pays no more.
``bench_stages.py --only rl`` prints the shipped configs' figures for ``benchmarks/RESULTS.md``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from typing import Any


def throughput_config(name: str, steps: int, variant: dict[str, Any] | None = None) -> Any:
    """Shipped config ``name`` changed by ``variant``, cut to ``steps`` env steps for timing.

    No evaluation, checkpoints, progress bar or TensorBoard, no wall limit: what is left is
    ``learn`` itself. ``variant`` holds top-level config keys, and ``ppo`` for PPO keys.
    """
    from corobot_env.baselines.rl.config import TrainConfig
    from corobot_env.data import DATA_DIR

    change = dict(variant or {})
    base = TrainConfig.from_file(DATA_DIR / "policies" / f"{name}.train.toml")
    ppo = dataclasses.replace(base.ppo, **change.pop("ppo", {}))
    return dataclasses.replace(
        base,
        ppo=ppo,
        timesteps=steps,
        max_wall_s=0.0,
        eval_freq=0,
        checkpoint_freq=0,
        progress_bar=False,
        tensorboard=False,
        **change,
    )


def run(name: str, steps: int, variant: dict[str, Any]) -> str:
    """One cut-short training run of config ``name`` changed by ``variant``: its figures."""
    from corobot_env.baselines.rl.train import train

    config = throughput_config(name, steps, variant)
    load0, cpu0 = os.getloadavg()[0], time.process_time()
    with tempfile.TemporaryDirectory() as out:
        result = train(config, out)
    return (
        f"{name} {json.dumps(variant) if variant else '(as shipped)'}: {config.n_envs} robots, "
        f"PPO {config.ppo.n_epochs} epochs × {config.ppo.batch_size} per "
        f"{config.n_envs * config.ppo.n_steps:,} steps; {result.steps_this_run:,} env steps in "
        f"{result.wall_s:.1f} s of learn = {result.steps_per_s:,.0f} env steps/s; "
        f"{time.process_time() - cpu0:.1f} CPU-s; load {load0:.1f} → {os.getloadavg()[0]:.1f}"
    )


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="ppo-corpus", help="a shipped policy's name")
    parser.add_argument("--steps", type=int, default=20_480, help="env steps per run")
    parser.add_argument("--variant", action="append", default=[], help="JSON config changes")
    parser.add_argument(
        "--warmup", type=int, default=2_560, help="env steps of an unreported first run (JIT)"
    )
    args = parser.parse_args(argv)
    try:
        variants = [json.loads(v) for v in args.variant]
    except json.JSONDecodeError as exc:
        parser.error(f"--variant is not JSON: {exc}")
    if args.warmup > 0:
        run(args.config, args.warmup, {})  # numba, torch and the world caches warm for all runs
    runs: list[dict[str, Any]] = [{}, *variants]
    for variant in runs:
        print(run(args.config, args.steps, variant), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
