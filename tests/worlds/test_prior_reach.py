from __future__ import annotations

import math

import numpy as np
import pytest

from corobot_env.evaluation.diagnose import main as diagnose_main
from corobot_env.evaluation.diagnose import prior_reachability
from corobot_env.fusion.cloud import PointCloud
from corobot_env.fusion.types import Trajectory
from corobot_env.worlds import World, build_world, load_suite
from corobot_env.worlds.generate import (
    EASY_MAX_RATIO,
    campus_scenarios,
    make_suite,
    prior_margin_m,
)
from corobot_env.worlds.load import WorldParams
from corobot_env.worlds.passages import NARROW_GAP_M, narrowest_gap_m
from corobot_env.worlds.prior_reach import PRIOR_RES_M, PRIOR_SLACK_M, PriorGrid


def _ring_world(extra: np.ndarray | None = None) -> World:
    """A 12 m ring of returns seen from the origin (free disc inside), plus ``extra`` returns."""
    a = np.linspace(-math.pi, math.pi, 2000, endpoint=False)
    pts = np.stack([6.0 * np.cos(a), 6.0 * np.sin(a), np.zeros_like(a)], axis=1)
    if extra is not None:
        pts = np.concatenate([pts, extra])
    n = pts.shape[0]
    traj = Trajectory(np.zeros(1, np.int64), np.zeros((1, 3)), np.zeros((1, 3)), (np.nan,) * 3)
    cloud = PointCloud(
        points=pts,
        scan_index=np.zeros(n, np.int64),
        t_ns=np.zeros(n, np.int64),
        scan_t_ns=np.zeros(1, np.int64),
        scan_origin=np.zeros((1, 3)),
        scan_rpy=np.zeros((1, 3)),
        no_return=np.zeros((1, 1), bool),
        beam_angles=np.zeros(1),
        trajectory=traj,
        source="unit",
    )
    return build_world(cloud, WorldParams(resolution_m=0.05))


class _LinePrior:
    """A fake prior map: a wall along N = 0 (distance |N| − 0.1 m), open elsewhere."""

    def distance(self, q: np.ndarray) -> np.ndarray:
        return np.abs(np.asarray(q)[..., 0]) - 0.1


def test_the_slack_covers_the_segment_between_neighbour_centres() -> None:
    assert math.sqrt(2.0) * PRIOR_RES_M / 2.0 <= PRIOR_SLACK_M
    assert PRIOR_SLACK_M - math.sqrt(2.0) * PRIOR_RES_M / 2.0 < 1e-3
    # the suites' prior proof is now the policies' rule at their own margin (witnesses on the
    # rule's grid, checked at the samples stored): no slack is added to it
    assert prior_margin_m() == pytest.approx(0.2086 + 0.2, abs=1e-3)


def test_the_prior_grid_samples_the_prior_inside_free_space() -> None:
    world = _ring_world()
    grid = PriorGrid.build(world, _LinePrior())
    ij = grid.cell([2.03, -1.0])
    assert ij is not None
    centre = grid.origin_ne + (np.asarray(ij) + 0.5) * grid.resolution_m
    assert grid.distance_m[ij] == pytest.approx(abs(centre[0]) - 0.1, abs=1e-6)
    assert grid.cell([1e3, 0.0]) is None
    assert np.isneginf(grid.distance_m[grid.cell([0.0, 5.99])])  # on the ring: not free
    assert grid.connected([2.0, 0.0], [2.0, 3.0], 0.5)
    assert not grid.connected([2.0, 0.0], [-2.0, 0.0], 0.5)  # the wall parts north and south
    assert grid.connected([2.0, 0.0], [-2.0, 0.0], -0.2)  # unless the margin is negative
    assert math.isinf(grid.shortest_m([2.0, 0.0], [-2.0, 0.0], 0.5))
    assert grid.shortest_m([2.0, -2.0], [2.0, 2.0], 0.5) == pytest.approx(4.0, abs=0.15)


def test_campus_scenarios_are_reachable_on_the_prior_map(small_world: World) -> None:
    scen = campus_scenarios(small_world, np.random.default_rng(3), "easy", 2, 1)
    suite = make_suite(small_world, "mine", scen, {})
    assert suite.prior_margin_m == prior_margin_m()
    rows = prior_reachability(small_world, suite, suite.prior_margin_m)
    assert all(math.isfinite(r.prior_shortest_m) for r in rows)
    for r, s in zip(rows, scen, strict=True):  # easy on the prior map, too
        assert 0.9 * s.straight_m <= r.prior_shortest_m <= EASY_MAX_RATIO * s.straight_m + 1e-9
    far = prior_reachability(small_world, suite, 5.0)  # no 10 m wide corridor on the campus
    assert not any(math.isfinite(r.prior_shortest_m) for r in far)


def test_diagnose_prints_a_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert diagnose_main(["campus-easy"]) == 2  # usage: a margin is required
    assert "usage" in capsys.readouterr().out


def _corridor(width_m: float, length_m: float = 4.0) -> np.ndarray:
    """Returns of two walls ``width_m`` apart along E ∈ [−length/2, length/2] at N = ±width/2."""
    e = np.arange(-length_m / 2, length_m / 2 + 1e-9, 0.02)
    walls = [np.stack([np.full_like(e, s * width_m / 2), e, np.zeros_like(e)], 1) for s in (-1, 1)]
    return np.concatenate(walls)


def _path(world: World, e0: float, e1: float) -> np.ndarray:
    e = np.arange(e0, e1, world.resolution_m)
    return world.truth.cell_index(np.stack([np.full_like(e, 0.01), e], axis=1))


def test_a_narrow_passage_is_a_gap_between_obstacles_on_both_sides() -> None:
    world = _ring_world(_corridor(1.0))
    cells = _path(world, -4.0, 4.0)
    gap = narrowest_gap_m(world, cells, (0.0, -4.0), (0.0, 4.0))
    assert gap < NARROW_GAP_M and gap == pytest.approx(1.0, abs=0.1)
    wide = _ring_world(_corridor(2.0))
    assert narrowest_gap_m(wide, _path(wide, -4.0, 4.0), (0.0, -4.0), (0.0, 4.0)) > NARROW_GAP_M


def test_one_wall_or_a_gap_at_the_ends_is_no_passage() -> None:
    one_wall = _ring_world(_corridor(1.0)[_corridor(1.0)[:, 0] > 0])
    cells = _path(one_wall, -4.0, 4.0)
    assert math.isinf(narrowest_gap_m(one_wall, cells, (0.0, -4.0), (0.0, 4.0)))
    short = _ring_world(_corridor(1.0, length_m=1.0))  # the gap spans E −0.5…0.5 only
    cells = _path(short, 0.0, 3.0)
    assert math.isinf(narrowest_gap_m(short, cells, (0.0, 0.0), (0.0, 3.0)))  # at the start
    cells = _path(short, -3.0, 3.0)
    assert narrowest_gap_m(short, cells, (0.0, -3.0), (0.0, 3.0)) < NARROW_GAP_M


@pytest.mark.slow
def test_every_shipped_scenario_is_reachable_on_the_campus_prior_map(campus_world: World) -> None:
    for name in ("campus-easy", "campus-hard", "thesis"):
        suite = load_suite(name)
        assert suite.prior_margin_m is not None
        rows = prior_reachability(campus_world, suite, suite.prior_margin_m)
        assert all(math.isfinite(r.prior_shortest_m) for r in rows), name
        if name == "campus-easy":
            ratios = [
                r.prior_shortest_m / s.straight_m
                for r, s in zip(rows, suite.scenarios, strict=True)
            ]
            assert max(ratios) <= EASY_MAX_RATIO + 1e-9
