"""Speed of ``corobot eval``: 20 episodes of the shipped PPO policy (goal ≤ 60 s).

    PYTHONPATH=. python benchmarks/bench_rl_eval.py [--policy ppo] [--suite campus-hard]
        [--episodes 20] [--out DIR] [--act-only]

Runs ``corobot eval --policy POLICY --suite SUITE --episodes N --out DIR`` in this process and
prints the wall time of the whole command (world build or cache load, policy load, episodes)
and of the episodes alone (``eval.json`` ``wall_s``), CPU seconds of the process, the episode
count and success, and the load average (a shared machine: the CPU figure does not grow with
the load). The goal is judged on the whole command. It also prints the policy's cost per
``act`` (CPU ms per call over 200 random observations of the env's space): SB3's ``predict``
against the direct forward pass ``SB3Policy`` uses (``--act-only``: that figure alone).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

GOAL_S = 60.0


def _load() -> str:
    path = Path("/proc/loadavg")
    return " ".join(path.read_text().split()[:3]) if path.exists() else "n/a"


def act_figures(policy: str = "ppo", calls: int = 200) -> str:
    """CPU ms per ``act`` of ``policy``: SB3 ``predict`` vs the direct forward pass."""
    import numpy as np

    from corobot_env.baselines.rl.checkpoints import resolve_model
    from corobot_env.baselines.rl.sb3_policy import _mean_action_net, load_policy

    name, _, path = policy.partition(":")
    pol = load_policy(resolve_model(name, path or None), name)
    space = pol.model.observation_space
    space.seed(0)
    obs = [{k: np.asarray(v, np.float32) for k, v in space.sample().items()} for _ in range(calls)]
    stats, model = pol.vecnormalize, pol.model
    fast = _mean_action_net(model)

    def timed(fn: object) -> float:
        c0 = time.process_time()
        for o in obs:
            fn(stats.normalize_obs(o))  # type: ignore[operator]
        return 1e3 * (time.process_time() - c0) / calls

    slow = timed(lambda o: model.predict(o, deterministic=True))
    quick = timed(fast) if fast is not None else float("nan")
    return (
        f"act of {policy}: predict {slow:.2f} ms CPU, direct forward {quick:.2f} ms CPU per call "
        f"({calls} observations); load average {_load()}"
    )


def main(argv: list[str] | None = None) -> int:
    """Time one ``corobot eval`` and print the figures; returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="ppo")
    ap.add_argument("--suite", default="campus-hard")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--act-only", action="store_true", help="only the per-act cost")
    args = ap.parse_args(argv)
    if args.act_only:
        print(act_figures(args.policy))
        return 0
    os.environ.setdefault("MPLBACKEND", "Agg")
    from corobot_env.cli import main as cli

    out = args.out or Path(tempfile.mkdtemp(prefix="bench-rl-eval-"))
    load0 = _load()
    c0, t0 = time.process_time(), time.perf_counter()
    cmd = [
        "eval",
        "--policy",
        args.policy,
        "--suite",
        args.suite,
        "--episodes",
        str(args.episodes),
        "--out",
        str(out),
    ]
    rc = cli(cmd)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    doc = json.loads((out / "eval.json").read_text())
    verdict = "meets" if wall <= GOAL_S else "misses"
    print(
        f"corobot {' '.join(cmd)}: {wall:.1f} s wall ({doc['wall_s']:.1f} s of episodes), "
        f"{cpu:.1f} s CPU, {doc['episodes']} episodes, {doc['successes']} successes; "
        f"{verdict} the {GOAL_S:.0f} s goal; load average {load0} → {_load()}"
    )
    print(act_figures(args.policy))
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
