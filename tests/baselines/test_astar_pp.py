"""Grid A* (against skimage's Dijkstra), line-of-sight shortcut, regulated pure pursuit loops."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from skimage.graph import MCP_Geometric

from corobot_env.baselines.astar_pp import (
    AStarPPParams,
    AStarPPPolicy,
    ClearanceGrid,
    astar,
    densify,
    shortcut,
)
from corobot_env.baselines.errors import BaselineError
from corobot_env.evaluation.episode import run_episode
from corobot_env.evaluation.toy import make_toy_env, toy_suite


def path_cost(cost, cells):
    steps = np.hypot(*np.diff(cells, axis=0).T)
    c = cost[cells[:, 0], cells[:, 1]]
    return float(np.sum(steps * 0.5 * (c[:-1] + c[1:])))


@given(seed=st.integers(0, 100_000))
def test_astar_cost_equals_dijkstra_on_random_grids(seed):
    rng = np.random.default_rng(seed)
    cost = rng.uniform(1.0, 4.0, size=(12, 15))
    cost[rng.random(cost.shape) < 0.25] = np.inf
    start, goal = (0, 0), (11, 14)
    cost[start] = cost[goal] = 1.0
    cells = astar(cost, start, goal)
    cum, _ = MCP_Geometric(cost, fully_connected=True).find_costs([start], [goal])
    if not np.isfinite(cum[goal]):
        assert cells is None
        return
    assert cells is not None
    assert tuple(cells[0]) == start and tuple(cells[-1]) == goal
    assert np.all(np.abs(np.diff(cells, axis=0)) <= 1)  # 8-connected steps
    assert np.all(np.isfinite(cost[cells[:, 0], cells[:, 1]]))
    assert path_cost(cost, cells) == pytest.approx(float(cum[goal]), rel=1e-9)


def test_astar_leaves_a_lethal_start_and_refuses_a_lethal_goal():
    cost = np.ones((3, 3))
    cost[0, 0] = np.inf
    assert astar(cost, (0, 0), (2, 2)).tolist() == [[0, 0], [1, 1], [2, 2]]
    assert astar(cost, (2, 2), (0, 0)) is None


def test_shortcut_removes_zigzags_but_keeps_clearance():
    clear = np.full((40, 40), 2.0)
    clear[15:25, 18:22] = 0.1  # a thin obstacle in the middle
    grid = ClearanceGrid(np.zeros(2), 0.1, clear)
    around = np.array([[0.5, 2.0], [1.4, 1.6], [2.6, 1.6], [3.5, 2.0]])  # passes beside it
    zig = densify(around, 0.1)
    cut = shortcut(zig, grid, floor_m=1.0, sample_m=0.05)
    assert cut.shape[0] < zig.shape[0]
    samples = densify(cut, 0.01)
    assert grid.lookup(samples).min() >= grid.lookup(zig).min() - 1e-9
    straight = shortcut(np.array([[0.5, 0.5], [1.0, 0.6], [1.5, 0.5]]), grid, 1.0, 0.05)
    assert straight.tolist() == [[0.5, 0.5], [1.5, 0.5]]


def test_densify_spacing_and_ends():
    pts = densify(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 0.5]]), 0.1)
    assert np.allclose(pts[0], [0, 0]) and np.allclose(pts[-1], [1.0, 0.5])
    assert np.hypot(*np.diff(pts, axis=0).T).max() <= 0.1 + 1e-12


@pytest.mark.parametrize(
    "bad",
    [{"resolution_m": 0.0}, {"lookahead_min_m": 2.0}, {"w_near": -1.0}, {"rotate_deg": math.inf}],
)
def test_bad_parameters_raise(bad):
    with pytest.raises(BaselineError):
        AStarPPParams(**bad)


@pytest.mark.parametrize("access", ["prior", "online"])
def test_goes_around_the_wall_through_the_gap(access):
    env = make_toy_env("gap", max_episode_steps=400)
    policy = AStarPPPolicy()
    r = run_episode(env, policy, toy_suite("gap").scenario("around"), 0, map_access=access)
    assert r.success and not r.collision
    assert r.min_clearance_m > 0.15
    assert r.path_ratio < 1.3
    assert policy.plan_ms and policy.overlay().planned.shape[1] == 3
    if access == "online":
        assert len(policy.plan_ms) > 1  # it replanned once it saw the wall


def test_turns_on_the_spot_towards_a_goal_behind():
    policy = AStarPPPolicy()
    policy.reset()
    o = {
        "scan": np.full(1081, 30.0, np.float32),
        "scan_valid": np.zeros(1081, np.float32),
        "pose": np.zeros(3, np.float32),
        "velocity": np.zeros(2, np.float32),
        "goal": np.array([4.0, math.pi - 0.3], np.float32),  # behind, to the right
    }
    a = policy.act(o)
    assert a[0] == pytest.approx(-a[1]) and a[0] > 0  # right turn on the spot


def test_the_global_field_keeps_the_profile_clearance_not_the_corobots():
    """Under the Jackal the field's rule is footprint + the profile's d_s (0.03 m), not 0.2 m:
    with the Corobot's d_s BARN's narrow worlds had no path (barn-12 stood still 100 s)."""
    from corobot_env.baselines.policy import PolicyContext

    seen = []
    for ctx in (PolicyContext(), PolicyContext(robot="jackal", safety_margin_m=0.03)):
        policy = AStarPPPolicy()
        policy.reset(context=ctx)
        field = policy.global_planner.field

        def spy(*args, margin_m, _field=field, **kw):
            seen.append(margin_m)
            return _field(*args, margin_m=margin_m, **kw)

        policy.global_planner.field = spy
        obs = {
            "pose": np.zeros(3, np.float32),
            "goal": np.array([3.0, 0.0], np.float32),
            "scan": np.full(ctx.beam_angles_rad.size, 30.0, np.float32),
            "scan_valid": np.zeros(ctx.beam_angles_rad.size, np.float32),
            "velocity": np.zeros(2, np.float32),
        }
        policy.act(obs)
        assert seen[-1] == pytest.approx(ctx.footprint_radius_m + ctx.margin_m(0.2))
    assert seen[0] > seen[1]
