"""The scan-to-map matcher and the localizer (baselines/localize.py) on a known room."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.localize import (
    LocalizeParams,
    Localizer,
    ScanMatcher,
    ScanMatchParams,
    compose,
    inverse,
    scan_body_points,
)
from corobot_env.baselines.maps import PointClearanceMap
from corobot_env.baselines.policy import PolicyContext


def _room() -> np.ndarray:
    """(k, 2) N-E points of a 10 m × 8 m room's walls with a 1 m box in one corner, 2 cm apart."""
    n, e = np.arange(-5.0, 5.0, 0.02), np.arange(-4.0, 4.0, 0.02)
    walls = [np.column_stack([n, np.full_like(n, v)]) for v in (-4.0, 4.0)]
    walls += [np.column_stack([np.full_like(e, v), e]) for v in (-5.0, 5.0)]
    box = np.arange(2.0, 3.0, 0.02)
    walls += [
        np.column_stack([box, np.full_like(box, -2.0)]),
        np.column_stack([np.full_like(box, 2.0), box - 5.0]),
    ]
    return np.vstack(walls)


ROOM = _room()
MAP = PointClearanceMap(np.column_stack([ROOM, np.zeros(len(ROOM))]), planar=True)
TRUTH = np.array([0.6, -0.4, math.radians(20.0)])


def _to_body(pose: np.ndarray, ne: np.ndarray) -> np.ndarray:
    """N-E points seen from ``pose`` in the body frame (x forward, y right)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = ne - pose[:2]
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def _scan_of_room(pose: np.ndarray, stride: int = 7) -> np.ndarray:
    """Body points of every ``stride``-th wall point within 6 m of the pose."""
    near = ROOM[np.hypot(*(ROOM - pose[:2]).T) < 6.0][::stride]
    return _to_body(pose, near)


def test_the_match_recovers_the_true_pose_from_an_offset_guess() -> None:
    body = _scan_of_room(TRUTH)
    guess = TRUTH + np.array([0.15, -0.12, math.radians(3.0)])
    found = ScanMatcher(ScanMatchParams(iterations=20)).match(MAP, body, guess)
    assert found.ok and found.points >= 40 and found.rms_m < 0.02
    assert np.hypot(*(found.pose[:2] - TRUTH[:2])) < 0.02
    assert abs(found.pose[2] - TRUTH[2]) < math.radians(0.3)


def test_the_anchor_holds_what_the_scan_leaves_open() -> None:
    n = np.arange(-5.0, 5.0, 0.02)  # a corridor: walls E = ±1 m, nothing along N
    walls = np.vstack([np.column_stack([n, np.full_like(n, v)]) for v in (-1.0, 1.0)])
    corridor = PointClearanceMap(np.column_stack([walls, np.zeros(len(walls))]), planar=True)
    truth = np.array([0.0, 0.0, 0.0])
    body = _to_body(truth, walls[np.abs(walls[:, 0]) < 3.0][::5])
    anchor, guess = np.array([0.3, 0.0, 0.0]), np.array([0.5, 0.0, 0.0])  # both off along N
    free = ScanMatcher(ScanMatchParams(iterations=30)).match(corridor, body, guess)
    held = ScanMatcher(ScanMatchParams(iterations=30)).match(corridor, body, guess, anchor)
    assert free.ok and held.ok and held.rms_m < 0.01
    assert abs(free.pose[0] - guess[0]) < 0.01  # along: nothing in the scan moves the fit …
    assert abs(held.pose[0] - anchor[0]) < 0.02  # … but the anchor (the EKF) pulls it there
    assert abs(held.pose[1]) < 0.01 and abs(held.pose[2]) < math.radians(0.2)  # across: walls


def test_too_few_points_near_the_map_is_no_match() -> None:
    far = np.array([[30.0, 30.0]] * 100)  # every point far from the room's walls
    found = ScanMatcher().match(MAP, far, TRUTH)
    assert not found.ok and found.points == 0 and math.isinf(found.rms_m)


def test_a_fit_that_moves_too_far_is_refused() -> None:
    body = _scan_of_room(TRUTH)
    guess = TRUTH + np.array([0.3, 0.0, 0.0])
    found = ScanMatcher(ScanMatchParams(iterations=20, max_step_m=0.1)).match(MAP, body, guess)
    assert not found.ok and np.hypot(*(found.pose[:2] - TRUTH[:2])) < 0.02  # found, not taken


poses = st.tuples(
    st.floats(-20, 20), st.floats(-20, 20), st.floats(-math.pi + 1e-6, math.pi - 1e-6)
).map(np.array)


@given(poses, poses)
def test_compose_and_inverse_are_the_se2_group(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_allclose(compose(a, inverse(a)), 0.0, atol=1e-9)
    np.testing.assert_allclose(compose(inverse(a), a), 0.0, atol=1e-9)
    ab = compose(a, b)
    np.testing.assert_allclose(compose(inverse(a), ab), b, atol=1e-9)


def test_scan_body_points_place_returns_from_the_mount() -> None:
    ctx = PolicyContext()
    scan = np.full(ctx.beam_angles_rad.size, ctx.range_max_m)
    valid = np.zeros(scan.size)
    scan[540], valid[540] = 2.0, 1.0  # straight ahead
    left = int(np.argmin(np.abs(ctx.beam_angles_rad - math.pi / 2)))  # ROS +90°: the left
    scan[left], valid[left] = 1.0, 1.0
    pts = scan_body_points({"scan": scan, "scan_valid": valid}, ctx, stride=1)
    mx, my, myaw = ctx.lidar_mount
    assert myaw == 0.0
    np.testing.assert_allclose(pts, [[mx + 2.0, my], [mx, my - 1.0]], atol=1e-9)  # y right


def _observation(pose: np.ndarray, ctx: PolicyContext) -> dict[str, np.ndarray]:
    """A scan of the room from the true pose (beams cast on the wall points), fused ``pose``."""
    mx, my, _ = ctx.lidar_mount
    body = _to_body(TRUTH, ROOM) - [mx, my]
    ang = -np.arctan2(body[:, 1], body[:, 0])  # ROS angle (left positive)
    rng = np.hypot(body[:, 0], body[:, 1])
    idx = np.rint(
        (ang - ctx.beam_angles_rad[0]) / (ctx.beam_angles_rad[1] - ctx.beam_angles_rad[0])
    )
    scan = np.full(ctx.beam_angles_rad.size, ctx.range_max_m)
    ok = (idx >= 0) & (idx < scan.size)
    for i, r in zip(idx[ok].astype(int), rng[ok], strict=True):
        scan[i] = min(scan[i], r)
    return {"scan": scan, "scan_valid": (scan < ctx.range_max_m).astype(float), "pose": pose}


def test_the_localizer_matches_every_kth_period_and_holds_the_correction() -> None:
    ctx = PolicyContext()
    fused = TRUTH + np.array([0.1, 0.08, math.radians(1.5)])
    loc = Localizer(LocalizeParams(every=2, min_map_points=0))
    first = loc.correct(_observation(fused, ctx), ctx, MAP)
    assert loc.last_due and loc.last_ok and loc.accepted == 1
    assert np.hypot(*(first[:2] - TRUTH[:2])) < 0.03  # the beams quantise the scan a little
    held = loc.correct(_observation(fused, ctx), ctx, MAP)
    assert not loc.last_due and loc.matches == 1
    np.testing.assert_allclose(held, first, atol=1e-9)  # the correction is held in between
    loc.reset()
    assert loc.matches == 0 and np.all(loc.correction == 0.0)


def test_a_sparse_map_is_not_matched() -> None:
    ctx = PolicyContext()
    loc = Localizer(LocalizeParams(min_map_points=10**6))
    pose = loc.correct(_observation(TRUTH, ctx), ctx, MAP)
    assert not loc.last_due and loc.matches == 0
    np.testing.assert_allclose(pose, TRUTH, atol=1e-9)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: ScanMatchParams(beam_stride=0), "beam_stride"),
        (lambda: ScanMatchParams(gate_m=0.0), "gate_m"),
        (lambda: ScanMatchParams(damping=-1.0), "damping"),
        (lambda: LocalizeParams(every=0), "every"),
        (lambda: LocalizeParams(max_offset_m=math.inf), "max_offset_m"),
    ],
)
def test_impossible_settings_are_refused(make, match) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(BaselineError, match=match):
        make()
