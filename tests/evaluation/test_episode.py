"""The evaluation loop on the toy world: outcomes, truth-based metrics, map access, context."""

from __future__ import annotations

import math

import numpy as np
import pytest

from corobot_env.baselines.maps import PointClearanceMap
from corobot_env.baselines.policy import Policy, PolicyContext
from corobot_env.evaluation.episode import EpisodeResult, policy_context, run_episode
from corobot_env.evaluation.errors import EvaluationError
from corobot_env.evaluation.toy import ToyEnv, make_toy_env, toy_suite, wall

COLUMNS = [
    *("policy", "scenario", "seed", "split", "success", "collision", "timeout", "time_s"),
    *("path_length_m", "shortest_m", "path_ratio", "spl", "barn_score", "min_clearance_m"),
    *("mean_clearance_m", "unsafe_time_frac", "mean_abs_accel", "mean_abs_ang_accel"),
    *("plan_ms_mean", "plan_ms_p95"),
]


class Constant:
    """Scripted policy: the same action every period; records its context."""

    def __init__(self, action=(1.0, 1.0)):
        self.action = np.asarray(action, dtype=np.float32)
        self.contexts: list[PolicyContext | None] = []

    def reset(self, seed=None, *, context=None):
        self.contexts.append(context)

    def act(self, observation):
        return self.action


def test_scripted_policy_is_a_policy():
    assert isinstance(Constant(), Policy)


def test_columns_are_the_required_ones_in_order():
    assert EpisodeResult.columns()[: len(COLUMNS)] == COLUMNS


def test_driving_straight_down_the_corridor_succeeds_with_exact_metrics():
    env = make_toy_env("corridor", max_episode_steps=400)
    sc = toy_suite("corridor").scenario("straight")
    r = run_episode(env, Constant(), sc, seed=0, map_access="online", policy_name="const")
    assert (r.success, r.collision, r.timeout, r.left_map) == (True, False, False, False)
    # from rest at 1 m/s² to 0.33 m/s, then 0.33 m/s until within 0.3 m of N = 7
    assert r.time_s == pytest.approx(0.1 * r.steps)
    assert r.path_length_m == pytest.approx(r.trajectory[-1, 0])
    assert 6.7 <= r.trajectory[-1, 0] < 6.74
    assert r.spl == pytest.approx(1.0)  # drove less than ℓ (stops at the tolerance)
    t_opt = 7.0 / 0.33
    assert r.barn_score == pytest.approx(t_opt / max(r.time_s, 2 * t_opt))
    # walls at E = ±1.2 m, footprint half-width 0.145 m, cell centres at E = ±1.225 / −1.175
    assert r.min_clearance_m == pytest.approx(1.175 - 0.145 - 0.025, abs=1e-6)
    assert r.unsafe_time_frac == 0.0
    assert r.mean_abs_ang_accel == pytest.approx(0.0, abs=1e-9)
    assert r.row()["success"] == 1 and isinstance(r.row()["collision"], int)


def test_driving_into_a_wall_is_a_collision_with_zero_scores():
    env = ToyEnv(wall((2.0, -1.0), (2.0, 1.0)), goal=(5.0, 0.0), max_episode_steps=200)
    sc = toy_suite("corridor").scenario("straight")
    sc = type(sc)("wall", "test", (0.0, 0.0, 0.0), (5.0, 0.0), 7.0, 1.4)
    r = run_episode(env, Constant(), sc, seed=0, map_access="online")
    assert (r.success, r.collision, r.timeout) == (False, True, False)
    assert r.spl == 0.0 and r.barn_score == 0.0
    assert r.min_clearance_m == 0.0 and r.unsafe_time_frac > 0.0
    assert r.trajectory[-1, 0] == pytest.approx(2.0 - 0.15, abs=0.05)


def test_standing_still_times_out():
    env = make_toy_env("corridor", max_episode_steps=30)
    sc = toy_suite("corridor").scenario("straight")
    r = run_episode(env, Constant((0.0, 0.0)), sc, seed=1, map_access="online")
    assert (r.success, r.collision, r.timeout, r.steps) == (False, False, True, 30)
    assert r.path_length_m == 0.0 and r.mean_abs_accel == 0.0
    assert r.final_goal_m == pytest.approx(7.0)
    assert math.isfinite(r.plan_ms_mean) and r.plan_ms_p95 >= 0.0


@pytest.mark.parametrize("access", ["prior", "online"])
def test_map_access_decides_whether_the_prior_map_is_given(access):
    env = make_toy_env("corridor", max_episode_steps=5)
    sc = toy_suite("corridor").scenario("straight")
    policy = Constant((0.0, 0.0))
    r = run_episode(env, policy, sc, seed=0, map_access=access)
    ctx = policy.contexts[-1]
    assert ctx is not None and ctx.map_access == access and r.map_access == access
    assert isinstance(ctx.prior_map, PointClearanceMap) == (access == "prior")
    assert ctx.goal_ned[:2] == (7.0, 0.0)
    assert ctx.beam_angles_rad.shape == (1081,)
    assert ctx.v_max_mps == pytest.approx(0.33)


def test_context_and_info_errors_name_the_problem():
    env = make_toy_env("corridor")
    with pytest.raises(EvaluationError, match="map_access"):
        policy_context(env, None, "maybe")

    class NoTruth(ToyEnv):
        def _info(self, collided):
            return {"collision": collided}

    bad = NoTruth(wall((2.0, -1.0), (2.0, 1.0)))
    with pytest.raises(EvaluationError, match="pose_true"):
        run_episode(bad, Constant(), toy_suite().scenario("straight"), 0, map_access="online")


def test_on_step_sees_every_step_and_the_fused_trace_is_recorded():
    env = make_toy_env("corridor", max_episode_steps=12)
    sc = toy_suite("corridor").scenario("straight")
    seen: list[tuple[int, float, float]] = []

    def hook(step, obs, action, info):
        seen.append((step, float(action[0]), float(info["pose_true"][0])))
        assert obs["pose"].shape == (3,)

    r = run_episode(env, Constant((0.5, 0.5)), sc, seed=0, map_access="online", on_step=hook)
    assert [s[0] for s in seen] == list(range(1, r.steps + 1)) and r.steps == 12
    assert all(a == 0.5 for _, a, _ in seen)
    assert [n for _, _, n in seen] == pytest.approx(r.trajectory[1:, 0].tolist())
    # the toy env's observation pose is the truth (as float32): the fused trace follows it
    assert r.fused_trajectory.shape == r.trajectory.shape == (13, 3)
    np.testing.assert_allclose(r.fused_trajectory, r.trajectory, atol=1e-5)
    assert r.fused_error_m().max() < 1e-5
    assert "fused_trajectory" not in r.row() and "trajectory" not in r.row()


def test_fused_trace_prefers_the_envs_pose_fused():
    class Offset(ToyEnv):
        def _info(self, collided):
            info = super()._info(collided)
            info["pose_fused"] = self.pose + np.array([0.3, 0.4, 0.0])
            return info

    env = Offset(wall((9.0, -1.0), (9.0, 1.0)), goal=(5.0, 0.0), max_episode_steps=5)
    r = run_episode(env, Constant(), toy_suite().scenario("straight"), 0, map_access="online")
    np.testing.assert_allclose(r.fused_error_m(), 0.5)
