"""DWA: the window respects the env's limits, rollouts are the env's arcs, closed loops."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from corobot_env.baselines.dwa import DWAParams, DWAPolicy
from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.maps import PointClearanceMap
from corobot_env.baselines.obstacles import ObstacleField, sensor_pose
from corobot_env.baselines.policy import PolicyContext
from corobot_env.envs.kinematics import DiffDriveParams, body_twist, diff_drive_step
from corobot_env.evaluation.episode import run_episode
from corobot_env.evaluation.toy import ToyEnv, make_toy_env, toy_suite, wall

FREE = {
    "scan": np.full(1081, 30.0, np.float32),
    "scan_valid": np.zeros(1081, np.float32),
    "velocity": np.zeros(2, np.float32),
}


def obs(pose=(0.0, 0.0, 0.0), goal=(5.0, 0.0), **extra):
    return {
        **FREE,
        "pose": np.asarray(pose, np.float32),
        "goal": np.asarray(goal, np.float32),
        **extra,
    }


def test_window_stays_within_speed_turn_and_acceleration_limits():
    policy = DWAPolicy()
    policy.reset()
    veh = DiffDriveParams()
    now = np.array([0.2, 0.1])
    cand = policy.window(now)
    v, w = body_twist(cand[:, 0], cand[:, 1], veh)
    assert np.all(np.abs(cand) <= veh.max_wheel_speed_mps + 1e-12)
    assert np.all(np.abs(w) <= veh.max_yaw_rate_rps + 1e-12)
    v0, w0 = body_twist(now[0], now[1], veh)
    reach = veh.max_wheel_accel_mps2 * 0.1
    assert np.all(np.abs(v - v0) <= reach + 1e-12)
    assert np.all(np.abs(w - w0) <= 2 * reach / veh.track_m + 1e-12)
    assert np.all(v >= 0.0)  # v_min = 0: no reversing by default
    assert cand.shape == (7 * 21, 2)


def test_rollouts_are_the_env_arcs_at_every_sample_time():
    policy = DWAPolicy()
    policy.reset()
    pose = np.array([1.0, -2.0, 0.7])
    cand = np.array([[0.3, 0.1], [0.2, -0.2], [0.33, 0.33]])
    traj = policy.rollouts(pose, cand)
    assert traj.shape == (3, 25, 3)
    for k, (vl, vr) in enumerate(cand):
        expected = diff_drive_step(pose, vl, vr, 1.7, DiffDriveParams())
        np.testing.assert_allclose(traj[k, 16], expected, atol=1e-12)  # t = 17 · 0.1 s


def test_open_space_drives_straight_at_the_goal():
    policy = DWAPolicy()
    policy.reset()
    a = policy.act(obs(velocity=np.array([0.33, 0.0], np.float32)))
    assert a.dtype == np.float32 and a.shape == (2,)
    assert a[0] == pytest.approx(1.0) and a[1] == pytest.approx(1.0)


def test_a_wall_straight_ahead_rules_out_the_straight_rollout():
    wall_pts = np.column_stack([np.full(41, 0.7), np.linspace(-1, 1, 41), np.zeros(41)])
    ctx = PolicyContext(map_access="prior", prior_map=PointClearanceMap(wall_pts, planar=True))
    policy = DWAPolicy()
    policy.reset(context=ctx)
    a = policy.act(obs(velocity=np.array([0.33, 0.0], np.float32)))
    assert policy.status == "ok" and not np.allclose(a, [1.0, 1.0])
    chosen = policy.overlay().planned[:, :2]  # the rollout it drives: clear of the wall
    gap = np.hypot(*(chosen[:, None, :] - wall_pts[None, :, :2]).transpose(2, 0, 1)).min()
    assert gap > ctx.footprint_radius_m + DWAParams().safety_margin_m


def test_sensor_pose_uses_the_lidar_mount_ahead_of_the_centre():
    np.testing.assert_allclose(
        sensor_pose([1.0, 2.0, math.pi / 2], PolicyContext()), [1.0, 2.15, math.pi / 2], atol=1e-12
    )


def test_online_field_remembers_scans_and_prior_field_does_not():
    scan = np.full(1081, 30.0, np.float32)
    scan[540] = 2.0  # a return straight ahead
    o = obs(scan=scan, scan_valid=(scan < 30).astype(np.float32))
    online = ObstacleField(PolicyContext(map_access="online"), remember=True)
    online.update(o)
    online.update(obs())
    assert online.distance(np.array([[2.15, 0.0]]))[0] == pytest.approx(0.0, abs=1e-9)
    forget = ObstacleField(PolicyContext(map_access="online"), remember=False)
    forget.update(o)
    forget.update(obs())
    assert np.isinf(forget.distance(np.array([[2.15, 0.0]]))[0])


@pytest.mark.parametrize(
    "bad", [{"horizon_s": 0.0}, {"n_v": 1}, {"w_speed": -1.0}, {"v_min_mps": math.nan}]
)
def test_bad_parameters_raise_with_the_field_name(bad):
    with pytest.raises(BaselineError, match=next(iter(bad))):
        DWAParams(**bad)


@pytest.mark.parametrize("access", ["prior", "online"])
def test_closed_loop_down_the_corridor(access):
    env = make_toy_env("corridor", max_episode_steps=350)
    r = run_episode(
        env, DWAPolicy(), toy_suite("corridor").scenario("straight"), 0, map_access=access
    )
    assert r.success and not r.collision
    assert r.min_clearance_m > 0.5


def test_wall_in_the_way_never_collides():
    """Classic DWA has local minima (a wall across the goal line): it may stop, never hit."""
    env = ToyEnv(wall((3.0, -3.0), (3.0, 3.0)), goal=(6.0, 0.0), max_episode_steps=200)
    sc = toy_suite("gap").scenario("around")
    sc = type(sc)("blocked", "test", (0.0, 0.0, 0.0), (6.0, 0.0), 12.0, 2.0)
    r = run_episode(env, DWAPolicy(), sc, 0, map_access="online")
    assert not r.collision and r.min_clearance_m >= 0.05


@pytest.mark.parametrize("remember", [False, True])
def test_capped_distance_is_exactly_the_distance_clipped_at_the_cap(remember):
    rng = np.random.default_rng(3)
    scan = rng.uniform(0.3, 6.0, 1081).astype(np.float32)
    o = obs(scan=scan, scan_valid=np.ones(1081, np.float32))
    field = ObstacleField(PolicyContext(map_access="online"), remember=remember, voxel_m=0.0)
    field.update(o)
    q = rng.uniform(-2.5, 2.5, (40, 25, 2))  # a DWA-shaped query, near and far from returns
    full = field.distance(q)
    assert np.isfinite(full).all()
    for cap in (0.2, 0.7, 1.31, 50.0):
        np.testing.assert_array_equal(field.distance(q, cap), np.minimum(full, cap))


def test_dwa_acts_the_same_with_and_without_the_capped_queries(monkeypatch):
    env = ToyEnv(wall((2.5, -3.0), (2.5, 0.4)), goal=(5.0, 0.0), max_episode_steps=60)
    sc = type(toy_suite("corridor").scenario("straight"))(
        "w", "test", (0.0, 0.0, 0.0), (5.0, 0.0), 6.0, 1.2
    )
    fast = run_episode(env, DWAPolicy(), sc, 0, map_access="online")
    full = ObstacleField.distance
    monkeypatch.setattr(ObstacleField, "distance", lambda self, q, upper_m=math.inf: full(self, q))
    slow = run_episode(env, DWAPolicy(), sc, 0, map_access="online")
    np.testing.assert_array_equal(fast.trajectory, slow.trajectory)
    assert fast.min_clearance_m < 1.0  # the wall was near enough for the cap to matter


class BiasedPose(ToyEnv):
    """The toy world with the observation's pose off the truth by a fixed offset (as a drifted
    EKF), the goal given relative to that pose (as the env does)."""

    BIAS = np.array([0.2, -0.15, 0.0])

    def _obs(self):
        o = super()._obs()
        pose = self.pose + self.BIAS
        d = self.goal_ne - pose[:2]
        bearing = math.atan2(d[1], d[0]) - pose[2]
        o["pose"] = pose.astype(np.float32)
        o["goal"] = np.array([math.hypot(*d), math.atan2(math.sin(bearing), math.cos(bearing))])
        o["goal"] = o["goal"].astype(np.float32)
        return o


def room():
    """A 10 m × 5 m room with a pillar: enough structure to pin a pose in N, E and yaw."""
    corners = [(-1.0, -2.5), (9.0, -2.5), (9.0, 2.5), (-1.0, 2.5), (-1.0, -2.5)]
    walls = [wall(a, b, 0.02) for a, b in itertools.pairwise(corners)]
    return np.vstack([*walls, wall((3.0, 1.0), (3.0, 1.8), 0.02), wall((3.0, 1.8), (3.6, 1.8))])


@pytest.mark.parametrize("name", ["dwa", "astar-pp", "apf"])
def test_scan_localization_removes_a_pose_bias_on_the_prior_map(name):
    from corobot_env.baselines.registry import make_policy

    sc = type(toy_suite().scenario("straight"))("b", "test", (0.0, 0.0, 0.0), (6.0, -1.0), 6.1, 1.0)
    end = {}
    for localize in ("none", "scan"):
        env = BiasedPose(room(), max_episode_steps=260)
        policy = make_policy(name)
        policy.params = type(policy.params)(localize=localize)
        r = run_episode(env, policy, sc, 0, map_access="prior")
        believed = np.array(policy._travelled)[:, :2]
        end[localize] = np.hypot(*(believed[-1] - r.trajectory[-2, :2]))
        assert not r.collision
        if localize == "scan":
            assert policy.localizer.accepted > 10
            assert r.success
    assert end["none"] == pytest.approx(np.hypot(0.2, 0.15), abs=1e-3)
    assert end["scan"] < 0.05


def test_localize_must_be_scan_or_none():
    with pytest.raises(BaselineError, match="localize"):
        DWAParams(localize="gps")
