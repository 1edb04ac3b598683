"""The global plan as an observation: features, shaping, training and the deployed policy."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import corobot_env  # noqa: F401
from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.maps import PointClearanceMap
from corobot_env.baselines.rl.config import PlanParams
from corobot_env.baselines.rl.errors import RLError
from corobot_env.baselines.rl.plan_obs import PLAN_DIM, FieldCache, PlanTracker


@pytest.fixture(scope="module")
def wall_map() -> PointClearanceMap:
    """A wall 3 m north of the origin from E −3 to +1 m: the way north passes its east end."""
    wall = [[3.0, e, 0.0] for e in np.arange(-3.0, 1.0, 0.05)]
    return PointClearanceMap(wall, planar=True)


def _obs(n: float, e: float, yaw: float, goal_ne: tuple[float, float]) -> dict[str, Any]:
    d = np.subtract(goal_ne, (n, e))
    bearing = math.atan2(d[1], d[0]) - yaw
    return {
        "pose": np.array([n, e, yaw]),
        "goal": np.array([float(np.hypot(*d)), bearing]),
    }


def test_the_plan_points_round_the_wall_where_the_goal_points_into_it(wall_map: Any) -> None:
    goal = (6.0, 0.0)
    tracker = PlanTracker(PlanParams(enabled=True), FieldCache())
    start = _obs(0.0, 0.0, 0.0, goal)  # facing north, the goal straight ahead behind the wall
    tracker.start(wall_map, start)
    feats, ctg = tracker.features(start)
    assert feats.shape == (PLAN_DIM,) and feats.dtype == np.float32
    assert feats[0] == 1.0 and ctg > 6.0  # on the field; the way is longer than the line
    assert 0.0 < feats[2] <= 1.0  # detour ratio
    far_bearing = math.atan2(feats[5], feats[6])
    assert far_bearing > math.radians(10.0)  # to the right (east), round the wall's open end
    assert abs(float(start["goal"][1])) < 1e-9  # while the goal is dead ahead
    # moving east (towards the opening) is progress along the field, not towards the goal
    tracker.shaping(ctg, float(start["goal"][0]))
    step = _obs(0.0, 0.25, 0.0, goal)
    _, ctg2 = tracker.features(step)
    plan_progress, range_progress = tracker.shaping(ctg2, float(step["goal"][0]))
    assert plan_progress > 0.0 and range_progress <= 0.0


def test_off_the_field_the_plan_falls_back_to_the_goal(wall_map: Any) -> None:
    goal = (6.0, 0.0)
    tracker = PlanTracker(PlanParams(enabled=True))
    tracker.start(wall_map, _obs(0.0, 0.0, 0.0, goal))
    far = _obs(-500.0, 0.0, 0.3, goal)  # outside the field's box
    feats, ctg = tracker.features(far)
    assert feats[0] == 0.0 and feats[1] == 1.0 and math.isinf(ctg)
    b = float(far["goal"][1])
    assert np.allclose(feats[3:], [math.sin(b), math.cos(b)] * 2, atol=1e-6)


def test_fields_are_cached_per_start_and_goal(wall_map: Any) -> None:
    cache = FieldCache(size=2)
    a = cache.get(wall_map, np.array([0.0, 0.0]), np.array([6.0, 0.0]))
    assert cache.get(wall_map, np.array([0.3, 0.2]), np.array([6.05, 0.0])) is a
    cache.get(wall_map, np.array([0.0, 0.0]), np.array([6.0, 4.0]))
    assert cache.builds == 2


def test_a_plan_policy_without_the_prior_map_says_so(wall_map: Any) -> None:
    with pytest.raises(RLError, match=r"prior map.*ppo:ppo-campus-easy"):
        PlanTracker(PlanParams(enabled=True)).start(None, _obs(0.0, 0.0, 0.0, (6.0, 0.0)))


def test_the_plan_needs_an_in_process_vec_env(make_config: Any) -> None:
    from corobot_env.baselines.rl.envs import load_suite, make_vec_env, split_pool

    cfg = make_config(plan={"enabled": True})
    pool, _ = split_pool(load_suite(cfg.suite), cfg)
    with pytest.raises(RLError, match="batched' or 'dummy"):
        make_vec_env(cfg, cfg.suite, pool, n_envs=2, vec_env="subproc")


@pytest.mark.parametrize("vec_env", ["batched", "dummy"])
def test_a_plan_model_trains_and_drives_the_env_through_sb3policy(
    make_config: Any, tmp_path: Path, vec_env: str
) -> None:
    import gymnasium as gym

    from corobot_env.baselines.rl.envs import load_suite
    from corobot_env.baselines.rl.sb3_policy import load_policy
    from corobot_env.baselines.rl.train import train
    from corobot_env.evaluation.episode import run_episode

    cfg = make_config(plan={"enabled": True}, vec_env=vec_env, timesteps=256)
    result = train(cfg, tmp_path / "run")
    suite = load_suite(cfg.suite)
    env = gym.make("Corobot-RHC-v0", world=suite.world, max_episode_steps=20)
    policy = load_policy(result.model_path, "ppo", env=env)
    assert policy.plan is not None
    assert "plan" in policy.model.observation_space.spaces
    scenario = suite.split("test")[0]
    run = run_episode(env, policy, scenario, seed=0, map_access="prior")
    assert run.steps >= 1
    with pytest.raises(BaselineError, match="prior map"):
        run_episode(env, policy, scenario, seed=0, map_access="online")


@pytest.mark.parametrize("use_sde", [False, True])
def test_the_fast_forward_equals_predict(make_config: Any, tmp_path: Path, use_sde: bool) -> None:
    import gymnasium as gym

    from corobot_env.baselines.rl.envs import load_suite
    from corobot_env.baselines.rl.sb3_policy import _mean_action_net, load_policy
    from corobot_env.baselines.rl.train import train

    cfg = make_config(timesteps=128, ppo={"n_steps": 64, "use_sde": use_sde, "net_arch": [16]})
    result = train(cfg, tmp_path / "run")
    env = gym.make("Corobot-RHC-v0", world=load_suite(cfg.suite).world)
    policy = load_policy(result.model_path, "ppo", env=env)
    fast = _mean_action_net(policy.model)
    assert fast is not None
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        o = policy.vecnormalize.normalize_obs(
            {k: np.asarray(v, np.float32) for k, v in obs.items()}
        )
        slow, _ = policy.model.predict(o, deterministic=True)
        assert np.allclose(np.clip(fast(o), -1, 1), slow, atol=1e-6)
        obs, *_ = env.step(policy.act(obs))


def test_a_compacted_model_acts_as_before(make_config: Any, tmp_path: Path) -> None:
    import gymnasium as gym

    from corobot_env.baselines.rl.compact import strip_optimizer
    from corobot_env.baselines.rl.envs import load_suite
    from corobot_env.baselines.rl.sb3_policy import load_policy
    from corobot_env.baselines.rl.train import train

    cfg = make_config(timesteps=128, ppo={"n_steps": 64, "net_arch": [64, 64]})
    model = train(cfg, tmp_path / "run").model_path
    env = gym.make("Corobot-RHC-v0", world=load_suite(cfg.suite).world)
    obs, _ = env.reset(seed=0)
    before = load_policy(model, "ppo", env=env).act(obs)
    size0, size1 = strip_optimizer(model)
    assert size1 < 0.6 * size0
    assert np.array_equal(load_policy(model, "ppo", env=env).act(obs), before)
    with pytest.raises(RLError, match="not a model zip"):
        strip_optimizer(model.with_suffix(".json"))


def test_reverse_driving_is_a_named_penalty_of_the_training_reward(make_config: Any) -> None:
    from corobot_env.baselines.rl.envs import load_suite, make_vec_env, split_pool
    from corobot_env.baselines.rl.plan_obs import PlanObservation

    rewards, terms = [], []
    for weight in (0.0, 0.5):
        cfg = make_config(plan={"enabled": True, "reverse_weight": weight}, seed=3)
        pool, _ = split_pool(load_suite(cfg.suite), cfg)
        venv = make_vec_env(cfg, cfg.suite, pool, n_envs=2, vec_env="dummy")
        plan = venv
        while not isinstance(plan, PlanObservation):
            plan = plan.venv
        plan.seed(3)
        plan.reset()
        plan.step_async(np.array([[-1.0, -1.0], [1.0, 0.6]], dtype=np.float32))
        _, rew, _, infos = plan.step_wait()
        rewards.append(rew)
        terms.append([info["plan_reward_terms"]["reverse"] for info in infos])
        venv.close()
    assert terms[0] == terms[1] == [1.0, 0.0]  # full reverse; forward and turning
    assert np.allclose(rewards[0] - rewards[1], [0.5, 0.0], atol=1e-6)
