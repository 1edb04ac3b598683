"""The shipped policies: present, loadable with the rl extra, made for the current env layout."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import corobot_env  # noqa: F401
from corobot_env.baselines.rl.checkpoints import shipped_policies, shipped_policy_path, stem_of
from corobot_env.baselines.rl.layout import digest, env_layout, layout_of
from corobot_env.baselines.rl.sb3_policy import load_policy

SHIPPED = shipped_policies("ppo")


def _side(model: Path) -> dict:
    stem = stem_of(model)
    return json.loads(stem.with_name(stem.name + ".json").read_text())


def test_the_reproducible_single_world_policy_is_still_shipped() -> None:
    assert shipped_policy_path("ppo", "ppo-campus-easy").stem == "ppo-campus-easy"
    assert shipped_policy_path("ppo", "campus-easy").stem == "ppo-campus-easy"


@pytest.mark.parametrize("model", SHIPPED, ids=lambda p: p.stem)
def test_shipped_policy_files_are_complete_and_small(model: Path) -> None:
    stem = stem_of(model)
    for suffix in (".vecnormalize.npz", ".json", ".curve.png", ".eval.json", ".train.toml"):
        assert stem.with_name(stem.name + suffix).is_file(), suffix
    assert model.stat().st_size < 400_000  # a small MLP, "a few hundred kB at most"
    assert not list(model.parent.glob("*.pkl"))  # nothing that would need unpickling


@pytest.mark.parametrize("model", SHIPPED, ids=lambda p: p.stem)
def test_shipped_policy_matches_this_env_and_drives_it(model: Path) -> None:
    env = gym.make("Corobot-RHC-v0", world="small-test")
    policy = load_policy(model, "ppo", env=env)  # raises on another layout
    side = policy.checkpoint.meta
    feats = side["layout"]["features"]
    if policy.plan is None:
        assert side["layout_digest"] == digest(env_layout(env, features=feats))
        context = None
    else:  # the plan observation: the env's keys + "plan", built from the prior map
        from corobot_env.baselines.rl.plan_obs import with_plan
        from corobot_env.evaluation.episode import policy_context

        space = with_plan(env.observation_space)
        beams = env.unwrapped.beam_angles
        assert side["layout_digest"] == digest(
            layout_of(space, beam_angles_rad=beams, features=feats)
        )
        context = policy_context(env, None, "prior")
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0, context=context)
    for _ in range(3):
        a = policy.act(obs)
        assert a.shape == (2,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
        obs, *_ = env.step(a)
    env.close()


@pytest.mark.parametrize("model", SHIPPED, ids=lambda p: p.stem)
def test_shipped_evaluation_is_of_the_shipped_model_on_a_test_split(model: Path) -> None:
    stem = stem_of(model)
    side = _side(model)
    ev = json.loads(stem.with_name(stem.name + ".eval.json").read_text())
    assert ev["split"] == "test"
    assert ev["layout_digest"] == side["layout_digest"]
    assert ev["num_timesteps"] == side["num_timesteps"]
    assert ev["summary"]["success_rate"] == pytest.approx(ev["successes"] / ev["episodes"])


def _documented_build(world_hash: str) -> None:
    # trained on an earlier build of the world: docs/rl.md must say so, naming that build
    docs = (Path(__file__).parents[3] / "docs" / "rl.md").read_text(encoding="utf-8")
    assert f"`{world_hash[:8]}…`" in docs, "retrain, or document the build"


@pytest.mark.parametrize("model", SHIPPED, ids=lambda p: p.stem)
def test_shipped_policy_was_trained_on_train_splits_only(model: Path) -> None:
    from corobot_env.worlds.scenarios import load_suite

    side = _side(model)
    if "suites" not in side["suite"]:  # one suite: plain scenario ids
        suite = load_suite(side["suite"]["name"])
        if side["suite"]["world_hash"] != suite.world_hash:
            _documented_build(side["suite"]["world_hash"])
        seen = set(side["train_scenarios"]) | set(side["validation_scenarios"])
        assert seen <= {s.id for s in suite.split("train")}
        assert not seen & {s.id for s in suite.split("test")}
        return
    worlds = side["suite"]["worlds"]
    for ref in side["train_scenarios"] + side["validation_scenarios"]:  # "suite:id"
        name, _, sid = ref.rpartition(":")
        suite = load_suite(name)
        if worlds[suite.world] != suite.world_hash:
            _documented_build(worlds[suite.world])
        assert sid in {s.id for s in suite.split("train")}, ref
    excluded = set(side["suite"]["exclude_worlds"])
    assert not excluded & set(worlds)
