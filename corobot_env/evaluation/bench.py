"""Policy × scenario × seed grids through the one evaluation loop, on any executor.

A :class:`EpisodeTask` names everything an episode needs as picklable data (the suite, the
scenario id, the policy's registry name and arguments, the seed, the env factory), so the same
task runs in this process, in a spawned worker or on a Ray node and gives the same result.
Each worker keeps one env per (factory, world, arguments) for all its episodes.

Seeds: ``seeds=N`` runs seeds ``seed0 … seed0 + N − 1`` for every (policy, scenario); one seed
gives every policy the same env noise. The suite's ``map_access`` is passed to every episode.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from corobot_env.evaluation.episode import SAFETY_DISTANCE_M, EpisodeResult, run_episode
from corobot_env.evaluation.errors import EvaluationError
from corobot_env.evaluation.executors import Progress, execute

if TYPE_CHECKING:
    from corobot_env.worlds.grid import OccupancyGrid2D
    from corobot_env.worlds.scenarios import Suite


ENV_ID = "Corobot-RHC-v0"
EnvFactory = Callable[..., Any]
_ENVS: dict[Any, Any] = {}


def make_corobot_env(world: str, **kwargs: Any) -> Any:
    """``gym.make("Corobot-RHC-v0", world=world, **kwargs)`` (registers the env first)."""
    import gymnasium as gym

    import corobot_env  # noqa: F401  (registers Corobot-RHC-v0)

    return gym.make(ENV_ID, world=world, **kwargs)


@dataclass(frozen=True)
class EpisodeTask:
    """One episode as picklable data.

    Attributes:
        suite: the :class:`~corobot_env.worlds.scenarios.Suite` (its world and map_access).
        scenario_id: which scenario of the suite.
        policy: registry name (:func:`~corobot_env.baselines.registry.make_policy`).
        seed: env and policy seed.
        policy_kwargs: constructor arguments of the policy, as (key, value) pairs.
        env_factory: module-level callable ``factory(world, **env_kwargs) -> env``.
        env_kwargs: its keyword arguments, as (key, value) pairs.
        safety_distance_m: threshold of ``unsafe_time_frac``, m.
    """

    suite: Suite
    scenario_id: str
    policy: str
    seed: int
    policy_kwargs: tuple[tuple[str, Any], ...] = ()
    env_factory: EnvFactory = make_corobot_env
    env_kwargs: tuple[tuple[str, Any], ...] = ()
    safety_distance_m: float = SAFETY_DISTANCE_M


def _env_for(task: EpisodeTask) -> Any:
    key = (task.env_factory, task.suite.world, task.env_kwargs)
    if key not in _ENVS:
        _ENVS[key] = task.env_factory(task.suite.world, **dict(task.env_kwargs))
    return _ENVS[key]


def run_task(task: EpisodeTask) -> EpisodeResult:
    """Run one task in this process (the function every executor calls)."""
    from corobot_env.baselines.registry import make_policy

    env = _env_for(task)
    policy = make_policy(task.policy, **dict(task.policy_kwargs))
    return run_episode(
        env,
        policy,
        task.suite.scenario(task.scenario_id),
        task.seed,
        map_access=task.suite.map_access,
        policy_name=task.policy,
        suite=task.suite.name,
        safety_distance_m=task.safety_distance_m,
    )


def make_tasks(
    suite: Suite,
    policies: Sequence[str],
    seeds: int | Sequence[int],
    *,
    seed0: int = 0,
    split: str | None = None,
    scenario_ids: Sequence[str] | None = None,
    policy_kwargs: dict[str, dict[str, Any]] | None = None,
    env_factory: EnvFactory = make_corobot_env,
    env_kwargs: dict[str, Any] | None = None,
    safety_distance_m: float = SAFETY_DISTANCE_M,
) -> list[EpisodeTask]:
    """Every (policy, scenario, seed) of a suite as tasks, in that nesting order."""
    safety = safety_distance_m
    from corobot_env.baselines.registry import POLICIES

    if not policies:
        raise EvaluationError("no policies given; e.g. --policies rhc,dwa,astar-pp,apf")
    unknown = [p for p in policies if p not in POLICIES]
    if unknown:
        raise EvaluationError(
            f"unknown policy {unknown[0]!r}; known policies: {', '.join(POLICIES)}"
        )
    seed_list = list(range(seed0, seed0 + seeds)) if isinstance(seeds, int) else list(seeds)
    if not seed_list:
        raise EvaluationError(f"seeds={seeds!r}: need at least one seed")
    scenarios = suite.split(split) if split else suite.scenarios
    if scenario_ids:
        scenarios = tuple(suite.scenario(s) for s in scenario_ids)
    if not scenarios:
        raise EvaluationError(f"suite {suite.name!r} has no scenarios in split {split!r}")
    kwargs = policy_kwargs or {}
    env_kw = tuple(sorted({**suite_env_kwargs(suite), **(env_kwargs or {})}.items()))
    out = []
    for p in policies:
        pk = tuple(sorted(kwargs.get(p, {}).items()))
        for s in scenarios:
            for seed in seed_list:
                out.append(EpisodeTask(suite, s.id, p, seed, pk, env_factory, env_kw, safety))
    return out


def suite_env_kwargs(suite: Any) -> dict[str, Any]:
    """The env settings a suite's rules fix (``Suite.env_kwargs``; empty for other suites)."""
    return dict(getattr(suite, "env_kwargs", {}) or {})


def run_bench(
    tasks: Sequence[EpisodeTask],
    *,
    executor: str = "process",
    workers: int | None = None,
    address: str | None = None,
    progress: Progress | None = None,
) -> list[EpisodeResult]:
    """Run the tasks on the executor; results in task order."""
    kwargs: dict[str, Any] = {"workers": workers, "address": address, "progress": progress}
    return execute(run_task, list(tasks), executor=executor, **kwargs)


def world_truth(task: EpisodeTask) -> OccupancyGrid2D:
    """The truth grid of a task's world (for plots), from an env built in this process.

    A scenario on its own world (a BARN suite's) gets that world's truth.
    """
    own = getattr(task.suite.scenario(task.scenario_id), "world", "")
    if own:
        from corobot_env.worlds import load_world

        own_truth: OccupancyGrid2D = load_world(own).truth
        return own_truth
    env = _env_for(task)
    truth: OccupancyGrid2D = env.unwrapped.world.truth
    return truth
