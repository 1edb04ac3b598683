"""The Policy protocol, its context, the RHC policy's replanning, and the SB3 adapter."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from rhc_sim import corridor, observation, run_loop
from scipy.spatial import cKDTree

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.maps import PointClearanceMap
from corobot_env.baselines.policy import Policy, PolicyContext, goal_ned
from corobot_env.baselines.rhc import PlanStatus
from corobot_env.baselines.rhc_params import RHCParams
from corobot_env.baselines.rhc_policy import RHCPolicy, RHCPolicyParams
from corobot_env.baselines.rl.sb3_policy import SB3Policy

FAR = np.array([[100.0, 100.0, 0.0]])  # a map with nothing nearby


def obs_at(pose, goal, points=FAR):
    pts = np.asarray(points, dtype=float)[:, :2]
    return observation(pts, cKDTree(pts), np.asarray(pose, dtype=float), goal)


def test_rhc_policy_builds_and_resets_with_no_arguments():
    policy = RHCPolicy()
    assert isinstance(policy, Policy)
    policy.reset()
    policy.reset(seed=3, context=None)
    action = policy.act(obs_at((0, 0, 0), (-10, -10)))
    assert action.dtype == np.float32 and action.shape == (2,) and np.all(np.abs(action) <= 1)
    assert policy.context.map_access == "online" and policy.planner.params == RHCParams()


def test_goal_from_observation_body_frame_right_positive():
    # Facing East, goal 3 m away at bearing −90° (to the left) → due North of the robot.
    ned = goal_ned({"pose": [1.0, 2.0, np.pi / 2], "goal": [3.0, -np.pi / 2]})
    np.testing.assert_allclose(ned, [4.0, 2.0], atol=1e-12)


def test_replans_after_nc_waypoints():
    policy = RHCPolicy()
    policy.reset(context=PolicyContext(goal_ned=(20.0, 0.0, 0.0)))
    pose = np.zeros(3)
    seen = []
    for _ in range(140):  # 14 s at 0.33 m/s ≈ 4.6 m straight North
        policy.act(obs_at(pose, (20.0, 0.0)))
        seen.append(policy.stats.replans)
        pose = pose + [0.033, 0.0, 0.0]  # an ideal vehicle along the plan
    plans = policy.plans
    assert all(p.status is PlanStatus.OK and p.n_execute == 2 for p in plans)
    # A replan as soon as the two executed points (2 m) are reached (0.25 m acceptance).
    starts = np.array([p.start[0] for p in plans])
    assert len(plans) == 3 and starts[0] == 0.0
    assert np.all((np.diff(starts) >= 1.75) & (np.diff(starts) < 1.75 + 0.034))
    overlay = policy.overlay()
    assert overlay.planned.shape == (3, 3) and overlay.executed.shape == (6, 3)
    assert overlay.travelled.shape == (140, 3) and overlay.status == "ok"


def test_replans_when_the_plan_becomes_blocked():
    prior = PointClearanceMap(FAR)
    ctx = PolicyContext(goal_ned=(20.0, 0.0, 0.0), map_access="prior", prior_map=prior)
    policy = RHCPolicy()
    policy.reset(context=ctx)
    policy.act(obs_at((0, 0, 0), (20, 0)))
    first = policy.last_plan
    assert policy.stats.replans == 1 and first.executed[1, 0] == pytest.approx(2.0)
    prior.insert_points([[1.5, e, 0.0] for e in np.arange(-0.5, 0.5, 0.05)])  # a new obstacle
    policy.act(obs_at((0.05, 0, 0), (20, 0)))
    assert policy.stats.replans == 2 and policy.stats.blocked_replans == 1
    assert policy.last_plan is not first
    assert cKDTree(prior.points).query(policy.last_plan.points)[0].min() > 0.45


@pytest.mark.parametrize(("localize", "tolerance"), [("none", 0.05), ("scan", 0.1)])
def test_online_policy_maps_its_scans_and_times_insertion_apart(localize, tolerance):
    points, start, goal = corridor()
    policy = RHCPolicy(settings=RHCPolicyParams(localize=localize))
    ctx = PolicyContext(goal_ned=(*goal, 0.0))
    run_loop(points, start, goal, policy, ctx, t_max=3.0)
    stats = policy.stats
    assert len(stats.plan_ms) == stats.replans
    if localize == "none":  # every period's scan
        assert len(stats.insert_ms) == 30
    else:  # every scan while the map is sparse, then only after an accepted match (every 5th)
        assert 0 < stats.matches_accepted == stats.matches <= 6
        assert stats.matches_accepted < len(stats.insert_ms) < 30
    # The map holds the walls it saw, and nothing that is not near a wall. The sim's fused
    # pose is the truth; scan matching (to the map of the first scans) may slide it a few cm
    # along the corridor, where only the rippled chamfer field of the wall points constrains it.
    d = cKDTree(points[:, :2]).query(policy.map.points)[0]
    assert len(policy.map) > 200 and d.max() < tolerance


def test_failed_replan_holds_on_prior_and_looks_online():
    ang = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    ring = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(ang.size)])
    settings = RHCPolicyParams(wait_periods=3)
    for access, expect in (("prior", [0.0, 0.0]), ("online", [-0.3, 0.3])):
        policy = RHCPolicy(settings=settings)
        prior = PointClearanceMap(ring) if access == "prior" else None
        policy.reset(
            context=PolicyContext(goal_ned=(0.0, -8.0, 0.0), map_access=access, prior_map=prior)
        )
        if access == "online":  # as if it had already looked behind (the LIDAR sees 270°)
            policy.map.insert_points(ring)
        actions = [policy.act(obs_at((0, 0, 0), (0, -8), ring)) for _ in range(8)]
        assert policy.last_plan.status is PlanStatus.WAIT
        np.testing.assert_allclose(actions[0], expect, atol=1e-7)  # goal on the left: turn left
        assert policy.stats.replans == 2  # replanned once the 3 held periods were over


def test_at_goal_stops():
    policy = RHCPolicy()
    policy.reset(context=PolicyContext(goal_ned=(0.1, 0.0, 0.0)))
    assert policy.act(obs_at((0, 0, 0), (0.1, 0.0))).tolist() == [0.0, 0.0] and policy.at_goal


def test_stops_at_the_reachable_point_when_b_is_inside_the_margin():
    """B 0.3 m from a post: the policy stops within goal_tolerance_m of the plan's goal (the
    nearest reachable point), not only of B."""
    post = np.array([[0.55, 0.0, 0.0]])
    policy = RHCPolicy()
    policy.reset(
        context=PolicyContext(
            map_access="prior", prior_map=PointClearanceMap(post), goal_ned=(0.25, 0.0, 0.0)
        )
    )
    first = policy.act(obs_at((-1.0, 0, 0), (0.25, 0.0)))  # plans to the reachable point
    assert policy.last_plan.status is PlanStatus.GOAL and not policy.at_goal and first.any()
    g = policy.last_plan.goal
    assert g[0] < 0.25 and np.hypot(*(g - post[0])[:2]) >= policy.planner.params.margin_m()
    stop = policy.act(obs_at((g[0] - 0.1, g[1], 0), (0.25, 0.0)))
    assert stop.tolist() == [0.0, 0.0] and policy.at_goal


def test_the_controller_stops_no_farther_out_than_the_goal_tolerance():
    tight = RHCPolicy(RHCParams(goal_tolerance_m=0.05))
    tight.reset()
    assert tight.controller.params.final_radius_m == 0.05
    loose = RHCPolicy(RHCParams(goal_tolerance_m=0.4))
    loose.reset()
    assert loose.controller.params.final_radius_m == 0.15  # PIParams' own, the smaller


def test_context_overrides_vehicle_limits():
    ctx = PolicyContext(footprint_radius_m=0.4, v_max_mps=0.5, track_m=0.3)
    policy = RHCPolicy()
    policy.reset(context=ctx)
    assert policy.planner.params.footprint_radius_m == 0.4
    assert policy.controller.params.v_max_mps == 0.5 and policy.controller.params.track_m == 0.3


def test_observation_errors_name_the_problem():
    policy = RHCPolicy()
    with pytest.raises(BaselineError, match="lacks \\['scan_valid'\\]"):
        policy.act({"scan": np.zeros(1081), "pose": np.zeros(3)})
    bad = obs_at((0, 0, 0), (5, 0))
    bad["pose"] = np.array([np.nan, 0, 0], dtype=np.float32)
    with pytest.raises(BaselineError, match="not finite"):
        policy.act(bad)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"map_access": "prior"}, "needs a prior_map"),
        ({"map_access": "sideways"}, "map_access"),
        ({"v_max_mps": 0.0}, "v_max_mps"),
        ({"goal_ned": (1.0, np.inf, 0.0)}, "goal_ned"),
        ({"beam_angles_rad": []}, "beam_angles_rad"),
    ],
)
def test_context_validation(kwargs, match):
    with pytest.raises(BaselineError, match=match):
        PolicyContext(**kwargs)


def test_context_defaults_are_the_env_models_defaults():
    from corobot_env.envs.kinematics import DiffDriveParams
    from corobot_env.envs.lidar import LidarParams, beam_angles

    ctx, drive, lidar = PolicyContext(), DiffDriveParams(), LidarParams()
    np.testing.assert_array_equal(ctx.beam_angles_rad, beam_angles(lidar))
    assert ctx.lidar_mount == (lidar.mount_x_m, lidar.mount_y_m, lidar.mount_yaw_rad)
    assert (ctx.range_min_m, ctx.range_max_m) == (lidar.range_min_m, lidar.range_max_m)
    assert ctx.v_max_mps == drive.max_wheel_speed_mps and ctx.track_m == drive.effective_track_m
    assert ctx.footprint_radius_m == drive.footprint_radius_m
    assert RHCParams().footprint_radius_m == drive.footprint_radius_m


def test_context_defaults_are_corobot_rhc_v0():
    ctx = PolicyContext()
    assert ctx.beam_angles_rad.shape == (1081,) and not ctx.beam_angles_rad.flags.writeable
    assert (ctx.v_max_mps, ctx.track_m, ctx.control_period_s) == (0.33, 0.238, 0.1)
    assert ctx.goal_ned == (-10.0, -10.0, 0.0) and ctx.omega_max_rps == pytest.approx(np.pi / 2)
    assert PolicyContext(goal_ned=(1.0, 2.0)).goal_ned == (1.0, 2.0, 0.0)


class FakeModel:
    def __init__(self, action):
        self.action, self.calls = np.asarray(action), []

    def predict(self, obs, deterministic=False):
        self.calls.append((obs, deterministic))
        return self.action, None


class FakeVecNormalize:
    def normalize_obs(self, obs):
        return {k: v * 0 + 7 for k, v in obs.items()}


def test_sb3_adapter_predicts_deterministically_and_clips():
    model = FakeModel([[2.0, -0.5]])
    policy = SB3Policy(model, FakeVecNormalize())
    assert isinstance(policy, Policy)
    policy.reset()
    action = policy.act(obs_at((0, 0, 0), (5, 0)))
    assert action.dtype == np.float32 and action.tolist() == [1.0, -0.5]
    obs, deterministic = model.calls[0]
    assert deterministic and np.all(obs["scan"] == 7)
    with pytest.raises(BaselineError, match="predict"):
        SB3Policy(object())
    with pytest.raises(BaselineError, match="expected 2 finite"):
        SB3Policy(FakeModel([np.nan, 0.0])).act(obs_at((0, 0, 0), (5, 0)))


def test_sb3_load_without_sb3_names_the_rl_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(BaselineError, match=r"corobot-env\[rl\]"):
        SB3Policy.load("model.zip")


@pytest.mark.slow
def test_sb3_policy_refuses_a_plain_sb3_save_with_pickled_statistics(tmp_path):
    """A PPO + VecNormalize saved by SB3 itself (no sidecar, pickled statistics) is not loaded.

    Loading such files would unpickle them; the package's own checkpoints (zip + JSON sidecar
    + ``.vecnormalize.npz``) round-trip in ``tests/baselines/rl/test_train.py``.
    """
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from corobot_env.baselines.rl.errors import RLError

    class Tiny(gym.Env):
        observation_space = gym.spaces.Dict(
            {
                "scan": gym.spaces.Box(0.0, 30.0, (1081,), np.float32),
                "scan_valid": gym.spaces.Box(0.0, 1.0, (1081,), np.float32),
                "pose": gym.spaces.Box(-np.inf, np.inf, (3,), np.float32),
                "velocity": gym.spaces.Box(-np.inf, np.inf, (2,), np.float32),
                "goal": gym.spaces.Box(-np.inf, np.inf, (2,), np.float32),
            }
        )
        action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            return obs_at((0, 0, 0), (5, 0)), {}

        def step(self, action):
            return obs_at((0, 0, 0), (5, 0)), 0.0, True, False, {}

    venv = VecNormalize(DummyVecEnv([Tiny]))
    model = PPO("MultiInputPolicy", venv, n_steps=8, batch_size=8, device="cpu", seed=0)
    model.save(tmp_path / "ppo.zip")
    venv.save(str(tmp_path / "vecnorm.pkl"))
    with pytest.raises(BaselineError, match="not the checkpoint's own"):
        SB3Policy.load(str(tmp_path / "ppo.zip"), "PPO", str(tmp_path / "vecnorm.pkl"))
    with pytest.raises(RLError, match=str(tmp_path)):
        SB3Policy.load(str(tmp_path / "ppo.zip"), "PPO")  # no sidecar: nothing says what it is


def _jackal_like(**changes):
    ctx = PolicyContext(goal_ned=(8.0, 0.0, 0.0), map_access="online", v_max_mps=2.0)
    policy = RHCPolicy(settings=RHCPolicyParams(**changes))
    policy.reset(context=ctx)
    return policy


def test_the_contact_cap_slows_the_approach_to_a_surface_and_not_the_pass_along_it():
    policy = _jackal_like(contact_time_s=0.5)
    r = policy.planner.params.footprint_radius_m
    wall = np.array([[1.0 + r + 0.1, e, 0.0] for e in np.arange(-3, 3, 0.02)])  # 0.1 m ahead
    policy.map.insert_points(wall)
    full = np.array([0.5, 0.5], dtype=np.float32)  # 1 m/s straight on
    pos = np.array([1.0, 0.0, 0.0])
    head_on = policy._contact_capped(full, pos, 0.0)
    v = 0.5 * float(head_on.sum()) * 2.0
    assert v == pytest.approx(0.1 / 0.5, rel=0.05)  # (clearance − footprint) / 0.5 s
    along = policy._contact_capped(full, pos, np.pi / 2)  # parallel to the wall
    np.testing.assert_array_equal(along, full)
    turn = np.array([0.8, 0.4], dtype=np.float32)
    capped = policy._contact_capped(turn, pos, 0.0)
    assert capped[0] / capped[1] == pytest.approx(2.0)  # the same curvature, slower
    off = _jackal_like()  # the default (the Corobot's): no cap
    off.map.insert_points(wall)
    np.testing.assert_array_equal(off._contact_capped(full, pos, 0.0), full)


def test_a_failed_plan_stops_the_robot_before_it_turns_to_look():
    ang = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    ring = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(ang.size)])
    policy = RHCPolicy(settings=RHCPolicyParams(wait_periods=3, brake_before_look=True))
    policy.reset(context=PolicyContext(goal_ned=(0.0, -8.0, 0.0), map_access="online"))
    policy.map.insert_points(ring)
    moving = policy.act(obs_at((0, 0, 0), (0, -8), ring))  # the first pose: no speed yet
    np.testing.assert_allclose(moving, [-0.3, 0.3], atol=1e-7)
    policy.act(obs_at((0.05, 0, 0), (0, -8), ring))  # 0.5 m/s on the fused pose
    np.testing.assert_allclose(policy.act(obs_at((0.1, 0, 0), (0, -8), ring)), [0.0, 0.0])
    still = policy.act(obs_at((0.1, 0, 0), (0, -8), ring))  # stood still: looks again
    assert abs(float(still[0])) > 0.0


def test_a_robot_profile_tunes_the_guided_rhc_only(monkeypatch):
    import dataclasses

    from corobot_env.baselines.registry import make_policy
    from corobot_env.envs import robots

    block = {"contact_time_s": 0.25, "brake_before_look": True}
    tuned = dataclasses.replace(robots.ROBOTS["jackal"], tuning={"rhc": block})
    monkeypatch.setitem(robots.ROBOTS, "jackal", tuned)
    jackal = PolicyContext(robot="jackal", v_max_mps=2.0, safety_margin_m=0.03)
    guided = make_policy("rhc")
    guided.reset(0, context=jackal)
    assert guided.settings.contact_time_s == 0.25 and guided.settings.brake_before_look
    guided.reset(0, context=PolicyContext())  # the Corobot again: the defaults
    assert guided.settings == RHCPolicyParams()
    thesis = make_policy("rhc-thesis")  # the block names the guided RHC only
    thesis.reset(0, context=jackal)
    assert thesis.settings == RHCPolicyParams()
