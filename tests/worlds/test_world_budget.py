"""Case 5 of the reliability issue: world building is bounded in memory and ignores strays."""

from __future__ import annotations

import dataclasses
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from corobot_env.cli import main
from corobot_env.fusion.cloud import PointCloud
from corobot_env.worlds import WorldError, load, sources
from corobot_env.worlds.load import build_world
from corobot_env.worlds.sources import load_cloud


@pytest.fixture(scope="module")
def cloud_and_range() -> tuple[PointCloud, float | None]:
    p = load.WorldParams.from_kwargs(sources.source_defaults("small-test"))
    kind, path, name = sources.resolve_source("small-test")
    cloud, rng = sources.cloud_and_range(kind, path, name, p)
    return cloud, rng


def _with_point(cloud: PointCloud, ne: tuple[float, float]) -> PointCloud:
    point = cloud.scan_origin[0] + np.array([ne[0], ne[1], 0.0])
    return dataclasses.replace(
        cloud,
        points=np.vstack([cloud.points, point]),
        scan_index=np.append(cloud.scan_index, 0),
        t_ns=np.append(cloud.t_ns, cloud.scan_t_ns[0]),
    )


@pytest.mark.parametrize("far_m", [3_000.0, 30_000.0])
def test_case5_unbounded_memory_a_stray_far_point_is_left_out(
    cloud_and_range: tuple[PointCloud, float | None], far_m: float
) -> None:
    cloud, rng = cloud_and_range
    params = load.WorldParams.from_kwargs(sources.source_defaults("small-test"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base = build_world(cloud, params, "small-test", sensor_range_m=rng)
    with pytest.warns(UserWarning, match="1 returns farther than"):
        stray = build_world(
            _with_point(cloud, (far_m, 0.0)), params, "small-test", sensor_range_m=rng
        )
    assert stray.meta.world_hash == base.meta.world_hash


def test_case5_unbounded_memory_budget_refused_with_the_estimate_before_allocating(
    cloud_and_range: tuple[PointCloud, float | None],
) -> None:
    cloud, rng = cloud_and_range
    params = load.WorldParams.from_kwargs(sources.source_defaults("small-test"))
    with pytest.raises(WorldError, match=r"would need about .* GiB, more than the budget"):
        build_world(cloud, params, "small-test", sensor_range_m=rng, max_bytes=10_000)


def test_case5_unbounded_memory_cli_refuses_a_30_km_cloud_at_once(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cloud = load_cloud("small-test")
    far, pts = cloud.scan_origin.copy(), cloud.points.copy()
    last = cloud.n_scans - 1  # the last scan, returns and all, 30 km away: a real 30 km extent
    far[last, 0] += 30_000.0
    pts[cloud.scan_index == last, 0] += 30_000.0
    moved = dataclasses.replace(cloud, scan_origin=far, points=pts)
    path = moved.save(tmp_path / "c.npz")
    t0 = time.perf_counter()
    assert main(["worlds", "build", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("corobot worlds: error: ")
    assert "more than the budget" in err[0]
    assert time.perf_counter() - t0 < 30.0
