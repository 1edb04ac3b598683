"""Cost of one MPPI cycle (``mppi``): rollouts + critics in one numba kernel, softmax update.

Usage::

    python benchmarks/bench_mppi.py [--reps 300] [--batch 2000] [--horizon 56] [--json out.json]
    python benchmarks/bench_mppi.py --barn barn-85 [--at 60] [--reps 60]

``--barn WORLD``: instead of the synthetic campus, the Jackal on that BARN world (its
profile's MPPI tuning: 2,000 × 40, three body discs, the plan check) is driven ``--at``
control periods into its episode, and the cycle is timed from the pose and fields it has
there (its wheel speeds and warm start restored before each repetition).

On the synthetic campus of ``bench_rhc.py`` (raw points, planar :class:`PointClearanceMap`),
the policy's fields built once (the cost-to-go to B = (−10, −10) m at the policy's 0.1 m
lattice, the distance field), one :meth:`MPPIPolicy.optimise` cycle is timed from a free pose
``--reps`` times after a warm-up (the JIT compiles once, cached on disk): batch × horizon
sequences of 0.05 s steps (default 2,000 × 56, the Nav2 configuration), noise drawn in the
kernel, rollouts and critics over all cores (``prange``), the weighted update and the shift.
It prints the median and p95 wall time per cycle and the process CPU time per cycle with all
numba threads and with one (the one-thread figure is less disturbed by a loaded machine, where
a parallel region waits for its slowest thread), with the load average beside each.

Nav2's MPPI controller was measured at ~11.8 ms per cycle for 2,000 × 56 on a laptop CPU
(Intel i7, 4 cores, its PR 4352); this machine is not that one, and is shared: compare with
care.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_rhc import campus

from corobot_env.baselines.maps import PointClearanceMap
from corobot_env.baselines.mppi import MPPIParams, MPPIPolicy
from corobot_env.baselines.policy import PolicyContext


def load() -> str:
    """The 1-minute load average and the CPU count, as text."""
    return f"load {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs"


def cycles(policy: MPPIPolicy, reps: int, pose: np.ndarray, goal: np.ndarray) -> dict:
    """Median / p95 wall and median CPU ms of ``reps`` cycles from one pose (same start each)."""
    u, now = policy.u.copy(), policy._now.copy()

    def one() -> None:
        policy.u[:], policy._now[:] = u, now
        policy.optimise(pose, goal)

    for _ in range(5):  # JIT (cached on disk after the first run) and warm caches
        one()
    wall, cpu = [], []
    for _ in range(reps):
        c0, t0 = time.process_time(), time.perf_counter()
        one()
        wall.append(1e3 * (time.perf_counter() - t0))
        cpu.append(1e3 * (time.process_time() - c0))
    return {
        "ms_median": float(np.median(wall)),
        "ms_p95": float(np.percentile(wall, 95)),
        "cpu_ms_median": float(np.median(cpu)),
        "load": load(),
    }


def barn_policy(world: str, at: int) -> tuple[MPPIPolicy, np.ndarray, np.ndarray]:
    """The Jackal's MPPI ``at`` periods into ``world``'s BARN episode: (policy, pose, goal)."""
    from corobot_env.evaluation.bench import _env_for, make_tasks
    from corobot_env.evaluation.episode import run_episode
    from corobot_env.worlds import load_suite

    suite = load_suite("barn")
    task = make_tasks(suite, ["mppi"], 1, scenario_ids=[world], env_kwargs={"robot": "jackal"})[0]
    policy = MPPIPolicy()
    inner = policy.optimise
    seen: dict[str, np.ndarray] = {}

    class _ReachedError(Exception):
        pass

    def optimise(pose: np.ndarray, goal: np.ndarray) -> np.ndarray:
        if len(policy.cycle_ms) + 1 >= at:
            seen["pose"], seen["goal"] = pose.copy(), goal.copy()
            raise _ReachedError
        return inner(pose, goal)

    policy.optimise = optimise  # type: ignore[method-assign]
    with contextlib.suppress(_ReachedError):
        run_episode(_env_for(task), policy, suite.scenario(world), 0, map_access="online")
    policy.optimise = inner  # type: ignore[method-assign]
    if "pose" not in seen:
        raise SystemExit(f"bench_mppi: the episode on {world} ended before control period {at}")
    return policy, seen["pose"], seen["goal"]


def main(argv: list[str] | None = None) -> None:
    """Parse ``argv`` (default: the command line), measure, print."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=300)
    ap.add_argument("--batch", type=int, default=2000)
    ap.add_argument("--horizon", type=int, default=56)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--barn", default=None, help="a BARN world (e.g. barn-85): time there")
    ap.add_argument("--at", type=int, default=60, help="with --barn: control periods in")
    args = ap.parse_args(argv)
    import numba

    if args.barn:
        policy, pose, goal = barn_policy(args.barn, args.at)
        params = policy.params
    else:
        cmap = PointClearanceMap(campus(args.seed), planar=True)
        ctx = PolicyContext(map_access="prior", prior_map=cmap, goal_ned=(-10.0, -10.0, 0.0))
        params = MPPIParams(batch=args.batch, horizon=args.horizon, localize="none")
        policy = MPPIPolicy(params)
        policy.reset(args.seed, context=ctx)
        pose, goal = np.array([5.0, 5.0, 0.0]), np.array([-10.0, -10.0])
        policy._fields(pose, goal)
    threads = numba.get_num_threads()
    out: dict = {"machine": platform.processor() or platform.machine(), "threads": threads}
    out["batch"], out["horizon"], out["dt_s"] = params.batch, params.horizon, params.dt_s
    out["all_threads"] = cycles(policy, args.reps, pose, goal)
    numba.set_num_threads(1)
    out["one_thread"] = cycles(policy, args.reps, pose, goal)
    numba.set_num_threads(threads)
    for name, label in (("all_threads", f"{threads} threads"), ("one_thread", "1 thread")):
        r = out[name]
        print(
            f"MPPI {params.batch} x {params.horizon} at {params.dt_s} s, {label}: median "
            f"{r['ms_median']:.2f} ms, p95 {r['ms_p95']:.2f} ms per cycle (CPU "
            f"{r['cpu_ms_median']:.2f} ms)  [{r['load']}]"
        )
    print("Nav2 MPPI 2000 x 56: ~11.8 ms per cycle on a laptop i7 (4 cores), its PR 4352")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
