"""The boundary-cell cast equals the marching (exact) cast: clutter, 360° fans, the campus world."""

from __future__ import annotations

import math

import numpy as np
import pytest

from corobot_env.envs.lidar import HAVE_NUMBA, LidarParams, cast_scan
from corobot_env.envs.lidar_boundary import boundary_index
from corobot_env.worlds.grid import OccupancyGrid2D

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")
RES = 0.05


def _agree(grid: OccupancyGrid2D, poses: np.ndarray, params: LidarParams) -> None:
    a, va = cast_scan(grid, poses, params, backend="numba")
    b, vb = cast_scan(grid, poses, params, backend="boundary")
    np.testing.assert_array_equal(va, vb)
    assert np.max(np.abs(a - b)) <= 1e-9  # both exact: the same slab entry to rounding


@pytest.mark.parametrize(
    ("n_beams", "inc_deg"), [(1081, 0.25), (1440, 0.25), (360, 1.0), (7, 40.0)]
)
def test_equal_to_marching_on_clutter(n_beams: int, inc_deg: float) -> None:
    rng = np.random.default_rng(11)
    occ = rng.random((400, 300)) < 0.02
    occ[100:180, 60:64] = True  # a thick wall: interior cells are not boundary cells
    occ[250, :] = True
    grid = OccupancyGrid2D(np.array([-10.0, -7.5]), RES, occ)
    free = np.argwhere(~occ)[rng.choice(int((~occ).sum()), 40)]
    poses = np.column_stack(
        [free * RES + [-10.0, -7.5] + rng.uniform(0, RES, (40, 2)), rng.uniform(-4, 4, 40)]
    )
    angle_min = -math.radians(inc_deg) * (n_beams - 1) / 2
    params = LidarParams(
        n_beams=n_beams,
        angle_min_rad=angle_min,
        angle_increment_rad=math.radians(inc_deg),
        range_max_m=12.0,
    )
    _agree(grid, poses, params)


def test_beams_parallel_to_a_grid_axis() -> None:
    # yaw 0: the straight-ahead beam has dE == 0 exactly (1/dE = inf), which the branch-free
    # slab test cannot take; the cast then runs the exact per-axis form for the whole scan.
    # (Positions off the cell centres: a diagonal beam through cell corners is a tie the two
    # exact casts break differently.)
    rng = np.random.default_rng(5)
    occ = rng.random((200, 200)) < 0.03
    grid = OccupancyGrid2D(np.array([0.0, 0.0]), RES, occ)
    free = np.argwhere(~occ)[rng.choice(int((~occ).sum()), 40)]
    poses = np.column_stack([(free + rng.uniform(0.1, 0.9, (40, 2))) * RES, np.zeros(40)])
    fan = LidarParams(mount_x_m=0.0)
    ring = LidarParams(
        mount_x_m=0.0, n_beams=360, angle_min_rad=-math.pi, angle_increment_rad=math.radians(1.0)
    )
    for params in (fan, ring):
        _agree(grid, poses, params)


def test_sensor_inside_an_obstacle_and_outside_the_grid() -> None:
    occ = np.zeros((100, 100), bool)
    occ[40:60, 40:60] = True
    grid = OccupancyGrid2D(np.array([0.0, 0.0]), RES, occ)
    inside = np.array([[2.5, 2.5, 0.3]])  # an interior cell of the block
    params = LidarParams(mount_x_m=0.0)
    ranges, valid = cast_scan(grid, inside, params, backend="boundary")
    assert not valid.any() and np.all(ranges == params.range_max_m)
    outside = np.array([[-3.0, 2.5, 0.0], [2.5, 8.0, -math.pi / 2], [-1.0, -1.0, 0.7]])
    _agree(grid, np.vstack([inside, outside]), params)


def test_index_keeps_row_runs_holding_boundary_cells() -> None:
    occ = np.zeros((40, 40), bool)
    occ[2:7, 2:7] = True  # a 5 × 5 block: every row holds a boundary cell, one run per row
    occ[10, 14:20] = True  # a row run across column 16 (a multiple of RUN_CELLS): split there
    occ[12, 30] = True  # a lone cell
    ix = boundary_index(OccupancyGrid2D(np.array([0.0, 0.0]), RES, occ))
    runs = sorted(tuple(c) for c in ix.cells.tolist())
    block = [(i, 2, 6) for i in range(2, 7)]
    assert runs == sorted([*block, (10, 14, 15), (10, 16, 19), (12, 30, 30)])
    covered = np.zeros_like(occ)
    for i, j0, j1 in runs:
        covered[i, j0 : j1 + 1] = True
    assert (covered <= occ).all()  # every run lies inside the occupied set
    row = ix.cells.tolist().index([10, 16, 19])
    # the run's rectangle: centre N, E and half-diagonal, m
    np.testing.assert_allclose(
        ix.centres[:, row], [10.5 * RES, 18.0 * RES, 0.5 * RES * np.sqrt(17.0)]
    )


@pytest.mark.slow
def test_equal_to_marching_on_the_campus_world() -> None:
    from corobot_env.worlds import load_world

    world = load_world("freiburg-campus")
    g = world.truth
    rng = np.random.default_rng(3)
    idx = np.argwhere(world.free & (g.distance_m > 0.2))
    sel = idx[rng.integers(len(idx), size=400)]
    poses = np.column_stack(
        [g.origin_ne + (sel + rng.random((400, 2))) * g.resolution_m, rng.uniform(-4, 4, 400)]
    )
    _agree(g, poses, LidarParams())
