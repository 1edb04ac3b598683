"""Run the thesis closed loop once: env, prior map, RHC + PI, the evaluation loop, the outputs.

:func:`run_demo` builds ``Corobot-RHC-v0`` on the scenario's world, hands the
:class:`~corobot_env.baselines.rhc_policy.RHCPolicy` (thesis settings) its context through
:func:`~corobot_env.evaluation.episode.policy_context` (with the prior map this demo chose),
drives one episode with :func:`~corobot_env.evaluation.episode.run_episode` (the project's one
evaluation loop, measured from the truth) and writes ``summary.json``, ``trace.npz`` and the
figures into the output folder.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from corobot_env.baselines.policy import PolicyContext
from corobot_env.baselines.rhc_policy import RHCPolicy
from corobot_env.demo.config import DemoConfig
from corobot_env.demo.errors import DemoError
from corobot_env.demo.summary import summarize
from corobot_env.demo.trace import DemoTrace, TracingPolicy
from corobot_env.worlds.errors import WorldError

if TYPE_CHECKING:
    from corobot_env.worlds.scenarios import Scenario, Suite


ENV_ID = "Corobot-RHC-v0"


@dataclass(frozen=True)
class Setup:
    """What one run drives on: the world, its suite (if any), the scenario and the map access."""

    world: str
    suite: Suite | None
    scenario: Scenario | None  # None in world mode until the env draws the pair
    map_access: str
    suite_arg: str | None = None  # the suite as given (shipped name or path), for gym.make


@dataclass(frozen=True)
class DemoResult:
    """The outcome of :func:`run_demo`: the summary (as written), the trace and the files."""

    summary: dict[str, Any]
    trace: DemoTrace
    files: list[Path]


def resolve(config: DemoConfig) -> Setup:
    """The suite's scenario (or the world mode's pair, completed later by the env)."""
    from corobot_env.worlds import load_suite

    if config.world is not None:
        return Setup(config.world, None, None, config.map_access or "prior")
    name, sid = config.suite, config.scenario
    if sid is not None and ":" in sid:
        name, _, sid = sid.rpartition(":")
    try:
        suite = load_suite(name)
        scenario = suite.scenario(sid) if sid is not None else _first_test(suite)
    except WorldError as exc:
        raise DemoError(f"demo: {exc}") from exc
    return Setup(suite.world, suite, scenario, config.map_access or suite.map_access, name)


def _first_test(suite: Suite) -> Scenario:
    tests = suite.split("test")
    return tests[0] if tests else suite.scenarios[0]


def make_env(setup: Setup, config: DemoConfig) -> Any:
    """``gym.make("Corobot-RHC-v0", world=…, suite=…, max_episode_steps=…)``."""
    import gymnasium as gym

    import corobot_env  # noqa: F401  (registers the env)

    kwargs: dict[str, Any] = {"world": setup.world, "max_episode_steps": config.max_steps}
    if setup.suite is not None and setup.scenario is not None:  # the env checks the world hash
        kwargs.update(suite=setup.suite_arg, split=setup.scenario.split)
    return gym.make(ENV_ID, **kwargs)


def world_scenario(env: Any, config: DemoConfig) -> Scenario:
    """World mode: the given pair, or the env's reachable draw from the seed, as a Scenario."""
    from corobot_env.envs import EnvError
    from corobot_env.worlds.generate import inflation_m, prove
    from corobot_env.worlds.scenarios import Scenario

    options = {"start": config.start, "goal": config.goal} if config.start is not None else None
    try:
        _, info = env.reset(seed=config.seed, options=options)
    except EnvError as exc:
        raise DemoError(f"demo: {exc}") from exc
    start, goal = np.asarray(info["pose_true"], float), np.asarray(info["goal_ne"], float)
    straight = float(np.hypot(*(goal - start[:2])))
    proof = prove(env.unwrapped.world, inflation_m(), start[:2], goal)
    shortest = proof.shortest_m if proof is not None else straight
    return Scenario(
        id=f"{'given' if options else 'drawn'}-seed{config.seed}",
        split="test",
        start=(float(start[0]), float(start[1]), float(start[2])),
        goal=(float(goal[0]), float(goal[1])),
        shortest_m=max(shortest, 1e-6),
        difficulty=max(shortest / max(straight, 1e-9), 1.0),
    )


def demo_context(
    env: Any, scenario: Scenario, config: DemoConfig, map_access: str
) -> PolicyContext:
    """The evaluation loop's context, with this demo's prior map for ``map_access="prior"``."""
    from corobot_env.demo.priors import prior_map
    from corobot_env.evaluation.episode import policy_context

    ctx = policy_context(env, scenario, "online")
    if map_access == "online":
        return ctx
    world = env.unwrapped.world
    return ctx.replace(map_access="prior", prior_map=prior_map(world, config.prior_map))


def run_demo(config: DemoConfig, out_dir: str | Path | None = None) -> DemoResult:
    """Run one closed-loop episode and (with ``out_dir``) write its summary and figures.

    Raises:
        DemoError: an unknown suite, scenario or world, or a start/goal the env refuses.
    """
    from corobot_env.evaluation.episode import run_episode, truth_clearance

    wall0 = time.perf_counter()
    setup = resolve(config)
    with _stage(config, "world (build or cache load)"):
        env = _make(setup, config)
        scenario = setup.scenario if setup.scenario is not None else world_scenario(env, config)
    with _stage(config, f"prior map ({config.prior_map})" if setup.map_access == "prior" else ""):
        ctx = demo_context(env, scenario, config, setup.map_access)
    policy = _policy(config)
    bar = _LazyBar(config)  # its clock starts at the first step: reset and first plan apart
    tracer = TracingPolicy(policy, on_step=lambda _: bar.update())
    try:
        result = run_episode(
            env,
            tracer,
            scenario,
            config.seed,
            map_access=setup.map_access,
            policy_name=config.planner,
            suite=getattr(setup.suite, "name", ""),
            context=ctx,
        )
    finally:
        bar.close()
    trace = _trace(env, tracer, result, scenario, setup)
    summary = summarize(result, policy, trace, truth_clearance(env), config)
    summary["localizer_matches"] = [policy.stats.matches_accepted, policy.stats.matches]
    match_ms = policy.stats.match_ms
    summary["localize_ms_median"] = float(np.median(match_ms)) if match_ms else math.nan
    summary["wall_s"] = round(time.perf_counter() - wall0, 2)
    files = write_outputs(summary, trace, env, config, out_dir) if out_dir is not None else []
    env.close()
    return DemoResult(summary, trace, files)


def _policy(config: DemoConfig) -> RHCPolicy:
    """``rhc-thesis``: the thesis's RHC; ``rhc``: the same tree guided by the cost-to-go."""
    if config.planner == "rhc":
        from corobot_env.baselines.rhc_guided import GuidedRHCPolicy

        return GuidedRHCPolicy(config.rhc_params(), settings=config.policy_settings())
    return RHCPolicy(config.rhc_params(), settings=config.policy_settings())


def _make(setup: Setup, config: DemoConfig) -> Any:
    from corobot_env.envs import EnvError

    try:
        return make_env(setup, config)
    except EnvError as exc:
        raise DemoError(f"demo: {exc}") from exc


@contextlib.contextmanager
def _stage(config: DemoConfig, what: str) -> Iterator[None]:
    """One progress line for a long stage (``what``: "" for none), with its time."""
    if not (config.progress and what):
        yield
        return
    print(f"  {what} …", end="", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    yield
    print(f" {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)


class _LazyBar:
    """The episode's step bar, opened at the first step (so setup never counts as steps)."""

    def __init__(self, config: DemoConfig) -> None:
        self.config, self.t0 = config, time.perf_counter()
        self.bar: Any = None

    def update(self) -> None:
        if self.bar is None:
            from tqdm import tqdm

            if self.config.progress:
                print(
                    f"  episode start (policy reset, first plan) "
                    f"{time.perf_counter() - self.t0:.1f} s",
                    file=sys.stderr,
                )
            self.bar = tqdm(
                total=self.config.max_steps,
                unit="step",
                desc="  episode",
                disable=not self.config.progress,
                leave=False,
                mininterval=0.5,
                initial=1,
            )
            return
        self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _trace(
    env: Any, tracer: TracingPolicy, result: Any, scenario: Scenario, setup: Setup
) -> DemoTrace:
    base = env.unwrapped
    drive = base.config.drive
    policy = tracer.policy
    where = f"{getattr(setup.suite, 'name', '') or setup.world} / {scenario.id}"
    return DemoTrace(
        true=np.asarray(result.trajectory, dtype=np.float64),
        fused=tracer.fused,
        used=tracer.used,
        plans=list(policy.plans),
        plan_steps=list(tracer.plan_steps),
        dt_s=float(base.config.control_period_s),
        start=np.asarray(scenario.start, dtype=np.float64),
        goal=np.asarray(scenario.goal, dtype=np.float64)[:2],
        goal_tolerance_m=float(base.config.goal_tolerance_m),
        footprint=np.asarray(drive.footprint_corners_body(), dtype=np.float64),
        title=f"{where} · {setup.map_access} map · seed {result.seed}",
        extra={"world": setup.world},
    )


def write_outputs(
    summary: dict[str, Any], trace: DemoTrace, env: Any, config: DemoConfig, out_dir: str | Path
) -> list[Path]:
    """Write ``summary.json``, ``trace.npz`` and the figures into ``out_dir``; their paths."""
    from corobot_env.demo.figures import write_figures

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DemoError(f"demo: cannot create the output folder {out}: {exc}") from exc
    figures = write_figures(trace, env.unwrapped.world, out, config)
    summary["figures"] = [p.name for p in figures]
    files = [_write_summary(summary, out / "summary.json"), _write_trace(trace, out / "trace.npz")]
    return files + figures


def _write_summary(summary: dict[str, Any], path: Path) -> Path:
    path.write_text(json.dumps(_jsonable(summary), indent=1, allow_nan=False) + "\n")
    return path


def _jsonable(value: Any) -> Any:
    """NaN/inf → None, NumPy scalars → Python, recursively."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _plan_goal(plan: Any) -> Any:
    """N-E m the plan aimed at (``Plan.goal``: B, or the reachable point next to it)."""
    goal = getattr(plan, "goal", None)
    return np.full(2, np.nan) if goal is None else np.asarray(goal, dtype=np.float64)[:2]


def _write_trace(trace: DemoTrace, path: Path) -> Path:
    """True and fused poses and every plan's polyline (NED m), for further analysis."""
    polylines = [p.polyline[:, :2] for p in trace.plans]
    counts = np.array([len(p) for p in polylines], dtype=np.int64)
    flat = np.concatenate(polylines) if polylines else np.empty((0, 2))
    np.savez_compressed(
        path,
        true_pose=trace.true,
        fused_pose=trace.fused,
        used_pose=trace.used,
        dt_s=np.float64(trace.dt_s),
        plan_step=np.asarray(trace.plan_steps, dtype=np.int64),
        plan_status=np.array([p.status.value for p in trace.plans], dtype="U8"),
        plan_n_points=counts,
        plan_polyline_ne=flat,
        plan_goal_ne=np.array([_plan_goal(p) for p in trace.plans]).reshape(-1, 2),
        goal_ne=trace.goal,
    )
    return path
