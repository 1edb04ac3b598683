"""Training and evaluation envs: scenario sampling (train split only), curriculum, vectorisation.

:class:`ScenarioSampler` chooses each episode's start and goal from a fixed pool of suite
scenarios (the train split, minus the held-out validation share) and hands them to the env as
``reset`` options; with ``reverse_prob`` it drives a pair goal → start (random start yaw) and
with ``yaw_jitter_rad`` it perturbs the start yaw, so 30 pairs give many distinct episodes
without ever touching the test split. Its curriculum level (the share of the pool, easiest
first) is set from the learner through ``VecEnv.env_method("set_curriculum_level", x)``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from corobot_env.baselines.rl.config import TrainConfig
from corobot_env.baselines.rl.errors import RLError
from corobot_env.baselines.rl.scenario_draw import ScenarioDraw
from corobot_env.envs.rewards import RewardWeights

if TYPE_CHECKING:
    from corobot_env.worlds.scenarios import Suite


ENV_ID = "Corobot-RHC-v0"


class ScenarioSampler(gym.Wrapper):
    """Draw every episode's start/goal with a :class:`ScenarioDraw` (same arguments).

    Args:
        env: a ``Corobot-RHC-v0`` env on the scenarios' world.
        scenarios: the pool (see :class:`ScenarioDraw`).
        mode: ``"random"`` or ``"cycle"``.
        reverse_prob: chance to swap start and goal, 0–1.
        yaw_jitter_rad: start yaw perturbation, rad.
        level: initial curriculum level (0, 1].
    """

    def __init__(
        self,
        env: gym.Env,
        scenarios: Sequence[Any],
        *,
        mode: str = "random",
        reverse_prob: float = 0.0,
        yaw_jitter_rad: float = 0.0,
        level: float = 1.0,
    ) -> None:
        super().__init__(env)
        self.draw = ScenarioDraw(
            scenarios,
            mode=mode,
            reverse_prob=reverse_prob,
            yaw_jitter_rad=yaw_jitter_rad,
            level=level,
        )

    def set_curriculum_level(self, level: float) -> int:
        """Draw from the first ``ceil(level · pool)`` scenarios; returns that count."""
        return self.draw.set_curriculum_level(level)

    @property
    def level(self) -> float:
        """The current curriculum level."""
        return self.draw.level

    @property
    def pool_size(self) -> int:
        """How many scenarios the current level draws from."""
        return self.draw.pool_size

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset on the next drawn scenario (explicit ``options`` pass through unchanged)."""
        if seed is not None:
            self.draw.rng = np.random.default_rng(seed)
        if options:
            return self.env.reset(seed=seed, options=options)
        *first, last = self.draw.options()
        for opts in first:
            try:
                return self.env.reset(seed=seed, options=opts)
            except ValueError:  # EnvError: an augmented start too close to a wall
                pass
        return self.env.reset(seed=seed, options=last)


def load_suite(name: str) -> Suite:
    """A suite by shipped name or path; :class:`RLError` (naming the shipped ones) otherwise."""
    from corobot_env.worlds import WorldError
    from corobot_env.worlds.scenarios import load_suite as _load

    try:
        return _load(name)
    except WorldError as exc:
        raise RLError(f"suite: {exc}") from exc


def split_pool(suite: Suite, config: TrainConfig) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
    """(training pool, validation pool) from the suite's **train** split only.

    Every ``round(1 / val_fraction)``-th train scenario (in id order) is held out for the
    periodic evaluation; with too few scenarios (or ``val_fraction=0``) the validation pool is
    the training pool. The training pool is ranked by the curriculum key when one is enabled.
    """
    train = tuple(sorted(suite.split("train"), key=lambda s: s.id))
    if not train:
        raise RLError(f"suite {suite.name!r} has no train scenarios")
    held: tuple[Any, ...] = ()
    if config.val_fraction > 0 and len(train) >= 4:
        every = max(2, round(1.0 / config.val_fraction))
        held = train[every - 1 :: every]
    pool = tuple(s for s in train if s not in held)
    if config.curriculum.enabled:
        key = config.curriculum.key
        pool = tuple(sorted(pool, key=lambda s: (getattr(s, key), s.id)))
    return pool, (held or pool)


def env_kwargs(config: TrainConfig, suite_ref: str) -> dict[str, Any]:
    """``gym.make`` arguments of the training envs (the suite's world, train split).

    The reward weights go in only when the config changes them from the env's defaults.
    """
    kwargs: dict[str, Any] = {"suite": suite_ref, "split": "train"}
    if config.max_episode_steps:
        kwargs["max_episode_steps"] = config.max_episode_steps
    if config.reward != RewardWeights():  # training reward weights (evaluation counts success)
        kwargs["reward"] = dataclasses.asdict(config.reward)
    return kwargs


def make_env_fn(
    config: TrainConfig,
    suite_ref: str,
    scenarios: Sequence[Any],
    *,
    mode: str = "random",
    monitor_file: str | None = None,
) -> Callable[[], gym.Env]:
    """A picklable factory of one sampled, monitored ``Corobot-RHC-v0``."""
    level = config.curriculum.level(0.0)
    augment = mode == "random"

    def make() -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        import corobot_env  # noqa: F401  (registers the env)

        env = gym.make(ENV_ID, **env_kwargs(config, suite_ref))
        env = ScenarioSampler(
            env,
            scenarios,
            mode=mode,
            level=level,
            reverse_prob=config.reverse_prob if augment else 0.0,
            yaw_jitter_rad=math.radians(config.yaw_jitter_deg) if augment else 0.0,
        )
        return Monitor(env, filename=monitor_file, info_keywords=("is_success",))

    return make


def make_vec_env(
    config: TrainConfig,
    suite_ref: str,
    scenarios: Sequence[Any],
    *,
    n_envs: int,
    vec_env: str,
    mode: str = "random",
    monitor_dir: Path | None = None,
    training: bool = True,
) -> Any:
    """``n_envs`` sampled envs in a Subproc/Dummy/batched VecEnv under a ``VecNormalize``.

    ``vec_env="batched"``: all robots in one native batch (:mod:`.batched`), no processes.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if vec_env == "batched":
        venv: Any = _batched(config, suite_ref, scenarios, n_envs, mode, monitor_dir)
        return finish_vec_env(venv, config, training)
    fns = [
        make_env_fn(
            config,
            suite_ref,
            scenarios,
            mode=mode,
            monitor_file=str(monitor_dir / f"env{k}") if monitor_dir is not None else None,
        )
        for k in range(n_envs)
    ]
    venv = SubprocVecEnv(fns) if vec_env == "subproc" and n_envs > 1 else DummyVecEnv(fns)
    return finish_vec_env(venv, config, training)


def _batched(
    config: TrainConfig,
    suite_ref: str,
    scenarios: Sequence[Any],
    n_envs: int,
    mode: str,
    monitor_dir: Path | None,
) -> Any:
    """The batched SB3 VecEnv: one ``CorobotVectorEnv``, one :class:`ScenarioDraw` per robot."""
    import corobot_env  # noqa: F401  (registers the env)
    from corobot_env.baselines.rl.batched import BatchedVecEnv

    augment = mode == "random"
    vec = gym.make_vec(
        ENV_ID,
        num_envs=n_envs,
        vectorization_mode="vector_entry_point",
        **env_kwargs(config, suite_ref),
    )
    draws = [
        ScenarioDraw(
            scenarios,
            mode=mode,
            level=config.curriculum.level(0.0),
            reverse_prob=config.reverse_prob if augment else 0.0,
            yaw_jitter_rad=math.radians(config.yaw_jitter_deg) if augment else 0.0,
        )
        for _ in range(n_envs)
    ]
    return BatchedVecEnv(vec, draws, monitor_dir)


def finish_vec_env(venv: Any, config: TrainConfig, training: bool) -> Any:
    """The sensor randomisation (when enabled) and ``VecNormalize`` on top.

    Evaluation envs get the randomiser switched off (observations pass through): SB3 syncs the
    normalisation statistics along wrapper chains of the same shape. With ``[plan]`` enabled the
    plan observation (:mod:`.plan_obs`) comes first, on every env (its reward shaping and reverse
    penalty on the training envs only).
    """
    if config.plan.enabled:
        import dataclasses

        from corobot_env.baselines.rl.plan_obs import PlanObservation

        params = (
            config.plan
            if training
            else dataclasses.replace(config.plan, shaping=False, reverse_weight=0.0)
        )
        venv = PlanObservation(venv, params, progress_weight=config.reward.progress)
    if config.randomize.enabled:
        from corobot_env.baselines.rl.randomize import ObservationRandomizer

        range_max = float(venv.observation_space["scan"].high.max())
        venv = ObservationRandomizer(
            venv, config.randomize, range_max, seed=config.seed, active=training
        )
    return _normalize(venv, config, training)


def _normalize(venv: Any, config: TrainConfig, training: bool) -> Any:
    from stable_baselines3.common.vec_env import VecNormalize

    return VecNormalize(
        venv,
        training=training,
        norm_obs=bool(config.normalize_obs_keys),
        norm_reward=config.normalize_reward and training,
        norm_obs_keys=list(config.normalize_obs_keys) or None,
        clip_obs=config.clip_obs,
        gamma=config.algo_params.gamma,
    )
