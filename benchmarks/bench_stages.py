"""Every stage of the pipeline timed on the real data, with peers side by side where installed.

Run: ``python benchmarks/bench_stages.py [--quick]`` (prints Markdown); ``write_results.py``
writes it into ``benchmarks/RESULTS.md``. Stages, in data-flow order:

- fusion and geodesy (with the pymap3d ratio): ``bench_fusion.py``'s functions;
- terrain build / insert / query on the Freiburg campus cloud, plus ``bench_terrain.py`` (which
  runs OctoMap beside ours) when present, else OctoMap's ``OcTree`` here if installed;
- vehicle and LIDAR models: ``bench_models.py``'s functions; env steps/s (and ir-sim):
  ``bench_env.py`` if present, and ``gym.make`` steps/s measured here;
- the world corpus: ``corobot fuse`` and the first world build from an empty cache per log
  (``bench_corpus.py``);
- RHC replan on the campus prior map: ``bench_rhc.py``'s ``time_replans``;
- the guided planners' costs (guided RHC replan with its cost-to-go lookups, the cost-to-go
  field on 40 m × 40 m at 5 cm, one MPPI cycle at 2,000 × 56): ``bench_guided.py`` and
  ``bench_mppi.py``, their output verbatim;
- each baseline's ``act`` in the env on a campus-easy scenario;
- this project's DWA against a straightforward NumPy DWA in the style of PythonRobotics
  (``dynamic_window_approach.py``: Python loops over v and ω samples, a trajectory per sample by
  repeated ``motion`` steps, obstacle cost by broadcasting over the obstacles), on identical
  inputs and sample counts.

Peers' scripts are imported, never copied; their printed output is captured verbatim.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import math
import os
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

Section = tuple[str, str]  # (title, Markdown body)


def peer(name: str) -> Any | None:
    """A sibling benchmark module (``bench_fusion`` …), or None when it does not exist yet."""
    try:
        return importlib.import_module(name)
    except ImportError:
        return None


def captured(fn: Callable[..., object], *args: object) -> str:
    """Run ``fn(*args)`` and return what it printed, as a fenced block."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        fn(*args)
    return "```\n" + buf.getvalue().rstrip() + "\n```"


def timed(fn: Callable[[], object], n: int) -> np.ndarray:
    """Wall times (ms) of ``n`` calls."""
    out = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter()
        fn()
        out[k] = 1e3 * (time.perf_counter() - t0)
    return out


def med_p95(ms: np.ndarray) -> str:
    return f"{np.median(ms):.3f} | {np.percentile(ms, 95):.3f}"


# ------------------------------------------------------------------------------ sections
def fusion(repeat: int) -> Section:
    mod = peer("bench_fusion")
    if mod is None:
        return "Fusion", "bench_fusion.py not present."
    body = captured(mod.bench_registration, repeat) + "\n\n" + captured(mod.bench_geodesy, repeat)
    return "Fusion and geodesy (bench_fusion.py; pymap3d side by side)", body


def terrain(quick: bool) -> Section:
    from corobot_env.terrain import ImplicitTerrain
    from corobot_env.worlds import load_world
    from corobot_env.worlds.load import load_cloud

    cloud = load_cloud("freiburg-campus")
    pts = cloud.points
    t0 = time.perf_counter()
    terrain_map = ImplicitTerrain.build(cloud)
    build_s = time.perf_counter() - t0
    half = ImplicitTerrain.build(pts[: len(pts) // 2])
    t0 = time.perf_counter()
    half.insert(pts[len(pts) // 2 :])
    insert_s = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    q = np.column_stack([rng.uniform(-60, 60, (100_000, 2)), np.zeros(100_000)])
    q_ms = timed(lambda: terrain_map.distance(q), 3 if quick else 5)
    prior = load_world("freiburg-campus").prior()
    lines = [
        "| operation | figure |",
        "| --- | ---: |",
        f"| build, whole cloud ({len(pts):,} points) | {build_s:.2f} s |",
        f"| insert half the cloud into a map of the other half | {insert_s:.2f} s |",
        f"| distance, 100k planar queries | {np.median(q_ms):.1f} ms "
        f"({1e5 / np.median(q_ms) * 1e3 / 1e6:.2f} M queries/s) |",
        f"| the world's cached prior map | {type(prior).__name__}, {prior.nbytes / 1e6:.0f} MB |",
    ]
    body = "\n".join(lines)
    mod = peer("bench_terrain")
    if mod is not None and hasattr(mod, "main"):  # it runs OctoMap (pyoctomap) side by side
        body += "\n\nbench_terrain.py (OctoMap beside ours):\n\n" + _run_main(mod)
    else:
        body += "\n\n" + _octomap(pts, build_s)
    return "Terrain (Freiburg campus cloud)", body


def _octomap(pts: np.ndarray, ours_s: float) -> str:
    try:
        import octomap  # type: ignore[import-not-found, unused-ignore]
    except ImportError:
        return "OctoMap: not installed (PyPI `octomap-python` or `pyoctomap`); no ratio."
    tree = octomap.OcTree(0.1)
    t0 = time.perf_counter()
    tree.insertPointCloud(pts, np.zeros(3))
    theirs = time.perf_counter() - t0
    return (
        f"OctoMap OcTree(0.1 m) insertPointCloud: {theirs:.2f} s; "
        f"ours / OctoMap = {ours_s / theirs:.2f}"
    )


def _run_main(mod: Any, args: list[str] | None = None) -> str:
    argv = sys.argv
    sys.argv = [mod.__name__, *(args or [])]
    try:
        return captured(mod.main)
    finally:
        sys.argv = argv


def models(repeat: int, quick: bool) -> Section:
    mod = peer("bench_models")
    if mod is None:
        return "Vehicle and sensor models", "bench_models.py not present."
    grid, poses, label = mod.campus(10 if quick else 40, False)
    body = captured(mod.bench_kinematics, repeat) + "\n\n"
    body += captured(mod.bench_lidar, grid, poses, label, repeat)
    return "Vehicle and sensor models (bench_models.py)", body


def env_steps(quick: bool) -> Section:
    import gymnasium as gym

    import corobot_env  # noqa: F401

    lines = ["| world | steps/s (random actions, resets included) |", "| --- | ---: |"]
    for world in ("small-test", "freiburg-campus"):
        env = gym.make("Corobot-RHC-v0", world=world)
        env.reset(seed=0)
        env.action_space.seed(0)
        n, t0 = (500 if quick else 3000), time.perf_counter()
        for _ in range(n):
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                env.reset()
        lines.append(f"| {world} | {n / (time.perf_counter() - t0):,.0f} |")
    body = "\n".join(lines)
    mod = peer("bench_env")
    if mod is not None and hasattr(mod, "main"):
        body += (
            "\n\n`bench_env.py --peers` (batched env; ir-sim and irsim-x from their own venvs):\n\n"
        )
        body += _run_main(mod, ["--peers"])
    else:
        body += "\n\nbench_env.py not present: no ir-sim comparison here."
    return "Env step", body


def corpus_speed(quick: bool) -> Section:
    """``corobot fuse`` and the first world build (empty cache) per corpus log (bench_corpus.py)."""
    mod = peer("bench_corpus")
    if mod is None:
        return "World corpus", "bench_corpus.py not present."
    names = ["freiburg-campus", "fr079"] if quick else []
    body = captured(mod.main, ["--names", *names] if names else [])
    return "World corpus: fuse and first build per log (bench_corpus.py)", body


def rhc_replan(quick: bool) -> Section:
    mod = peer("bench_rhc")
    if mod is None:
        return "RHC replan", "bench_rhc.py not present."
    from corobot_env.baselines.rhc_params import RHCParams
    from corobot_env.worlds import load_world

    prior = load_world("freiburg-campus").prior()
    params = RHCParams()
    poses = _campus_poses(prior, params.margin_m(), 60 if quick else 300)
    r = mod.time_replans(params, prior, poses, budget_s=5.0 if quick else 30.0)
    body = (
        "| map | replans | median ms | p95 ms | statuses |\n| --- | ---: | ---: | ---: | --- |\n"
        f"| campus prior (ImplicitTerrain) | {r['n']} | {r['median_ms']:.3f} | "
        f"{r['p95_ms']:.3f} | {r['status']} |"
    )
    return "RHC replan at the thesis parameters (bench_rhc.time_replans)", body


def guided_costs(quick: bool) -> Section:
    guided, mppi = peer("bench_guided"), peer("bench_mppi")
    if guided is None or mppi is None:
        return "Guided planners' cost", "bench_guided.py / bench_mppi.py not present."
    reps = "40" if quick else "100"
    body = captured(guided.main, ["--reps", reps]) + "\n\n"
    body += captured(mppi.main, ["--reps", "60" if quick else "300"])
    return "Guided planners' cost (bench_guided.py, bench_mppi.py)", body


def _campus_poses(cmap: Any, margin: float, n: int) -> list[tuple[np.ndarray, float]]:
    """Poses in free space along the logged drive (scan origins), clear of the margin."""
    from corobot_env.worlds import load_world

    origins = load_world("freiburg-campus").scan_origins_ne
    rng = np.random.default_rng(0)
    pick = origins[rng.choice(len(origins), 4 * n)]
    q = np.column_stack([pick, np.zeros(len(pick))])
    ok = np.asarray(cmap.distance(q)) > margin + 0.1
    return [(p, float(rng.uniform(-math.pi, math.pi))) for p in q[ok][:n]]


def baselines(quick: bool) -> Section:
    import gymnasium as gym

    import corobot_env  # noqa: F401
    from corobot_env.baselines.registry import make_policy
    from corobot_env.evaluation.episode import policy_context
    from corobot_env.worlds import load_suite

    suite = load_suite("campus-easy")
    sc = suite.split("test")[0]
    env = gym.make("Corobot-RHC-v0", world=suite.world)
    lines = ["| policy | act calls | median ms | p95 ms |", "| --- | ---: | ---: | ---: |"]
    for name in ("rhc", "dwa", "astar-pp", "apf"):
        obs, _ = env.reset(seed=0, options={"scenario": sc})
        policy = make_policy(name)
        policy.reset(seed=0, context=policy_context(env, sc, suite.map_access))
        ms = []
        for _ in range(150 if quick else 400):
            t0 = time.perf_counter()
            action = policy.act(obs)
            ms.append(1e3 * (time.perf_counter() - t0))
            obs, _, term, trunc, _ = env.step(action)
            if term or trunc:
                break
        lines.append(f"| {name} | {len(ms)} | {med_p95(np.array(ms))} |")
    title = f"Each policy's act (campus-easy {sc.id}, {suite.map_access} map, in the env)"
    return title, "\n".join(lines)


def dwa_vs_pythonrobotics(quick: bool) -> Section:
    import gymnasium as gym

    import corobot_env  # noqa: F401
    from corobot_env.baselines.dwa import DWAParams, DWAPolicy
    from corobot_env.baselines.maps import scan_points_ned
    from corobot_env.baselines.policy import PolicyContext

    env = gym.make("Corobot-RHC-v0", world="freiburg-campus")
    obs, _ = env.reset(seed=3)
    ctx = PolicyContext(map_access="online")
    ob = scan_points_ned(
        obs["scan"],
        obs["scan_valid"],
        ctx.beam_angles_rad,
        obs["pose"],
        range_min_m=ctx.range_min_m,
        range_max_m=ctx.range_max_m,
    )[:, :2]
    ours = DWAPolicy(DWAParams(localize="none"))  # the DWA alone, as the reference is

    def fresh_act() -> None:
        ours.reset(context=ctx)
        ours.act(obs)

    n = 20 if quick else 60
    ours_ms = timed(fresh_act, n)
    p = ours.params
    state = np.array([*obs["pose"], 0.0, 0.0], dtype=np.float64)
    goal = state[:2] + 5.0
    ref_ms = timed(lambda: pythonrobotics_dwa(state, goal, ob, p.n_v, p.n_omega, p.horizon_s), n)
    body = (
        f"Inputs: one campus scan ({len(ob)} obstacle points), {p.n_v} × {p.n_omega} "
        f"(v, ω) samples, {p.horizon_s} s horizon at 0.1 s.\n\n"
        "| implementation | median ms | p95 ms |\n| --- | ---: | ---: |\n"
        f"| corobot_env DWAPolicy.act (broadcast rollouts) | {med_p95(ours_ms)} |\n"
        f"| NumPy DWA in the style of PythonRobotics | {med_p95(ref_ms)} |\n\n"
        "Ratio (PythonRobotics-style / ours, medians): "
        f"{np.median(ref_ms) / np.median(ours_ms):.1f}×"
    )
    return "DWA against a PythonRobotics-style NumPy DWA", body


def pythonrobotics_dwa(
    x: np.ndarray, goal: np.ndarray, ob: np.ndarray, n_v: int, n_w: int, horizon_s: float
) -> tuple[float, float]:
    """The PythonRobotics DWA loop (Atsushi Sakai's ``dynamic_window_approach.py``), restated.

    ``x = [x, y, yaw, v, ω]``; per (v, ω) sample: ``predict_trajectory`` by repeated ``motion``,
    then to-goal, speed and obstacle costs (the obstacle cost broadcasts over all obstacles).
    """
    max_speed, max_yaw_rate, max_accel, max_delta_yaw = 0.33, math.pi / 2, 1.0, 8.4
    dt, robot_radius = 0.1, 0.21
    dw = [
        max(0.0, x[3] - max_accel * dt),
        min(max_speed, x[3] + max_accel * dt),
        max(-max_yaw_rate, x[4] - max_delta_yaw * dt),
        min(max_yaw_rate, x[4] + max_delta_yaw * dt),
    ]
    best, best_u = math.inf, (0.0, 0.0)
    for v in np.linspace(dw[0], dw[1], n_v):
        for y in np.linspace(dw[2], dw[3], n_w):
            traj = _predict_trajectory(x, v, y, horizon_s, dt)
            dx, dy = goal[0] - traj[-1, 0], goal[1] - traj[-1, 1]
            err = math.atan2(dy, dx) - traj[-1, 2]
            to_goal = abs(math.atan2(math.sin(err), math.cos(err)))
            d = np.hypot(traj[:, None, 0] - ob[None, :, 0], traj[:, None, 1] - ob[None, :, 1])
            ob_cost = math.inf if np.any(d <= robot_radius) else 1.0 / np.min(d)
            cost = 0.15 * to_goal + (max_speed - traj[-1, 3]) + ob_cost
            if cost < best:
                best, best_u = cost, (float(v), float(y))
    return best_u


def _predict_trajectory(
    x0: np.ndarray, v: float, y: float, horizon_s: float, dt: float
) -> np.ndarray:
    x, traj, t = np.array(x0), [np.array(x0)], 0.0
    while t <= horizon_s:
        x = _motion(x, (v, y), dt)
        traj.append(x)
        t += dt
    return np.array(traj)


def _motion(x: np.ndarray, u: tuple[float, float], dt: float) -> np.ndarray:
    out = np.array(x)  # PythonRobotics mutates its input here; this copy does not
    out[2] += u[1] * dt
    out[0] += u[0] * math.cos(out[2]) * dt
    out[1] += u[0] * math.sin(out[2]) * dt
    out[3], out[4] = u
    return out


def bench_loop(quick: bool) -> Section:
    """Where ``corobot bench``'s time goes (profile_bench.py: CPU per act, step, start-up)."""
    mod = peer("profile_bench")
    if mod is None:
        return "Bench episodes", "profile_bench.py not present."
    ids = ["easy-test-030", "easy-test-035"] if quick else []
    argv = ["--scenarios", ",".join(ids)] if ids else []
    body = captured(mod.main, argv)
    return "Bench episodes, CPU time per policy (profile_bench.py, campus-easy test)", body


def rl_throughput(quick: bool) -> Section:
    """PPO training throughput (env steps/s, learning included) of the shipped configs.

    ppo-campus-easy (one world) with its own vec env and with the native batch; ppo-corpus (ten
    worlds, plan observation) with the batch it trains on. Each run is cut short and has no
    evaluation, checkpoints or TensorBoard; the figure is the throughput callback's (env steps
    of ``learn`` over its wall time, the PPO updates included; the first reset, which builds
    the worlds' ray-cast indexes and the first plan fields, is not in it).
    """
    title = "RL training throughput (PPO, the shipped config)"
    if peer("stable_baselines3") is None:
        return title, "stable-baselines3 not installed (`rl` extra): skipped."
    import dataclasses
    import tempfile

    from bench_rl_train import throughput_config

    from corobot_env.baselines.rl.train import train

    runs = (
        ("ppo-campus-easy", 4_096 if quick else 16_384, None),
        ("ppo-corpus", 10_240 if quick else 40_960, "batched"),
    )
    lines = []
    for name, steps, only in runs:
        config = throughput_config(name, steps)
        vec_envs = (only,) if only else tuple(dict.fromkeys((config.vec_env, "batched")))
        for vec_env in vec_envs:
            run = dataclasses.replace(config, vec_env=vec_env)
            cpu0 = time.process_time()
            with tempfile.TemporaryDirectory() as out:
                result = train(run, out)
            cpu = time.process_time() - cpu0
            where = ", ".join(config.suites) if config.suites else config.suite
            lines.append(
                f"`corobot train --config corobot_env/data/policies/{name}.train.toml --vec-env "
                f"{vec_env}` cut to {steps:,} steps (no evaluation, checkpoints or TensorBoard), "
                f"{run.n_envs} envs on {where}, PPO {run.ppo.n_epochs} epochs of "
                f"{run.ppo.batch_size}-sample minibatches per {run.n_envs * run.ppo.n_steps:,} "
                f"steps: {result.steps_this_run:,} env steps in {result.wall_s:.1f} s of `learn` "
                f"= **{result.steps_per_s:,.0f} env steps/s** ({cpu:.1f} CPU-s of this process "
                f"with set-up; load average {os.getloadavg()[0]:.1f}; worker start-up not "
                "included)."
            )
    return title, "\n\n".join(lines)


SECTIONS: dict[str, Callable[[argparse.Namespace], Section]] = {
    "fusion": lambda a: fusion(a.repeat),
    "terrain": lambda a: terrain(a.quick),
    "models": lambda a: models(a.repeat, a.quick),
    "env": lambda a: env_steps(a.quick),
    "corpus": lambda a: corpus_speed(a.quick),
    "rhc": lambda a: rhc_replan(a.quick),
    "guided": lambda a: guided_costs(a.quick),
    "baselines": lambda a: baselines(a.quick),
    "dwa": lambda a: dwa_vs_pythonrobotics(a.quick),
    "bench": lambda a: bench_loop(a.quick),
    "rl": lambda a: rl_throughput(a.quick),
}


def run_all(args: argparse.Namespace) -> list[Section]:
    """Every selected section; a failing one is reported, never hides the others."""
    out = []
    for key, fn in SECTIONS.items():
        if args.only and key not in args.only:
            continue
        t0 = time.perf_counter()
        try:
            title, body = fn(args)
        except Exception as exc:  # report and go on: one broken stage must not hide the rest
            title, body = key, f"failed: {type(exc).__name__}: {exc}"
        out.append((f"{title} ({time.perf_counter() - t0:.0f} s)", body))
        print(f"[bench_stages] {key} done", file=sys.stderr, flush=True)
    return out


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run)")
    ap.add_argument("--repeat", type=int, default=3, help="best of N for the peers' timings")
    ap.add_argument("--only", nargs="*", choices=sorted(SECTIONS), help="run only these")
    return ap


def main() -> None:
    for title, body in run_all(parser().parse_args()):
        print(f"## {title}\n\n{body}\n")


if __name__ == "__main__":
    main()
