"""The native vector env: N robots in one RobotBatch equal N single envs; errors; rendering."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import corobot_env  # noqa: F401  (registers the env)
from corobot_env.envs import EnvError
from corobot_env.envs.rewards import RewardWeights, total_reward
from corobot_env.envs.vector import CorobotVectorEnv

KW = {"world": "small-test", "goal_distance_m": (0.6, 2.0)}
STEPS = 40  # short episodes: truncations, goals and collisions within a short rollout


def _vec(n: int, **kw: object) -> CorobotVectorEnv:
    env = gym.make_vec(
        "Corobot-RHC-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        max_episode_steps=STEPS,
        **{**KW, **kw},
    )
    assert isinstance(env, CorobotVectorEnv)
    return env


def _same_info(vec_info: dict, single: dict) -> None:
    assert sorted(vec_info) == sorted(single)
    for k, v in single.items():
        if isinstance(v, dict):
            assert vec_info[k] == v, k
        else:
            np.testing.assert_array_equal(vec_info[k], v, err_msg=k)


def test_batch_equals_single_envs_over_a_rollout() -> None:
    from corobot_env.envs.batch import PARALLEL_MIN_ROBOTS

    n, seed = PARALLEL_MIN_ROBOTS, 11  # the batch runs the parallel kernels, the singles serial
    venv = _vec(n)
    singles = [gym.make("Corobot-RHC-v0", max_episode_steps=STEPS, **KW) for _ in range(n)]
    obs, infos = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        o, info = env.reset(seed=seed + i)
        for k in o:
            np.testing.assert_array_equal(obs[k][i], o[k])
        _same_info(venv.robot_info(infos, i), info)
    actions = np.random.default_rng(0).uniform(-1, 1, (150, n, 2)).astype(np.float32)
    actions[:, :, :] += [0.6, 0.6]  # mostly forward: reaches goals and walls
    ended = 0
    for a in np.clip(actions, -1, 1):
        obs, rew, term, trunc, infos = venv.step(a)
        for i, env in enumerate(singles):
            o, r, te, tr, info = env.step(a[i])
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
            # the kernel's reward is the reference weighted sum of its terms
            assert r == pytest.approx(
                total_reward(info["reward_terms"], RewardWeights()), abs=1e-12
            )
            if te or tr:
                ended += 1
                assert infos["_final_obs"][i]
                for k in o:
                    np.testing.assert_array_equal(infos["final_obs"][i][k], o[k])
                _same_info(venv.robot_info(infos["final_info"], i), info)
                o, _ = env.reset()
            for k in o:
                np.testing.assert_array_equal(obs[k][i], o[k])
    assert ended >= n  # the rollout crossed episode ends (autoreset tested)


def test_a_collision_in_the_batch_equals_the_single_env() -> None:
    # The kernel flags the robot (distance-field rejection fails), the exact test finds the
    # contact and fixes the robot's flags, terms and reward: as in a batch of one.
    from corobot_env.worlds import load_world

    world = load_world("small-test")
    g = world.truth
    r = g.resolution_m
    near = np.argwhere(world.free & (g.distance_m > 0.3) & (g.distance_m < 0.4))
    p = g.origin_ne + (near[len(near) // 2] + 0.5) * r
    cands = g.origin_ne + (np.argwhere(world.free & (g.distance_m > 1.0)) + 0.5) * r
    goal = cands[np.argmax(world.clearance_m(cands) > 0.5)]  # clear of unobserved space too
    occ = g.origin_ne + (np.argwhere(g.occupied) + 0.5) * r
    to = occ[np.argmin(np.hypot(*(occ - p).T))] - p  # towards the nearest obstacle
    start = [p[0], p[1], float(np.arctan2(to[1], to[0]))]
    n = 4
    venv = _vec(n)
    singles = [gym.make("Corobot-RHC-v0", max_episode_steps=STEPS, **KW) for _ in range(n)]
    opts = {"start": start, "goal": goal.tolist()}
    venv.reset(seed=5, options=opts)
    for i, env in enumerate(singles):
        env.reset(seed=5 + i, options=opts)
    collided = 0
    for _ in range(30):
        _, rew, term, _, infos = venv.step(np.ones((n, 2)))
        for i, env in enumerate(singles):
            _, r_i, te, _, info = env.step(np.ones(2))
            assert (rew[i], term[i]) == (r_i, te)
            if info["collision"]:
                collided += 1
                _same_info(venv.robot_info(infos["final_info"], i), info)
                assert info["reward_terms"]["collision"] == 1.0 and not info["is_success"]
                assert r_i == pytest.approx(total_reward(info["reward_terms"], RewardWeights()))
        if term.any():
            break
    assert collided == n  # every robot drove into the obstacle on the same step


def test_same_seeds_give_bit_identical_rollouts() -> None:
    runs = []
    for _ in range(2):
        venv = _vec(4)
        obs, _ = venv.reset(seed=5)
        out = [obs["scan"].copy()]
        rng = np.random.default_rng(1)
        for _ in range(30):
            obs, rew, *_ = venv.step(rng.uniform(-1, 1, (4, 2)))
            out += [obs["scan"].copy(), obs["pose"].copy(), rew.copy()]
        runs.append(out)
    for a, b in zip(*runs, strict=True):
        assert a.tobytes() == b.tobytes()


def test_bad_actions_name_the_robot_and_change_nothing() -> None:
    venv, twin = _vec(4), _vec(4)
    venv.reset(seed=2)
    twin.reset(seed=2)
    with pytest.raises(EnvError, match=r"shape \(4, 2\)"):
        venv.step(np.zeros((3, 2)))
    bad = np.zeros((4, 2))
    bad[2, 1] = np.nan
    with pytest.raises(EnvError, match="robot 2"):
        venv.step(bad)
    bad[2, 1] = np.inf
    with pytest.raises(EnvError, match="robot 2"):
        venv.step(bad)
    good = np.full((4, 2), 0.4)
    obs_a, rew_a, *_ = venv.step(good)
    obs_b, rew_b, *_ = twin.step(good)
    for k in obs_a:
        np.testing.assert_array_equal(obs_a[k], obs_b[k])
    np.testing.assert_array_equal(rew_a, rew_b)


def test_spaces_seeding_and_render() -> None:
    venv = _vec(4, render_mode="rgb_array", render_px=64)
    single = gym.make("Corobot-RHC-v0", world="small-test")
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.observation_space["scan"].shape == (4, 1081)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, _ = venv.reset(seed=[7, 8, 9, 10])
    obs2, _ = _vec(4).reset(seed=7)
    np.testing.assert_array_equal(obs["scan"], obs2["scan"])
    assert venv.observation_space.contains(obs)
    assert venv.render().shape == (64, 64, 3)
    venv.render_robot = None
    assert venv.render().shape == (128, 128, 3)


def test_one_world_per_robot() -> None:
    venv = _vec(2, worlds=["small-test", "small-test"])
    obs, _ = venv.reset(seed=0)
    assert obs["scan"].shape == (2, 1081)
    with pytest.raises(EnvError, match="worlds"):
        _vec(3, worlds=["small-test"])


def test_bad_reset_options_and_partial_resets() -> None:
    venv = _vec(3)
    with pytest.raises(EnvError, match="unknown options"):
        venv.reset(seed=0, options={"stat": [0, 0]})
    with pytest.raises(EnvError, match="first reset"):
        venv.reset(seed=0, options={"reset_mask": [True, False, True]})
    venv.reset(seed=0)
    pose1 = venv._batch.pose[1].copy()
    venv.step(np.full((3, 2), 0.5))
    moved = venv._batch.pose[1].copy()
    venv.reset(options={"reset_mask": np.array([True, False, False])})
    np.testing.assert_array_equal(venv._batch.pose[1], moved)  # robot 1 kept its episode
    assert not np.array_equal(moved, pose1)
