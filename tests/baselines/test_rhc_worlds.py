"""Small known worlds, closed loop (tiny diff-drive sim + point-map LIDAR): expected outcomes.

Every run is judged against the raw points (the truth), never against the map the policy
planned on: no collision (CM never within the footprint radius of a point) and, for the
prior map, every plan the policy made clears the raw points by d_s + footprint − 1 cm.
"""

from __future__ import annotations

import numpy as np
import pytest
from rhc_sim import corridor, dead_end, run_loop, wall, wall_with_gap
from test_rhc_planner import check_plan_against_points

from corobot_env.baselines.maps import PointClearanceMap
from corobot_env.baselines.policy import PolicyContext
from corobot_env.baselines.rhc_policy import RHCPolicy, RHCPolicyParams


def context(points, goal, access):
    prior = None
    if access == "prior":
        prior = PointClearanceMap(points)
    elif access == "terrain":  # the thesis's map (isosurface 0.3 m from the points) as prior
        from corobot_env.terrain import terrain

        prior, access = terrain.ImplicitTerrain.build(points), "prior"
    return PolicyContext(goal_ned=(*goal, 0.0), map_access=access, prior_map=prior)


def assert_safe(result, policy, points):
    assert not result.collided
    assert result.min_clearance_m >= policy.context.footprint_radius_m + 0.1
    for plan in policy.plans:
        if plan.status.moves:
            check_plan_against_points(plan, points, policy.planner.params)


@pytest.mark.parametrize("access", ["prior", "online", "terrain"])
def test_corridor_reaches_the_end_centred(access):
    points, start, goal = corridor()
    policy = RHCPolicy()
    result = run_loop(points, start, goal, policy, context(points, goal, access), t_max=60)
    assert result.reached and result.time_s < 45.0
    assert_safe(result, policy, points)
    assert np.abs(result.path[:, 1]).max() < 1.0 - 0.45 + 0.05  # inside the free band
    # Nc = 2 of 3 planned points executed per replan: ~10 m in 2 m steps, then the goal.
    assert 4 <= policy.stats.replans <= 8 and policy.stats.statuses["goal"] >= 1


def test_wall_with_gap_goes_through_the_gap_prior_map():
    points, start, goal, (lo, hi) = wall_with_gap()
    points = np.vstack([points, wall((5, -15), (5, -6)), wall((5, 6), (5, 15))])  # no way round
    policy = RHCPolicy()
    result = run_loop(points, start, goal, policy, context(points, goal, "prior"), t_max=90)
    assert result.reached
    assert_safe(result, policy, points)
    crossing = result.path[np.argmin(np.abs(result.path[:, 0] - 5.0)), 1]
    assert lo + 0.25 < crossing < hi - 0.25


def test_wall_with_gap_online_mapping():
    """Online, the greedy cost finds a gap that the scans show within the horizon's reach."""
    lo, hi = 0.2, 1.8
    points = np.vstack([wall((5, -15), (5, lo)), wall((5, hi), (5, 15))])
    policy = RHCPolicy()
    result = run_loop(points, (0, 0, 0), (10, 0), policy, context(points, (10, 0), "online"))
    assert result.reached and not result.collided
    assert result.min_clearance_m >= policy.context.footprint_radius_m + 0.1
    crossing = result.path[np.argmin(np.abs(result.path[:, 0] - 5.0)), 1]
    assert lo + 0.25 < crossing < hi - 0.25
    assert len(policy.map) > 100 and policy.stats.insert_ms  # it mapped from its scans


@pytest.mark.parametrize("access", ["prior", "online", "terrain"])
def test_dead_end_turns_to_look_and_gets_out(access):
    """Inside a U with the goal behind its closed end: no path forward, so the fallback
    turns to look (thesis ch. 4.2), drives out and round the U."""
    points, start, goal = dead_end()
    policy = RHCPolicy()
    result = run_loop(points, start, goal, policy, context(points, goal, access), t_max=120)
    assert policy.stats.statuses["turn"] >= 1
    assert result.reached
    assert_safe(result, policy, points)


def test_walled_in_start_stays_put_and_reports_stuck():
    ang = np.linspace(0, 2 * np.pi, 500, endpoint=False)
    ring = np.column_stack([1.0 * np.cos(ang), 1.0 * np.sin(ang), np.zeros(ang.size)])
    policy = RHCPolicy()
    result = run_loop(ring, (0, 0, 0), (8, 0), policy, context(ring, (8, 0), "prior"), t_max=15)
    assert not result.reached and not result.collided
    np.testing.assert_allclose(result.path[-1, :2], [0.0, 0.0], atol=1e-9)  # never moved
    assert set(policy.stats.statuses) <= {"wait", "stuck"} and policy.stats.replans >= 20
    assert policy.last_plan.status.value == "stuck"


def _terrain_policy():
    return RHCPolicy(settings=RHCPolicyParams(online_map="terrain"))


@pytest.mark.parametrize("world", ["corridor", "dead_end", "gap"])
def test_online_terrain_map_reaches_the_goal_through_observed_space_only(world):
    """Online into the terrain (unknown blocked): the known worlds' outcomes, and every plan
    made runs through space the map had carved free (beyond the footprint of its start)."""
    if world == "gap":
        points = np.vstack([wall((5, -15), (5, 0.2)), wall((5, 1.8), (5, 15))])
        start, goal = (0, 0, 0), (10, 0)
    else:
        points, start, goal = corridor() if world == "corridor" else dead_end()
    policy = _terrain_policy()
    seen = []
    original = policy.planner.plan

    def plan_and_check(cmap, position, heading, target, **kw):
        plan = original(cmap, position, heading, target, **kw)
        if plan.status.moves:  # checked against the map as it was when planning
            pts = np.concatenate([plan.start[None, :], plan.points])
            t = np.linspace(0.0, 1.0, 21)
            samples = pts[:-1, None, :] + t[None, :, None] * np.diff(pts, axis=0)[:, None, :]
            samples = samples.reshape(-1, 3)
            away = (
                np.hypot(*(samples[:, :2] - plan.start[:2]).T) > policy.context.footprint_radius_m
            )
            seen.append(bool((cmap.occupancy_state(samples[away]) == 0).all()))
        return plan

    policy.planner.plan = plan_and_check  # type: ignore[method-assign]
    result = run_loop(points, start, goal, policy, context(points, goal, "online"), t_max=120)
    assert policy.planner.params.unknown_blocked is True
    assert result.reached and not result.collided
    assert result.min_clearance_m >= policy.context.footprint_radius_m + 0.1
    assert seen and all(seen)
    if world == "dead_end":
        assert policy.stats.statuses["turn"] >= 1
