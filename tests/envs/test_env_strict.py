"""Case 9 of the reliability issue: the env validates actions and options exactly."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import corobot_env  # noqa: F401  (registers the ids)
from corobot_env.envs import EnvError
from corobot_env.envs.corobot_rhc import check_action, check_reset_options


@pytest.fixture(scope="module")
def env() -> Iterator[gym.Env]:
    e = gym.make("Corobot-RHC-v0", world="small-test")
    e.reset(seed=0)
    yield e
    e.close()


BAD_ACTIONS: list[Any] = [
    np.zeros((1, 2), np.float32),
    np.zeros((2, 1), np.float32),
    np.array([0.1 + 1j, 0.2]),
    "ab",
    np.array(["0.1", "0.2"]),
    [0.1, None],
    np.array([True, False]),
    np.array([0.1, 0.2, 0.3]),
]


@pytest.mark.parametrize("action", BAD_ACTIONS, ids=lambda a: repr(a)[:20])
def test_case9_env_is_lenient_bad_action_shape_or_dtype_raises_env_error(
    env: gym.Env, action: Any
) -> None:
    with pytest.raises(EnvError, match="step: action"):
        env.unwrapped.step(action)


def test_case9_good_actions_still_accepted(env: gym.Env) -> None:
    for a in ([0.1, 0.2], (1, 0), np.array([2.0, -3.0], np.float32), np.array([1, 1], np.int64)):
        obs, *_ = env.unwrapped.step(a)
        assert np.isfinite(obs["pose"]).all()
    assert check_action([5.0, -5.0]).tolist() == [1.0, -1.0]
    assert check_action(np.zeros((4, 2)), n=4).shape == (4, 2)
    with pytest.raises(EnvError, match=r"shape \(4, 2\)"):
        check_action(np.zeros((3, 2)), n=4)


@pytest.mark.parametrize(
    "options",
    [[("start", [0, 0])], {"world": 5}, {"scenario": 7}, "start", {"nope": 1}],
    ids=["list", "world-int", "scenario-int", "str", "unknown-key"],
)
def test_case9_env_is_lenient_bad_reset_options_raise_env_error(env: gym.Env, options: Any) -> None:
    with pytest.raises(EnvError, match="reset: "):
        env.unwrapped.reset(options=options)
    with pytest.raises(EnvError):
        check_reset_options(options)


@pytest.mark.parametrize(
    "kwargs",
    [{"goal_distance_m": v} for v in (5.0, "far", (1.0, float("nan")))],
)
def test_case9_env_is_lenient_bad_make_kwargs_raise_env_error(kwargs: dict[str, Any]) -> None:
    with pytest.raises(EnvError, match="goal_distance_m"):
        gym.make("Corobot-RHC-v0", world="small-test", **kwargs)
