"""The env on the real Freiburg campus (slow: the world is built once per session)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import corobot_env  # noqa: F401
from corobot_env.envs import rendering

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def campus() -> gym.Env:
    return gym.make("Corobot-RHC-v0", render_mode="rgb_array", render_view_m=None, render_px=600)


def test_the_default_world_is_the_campus(campus: gym.Env) -> None:
    base = campus.unwrapped
    assert base.world.meta.name == "freiburg-campus" and base.world.meta.kind == "log"
    obs, _ = campus.reset(seed=0)
    assert campus.observation_space.contains(obs)
    for _ in range(20):
        obs, *_ = campus.step([0.5, 0.5])
    assert campus.observation_space.contains(obs)


def test_an_rgb_frame_shows_the_real_campus(campus: gym.Env) -> None:
    campus.reset(seed=0)
    frame = campus.render()
    assert frame.shape == (600, 600, 3)
    px = frame.reshape(-1, 3)
    free = np.all(px == rendering.FREE, axis=1).mean()
    walls = np.all(px == rendering.OCCUPIED, axis=1).mean()
    # The campus's observed free space covers about a third of its bounding square and its
    # buildings' outlines and vegetation a few per cent: a real map, not a blank frame.
    assert 0.2 < free < 0.6 and 0.01 < walls < 0.2
    # Rows of the frame differ (structure), and the map is not symmetric top-bottom.
    assert np.unique(frame.reshape(600, -1), axis=0).shape[0] > 300
    assert not np.array_equal(frame, frame[::-1])


def test_the_thesis_scenario_runs_on_the_campus() -> None:
    env = gym.make("Corobot-RHC-v0", suite="thesis", split="test")
    _, info = env.reset(seed=0)
    assert np.allclose(info["goal_ne"] - info["pose_true"][:2], [-10.0, -10.0])
    for _ in range(10):
        _, _, terminated, _, info = env.step([1.0, 1.0])
    assert not terminated and info["distance_to_goal_m"] < 14.0  # started 14.14 m away
