"""The loop on the real env (``Corobot-RHC-v0`` on the shipped ``small-test`` world)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import corobot_env  # noqa: F401
from corobot_env.baselines.registry import make_policy
from corobot_env.evaluation import metrics
from corobot_env.evaluation.clearance import TruthClearance
from corobot_env.evaluation.episode import run_episode
from corobot_env.worlds import search
from corobot_env.worlds.scenarios import Scenario

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def env_and_scenario():
    env = gym.make("Corobot-RHC-v0", world="small-test", max_episode_steps=700)
    _, info = env.reset(seed=5)  # the env draws a reachable start and goal
    world = env.unwrapped.world
    start, goal = np.asarray(info["pose_true"]), np.asarray(info["goal_ne"])
    trav = world.traversable(0.3586)
    cell = lambda p: tuple(int(v) for v in world.truth.cell_index(p))  # noqa: E731
    shortest, _ = search.shortest_path(trav, cell(start[:2]), cell(goal), world.resolution_m)
    straight = float(np.hypot(*(goal - start[:2])))
    assert math.isfinite(shortest)
    sc = Scenario("drawn-5", "test", tuple(start), tuple(goal), shortest, shortest / straight)
    yield env, sc
    env.close()


@pytest.mark.parametrize("access", ["online", "prior"])
def test_astar_pp_reaches_the_goal_measured_on_the_truth(env_and_scenario, access):
    env, sc = env_and_scenario
    r = run_episode(env, make_policy("astar-pp"), sc, seed=0, map_access=access)
    assert r.success and not r.collision and not r.left_map
    np.testing.assert_allclose(r.trajectory[0], sc.start, atol=1e-9)
    world, drive = env.unwrapped.world, env.unwrapped.config.drive
    clear = TruthClearance(world.truth, drive.length_m, drive.width_m).footprint_clearance(
        r.trajectory
    )
    assert r.min_clearance_m == pytest.approx(clear.min()) and r.min_clearance_m > 0.0
    assert r.spl == pytest.approx(metrics.spl(True, sc.shortest_m, r.path_length_m))
    assert r.time_s == pytest.approx(0.1 * r.steps)


def test_same_seed_same_row(env_and_scenario):
    env, sc = env_and_scenario
    rows = [run_episode(env, make_policy("apf"), sc, 7, map_access="online").row() for _ in "ab"]
    for row in rows:
        row.pop("plan_ms_mean"), row.pop("plan_ms_p95")
    assert rows[0] == rows[1]
