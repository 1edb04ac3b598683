"""What the whole-BARN bench costs: CPU per episode and per step, per policy, and the world build.

``corobot bench --suite barn --policies rhc,mppi,dwa,astar-pp,apf --seeds 1 --robot jackal
--split all`` is 1,250 episodes. This script runs a few of them in this process, one after the
other (``run_episode``, the bench's own function), and prints for each policy the CPU seconds
(``time.process_time``: all threads of the process, so numba's parallel kernels count in full)
per episode and per control step, the episodes' outcomes, and the projection for the whole
bench: per policy ``250 × mean steps × CPU per step`` with the mean steps of a bench run
(``--steps-from DIR``: its ``episodes.csv``) or of the episodes run here, summed and divided by
the worker count (CPU-bound workers on idle cores). It also times one world build with an
empty cache and with the cache warm (``load_world``; the bench builds each world once per
worker process and caches it on disk under ``COROBOT_CACHE_DIR``).

Run: ``python benchmarks/barn_cost.py [--policies rhc,mppi,dwa,astar-pp,apf]
[--worlds barn-1,barn-85,barn-170] [--workers 2] [--steps-from DIR ...]``; the figures depend
on the load, so the load average is printed beside them.
"""

from __future__ import annotations

import argparse
import csv
import os
import tempfile
import time
from pathlib import Path

DEFAULT_WORLDS = "barn-1,barn-85,barn-170"  # train worlds: easy, middling, narrow


def _load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "n/a"


def world_build_s(name: str) -> tuple[float, float]:
    """(cold, warm) seconds of ``load_world(name)``: an empty cache, then the one just written."""
    from corobot_env.worlds import load_world

    old = os.environ.get("COROBOT_CACHE_DIR")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["COROBOT_CACHE_DIR"] = tmp
        t = time.perf_counter()
        load_world(name)
        cold = time.perf_counter() - t
        t = time.perf_counter()
        load_world(name)
        warm = time.perf_counter() - t
    if old is None:
        os.environ.pop("COROBOT_CACHE_DIR", None)
    else:
        os.environ["COROBOT_CACHE_DIR"] = old
    return cold, warm


def bench_steps(dirs: list[str]) -> dict[str, float]:
    """Mean steps per episode of each policy in bench folders' ``episodes.csv``.

    A policy's figure pools the episodes of every folder that has it, except that a folder
    whose name starts with ``=`` replaces what the folders before it gave for its policies
    (``--steps-from OLD =NEW``: the policies NEW ran are measured there, the rest in OLD).
    """
    steps: dict[str, list[float]] = {}
    for d in dirs:
        fresh: dict[str, list[float]] = {}
        with open(Path(d.removeprefix("=")) / "episodes.csv", newline="") as fh:
            for row in csv.DictReader(fh):
                fresh.setdefault(row["policy"], []).append(float(row["steps"]))
        for pol, v in fresh.items():
            steps[pol] = v if d.startswith("=") else steps.get(pol, []) + v
    return {p: sum(v) / len(v) for p, v in steps.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policies", default="rhc,mppi,dwa,astar-pp,apf")
    ap.add_argument("--worlds", default=DEFAULT_WORLDS)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--steps-from", nargs="*", default=[])
    ap.add_argument("--n-worlds", type=int, default=250, help="worlds in the whole bench")
    args = ap.parse_args(argv)

    from corobot_env.baselines.registry import make_policy
    from corobot_env.evaluation.bench import _env_for, make_tasks
    from corobot_env.evaluation.episode import run_episode
    from corobot_env.worlds import load_suite

    worlds = [w for w in args.worlds.split(",") if w]
    policies = [p for p in args.policies.split(",") if p]
    import numba

    print(f"load average at the start: {_load()}; numba threads {numba.get_num_threads()}")
    cold, warm = world_build_s(worlds[0])
    print(f"world build {worlds[0]}: {cold:.2f} s with an empty cache, {warm:.2f} s cached")
    suite = load_suite("barn")
    measured = bench_steps(args.steps_from) if args.steps_from else {}
    total_cpu = 0.0
    print("| policy | episodes | outcomes | steps | CPU s / episode | CPU ms / step |")
    print("| --- | --- | --- | --- | --- | --- |")
    for pol in policies:
        tasks = make_tasks(suite, [pol], 1, scenario_ids=worlds, env_kwargs={"robot": "jackal"})
        # one short episode first: numba compiles (or loads its cache) outside the timing
        warm_env = _env_for(tasks[0])
        run_episode(warm_env, make_policy(pol), suite.scenario(worlds[0]), 0, map_access="online")
        cpu = steps = 0.0
        outcomes = []
        for task in tasks:
            env = _env_for(task)
            c = time.process_time()
            r = run_episode(
                env, make_policy(pol), suite.scenario(task.scenario_id), 0, map_access="online"
            )
            cpu += time.process_time() - c
            steps += r.steps
            outcomes.append("S" if r.success else "C" if r.collision else "T")
        per_step = cpu / max(steps, 1.0)
        mean_steps = measured.get(pol, steps / len(tasks))
        total_cpu += args.n_worlds * mean_steps * per_step
        print(
            f"| {pol} | {len(tasks)} | {''.join(outcomes)} | {steps:.0f} | "
            f"{cpu / len(tasks):.2f} | {1e3 * per_step:.2f} |"
        )
    print(
        f"projected whole bench ({args.n_worlds} worlds × {len(policies)} policies, "
        f"{args.workers} workers on idle cores): {total_cpu:.0f} CPU s, "
        f"{total_cpu / args.workers / 60:.1f} min wall"
        + (f" (mean steps from {', '.join(args.steps_from)})" if measured else "")
    )
    print(f"load average at the end: {_load()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
