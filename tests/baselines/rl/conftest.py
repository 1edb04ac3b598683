"""Fixtures of the RL tests: a tiny suite on the shipped ``small-test`` world, tiny configs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")


@pytest.fixture(scope="session")
def tiny_suite(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 4-train/2-test easy suite on ``small-test``, proved by the worlds package's generator."""
    from corobot_env.worlds import generate, load_world

    world = load_world("small-test")
    scenarios = generate.campus_scenarios(world, np.random.default_rng(0), "easy", 4, 2)
    suite = generate.make_suite(world, "tiny", scenarios, {})
    return suite.save(tmp_path_factory.mktemp("suite") / "tiny.json")


@pytest.fixture(scope="session")
def make_config(tiny_suite: Path):
    """A factory of configs small enough for a unit test (in-process envs, tiny nets)."""
    return lambda algo="ppo", **changes: _tiny_config(tiny_suite, algo, **changes)


def _tiny_config(suite: Path, algo: str = "ppo", **changes: object):
    from corobot_env.baselines.rl.config import PPOParams, SACParams, TrainConfig

    base = TrainConfig(
        algo=algo,
        suite=str(suite),
        timesteps=512,
        n_envs=2,
        vec_env="dummy",
        max_episode_steps=100,
        eval_freq=0,
        checkpoint_freq=0,
        progress_bar=False,
        tensorboard=False,
        ppo=PPOParams(n_steps=128, batch_size=64, n_epochs=2, net_arch=(16,)),
        sac=SACParams(
            buffer_size=2000,
            batch_size=32,
            learning_starts=100,
            train_freq=4,
            gradient_steps=1,
            net_arch=(16,),
        ),
    )
    return base.replace(**changes) if changes else base
