from __future__ import annotations

import math

import numpy as np
import pytest

from corobot_env.worlds import search


def test_straight_and_diagonal_lengths_are_exact() -> None:
    trav = np.ones((20, 20), dtype=bool)
    length, cells = search.shortest_path(trav, (0, 0), (0, 10), 0.1)
    assert length == pytest.approx(1.0) and len(cells) == 11
    length, _ = search.shortest_path(trav, (0, 0), (10, 10), 0.1)
    assert length == pytest.approx(10 * math.sqrt(2) * 0.1)


def test_wall_with_gap_forces_the_detour_through_it() -> None:
    trav = np.ones((30, 30), dtype=bool)
    trav[:, 15] = False
    trav[27, 15] = True  # the only gap, near the top
    length, cells = search.shortest_path(trav, (5, 5), (5, 25), 1.0)
    assert (27, 15) in {tuple(c) for c in cells}
    # No path can be shorter than the two straight legs through the gap.
    assert length >= math.hypot(22, 10) + math.hypot(22, 10) - 1e-9
    trav[27, 15] = False
    length, cells = search.shortest_path(trav, (5, 5), (5, 25), 1.0)
    assert math.isinf(length) and cells.shape == (0, 2)


def test_traversable_keeps_the_inflation_from_blocked_and_unknown_cells() -> None:
    occ = np.zeros((41, 41), dtype=bool)
    occ[20, 20] = True
    free = ~occ
    free[:, 0] = False  # an unobserved column
    trav = search.traversable(occ, free, 0.1, 0.5)
    ii, jj = np.nonzero(trav)
    assert np.all(np.hypot(ii - 20, jj - 20) * 0.1 >= 0.5 - 1e-12)
    assert np.all(jj * 0.1 >= 0.5 - 1e-12)
    assert trav[20, 25] and not trav[20, 24]


def test_components_are_8_connected() -> None:
    trav = np.zeros((3, 3), dtype=bool)
    trav[0, 0] = trav[1, 1] = trav[2, 2] = True
    _, n = search.components(trav)
    assert n == 1


def test_segment_is_clear() -> None:
    trav = np.ones((10, 10), dtype=bool)
    assert search.segment_is_clear(trav, np.array([0.5, 0.5]), np.array([9.5, 9.5]))
    trav[5, 5] = False
    assert not search.segment_is_clear(trav, np.array([0.5, 0.5]), np.array([9.5, 9.5]))
    assert not search.segment_is_clear(trav, np.array([0.5, 0.5]), np.array([12.0, 0.5]))


def test_lengths_are_the_floats_of_skimages_mcp_geometric() -> None:
    # the grid proofs moved from MCP_Geometric to core.grid_dijkstra: same metric, same floats
    from skimage.graph import MCP_Geometric

    rng = np.random.default_rng(3)
    for _ in range(8):
        trav = rng.random((60, 70)) > 0.3
        s, g = (1, 2), (55, 66)
        trav[s] = trav[g] = True
        costs = np.where(trav, 0.05, np.inf)
        mcp = MCP_Geometric(costs, fully_connected=True)
        cum, _ = mcp.find_costs([s])
        ref = np.where(trav, cum, np.inf)
        assert np.array_equal(search.path_lengths_m(trav, s, 0.05), ref)
        length, cells = search.shortest_path(trav, s, g, 0.05)
        assert length == ref[g] or (math.isinf(length) and math.isinf(ref[g]))
        if math.isfinite(length):  # a connected 8-neighbour chain from start to goal
            assert tuple(cells[0]) == s and tuple(cells[-1]) == g
            assert np.abs(np.diff(cells, axis=0)).max() == 1 and trav[tuple(cells.T)].all()
            steps = np.abs(np.diff(cells, axis=0)).sum(axis=1)
            assert np.isclose(0.05 * np.where(steps == 2, math.sqrt(2), 1.0).sum(), length)
