from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from corobot_env.fusion.cloud import PointCloud
from corobot_env.fusion.types import Trajectory
from corobot_env.worlds import World, WorldError, build_world
from corobot_env.worlds.load import WorldParams
from corobot_env.worlds.truth import Raster, carve_free, close_gaps, rasterize


def _cloud(points: np.ndarray, origin: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> PointCloud:
    n = points.shape[0]
    traj = Trajectory(
        np.zeros(1, np.int64), np.zeros((1, 3)), np.zeros((1, 3)), (np.nan, np.nan, np.nan)
    )
    return PointCloud(
        points=points.astype(np.float64),
        scan_index=np.zeros(n, np.int64),
        t_ns=np.zeros(n, np.int64),
        scan_t_ns=np.zeros(1, np.int64),
        scan_origin=np.array([origin], dtype=np.float64),
        scan_rpy=np.zeros((1, 3)),
        no_return=np.zeros((1, 1), bool),
        beam_angles=np.zeros(1),
        trajectory=traj,
        source="unit",
    )


def _wall_cloud() -> PointCloud:
    """A wall 3 m north of the origin, seen from the origin: 61 returns from E -3 to 3 m."""
    e = np.linspace(-3.0, 3.0, 61)
    return _cloud(np.stack([np.full_like(e, 3.0), e, np.zeros_like(e)], axis=1))


def test_the_truth_is_raw_returns_and_carved_rays() -> None:
    world = build_world(_wall_cloud(), WorldParams(resolution_m=0.1, close_cells=0))
    g = world.truth
    assert g.is_occupied([[3.02, 0.0], [3.05, 2.0]]).all()
    assert not g.is_occupied([[2.85, 0.0], [3.2, 0.0]]).any()  # not inflated
    assert world.in_free_space([[0.5, 0.0], [2.5, 1.0], [1.5, -1.0]]).all()
    assert not world.in_free_space([[3.5, 0.0], [-0.5, 0.0]]).any()  # behind the wall, behind us
    assert not (world.free & g.occupied).any()


def test_returns_outside_the_height_band_are_not_obstacles() -> None:
    pts = np.array([[2.0, 0.0, 0.0], [2.0, 1.0, 0.5]])  # second: 0.5 m below the LIDAR
    world = build_world(_cloud(pts), WorldParams(resolution_m=0.1, band_m=(-0.2, 1.0)))
    assert world.truth.is_occupied([[2.0, 0.0]])[0]
    assert not world.truth.is_occupied([[2.0, 1.0]])[0]


def test_a_cloud_without_obstacles_is_an_error() -> None:
    pts = np.array([[2.0, 0.0, 0.9]])
    with pytest.raises(WorldError, match="height band"):
        build_world(_cloud(pts), WorldParams())


def test_rays_are_cut_at_the_carving_range() -> None:
    r = Raster((0.0, 0.0), 1.0, (1, 50))
    free = carve_free(r, np.array([[0.5, 0.5]]), np.array([[0.5, 40.5]]), 10.0)
    assert free[0, :10].all() and not free[0, 12:].any()


def test_close_gaps_never_covers_returns() -> None:
    free = np.ones((9, 9), dtype=bool)
    free[4, 4] = False
    occ = np.zeros_like(free)
    occ[2, 2] = True
    closed = close_gaps(free & ~occ, occ, 1)
    assert closed[4, 4] and not closed[2, 2]


def test_rasterize_ignores_points_off_the_grid() -> None:
    r = Raster((0.0, 0.0), 1.0, (2, 2))
    grid = rasterize(r, np.array([[0.5, 0.5], [5.0, 5.0], [-1.0, 0.5]]))
    assert grid.sum() == 1 and grid[0, 0]


@pytest.mark.parametrize(
    ("params", "match"),
    [
        ({"resolution_m": 0.0}, "resolution_m"),
        ({"resolution_m": float("nan")}, "resolution_m"),
        ({"band_m": (0.1, 1.0)}, "band"),
        ({"close_cells": -1}, "close_cells"),
        ({"crop_ne": (1.0, 0.0, 0.0, 1.0)}, "crop_ne"),
        ({"resolutoin_m": 0.05}, "unknown world parameters"),
    ],
)
def test_bad_world_parameters_raise(params: dict, match: str) -> None:
    with pytest.raises(WorldError, match=match):
        WorldParams.from_kwargs(params)


def test_returned_rays_are_carved_up_to_their_return_at_any_range() -> None:
    far = _cloud(np.array([[50.0, 0.0, 0.0]]))  # one return 50 m north (beyond a UTM-30LX)
    world = build_world(far, WorldParams(resolution_m=0.5, close_cells=0))
    assert world.in_free_space([[10.0, 0.0], [40.0, 0.0], [49.2, 0.0]]).all()
    assert world.meta.carve_range_m is None and world.meta.sensor_range_m is None
    capped = build_world(far, WorldParams(resolution_m=0.5, close_cells=0, max_carve_m=30.0))
    assert capped.in_free_space([[20.0, 0.0]])[0] and not capped.in_free_space([[40.0, 0.0]])[0]
    assert capped.meta.carve_range_m == 30.0
    assert capped.truth.is_occupied([[50.1, 0.0]])[0]  # a longer return is still an obstacle


def test_the_carving_range_comes_from_the_logging_sensor() -> None:
    from corobot_env.worlds.load import carve_range_m

    assert carve_range_m(WorldParams(), 81.9) == 81.9  # the log's no-return threshold
    assert carve_range_m(WorldParams(), None) == np.inf  # a cloud records no sensor range
    assert carve_range_m(WorldParams(max_carve_m=30.0), 81.9) == 30.0  # the override wins
    world = build_world(_wall_cloud(), WorldParams(resolution_m=0.1), sensor_range_m=81.9)
    assert world.meta.sensor_range_m == 81.9 and world.meta.carve_range_m == 81.9


def test_no_return_beams_are_not_carved() -> None:
    cloud = _cloud(np.array([[3.0, 0.0, 0.0]]))  # one return north; the beam east saw nothing
    cloud = dataclasses.replace(cloud, no_return=np.ones((1, 2), bool), beam_angles=np.zeros(2))
    world = build_world(cloud, WorldParams(resolution_m=0.1, close_cells=0, margin_m=5.0))
    assert world.in_free_space([[1.5, 0.0]])[0]
    assert not world.in_free_space([[0.0, 3.0], [0.0, -3.0]]).any()


@pytest.mark.parametrize("value", [0.0, -5.0, float("nan"), float("inf")])
def test_a_bad_carving_range_raises(value: float) -> None:
    with pytest.raises(WorldError, match="max_carve_m"):
        WorldParams(max_carve_m=value)


@pytest.mark.slow
def test_the_campus_is_carved_to_the_sick_range(campus_world: World) -> None:
    m = campus_world.meta
    # the no-return threshold the reader learnt from the log (just below its 81.83/81.91 m codes)
    assert m.sensor_range_m == pytest.approx(81.9, abs=0.3)
    assert m.carve_range_m == pytest.approx(m.sensor_range_m)
    # Slivers of open ground seen only by 30–81 m rays (unobserved when rays were cut at 30 m):
    # a 0.3 × 3 m strip near the thesis goal B and a speck north-west of the start.
    strip = np.stack([np.full(62, -9.5), np.linspace(-13.5, -10.45, 62)], axis=1)
    assert campus_world.in_free_space(strip).all()
    assert campus_world.in_free_space([[1.7, -8.6]])[0]
