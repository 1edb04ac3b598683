"""Steps per second of ``Corobot-RHC-v0`` and of ir-sim configured like for like.

Run: ``python benchmarks/bench_env.py [--steps N] [--repeat R] [--worlds small-test
freiburg-campus] [--irsim-steps M] [--profile] [--breakdown] [--peers] [--cast-only]
[--json OUT]``. Prints:

- the ray cast: CPU µs per exact 1081-beam scan of the boundary-run cast and of the marching
  cast (the reference) on 200 random free poses of the last world, and their largest
  difference (``--cast-only``: this line alone);

- one env made by ``gym.make`` (its wrappers included: ``TimeLimit``, ``OrderEnforcing``,
  the passive env checker), random actions (drawn up front from a seeded generator, so the
  sampler's cost is not counted), resets included whenever an episode ends, the full
  1081-beam scan and the fused EKF state, per world;
- ``gymnasium.vector`` with 2 workers (sync and async), env-steps per second;
- ir-sim (``pip install ir-sim``), no rendering, one differential robot with the Corobot's
  footprint and limits, a 1081-beam 270° 30 m lidar, 0.1 s steps, random actions, reset on
  collision, in two worlds: ``benchmarks/irsim/small_test.yaml`` is the same small-test truth
  exported as its obstacle map (``benchmarks/irsim/small_test.png``, written by
  ``--write-irsim-map``): like for like; ``benchmarks/irsim/toy_obstacles.yaml`` is a
  30 m box with 12 rectangles, far simpler than the real map: a lower bound on ir-sim's cost.
  The ratios divide the single-env figure on small-test by each, in wall time and in CPU time
  (CPU time is the robust one on a shared machine: both sides measured the same way).

The goals: ≥ 3,000 steps/s for one env, ≥ 10× ir-sim. Figures are the best of R
repeats (the machine is shared; the load average is printed beside them); the single env also
reports steps per CPU-second of its own process, which a loaded machine distorts far less.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import math
import os
import platform
import pstats
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import corobot_env
import corobot_env.envs.lidar

HERE = Path(__file__).resolve().parent
IRSIM_DIR = HERE / "irsim"
IRSIM_WORLDS = {"same-world": "small_test.yaml", "toy-obstacles": "toy_obstacles.yaml"}
IRSIM_PNG = IRSIM_DIR / "small_test.png"


def _run_single(env: gym.Env, actions: np.ndarray) -> tuple[float, int, float]:
    """(steps per wall second, resets, steps per CPU second of this process)."""
    resets = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for a in actions:
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            env.reset()
            resets += 1
    n = len(actions)
    return n / (time.perf_counter() - t0), resets, n / (time.process_time() - c0)


def bench_single(world: str, steps: int, repeat: int) -> dict[str, Any]:
    """Best steps/s of one ``gym.make`` env over ``repeat`` runs of ``steps`` random actions."""
    env = gym.make("Corobot-RHC-v0", world=world)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    _run_single(env, rng.uniform(-1, 1, (200, 2)).astype(np.float32))  # JIT, caches
    runs = [
        _run_single(env, rng.uniform(-1, 1, (steps, 2)).astype(np.float32)) for _ in range(repeat)
    ]
    rates = [r[0] for r in runs]
    cpu = [r[2] for r in runs]
    return {
        "world": world,
        "steps_per_s": max(rates),
        "all": rates,
        "resets": [r[1] for r in runs],
        "steps_per_cpu_s": max(cpu),
    }


def bench_vector(world: str, steps: int, mode: str, repeat: int) -> dict[str, Any]:
    """Best env-steps/s of a 2-worker ``gymnasium.vector`` env (autoreset included)."""
    envs = gym.make_vec("Corobot-RHC-v0", num_envs=2, vectorization_mode=mode, world=world)
    try:
        envs.reset(seed=0)
        rng = np.random.default_rng(1)
        rates = []
        for r in range(repeat + 1):
            actions = rng.uniform(-1, 1, (steps // 2, 2, 2)).astype(np.float32)
            t0 = time.perf_counter()
            for a in actions:
                envs.step(a)
            if r:  # the first run warms the workers up
                rates.append(2 * len(actions) / (time.perf_counter() - t0))
    finally:
        envs.close()
    return {"world": world, "mode": mode, "env_steps_per_s": max(rates), "all": rates}


def cast_poses(world: Any, n_poses: int = 200) -> np.ndarray:
    """(n, 3) robot poses [N, E, yaw] (m, rad) for the cast figures, seeded.

    Random cells of the world's observed free space ≥ 0.2 m from obstacles, a random point in
    each, random yaws; ``world`` a :class:`corobot_env.worlds.World`.
    """
    g = world.truth
    rng = np.random.default_rng(7)
    idx = np.argwhere(world.free & (g.distance_m > 0.2))
    sel = idx[rng.integers(len(idx), size=n_poses)]
    return np.column_stack(
        [
            g.origin_ne + (sel + rng.random((n_poses, 2))) * g.resolution_m,
            rng.uniform(-4, 4, n_poses),
        ]
    )


def bench_cast(world: str, n_poses: int = 200) -> dict[str, Any]:
    """CPU µs per exact 1081-beam scan (no noise) of each numba backend on random free poses.

    Poses: cells of the world's observed free space ≥ 0.2 m from obstacles, random yaws (seeded);
    the backends are checked equal on them (``max_abs_diff_m``).
    """
    from corobot_env.envs.lidar import _trace
    from corobot_env.envs.lidar_boundary import boundary_index
    from corobot_env.worlds import load_world

    w = load_world(world)
    g, params = w.truth, corobot_env.envs.lidar.LidarParams()
    poses = cast_poses(w, n_poses)
    t0 = time.perf_counter()
    boundary_index(g)
    out: dict[str, Any] = {"world": world, "index_build_s": time.perf_counter() - t0}
    ranges = {}
    for backend in ("boundary", "numba"):
        _trace(g, poses[:2], params, backend)  # compile / load the caches
        best = math.inf
        for _ in range(3):
            c0 = time.process_time()
            ranges[backend] = np.concatenate([_trace(g, p[None], params, backend) for p in poses])
            best = min(best, time.process_time() - c0)
        out[f"{backend}_us_per_scan"] = 1e6 * best / n_poses
    a, b = ranges["boundary"], ranges["numba"]
    both = np.isfinite(a) & np.isfinite(b)
    out["max_abs_diff_m"] = float(np.max(np.abs(a[both] - b[both]), initial=0.0))
    out["hit_mismatch"] = int(np.sum(np.isfinite(a) != np.isfinite(b)))
    return out


def write_irsim_map() -> None:
    """Export the small-test truth as ir-sim's obstacle image (black = occupied, North up)."""
    import matplotlib.pyplot as plt

    from corobot_env.worlds import load_world

    occ = load_world("small-test").truth.occupied
    img = np.where(occ[::-1], 0.0, 1.0)  # row 0 = North edge; ir-sim reads x = E, y = N
    plt.imsave(IRSIM_PNG, np.repeat(img[:, :, None], 3, axis=2))


def bench_irsim(yaml_name: str, steps: int, repeat: int) -> dict[str, Any]:
    """Best steps/s of ir-sim in one of its worlds (no rendering)."""
    import irsim

    cwd = os.getcwd()
    os.chdir(IRSIM_DIR)  # ir-sim resolves the map image relative to the working folder
    try:
        env = irsim.make(yaml_name, display=False, disable_all_plot=True, log_level="ERROR")
    finally:
        os.chdir(cwd)
    rng = np.random.default_rng(2)
    rates, resets, cpu = [], [], []
    for r in range(repeat + 1):
        v = rng.uniform(-0.33, 0.33, steps if r else 3)
        w = rng.uniform(-np.pi / 2, np.pi / 2, v.size)
        k = 0
        t0, c0 = time.perf_counter(), time.process_time()
        for vi, wi in zip(v, w, strict=True):
            env.step(np.array([[vi], [wi]]))
            if env.done():
                env.reset()
                k += 1
        if r:
            rates.append(v.size / (time.perf_counter() - t0))
            cpu.append(v.size / (time.process_time() - c0))
            resets.append(k)
    scan = env.get_lidar_scan()
    return {
        "world": yaml_name,
        "steps_per_s": max(rates),
        "steps_per_cpu_s": max(cpu),
        "all": rates,
        "resets": resets,
        "beams": len(scan["ranges"]),
        "version": irsim.__version__,
    }


def profile_single(world: str, steps: int) -> None:
    """Profile one env's steps (cProfile), top 15 functions by internal time."""
    env = gym.make("Corobot-RHC-v0", world=world)
    env.reset(seed=0)
    actions = np.random.default_rng(3).uniform(-1, 1, (steps, 2)).astype(np.float32)
    _run_single(env, actions[:200])
    prof = cProfile.Profile()
    prof.enable()
    _run_single(env, actions)
    prof.disable()
    pstats.Stats(prof).sort_stats("tottime").print_stats(15)


def breakdown(world: str, n: int, steps: int) -> dict[str, float]:
    """CPU µs per env-step of each phase of an n-robot batched step (bench-only wrapping).

    The phases are timed with ``time.process_time`` around the calls a vector-env step makes:
    the fused kernel (:func:`corobot_env.envs.batch._step_world`: kinematics, sensors, EKF,
    cast, scan noise, free space, contact rejection, rewards), the exact contact test, action
    checks, observation and info assembly, autoresets; "draws + Python" is the rest of
    ``RobotBatch.step`` (the per-robot generator calls). The cast's share of the kernel is
    measured by casting the step's scan poses again with the same serial kernel
    (``lidar_boundary.trace_poses``); "kernel without cast" is the difference. The batch runs
    its one-thread kernel here, so the two are comparable (CPU time, not wall time).
    """
    import corobot_env.envs.batch as batch_mod
    import corobot_env.envs.vector as vector_mod
    from corobot_env.envs.lidar import _body_dirs
    from corobot_env.envs.lidar_boundary import _trace_serial, boundary_index

    venv = gym.make_vec(
        "Corobot-RHC-v0", num_envs=n, vectorization_mode="vector_entry_point", world=world
    )
    venv.reset(seed=0)
    env: Any = venv.unwrapped if hasattr(venv, "unwrapped") else venv
    b = env._batch
    batch_mod.PARALLEL_MIN_ROBOTS = n + 1  # the one-thread kernel (bench-only)
    rng = np.random.default_rng(5)
    for _ in range(3):
        venv.step(rng.uniform(-1, 1, (n, 2)))
    spent: dict[str, float] = {}

    def timed(owner: Any, name: str, key: str) -> None:
        fn = getattr(owner, name)

        def wrapper(*a: Any, **k: Any) -> Any:
            c0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                spent[key] = spent.get(key, 0.0) + time.process_time() - c0

        setattr(owner, name, wrapper)

    for name in ("_step_parallel", "_step_serial"):
        timed(batch_mod, name, "fused kernel")
    timed(b, "_collisions", "exact contacts")
    timed(b, "step", "RobotBatch.step")
    timed(vector_mod, "check_actions", "action checks")
    timed(env, "_observations", "observations")
    timed(env, "_infos", "infos")
    timed(env, "_reset_robot", "autoresets")
    lidar = env.config.lidar
    g = b.worlds[0].truth
    ix = boundary_index(g)
    cast = 0.0
    c0 = time.process_time()
    for a in rng.uniform(-1, 1, (steps, n, 2)):
        venv.step(a)
        due = np.flatnonzero(b._scan_due)
        out = np.empty((due.size, lidar.n_beams))
        t0 = time.process_time()
        _trace_serial(
            b._scan_at[due],
            lidar.mount_x_m,
            lidar.mount_y_m,
            lidar.mount_yaw_rad,
            float(g.origin_ne[0]),
            float(g.origin_ne[1]),
            _body_dirs(lidar),
            lidar.angle_min_rad,
            lidar.angle_increment_rad,
            g.resolution_m,
            lidar.range_max_m,
            *ix,  # the BoundaryIndex fields, in the kernel's order
            out,
        )
        cast += time.process_time() - t0
    total = time.process_time() - c0 - cast
    per = 1e6 / (steps * n)
    out_us = {"whole step": total * per}
    for k, v in spent.items():
        out_us[k] = v * per
    out_us["  of which the cast"] = cast * per
    out_us["  kernel without cast"] = (spent.get("fused kernel", 0.0) - cast) * per
    inner = spent.get("fused kernel", 0.0) + spent.get("exact contacts", 0.0)
    out_us["draws + Python in RobotBatch.step"] = (spent.get("RobotBatch.step", 0.0) - inner) * per
    out_us["vector env rest"] = (total - spent.get("RobotBatch.step", 0.0)) * per - sum(
        out_us.get(k, 0.0) for k in ("action checks", "observations", "infos", "autoresets")
    )
    out_us.pop("RobotBatch.step", None)
    return out_us


def _child_batched(n: int, world: str, env_steps: int) -> dict[str, Any]:
    """In a fresh process: env-steps/s, CPU s per env-step and peak RSS of an n-robot batch."""
    import resource

    venv = gym.make_vec(
        "Corobot-RHC-v0", num_envs=n, vectorization_mode="vector_entry_point", world=world
    )
    venv.reset(seed=0)
    rng = np.random.default_rng(5)
    for _ in range(3):  # compile / warm the caches
        venv.step(rng.uniform(-1, 1, (n, 2)))
    actions = rng.uniform(-1, 1, (max(3, env_steps // n), n, 2))
    t0, c0 = time.perf_counter(), time.process_time()
    for a in actions:
        venv.step(a)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    done = actions.shape[0] * n
    status = Path("/proc/self/status").read_text()
    rss = next(int(line.split()[1]) for line in status.splitlines() if line.startswith("VmRSS"))
    import numba

    return {
        "n": n,
        "world": world,
        "threads": numba.get_num_threads(),
        "env_steps": done,
        "env_steps_per_s": done / wall,
        "cpu_s_per_env_step": cpu / done,
        "rss_mb": rss / 1024,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def bench_batched(world: str, sizes: list[int], env_steps: int) -> list[dict[str, Any]]:
    """The native vector env at each batch size, each in its own process (clean memory).

    Memory beyond the world: resident memory after stepping minus that of a batch of 1 (same
    world, same tables, same code), i.e. what the extra robots cost.
    """
    rows = []
    for n in sorted(set([1, *sizes])):
        cmd = [sys.executable, __file__, "--child-batched", str(n), world, str(env_steps)]
        res = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if res.returncode != 0:
            print(f"batched ×{n}: failed: {res.stderr.strip().splitlines()[-1:]}")
            continue
        rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
    one = next((r for r in rows if r["n"] == 1), None)
    for r in rows:
        if one is not None:
            r["rss_beyond_world_mb"] = r["rss_mb"] - one["rss_mb"]
    return [r for r in rows if r["n"] in sizes]


def memory_beyond_world(world: str, n: int) -> dict[str, float]:
    """Bytes a batch of n robots allocates beyond the world (tracemalloc, NumPy included).

    The world and its derived tables (distance field, boundary index) are loaded and built
    first by a batch of one; then the n-robot batch is made, every robot reset and stepped 3
    times, and the traced peak is taken.
    """
    import tracemalloc

    from corobot_env.envs.batch import RobotBatch
    from corobot_env.envs.corobot_rhc import EnvConfig, draw_start_goal
    from corobot_env.worlds import load_world

    cfg = EnvConfig(world=world)
    w = load_world(world)
    rng = np.random.default_rng(0)

    def run(k: int) -> None:
        batch = RobotBatch(cfg, [w] * k)
        for i in range(k):
            r = np.random.default_rng(i)
            batch.reset_robot(i, *draw_start_goal(w, None, cfg, r, {}), r)
        for _ in range(3):
            batch.step(rng.uniform(-1, 1, (k, 2)))

    run(1)  # tables, caches, compiled kernels
    tracemalloc.start()
    run(n)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {"n": n, "peak_mb": peak / 2**20}


PEERS = {"ir-sim": "ir-sim==2.12.*", "irsim-x": "irsim-x"}


def _peer_python(name: str, spec: str, root: Path) -> tuple[Path | None, str]:
    """A venv with ``spec`` installed from PyPI under ``root`` (kept for the next run)."""
    env_dir = root / name
    py = env_dir / "bin" / "python"
    if not py.exists():
        made = subprocess.run(
            [sys.executable, "-m", "venv", str(env_dir)], capture_output=True, text=True
        )
        if made.returncode != 0:
            return None, f"venv failed: {made.stderr.strip()[-200:]}"
        pip = subprocess.run(
            [str(py), "-m", "pip", "install", "-q", spec],
            capture_output=True,
            text=True,
            timeout=900,
        )
        if pip.returncode != 0:
            shutil.rmtree(env_dir, ignore_errors=True)
            return None, f"pip install {spec} failed: {pip.stderr.strip()[-300:]}"
    check = subprocess.run(
        [str(py), "-c", "import irsim; print(getattr(irsim, '__version__', '?'))"],
        capture_output=True,
        text=True,
    )
    if check.returncode != 0:
        return None, f"import irsim failed: {check.stderr.strip()[-200:]}"
    return py, (check.stdout.strip().splitlines() or ["?"])[-1]


def bench_peers(seconds: float, root: Path) -> dict[str, Any]:
    """Each peer from its own venv: ``irsim/irsim_rate.py`` on ``irsim/irsim-world.yaml``.

    The world: 40 random obstacles in 60 × 60 m, one diff-drive robot with a 1081-beam, 270°,
    30 m lidar, 0.1 s steps (the same world for both peers). CPU time is the child's.
    """
    import resource

    out: dict[str, Any] = {}
    for name, spec in PEERS.items():
        py, version = _peer_python(name, spec, root)
        if py is None:
            print(f"peer {name}: skipped ({version})")
            out[name] = {"skipped": version}
            continue
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        res = subprocess.run(
            [
                str(py),
                str(IRSIM_DIR / "irsim_rate.py"),
                str(IRSIM_DIR / "irsim-world.yaml"),
                str(seconds),
            ],
            capture_output=True,
            text=True,
            cwd=IRSIM_DIR,
            check=False,
        )
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if res.returncode != 0:
            print(f"peer {name}: skipped (run failed: {res.stderr.strip()[-200:]})")
            out[name] = {"skipped": "run failed"}
            continue
        rate = float(res.stdout.strip().splitlines()[-1])
        cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
        steps = rate * seconds
        out[name] = {
            "version": version,
            "steps_per_s": rate,
            "cpu_s_per_step": cpu / steps if steps else math.nan,
            "process_wall_s": wall,
        }
        print(
            f"peer {name:8s} {version:10s} {rate:8.1f} steps/s "
            f"({1e3 * out[name]['cpu_s_per_step']:.2f} CPU-ms per step incl. start-up; "
            "irsim-world.yaml)"
        )
    return out


def irsim_section(out: dict[str, Any], args: argparse.Namespace) -> None:
    """Run ir-sim in both worlds and put its figures and the ratios into ``out``."""
    small = next((s for s in out["single"] if s["world"] == "small-test"), None)
    out["irsim"], out["ratio_vs_irsim"], out["ratio_vs_irsim_cpu"] = {}, {}, {}
    steps = {"same-world": args.irsim_steps, "toy-obstacles": args.irsim_toy_steps}
    for key, yaml_name in IRSIM_WORLDS.items():
        try:
            ir = bench_irsim(yaml_name, steps[key], args.repeat)
        except ImportError:
            print("ir-sim: not installed (pip install ir-sim); no ratio")
            break
        out["irsim"][key] = ir
        if small is None:
            print(f"ir-sim {key}: {ir['steps_per_s']:.1f} steps/s (no small-test run: no ratio)")
            continue
        wall = out["ratio_vs_irsim"][key] = small["steps_per_s"] / ir["steps_per_s"]
        cpu = out["ratio_vs_irsim_cpu"][key] = small["steps_per_cpu_s"] / ir["steps_per_cpu_s"]
        print(
            f"ir-sim {ir['version']} {key:13s} {ir['steps_per_s']:8.1f} steps/s, "
            f"{ir['steps_per_cpu_s']:.1f} per CPU-second ({ir['beams']} beams); "
            f"Corobot-RHC-v0 small-test / ir-sim = {wall:.1f}× (wall), {cpu:.1f}× (CPU)"
        )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=3000)
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--worlds", nargs="+", default=["small-test", "freiburg-campus"])
    p.add_argument("--irsim-steps", type=int, default=20, help="steps on the same world")
    p.add_argument("--irsim-toy-steps", type=int, default=500)
    p.add_argument("--no-vector", action="store_true")
    p.add_argument("--profile", action="store_true", help="cProfile of the first world")
    p.add_argument(
        "--breakdown",
        action="store_true",
        help="CPU µs per env-step of each phase of a ×64 batched step",
    )
    p.add_argument("--write-irsim-map", action="store_true")
    p.add_argument("--batched", nargs="*", type=int, default=[8, 64, 256], help="batch sizes")
    p.add_argument("--batched-steps", type=int, default=6000, help="env steps per batch size")
    p.add_argument("--peers", action="store_true", help="ir-sim and irsim-x, own venvs")
    p.add_argument("--peer-seconds", type=float, default=20.0)
    p.add_argument(
        "--peer-dir",
        type=Path,
        default=Path(os.environ.get("COROBOT_CACHE_DIR", "/tmp")) / "bench-peers",
    )
    p.add_argument("--cast-only", action="store_true", help="only the ray cast line")
    p.add_argument("--child-batched", nargs=3, help=argparse.SUPPRESS)
    p.add_argument("--json", type=Path)
    args = p.parse_args()
    if args.child_batched:
        n, world, steps = args.child_batched
        print(json.dumps(_child_batched(int(n), world, int(steps))))
        return
    if args.write_irsim_map:
        write_irsim_map()
    out: dict[str, Any] = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
        "load_avg_before": os.getloadavg(),
        "corobot_env": corobot_env.__version__,
        "gymnasium": gym.__version__,
    }
    print(f"machine {out['machine']}; load average {out['load_avg_before']}")
    cast = out["cast"] = bench_cast(args.worlds[-1])
    print(
        f"ray cast     {cast['world']:16s} {cast['boundary_us_per_scan']:8.0f} µs CPU per "
        f"1081-beam scan (boundary runs; marching {cast['numba_us_per_scan']:.0f} µs; max |Δ| "
        f"{cast['max_abs_diff_m']:.1e} m, {cast['hit_mismatch']} hit mismatches)"
    )
    if args.cast_only:
        print(f"load average after {os.getloadavg()}")
        return
    out["single"] = [bench_single(w, args.steps, args.repeat) for w in args.worlds]
    # steps/s is wall time (what a user sees); steps per CPU-second is this process's own CPU
    # time, the figure that survives a shared, loaded machine.
    for s in out["single"]:
        runs = ", ".join(f"{r:.0f}" for r in s["all"])
        print(
            f"single env   {s['world']:16s} {s['steps_per_s']:8.0f} steps/s (runs {runs}; "
            f"{s['steps_per_cpu_s']:.0f} steps per CPU-second; resets {s['resets']})"
        )
    if not args.no_vector:
        out["vector"] = [
            bench_vector(args.worlds[0], args.steps, m, args.repeat) for m in ("sync", "async")
        ]
        for v in out["vector"]:
            rate = v["env_steps_per_s"]
            print(f"vector ×2    {v['world']:16s} {rate:8.0f} env-steps/s ({v['mode']})")
    batched_and_peers(out, args)
    irsim_section(out, args)
    out["load_avg_after"] = os.getloadavg()
    print(f"load average after {out['load_avg_after']}")
    if args.breakdown:
        world = args.worlds[-1]
        parts = out["breakdown_cpu_us"] = breakdown(world, 64, max(20, args.batched_steps // 64))
        for name, us in parts.items():
            print(f"breakdown ×64 {world:16s} {name:36s} {us:7.1f} CPU-µs per env-step")
    if args.profile:
        profile_single(args.worlds[0], args.steps)
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))


def batched_and_peers(out: dict[str, Any], args: argparse.Namespace) -> None:
    """The batch sizes of ``--batched`` and, with ``--peers``, ir-sim and irsim-x."""
    if args.batched:
        out["batched"] = bench_batched(args.worlds[-1], args.batched, args.batched_steps)
        for r in out["batched"]:
            mem = r.get("rss_beyond_world_mb", math.nan)
            print(
                f"batched ×{r['n']:<4d} {r['world']:16s} {r['env_steps_per_s']:8.0f} env-steps/s, "
                f"{1e6 * r['cpu_s_per_env_step']:.0f} CPU-µs per env-step, RSS "
                f"{r['rss_mb']:.0f} MB ({mem:+.0f} MB vs a batch of 1), "
                f"{r.get('threads', '?')} numba threads"
            )
    if args.batched:
        mem = out["memory_beyond_world"] = memory_beyond_world(args.worlds[-1], max(args.batched))
        print(
            f"memory       ×{mem['n']} robots allocate {mem['peak_mb']:.1f} MB beyond the world "
            "(tracemalloc peak: batch, resets, 3 steps)"
        )
    if args.peers:
        out["peers"] = bench_peers(args.peer_seconds, args.peer_dir)
        rates = [v["steps_per_s"] for v in out["peers"].values() if "steps_per_s" in v]
        campus = out["single"][-1]
        if rates:
            ratio = out["ratio_vs_faster_peer"] = campus["steps_per_s"] / max(rates)
            cpu_peer = min(v["cpu_s_per_step"] for v in out["peers"].values() if "steps_per_s" in v)
            ratio_cpu = out["ratio_vs_faster_peer_cpu"] = cpu_peer * campus["steps_per_cpu_s"]
            print(
                f"single env {campus['world']} / faster peer = {ratio:.1f}× (wall steps/s), "
                f"{ratio_cpu:.1f}× (CPU per step; the peers' CPU includes their start-up); the "
                "peers' world is far simpler than the campus map"
            )


if __name__ == "__main__":
    main()
