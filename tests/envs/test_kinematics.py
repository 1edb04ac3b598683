from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from corobot_env.envs.kinematics import (
    DiffDriveParams,
    ModelError,
    action_to_wheel_speeds,
    apply_wheel_limits,
    body_twist,
    diff_drive_step,
    wheel_speeds_from_twist,
    wheel_speeds_to_action,
)

P = DiffDriveParams()
speeds = st.floats(-0.5, 0.5, allow_nan=False)
yaws = st.floats(-math.pi, math.pi, allow_nan=False, exclude_max=True)
coords = st.floats(-100.0, 100.0, allow_nan=False)


def _icc_closed_form(pose, vl, vr, dt, track):
    """The thesis's ICC rotation written out directly (ch. 5.1), NED, clockwise positive."""
    n, e, psi = pose
    omega = (vl - vr) / track
    R = 0.5 * track * (vl + vr) / (vl - vr)
    cn, ce = n - R * math.sin(psi), e + R * math.cos(psi)
    psi2 = psi + omega * dt
    return np.array([cn + R * math.sin(psi2), ce - R * math.cos(psi2), psi2])


def _wheel_positions(pose, track):
    n, e, psi = pose
    right = np.array([-math.sin(psi), math.cos(psi)])  # body +y (right) in NED
    c = np.array([n, e])
    return c - 0.5 * track * right, c + 0.5 * track * right  # left, right


def test_left_wheel_faster_is_a_right_turn_and_yaw_grows() -> None:
    # Facing North, left wheel faster: the robot turns right (towards East) and yaw increases.
    pose = diff_drive_step([0.0, 0.0, 0.0], 0.3, 0.1, 0.5, P)
    assert pose[2] > 0.0
    assert pose[1] > 0.0 and pose[0] > 0.0
    _, omega = body_twist(0.3, 0.1, P)
    assert omega > 0.0  # clockwise positive (Singh 2015: do not "fix" this sign)
    # And the mirror image turns left.
    mirror = diff_drive_step([0.0, 0.0, 0.0], 0.1, 0.3, 0.5, P)
    np.testing.assert_allclose(mirror, pose * [1, -1, -1], atol=1e-15)


@pytest.mark.parametrize(
    ("pose", "vl", "vr", "dt"),
    [
        ((0.0, 0.0, 0.0), 0.3, 0.1, 1.0),
        ((5.0, -3.0, 1.2), -0.2, 0.25, 0.7),
        ((-1.0, 2.0, -2.5), 0.33, 0.32, 3.0),
        ((0.0, 0.0, 3.0), 0.1, -0.3, 10.0),  # more than a full turn
    ],
)
def test_matches_thesis_icc_rotation(pose, vl, vr, dt) -> None:
    got = diff_drive_step(pose, vl, vr, dt, P)
    ref = _icc_closed_form(pose, vl, vr, dt, P.track_m)
    np.testing.assert_allclose(got[:2], ref[:2], atol=1e-12)
    assert math.isclose(math.remainder(got[2] - ref[2], 2 * math.pi), 0.0, abs_tol=1e-12)


def test_straight_line() -> None:
    pose = diff_drive_step([1.0, 2.0, math.radians(30)], 0.2, 0.2, 2.0, P)
    np.testing.assert_allclose(
        pose, [1.0 + 0.4 * math.cos(math.radians(30)), 2.0 + 0.2, math.radians(30)], atol=1e-15
    )


def test_turn_on_the_spot() -> None:
    pose = diff_drive_step([1.0, 2.0, 0.5], 0.1, -0.1, 1.0, P)
    np.testing.assert_allclose(pose[:2], [1.0, 2.0], atol=1e-15)
    assert pose[2] == pytest.approx(0.5 + 0.2 / P.track_m)


@pytest.mark.parametrize("still", ["left", "right"])
def test_pivot_about_the_wheel_at_rest(still: str) -> None:
    start = np.array([3.0, -1.0, 0.8])
    vl, vr = (0.0, 0.25) if still == "left" else (0.25, 0.0)
    end = diff_drive_step(start, vl, vr, 0.9, P)
    k = 0 if still == "left" else 1
    np.testing.assert_allclose(
        _wheel_positions(end, P.track_m)[k], _wheel_positions(start, P.track_m)[k], atol=1e-14
    )
    # |R| = l/2: the CM stays l/2 from the fixed wheel.
    gap = np.hypot(*(end[:2] - _wheel_positions(start, P.track_m)[k]))
    assert gap == pytest.approx(P.track_m / 2)


def test_skid_factor_widens_the_effective_track() -> None:
    skid = DiffDriveParams(skid_factor=1.5)
    assert skid.effective_track_m == pytest.approx(1.5 * 0.238)
    a = diff_drive_step([0, 0, 0], 0.2, -0.2, 1.0, P)[2]
    b = diff_drive_step([0, 0, 0], 0.2, -0.2, 1.0, skid)[2]
    assert b == pytest.approx(a / 1.5)


def test_batch_equals_loop_and_inputs_untouched() -> None:
    rng = np.random.default_rng(3)
    poses = np.column_stack(
        [rng.normal(0, 10, 200), rng.normal(0, 10, 200), rng.uniform(-3, 3, 200)]
    )
    vl, vr = rng.uniform(-0.33, 0.33, 200), rng.uniform(-0.33, 0.33, 200)
    vr[:20] = vl[:20]  # straight lines in the batch too
    dt = rng.uniform(0, 2, 200)
    copies = [a.copy() for a in (poses, vl, vr, dt)]
    batch = diff_drive_step(poses, vl, vr, dt, P)
    loop = np.array([diff_drive_step(poses[i], vl[i], vr[i], dt[i], P) for i in range(200)])
    np.testing.assert_allclose(batch, loop, atol=1e-12)
    for a, b in zip((poses, vl, vr, dt), copies, strict=True):
        np.testing.assert_array_equal(a, b)
    assert batch.shape == (200, 3) and batch.dtype == np.float64
    grid = diff_drive_step(poses.reshape(20, 10, 3), vl.reshape(20, 10), vr.reshape(20, 10), 0.1, P)
    assert grid.shape == (20, 10, 3)


def test_broadcast_one_pose_many_commands() -> None:
    # A planner's use: one pose, a fan of candidate wheel commands.
    vl = np.linspace(-0.33, 0.33, 7)
    out = diff_drive_step(np.array([0.0, 0.0, 0.0]), vl, 0.1, 1.0, P)
    assert out.shape == (7, 3)
    np.testing.assert_allclose(out[3], diff_drive_step([0.0, 0.0, 0.0], vl[3], 0.1, 1.0, P))


@given(coords, coords, yaws, speeds, st.floats(-1e-6, 1e-6), st.floats(0.0, 5.0))
def test_continuous_across_equal_wheel_speeds(n, e, psi, v, eps, dt) -> None:
    straight = diff_drive_step([n, e, psi], v, v, dt, P)
    near = diff_drive_step([n, e, psi], v + eps, v - eps, dt, P)
    # Yaw moves by 2·eps·dt/l and the path bends by O(eps·dt²): no blow-up near R = ∞.
    assert np.all(np.isfinite(near))
    np.testing.assert_allclose(near[:2], straight[:2], atol=1e-9 + 5 * abs(eps) * dt**2)
    assert (
        abs(math.remainder(near[2] - straight[2], 2 * math.pi))
        <= 2 * abs(eps) * dt / P.track_m + 1e-12
    )


@given(coords, coords, yaws, speeds, speeds, st.floats(0.0, 5.0))
def test_two_half_steps_equal_one_full_step(n, e, psi, vl, vr, dt) -> None:
    full = diff_drive_step([n, e, psi], vl, vr, dt, P)
    half = diff_drive_step(diff_drive_step([n, e, psi], vl, vr, dt / 2, P), vl, vr, dt / 2, P)
    np.testing.assert_allclose(half[:2], full[:2], atol=1e-9)
    assert abs(math.remainder(half[2] - full[2], 2 * math.pi)) < 1e-9


def test_bad_inputs_raise_model_error() -> None:
    with pytest.raises(ModelError, match="NaN"):
        diff_drive_step([0.0, np.nan, 0.0], 0.1, 0.1, 0.1, P)
    with pytest.raises(ModelError, match="NaN"):
        diff_drive_step(np.zeros((2, 3)), np.array([0.1, np.inf]), 0.1, 0.1, P)
    with pytest.raises(ModelError, match="dt"):
        diff_drive_step([0.0, 0.0, 0.0], 0.1, 0.1, -0.1, P)
    with pytest.raises(ModelError, match=r"\(\.\.\., 3\)"):
        diff_drive_step(np.zeros((4, 2)), 0.1, 0.1, 0.1, P)


def test_params_validation_names_the_field() -> None:
    with pytest.raises(ModelError, match="skid_factor must be ≥ 1"):
        DiffDriveParams(skid_factor=0.9)
    with pytest.raises(ModelError, match="track_m"):
        DiffDriveParams(track_m=-0.2)
    with pytest.raises(ModelError, match="width_m"):
        DiffDriveParams(width_m=0.2)
    with pytest.raises(ModelError, match="max_wheel_speed_mps"):
        DiffDriveParams(max_wheel_speed_mps=float("nan"))


def test_defaults_and_footprint() -> None:
    assert (P.track_m, P.wheel_radius_m, P.max_wheel_speed_mps) == (0.238, 0.0525, 0.33)
    assert P.max_yaw_rate_rps == pytest.approx(math.pi / 2)
    assert P.footprint_radius_m == pytest.approx(0.5 * math.hypot(0.30, 0.29))
    corners = P.footprint_corners_body()
    assert np.max(np.hypot(corners[:, 0], corners[:, 1])) == pytest.approx(P.footprint_radius_m)
    with pytest.raises(AttributeError):
        P.track_m = 1.0  # type: ignore[misc]


def test_wheel_limits_speed_yaw_and_acceleration() -> None:
    prev = np.zeros(2)
    out = apply_wheel_limits([1.0, 1.0], prev, 0.1, P)
    np.testing.assert_allclose(out, [0.1, 0.1])  # 1 m/s² × 0.1 s
    fast = DiffDriveParams(max_wheel_accel_mps2=1e6)
    np.testing.assert_allclose(apply_wheel_limits([1.0, 1.0], prev, 0.1, fast), [0.33, 0.33])
    # Full spin command: the yaw-rate limit binds before the wheel-speed limit.
    spin = apply_wheel_limits([0.33, -0.33], prev, 0.1, fast)
    _, omega = body_twist(spin[0], spin[1], fast)
    assert omega == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(
        spin, [0.5 * P.track_m * math.pi / 2, -0.5 * P.track_m * math.pi / 2]
    )


@given(speeds, speeds, st.floats(-0.33, 0.33), st.floats(-0.33, 0.33), st.floats(0.01, 1.0))
def test_wheel_limits_always_hold(cl, cr, pl, pr, dt) -> None:
    prev = wheel_speeds_from_twist(*body_twist(pl, pr, P), P)
    prev = apply_wheel_limits(prev, prev, 1.0, DiffDriveParams(max_wheel_accel_mps2=1e9))
    out = apply_wheel_limits([cl, cr], prev, dt, P)
    assert np.all(np.abs(out) <= P.max_wheel_speed_mps + 1e-12)
    assert abs(body_twist(out[0], out[1], P)[1]) <= P.max_yaw_rate_rps + 1e-9
    assert np.all(np.abs(out - prev) <= P.max_wheel_accel_mps2 * dt + 1e-12)
    batch = apply_wheel_limits(np.array([[cl, cr]] * 3), np.array([prev] * 3), dt, P)
    np.testing.assert_allclose(batch, np.array([out] * 3), atol=1e-15)


def test_actions_scale_in_one_place() -> None:
    np.testing.assert_allclose(action_to_wheel_speeds([1.0, -0.5], P), [0.33, -0.165])
    np.testing.assert_allclose(action_to_wheel_speeds([3.0, -7.0], P), [0.33, -0.33])  # clipped
    with pytest.raises(ModelError, match="NaN"):
        action_to_wheel_speeds([np.nan, 0.0], P)
    with pytest.raises(ModelError, match=r"\(\.\.\., 2\)"):
        action_to_wheel_speeds([0.1, 0.2, 0.3], P)
    a = np.array([[0.25, -1.0], [0.0, 0.5]], dtype=np.float32)
    back = wheel_speeds_to_action(action_to_wheel_speeds(a, P), P)
    assert back.dtype == np.float32
    np.testing.assert_allclose(back, a, atol=1e-7)


def test_twist_round_trip() -> None:
    w = wheel_speeds_from_twist([0.2, -0.1], [0.5, -1.0], P)
    v, omega = body_twist(w[..., 0], w[..., 1], P)
    np.testing.assert_allclose(v, [0.2, -0.1])
    np.testing.assert_allclose(omega, [0.5, -1.0])
