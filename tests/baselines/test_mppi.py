"""MPPI (registry ``mppi``): rollouts, the numba kernel against its Python reference, a toy run."""

from __future__ import annotations

import numpy as np
import pytest

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.mppi import (
    _QTAB,
    MPPIParams,
    MPPIPolicy,
    _rollouts,
    _rollouts_numpy,
)
from corobot_env.baselines.registry import make_policy
from corobot_env.evaluation.episode import run_episode
from corobot_env.evaluation.toy import make_toy_env, toy_suite


def _kernel_args(k=16, t=10, seed=0):
    clear = np.full((60, 60), 2.0, np.float32)
    clear[30:34, 20:40] = 0.0  # an obstacle ahead
    ctg = np.hypot(*np.meshgrid(np.arange(60) - 50.0, np.arange(60) - 30.0, indexing="ij"))
    ctg = (0.1 * ctg).astype(np.float32)
    w = np.array([0.2, 0.4, 0.33, 40.0, 1e4, 5.0, 5.0, 1.5, 0.3, 2.0, 10.0])
    u = np.full((t, 2), 0.2, np.float32)
    pose = np.array([1.0, 3.0, 0.0])
    goal = np.array([5.0, 3.0])
    head = (pose, np.full(2, 0.2, np.float32), u, np.uint64(seed), _QTAB)
    extra = (0.1, 0.9, 0.33, 1.0, 0.238, 0.05, clear, ctg, np.zeros(2), 0.1, goal, w)
    out = np.empty((k, t, 2), np.float32)
    return head, extra, out


def test_numba_kernel_matches_the_python_reference():
    if _rollouts is None:
        pytest.skip("numba not installed: only the Python rollouts exist")
    head, extra, out_a = _kernel_args()
    out_b, cost_a, cost_b = out_a.copy(), np.empty(out_a.shape[0]), np.empty(out_a.shape[0])
    _rollouts(*head, *extra, out_a, cost_a)
    _rollouts_numpy(*head, *extra, out_b, cost_b)
    # fastmath reorders float32 operations: equal to float32 rounding
    assert np.allclose(out_a, out_b, atol=1e-5) and np.allclose(cost_a, cost_b, rtol=1e-4)
    # controls respect the wheel limit and the per-step acceleration limit (from "now")
    assert np.abs(out_a).max() <= 0.33 + 1e-6
    steps = np.diff(np.concatenate([np.full((16, 1, 2), 0.2), out_a], axis=1), axis=1)
    assert np.abs(steps).max() <= 1.0 * 0.05 + 1e-6


def test_kernel_noise_is_reproducible_and_gaussian():
    head, extra, out = _kernel_args(k=4000, t=2)
    head = (head[0], np.zeros(2, np.float32), np.zeros((2, 2), np.float32), *head[3:])
    extra = (1.0, 0.0, 100.0, 1e6, *extra[4:])  # σ = 1, white, no limits that bind
    cost = np.empty(4000)
    kernel = _rollouts if _rollouts is not None else _rollouts_numpy
    kernel(*head, *extra, out, cost)
    again = np.empty_like(out)
    kernel(*head, *extra, again, cost)
    assert np.array_equal(out, again)  # the same seed, the same draws (threads or not)
    x = out.ravel()
    assert abs(x.mean()) < 0.03 and abs(x.std() - 1.0) < 0.03
    assert abs(np.corrcoef(out[:, 0, 0], out[:, 0, 1])[0, 1]) < 0.05  # the wheels independent
    assert 0.66 < np.mean(np.abs(x) < 1.0) < 0.70  # P(|ξ| < 1) = 0.683


def test_rollouts_into_the_obstacle_cost_more():
    head, extra, _ = _kernel_args(k=2, t=40)
    clear = extra[6].copy()
    clear[:] = 2.0
    clear[30:34, 28:32] = 0.0  # a post 0.4 m wide at N 3.0–3.4, E 2.8–3.2
    extra = (0.0, *extra[1:6], clear, *extra[7:])  # no noise: the two sequences as given
    u = np.full((2, 40, 2), 0.3, np.float32)
    u[1, :, 1] = 0.0  # the second stops its right wheel and turns east
    pose = np.array([2.5, 3.0, 0.0])  # 0.5 m south of the post, heading north into it
    costs = []
    for seq in u:
        out, cost = np.empty((1, 40, 2), np.float32), np.empty(1)
        _rollouts_numpy(pose, np.full(2, 0.3, np.float32), seq, *head[3:], *extra, out, cost)
        costs.append(cost[0])
    assert costs[0] > costs[1]


def test_mppi_is_registered_and_drives_round_the_wall_gap():
    assert isinstance(make_policy("mppi"), MPPIPolicy)
    env = make_toy_env("gap", max_episode_steps=500)
    policy = MPPIPolicy(MPPIParams(batch=400, horizon=40, localize="none"))
    r = run_episode(env, policy, toy_suite("gap").scenario("around"), 0, map_access="prior")
    assert r.success and not r.collision
    assert policy.cycle_ms and policy.overlay().planned.shape[1] == 3


@pytest.mark.parametrize("bad", [{"batch": 0}, {"horizon": 1.5}, {"dt_s": 0.0}, {"w_path": -1.0}])
def test_bad_parameters_raise(bad):
    with pytest.raises(BaselineError):
        MPPIParams(**bad)


def test_a_robot_profile_replaces_the_defaults_it_names_only():
    import math

    from corobot_env.baselines.mppi import body_discs
    from corobot_env.baselines.policy import PolicyContext
    from corobot_env.envs.robots import robot_profile

    jackal = PolicyContext(robot="jackal", v_max_mps=2.0, safety_margin_m=0.03)
    policy = MPPIPolicy(MPPIParams(horizon=30))
    policy.reset(context=jackal)
    block = robot_profile("jackal").tuning["mppi"]  # the profile's, read through the context
    assert policy.params.v_ref_mps == block["v_ref_mps"]
    assert policy.params.horizon == 30  # set by the caller: kept
    assert policy.u.shape == (30, 2)
    radius, offsets = body_discs(jackal, 3)  # three discs cover the 0.508 × 0.430 m body
    assert radius == pytest.approx(math.hypot(0.508 / 6, 0.215)) and len(offsets) == 3
    assert policy._margin_m() == pytest.approx(radius + block["pose_margin_m"] + 0.03)
    assert policy.params.check_plan and policy.params.slow_band_m == block["slow_band_m"]
    assert body_discs(PolicyContext(), 3) == (PolicyContext().footprint_radius_m, [0.0])
    policy.reset()  # the Corobot again: the caller's parameters, unchanged
    assert policy.params == MPPIParams(horizon=30)


def test_a_profile_tuning_naming_an_unknown_field_is_refused():
    from dataclasses import replace

    from corobot_env.baselines.policy import PolicyContext
    from corobot_env.envs import robots

    bad = replace(robots.ROBOTS["jackal"], name="bad-jackal", tuning={"mppi": {"horizn": 3}})
    robots.ROBOTS["bad-jackal"] = bad
    try:
        with pytest.raises(BaselineError, match="horizn"):
            PolicyContext(robot="bad-jackal").tuned(MPPIParams(), "mppi")
    finally:
        del robots.ROBOTS["bad-jackal"]


def test_the_disc_cover_sees_what_the_body_ahead_of_the_centre_hits():
    head, extra, out = _kernel_args(k=1, t=1)
    clear = np.full((60, 60), 2.0, np.float32)
    clear[13, 30] = 0.05  # a cell 0.3 m ahead of the robot (N 1.3–1.4), on its axis
    pose = np.array([1.0, 3.05, 0.0])
    head = (pose, np.zeros(2, np.float32), np.zeros((1, 2), np.float32), *head[3:])
    w = extra[-1].copy()
    w[0], w[1] = 0.2, 0.25
    base = (0.0, *extra[1:6], clear, *extra[7:-1])  # no noise: standing still for one step
    one, cover = np.empty(1), np.empty(1)
    kernel = _rollouts if _rollouts is not None else _rollouts_numpy
    kernel(*head, *base, w, out, one)
    w3 = np.concatenate([w, [1.0, 3.0, -0.3, 0.0, 0.3]])
    kernel(*head, *base, w3, out, cover)
    assert one[0] < 1e4 <= cover[0]  # only the front disc touches it


def test_the_plan_check_swerves_to_the_best_sample_or_brakes():
    """An averaged sequence into the obstacle is replaced by the best sample, else a stop."""
    head, extra, _ = _kernel_args(k=1, t=40)
    extra = (*extra[:2], 2.0, 10.0, *extra[4:])  # 2 m/s wheels, 10 m/s²
    policy = MPPIPolicy(MPPIParams(horizon=40, check_plan=True))
    args = (*head, *extra, np.empty((1, 40, 2), np.float32), np.empty(1))
    into = np.full((40, 2), 1.5, np.float32)  # north at 1.5 m/s into the block at N 3.0-3.4
    _, c_into = policy._roll(args, into)
    assert c_into >= 1e4
    away = np.tile(np.array([[-0.2, 0.2]], np.float32), (40, 1))  # turn on the spot
    _, c_away = policy._roll(args, away)
    assert c_away < 1e4
    policy.u = into.copy()
    assert policy._check_plan(args, away, c_away) == "swerve"
    assert np.array_equal(policy.u, away)
    policy.u = into.copy()
    assert policy._check_plan(args, into, c_into) == "brake"
    speed = 0.5 * policy.u.sum(axis=1)
    assert speed[0] < 0.2 and speed[-1] == pytest.approx(0.0, abs=1e-6)  # slowing from 0.2 m/s
    policy.u = away.copy()
    assert policy._check_plan(args, into, c_into) == ""  # a clear average is kept


def test_the_speed_cap_slows_near_the_hard_check_and_not_in_the_open():
    from types import SimpleNamespace

    policy = MPPIPolicy(MPPIParams(slow_band_m=0.2, v_slow_mps=0.5))
    policy.reset()
    policy.context = policy.context.replace(v_max_mps=2.0)
    policy.field = SimpleNamespace(grid=SimpleNamespace(origin_ne=np.zeros(2), resolution_m=0.1))
    hard = policy._hard_m()
    fast = np.array([1.8, 1.8])
    for room, cap in ((1.0, None), (0.1, 0.5 + 1.5 * 0.5), (-0.05, 0.5)):
        policy._clear = np.full((40, 40), hard + room + 0.1 * np.sqrt(0.5), np.float32)
        pose = np.array([2.0, 2.0, 0.3])  # a cell corner: the bound is the value less 7 cm
        wheels = policy._speed_cap(pose, fast)
        if cap is None:
            assert np.array_equal(wheels, fast)  # in the open: untouched
        else:
            assert 0.5 * wheels.sum() == pytest.approx(cap, abs=0.02)
            assert wheels[0] == pytest.approx(wheels[1])  # same curvature


def test_the_fields_read_the_sensed_points_bounded_at_their_reach():
    from corobot_env.baselines.maps import PointClearanceMap
    from corobot_env.baselines.mppi import _Within

    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-5, 5, (400, 2)), np.zeros(400)])
    cloud = PointClearanceMap(pts, planar=True)
    q = np.column_stack([rng.uniform(-6, 6, (300, 2)), np.zeros(300)])
    near = _Within(cloud, 0.4).distance(q)
    assert np.allclose(near, np.minimum(cloud.distance(q), 0.4))  # exact below, capped above


def test_the_serial_kernel_of_the_plan_check_matches_the_parallel_one():
    from corobot_env.baselines.mppi import _rollout_one

    if _rollouts is None:
        pytest.skip("numba not installed: only the Python rollouts exist")
    head, extra, out_a = _kernel_args(k=1)
    out_b, cost_a, cost_b = out_a.copy(), np.empty(1), np.empty(1)
    _rollouts(*head, *extra, out_a, cost_a)
    _rollout_one(*head, *extra, out_b, cost_b)
    assert np.allclose(out_a, out_b, atol=1e-6) and np.allclose(cost_a, cost_b, rtol=1e-5)
