"""Map-based baselines keep out of space the prior map never observed (occupancy UNKNOWN)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from corobot_env.baselines.apf import ApfParams, ApfPolicy
from corobot_env.baselines.astar_pp import AStarPPParams, AStarPPPolicy
from corobot_env.baselines.dwa import DWAParams, DWAPolicy
from corobot_env.baselines.maps import Occupancy, PointClearanceMap
from corobot_env.baselines.obstacles import ObstacleField
from corobot_env.baselines.policy import PolicyContext
from corobot_env.evaluation.episode import policy_context, run_episode
from corobot_env.evaluation.toy import ToyEnv, toy_suite, wall

#: the never-observed box on the straight line start → goal: N 2.5..3.5 m, E −1..1 m
BOX = ((2.5, 3.5), (-1.0, 1.0))


class HoleyPrior:
    """A planar point map whose occupancy is UNKNOWN inside :data:`BOX`, FREE elsewhere."""

    occupancy_informative = True

    def __init__(self, points_ne: np.ndarray) -> None:
        pts = np.column_stack([points_ne, np.zeros(len(points_ne))])
        self.map = PointClearanceMap(pts, isolevel=0.025, planar=True)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.map, name)

    def occupancy_state_2d(self, xy: Any) -> np.ndarray:
        q = np.asarray(xy, dtype=np.float64)
        (n0, n1), (e0, e1) = BOX
        inside = (q[..., 0] >= n0) & (q[..., 0] <= n1) & (q[..., 1] >= e0) & (q[..., 1] <= e1)
        return np.where(inside, np.int8(Occupancy.UNKNOWN), np.int8(Occupancy.FREE))


def _in_box(traj: np.ndarray) -> np.ndarray:
    (n0, n1), (e0, e1) = BOX
    return (traj[:, 0] >= n0) & (traj[:, 0] <= n1) & (traj[:, 1] >= e0) & (traj[:, 1] <= e1)


def _episode(policy: Any) -> Any:
    walls = np.vstack([wall((-2.0, -4.0), (9.0, -4.0)), wall((-2.0, 4.0), (9.0, 4.0))])
    env = ToyEnv(walls, goal=(6.0, 0.0), max_episode_steps=450)
    sc = type(toy_suite().scenario("straight"))(
        "hole", "test", (0.0, 0.0, 0.0), (6.0, 0.0), 7.0, 1.0
    )
    ctx = replace(policy_context(env, sc, "prior"), prior_map=HoleyPrior(walls))
    return run_episode(env, policy, sc, 0, map_access="prior", context=ctx)


POLICIES = {
    "dwa": lambda on: DWAPolicy(DWAParams(unknown_blocked=on, localize="none")),
    "astar-pp": lambda on: AStarPPPolicy(AStarPPParams(unknown_blocked=on, localize="none")),
    "apf": lambda on: ApfPolicy(ApfParams(unknown_blocked=on, localize="none")),
}


@pytest.mark.parametrize("name", sorted(POLICIES))
def test_policy_goes_round_unobserved_space_never_into_it(name):
    r = _episode(POLICIES[name](True))
    assert not r.collision
    assert not _in_box(r.trajectory[:, :2]).any()
    if name == "astar-pp":  # a global planner finds the way round
        assert r.success


def test_without_the_rule_the_straight_line_crosses_unobserved_space():
    r = _episode(POLICIES["dwa"](False))
    assert _in_box(r.trajectory[:, :2]).any()


def test_unknown_grid_distance_and_a_map_that_cannot_tell():
    ctx = PolicyContext(map_access="prior", prior_map=HoleyPrior(np.array([[20.0, 20.0]])))
    field = ObstacleField(ctx, remember=False, unknown_blocked=True)
    field.prepare(np.zeros(2), np.array([6.0, 0.0]))
    off_m = field.unknown_offset_m  # the centre keeps unknown_clearance_m: r − 0.1 m
    assert off_m == pytest.approx(ctx.footprint_radius_m - 0.1)
    d = field.distance_prior(np.array([[3.0, 0.0], [1.5, 0.0], [0.0, 0.0], [50.0, 0.0]]))
    d = d - off_m
    assert d[0] == pytest.approx(0.0)  # inside the unknown box
    assert d[1] == pytest.approx(1.0, abs=0.1)  # 1 m short of it (cell-size lower bound)
    assert d[2] == pytest.approx(2.5, abs=0.1)
    assert d[3] == pytest.approx(0.0)  # outside the grid counts as unknown
    plain = PolicyContext(map_access="prior", prior_map=PointClearanceMap([[20.0, 20.0, 0.0]]))
    off = ObstacleField(plain, remember=False, unknown_blocked=True)
    off.prepare(np.zeros(2), np.array([6.0, 0.0]))
    assert off.unknown is None  # occupancy_informative = False: nothing to learn
