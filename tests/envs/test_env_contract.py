"""Contract tests over every registered Corobot id."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import corobot_env  # noqa: F401  (registers the ids)

IDS = sorted(i for i in gym.registry if i.startswith("Corobot"))
KW = {"world": "small-test"}


def _rollout(env: gym.Env, seed: int, n: int) -> list:
    rng = np.random.default_rng(seed)
    out = [env.reset(seed=seed)]
    for _ in range(n):
        step = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        out.append(step)
        if step[2] or step[3]:
            out.append(env.reset())
    return out


def test_the_thesis_env_is_registered_with_a_time_limit() -> None:
    assert "Corobot-RHC-v0" in IDS
    spec = gym.spec("Corobot-RHC-v0")
    assert isinstance(spec.entry_point, str) and spec.max_episode_steps == 1500


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array", **KW)
    check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env(env_id: str) -> None:
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # SB3 warns about anything it dislikes
        sb3_checker.check_env(gym.make(env_id, **KW), warn=True)


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_rollout(env_id: str) -> None:
    a = _rollout(gym.make(env_id, **KW), 7, 40)
    b = _rollout(gym.make(env_id, **KW), 7, 40)
    assert data_equivalence(a, b)
    c = _rollout(gym.make(env_id, **KW), 8, 40)
    assert not data_equivalence(a, c)


@pytest.mark.parametrize("env_id", IDS)
def test_pickled_env_continues_identically(env_id: str) -> None:
    env = gym.make(env_id, **KW)
    _rollout(env, 3, 5)
    clone = pickle.loads(pickle.dumps(env))
    action = np.array([0.4, 0.6], dtype=np.float32)
    assert data_equivalence(env.step(action), clone.step(action))


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", ["sync", "async"])
def test_vector_envs(env_id: str, mode: str) -> None:
    # Async workers are spawned, not forked: a forked child of a process whose numba thread
    # pool already ran (a batched test before this one) is not safe. The single env below
    # compiles and caches the kernels first, so the workers load them instead of racing to.
    vector_kwargs = {"context": "spawn"} if mode == "async" else {}
    warm = gym.make(env_id, **KW)
    warm.reset(seed=0)
    warm.step(warm.action_space.sample())
    warm.close()
    envs = gym.make_vec(
        env_id, num_envs=2, vectorization_mode=mode, vector_kwargs=vector_kwargs, **KW
    )
    try:
        obs, info = envs.reset(seed=[1, 2])
        assert obs["scan"].shape == (2, 1081) and obs["scan"].dtype == np.float32
        assert info["pose_true"].shape == (2, 3)
        for _ in range(5):
            obs, reward, _, _, info = envs.step(envs.action_space.sample())
        assert reward.shape == (2,) and envs.observation_space.contains(obs)
    finally:
        envs.close()
    # Worker 0 of a vector env replays a single env with the same seed.
    single = gym.make(env_id, **KW)
    o0, _ = single.reset(seed=1)
    envs = gym.make_vec(
        env_id, num_envs=2, vectorization_mode=mode, vector_kwargs=vector_kwargs, **KW
    )
    try:
        ov, _ = envs.reset(seed=[1, 2])
        assert np.array_equal(ov["scan"][0], o0["scan"])
    finally:
        envs.close()
