"""The shipped policy: present, loadable with the rl extra, made for the current env layout."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import corobot_env  # noqa: F401
from corobot_env.baselines.rl.checkpoints import shipped_policy_path, stem_of
from corobot_env.baselines.rl.layout import digest, env_layout
from corobot_env.baselines.rl.sb3_policy import load_policy


def test_shipped_policy_files_are_complete_and_small() -> None:
    model = shipped_policy_path("ppo")
    stem = stem_of(model)
    for suffix in (".vecnormalize.npz", ".json", ".curve.png", ".eval.json", ".train.toml"):
        assert stem.with_name(stem.name + suffix).is_file(), suffix
    assert model.stat().st_size < 400_000  # a small MLP, "a few hundred kB at most"
    assert not list(model.parent.glob("*.pkl"))  # nothing that would need unpickling


def test_shipped_policy_matches_this_env_and_drives_it() -> None:
    env = gym.make("Corobot-RHC-v0", world="small-test")
    policy = load_policy(shipped_policy_path("ppo"), "ppo", env=env)  # raises on another layout
    side = policy.checkpoint.meta
    assert side["layout_digest"] == digest(env_layout(env, features=side["layout"]["features"]))
    assert side["suite"]["name"] == "campus-easy"
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    for _ in range(3):
        a = policy.act(obs)
        assert a.shape == (2,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
        obs, *_ = env.step(a)
    env.close()


def test_shipped_evaluation_is_of_the_shipped_model_on_the_test_split() -> None:
    stem = stem_of(shipped_policy_path("ppo"))
    side = json.loads(stem.with_name(stem.name + ".json").read_text())
    ev = json.loads(stem.with_name(stem.name + ".eval.json").read_text())
    assert ev["split"] == "test" and ev["suite"] == "campus-easy"
    assert ev["layout_digest"] == side["layout_digest"]
    assert ev["num_timesteps"] == side["num_timesteps"]
    assert ev["summary"]["success_rate"] == pytest.approx(ev["successes"] / ev["episodes"])


def test_shipped_policy_was_trained_on_the_current_suite_train_split_only() -> None:
    from corobot_env.worlds.scenarios import load_suite

    stem = stem_of(shipped_policy_path("ppo"))
    side = json.loads(stem.with_name(stem.name + ".json").read_text())
    suite = load_suite(side["suite"]["name"])
    assert side["suite"]["world_hash"] == suite.world_hash  # else: retrain (new world/suite)
    seen = set(side["train_scenarios"]) | set(side["validation_scenarios"])
    assert seen <= {s.id for s in suite.split("train")}
    assert not seen & {s.id for s in suite.split("test")}
