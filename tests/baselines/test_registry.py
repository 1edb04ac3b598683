"""make_policy: every name builds a Policy with no arguments; clear errors otherwise."""

from __future__ import annotations

import numpy as np
import pytest

from corobot_env.baselines.dwa import DWAParams
from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.policy import Policy, PolicyContext
from corobot_env.baselines.registry import POLICIES, make_policy, shipped_models

OBS = {
    "scan": np.full(1081, 30.0, np.float32),
    "scan_valid": np.zeros(1081, np.float32),
    "pose": np.zeros(3, np.float32),
    "velocity": np.zeros(2, np.float32),
    "goal": np.array([5.0, 0.3], np.float32),
}


@pytest.mark.parametrize("name", ["rhc", "dwa", "astar-pp", "apf"])
def test_every_planner_builds_with_no_arguments_and_acts(name):
    policy = make_policy(name)
    assert isinstance(policy, Policy)
    policy.reset(seed=0, context=PolicyContext(map_access="online"))
    action = policy.act(OBS)
    assert action.dtype == np.float32 and action.shape == (2,)
    assert np.all(np.abs(action) <= 1.0) and np.all(np.isfinite(action))


def test_names_are_case_insensitive_and_kwargs_reach_the_constructor():
    policy = make_policy(" DWA ", params=DWAParams(n_v=3))
    assert policy.params.n_v == 3  # type: ignore[attr-defined]


def test_unknown_name_lists_the_known_ones():
    known = "known policies: rhc, rhc-thesis, dwa, astar-pp, mppi, apf, ppo"
    with pytest.raises(BaselineError, match=known):
        make_policy("teleport")


def test_ppo_without_a_model_says_how_to_get_one(tmp_path):
    with pytest.raises(BaselineError, match="corobot train"):
        make_policy("ppo", path=str(tmp_path / "missing.zip"))
    if not shipped_models("ppo"):
        with pytest.raises(BaselineError, match="no trained model"):
            make_policy("ppo")


def test_registry_names():
    assert list(POLICIES) == ["rhc", "rhc-thesis", "dwa", "astar-pp", "mppi", "apf", "ppo"]
