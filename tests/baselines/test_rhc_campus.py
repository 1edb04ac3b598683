"""The thesis closed loop on the real Freiburg campus (slow; the world is built once per session).

RHC + PI with the thesis settings drives ``Corobot-RHC-v0`` through the evaluation loop from A
to B of the ``thesis`` suite, with the prior map and with online mapping. Checked from the
truth only: B reached (the env's 0.3 m radius), no collision, the centre never outside the
observed free space, and the true path at least the footprint radius from every raw obstacle
return of the log (a cKDTree on the returns, built here independently of the demo's code).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from scipy.spatial import cKDTree

from corobot_env.demo.config import DemoConfig
from corobot_env.demo.run import DemoResult, run_demo
from corobot_env.envs.kinematics import DiffDriveParams

pytestmark = pytest.mark.slow
FOOTPRINT_RADIUS_M = DiffDriveParams().footprint_radius_m


@pytest.fixture(scope="module")
def campus() -> Any:
    from corobot_env.worlds import load_world

    return load_world("freiburg-campus")


@pytest.fixture(scope="module")
def returns(campus: Any) -> cKDTree:
    """Every logged return within the world's height band, as a 2-D tree (N-E, m)."""
    from corobot_env.worlds import load_cloud

    cloud = load_cloud("freiburg-campus")
    lo, hi = campus.meta.params["band_m"]
    height = cloud.scan_origin[cloud.scan_index, 2] - cloud.points[:, 2]
    keep = np.isfinite(cloud.points).all(axis=1) & (height >= lo) & (height <= hi)
    return cKDTree(cloud.points[keep, :2])


def _assert_reached_clear(
    result: DemoResult,
    campus: Any,
    returns: cKDTree,
    pose_error_m: float = 0.15,
    near_m: float | None = None,
) -> None:
    """Reached B (or, with ``near_m``, ended within ``near_m`` of it) safely on the truth."""
    s, true = result.summary, result.trace.true
    assert s["scenario"] == "thesis-A-B"
    assert s["collisions"] == 0 and not s["left_map"]
    if near_m is None:
        assert s["success"], f"did not reach B: {s}"
        assert not s["timeout"]
        assert np.hypot(*(true[-1, :2] - result.trace.goal)) <= 0.3 + 1e-9
    else:
        assert np.hypot(*(true[-1, :2] - result.trace.goal)) <= near_m, f"far from B: {s}"
    assert bool(campus.in_free_space(true[:, :2]).all())
    # The true centre path (poses 0.1 s ≤ 3.3 cm apart) clears every raw return by the
    # footprint radius; the footprint rectangle clears the truth grid (the env's contact model).
    gap, _ = returns.query(true[:, :2])
    assert gap.min() >= FOOTPRINT_RADIUS_M, f"closest raw return {gap.min():.3f} m"
    assert s["min_clearance_m"] > 0.0
    # The planner's (scan-matched) pose stayed close to the truth.
    assert s["localize"] == "scan" and s["planner_pose_error_m_max"] < pose_error_m


def test_the_thesis_loop_reaches_b_with_the_prior_map(campus: Any, returns: cKDTree) -> None:
    result = run_demo(DemoConfig(seed=0, progress=False, animation=False))
    assert result.summary["localize"] == "scan"  # RHCPolicyParams' default, as RHCPolicy()
    _assert_reached_clear(result, campus, returns)
    s = result.summary
    assert s["map_access"] == "prior" and math.isnan(s["map_insert_ms_median"])  # never inserts
    assert s["planner"]["paths"] == 343 and s["replans"] >= 10
    assert s["localizer_matches"][0] >= 0.9 * s["localizer_matches"][1] > 0


# Every seed of the table in docs/demo.md (0–5), not a hand-picked one.
@pytest.mark.parametrize("seed", range(6))
def test_the_thesis_loop_ends_near_b_mapping_online(
    seed: int, campus: Any, returns: cKDTree
) -> None:
    cfg = DemoConfig(map_access="online", seed=seed, progress=False, animation=False)
    result = run_demo(cfg)
    # Online the map lives in the frame of the start estimate (EKF σ 5 cm, 1°) and carries the
    # matching drift, 0.2–0.35 m: the robot stops where it believes B is, up to ~0.5 m from the
    # true B (docs/demo.md), so this checks safety and the neighbourhood, not the 0.15 m goal.
    _assert_reached_clear(result, campus, returns, pose_error_m=0.35, near_m=0.5)
    s = result.summary
    assert s["map_access"] == "online" and s["map_insert_ms_median"] > 0.0
    assert s["localizer_matches"][0] >= 0.9 * s["localizer_matches"][1] > 0


# The thesis's own map online: the implicit terrain carved scan by scan, the planner kept to
# observed free space. Every seed of the table in docs/demo.md 5b (6–11; seeds 6 and 7 were
# chosen before any terrain run of them was looked at); ~10–20 s each here. The map carries the
# start estimate's yaw error (≈ 0.25 m at B per degree), so this checks ending within 0.5 m.
@pytest.mark.parametrize("seed", range(6, 12))
def test_the_thesis_loop_ends_near_b_mapping_online_into_the_terrain(
    seed: int, campus: Any, returns: cKDTree
) -> None:
    cfg = DemoConfig(
        map_access="online", online_map="terrain", seed=seed, progress=False, animation=False
    )
    result = run_demo(cfg)
    _assert_reached_clear(result, campus, returns, pose_error_m=0.4, near_m=0.5)
    s = result.summary
    assert s["online_map"] == "terrain" and s["map_insert_ms_median"] > 0.0
    assert s["planner"]["unknown_blocked"] is True
    assert s["localizer_matches"][0] >= 0.9 * s["localizer_matches"][1] > 0
