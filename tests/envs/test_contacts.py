from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from corobot_env.envs.contacts import (
    _pymunk_contact,
    check_contact,
    footprint_collides,
    footprint_corners,
    merge_cells,
)
from corobot_env.envs.kinematics import DiffDriveParams, ModelError
from corobot_env.worlds.grid import OccupancyGrid2D

P = DiffDriveParams()
RES = 0.05
HX, HY = P.length_m / 2, P.width_m / 2


def wall_east(face_e: float = 0.5) -> OccupancyGrid2D:
    """Solid cells with their West face at E = face_e, N in [-2, 2)."""
    occ = np.zeros((80, 80), bool)
    occ[:, round((face_e + 2.0) / RES) :] = True
    return OccupancyGrid2D(np.array([-2.0, -2.0]), RES, occ)


@pytest.mark.parametrize("gap", [0.01, -0.01])
def test_touching_versus_clear_by_one_centimetre(gap: float) -> None:
    grid = wall_east(0.5)
    pose = [0.0, 0.5 - HY - gap, 0.0]  # facing North, right side `gap` short of the wall
    hit = footprint_collides(grid, pose, P)
    c = check_contact(grid, pose, P)
    assert hit is (gap < 0) and c.collided is (gap < 0)
    if gap < 0:
        assert c.depth_m == pytest.approx(-gap, abs=1e-9)
    else:
        assert np.all(np.isnan(c.point_ne)) and c.depth_m == 0.0


def test_contact_point_and_normal_on_the_right_side() -> None:
    grid = wall_east(0.5)
    c = check_contact(grid, [0.3, 0.5 - HY + 0.02, 0.0], P)
    assert c.collided
    assert c.point_ne[1] == pytest.approx(0.5 + 0.01, abs=1e-9)  # midway into the 2 cm overlap
    assert abs(c.point_ne[0] - 0.3) <= HX + 1e-9
    np.testing.assert_allclose(c.normal_ne, [0.0, 1.0], atol=1e-9)  # towards the obstacle (East)


def test_front_right_corner_contact() -> None:
    # Yawed 30°, the front-right corner pokes 1 cm into a wall to the East.
    yaw = math.radians(30.0)
    corners = footprint_corners([0.0, 0.0, yaw], P)
    corner = corners[np.argmax(corners[:, 1])]
    assert np.allclose(corner, corners[1])  # front-right is the Eastmost corner
    grid = wall_east(0.5)
    pose = [0.0, 0.5 - corner[1] + 0.01, yaw]
    c = check_contact(grid, pose, P)
    assert c.collided and c.depth_m == pytest.approx(0.01, abs=1e-9)
    tip = footprint_corners(pose, P)[1]
    np.testing.assert_allclose(c.point_ne, tip - [0.0, 0.005], atol=1e-6)
    assert not footprint_collides(grid, [0.0, 0.5 - corner[1] - 0.01, yaw], P)


def test_margin_grows_the_footprint() -> None:
    grid = wall_east(0.5)
    pose = [0.0, 0.5 - HY - 0.05, 0.0]
    assert not footprint_collides(grid, pose, P)
    assert footprint_collides(grid, pose, P, margin_m=0.06)
    assert not footprint_collides(grid, pose, P, margin_m=0.04)


def test_batch_and_outside_the_grid() -> None:
    grid = wall_east(0.5)
    poses = np.array([[[0.0, 0.0, 0.0], [0.0, 0.45, 0.0]], [[50.0, 50.0, 1.0], [0.0, -1.0, 2.0]]])
    out = footprint_collides(grid, poses, P)
    assert isinstance(out, np.ndarray) and out.shape == (2, 2)
    assert out.tolist() == [[False, True], [False, False]]


def test_grid_test_agrees_with_pymunk_on_clutter() -> None:
    rng = np.random.default_rng(0)
    occ = rng.random((120, 120)) < 0.02
    occ[40:44, 10:80] = True
    grid = OccupancyGrid2D(np.array([-3.0, -3.0]), RES, occ)
    disagree, hits = 0, 0
    for _ in range(400):
        n, e, yaw = rng.uniform(-2.5, 2.5), rng.uniform(-2.5, 2.5), rng.uniform(-math.pi, math.pi)
        grid_says = footprint_collides(grid, [n, e, yaw], P)
        point, _, _ = _pymunk_contact(grid, n, e, yaw, HX, HY)
        pymunk_says = point is not None
        hits += grid_says
        disagree += grid_says != pymunk_says
    assert hits > 100 and disagree == 0


@given(arrays(bool, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_merged_boxes_cover_exactly_the_cells(mask: np.ndarray) -> None:
    cover = np.zeros(mask.shape, int)
    boxes = merge_cells(mask)
    for i0, i1, j0, j1 in boxes:
        cover[i0:i1, j0:j1] += 1
    np.testing.assert_array_equal(cover, mask.astype(int))  # union exact, boxes disjoint
    assert len(boxes) <= max(int(mask.sum()), 0)


def test_merging_keeps_shape_counts_small() -> None:
    mask = np.zeros((50, 50), bool)
    mask[10:40, 5:45] = True  # one block of 1200 cells
    mask[0, :] = True
    assert len(merge_cells(mask)) == 2


def test_bad_pose() -> None:
    with pytest.raises(ModelError, match="pose"):
        check_contact(wall_east(), [0.0, np.nan, 0.0], P)
    with pytest.raises(ModelError, match="margin_m"):
        footprint_collides(wall_east(), [0.0, 0.0, 0.0], P, margin_m=-1.0)
