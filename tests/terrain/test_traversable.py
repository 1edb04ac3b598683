"""The shared traversability rule: margin, observed free space with ray gaps closed, witnesses."""

from __future__ import annotations

import numpy as np
import pytest

from corobot_env.baselines.maps import PointClearanceMap
from corobot_env.terrain.carving import FREE, OCCUPIED, UNKNOWN
from corobot_env.terrain.errors import TerrainError
from corobot_env.terrain.traversable import (
    ArrayMap,
    Traversability,
    TraversableGrid,
    close_gaps,
    simplify_polyline,
    witness_holds,
    witness_violations,
)


class StripedMap:
    """Open ground 10 m × 10 m, observed free except one-cell UNKNOWN stripes (ray gaps)."""

    occupancy_informative = True

    def distance_2d(self, ne: np.ndarray) -> np.ndarray:
        return np.full(ne.shape[:-1], 5.0)

    def occupancy_state_2d(self, ne: np.ndarray) -> np.ndarray:
        i = np.floor(ne[..., 1] / 0.1).astype(int)
        state = np.where(i % 5 == 0, UNKNOWN, FREE).astype(np.int8)
        outside = (ne[..., 0] < 0) | (ne[..., 0] > 10) | (ne[..., 1] < 0) | (ne[..., 1] > 10)
        return np.where(outside, UNKNOWN, state).astype(np.int8)


def test_ray_gaps_are_closed_before_unknown_space_counts() -> None:
    rule = Traversability(margin_m=0.4)
    grid = TraversableGrid.of_map(StripedMap(), (1.0, 1.0), (9.0, 9.0), rule)
    # one-cell stripes every 0.5 m are closed: the whole interior is traversable ...
    assert grid.traversable[5:-5, 5:-5].all()
    # ... but without closing, every stripe blocks
    raw = TraversableGrid.of_map(
        StripedMap(), (1.0, 1.0), (9.0, 9.0), Traversability(0.4, 0.1, close_gap_m=0.0)
    )
    assert not raw.traversable[40, :].all()
    assert witness_holds(grid, [[5.0, 2.0], [5.0, 8.0]])
    assert not witness_holds(raw, [[5.0, 2.0], [5.0, 8.0]])


def test_close_gaps_never_fills_over_returns() -> None:
    free = np.ones((7, 7), bool)
    free[3, :] = False
    occ = np.zeros_like(free)
    occ[3, 3] = True
    out = close_gaps(free, occ, 1)
    assert out[3, 1:3].all() and not out[3, 3]  # (the border erodes: constant 0 outside)


def test_margin_and_unknown_clearance() -> None:
    dist = np.tile(np.arange(10, dtype=float) * 0.1, (3, 1))  # clearance grows to the east
    known = np.ones((3, 10), bool)
    known[:, 9] = False  # unknown at the east edge
    g = TraversableGrid.from_arrays((0.0, 0.0), 0.1, dist, known, Traversability(0.4, 0.15))
    assert g.traversable[1].tolist() == [False] * 4 + [True] * 4 + [False] * 2
    with pytest.raises(TerrainError, match="margin_m"):
        Traversability(margin_m=-1.0)


def test_point_map_sees_no_unknown_and_a_wall_blocks() -> None:
    wall = [[3.0, e, 0.0] for e in np.arange(-3.0, 1.0, 0.05)]
    g = TraversableGrid.of_map(
        PointClearanceMap(wall, planar=True), (-4.0, -4.0), (8.0, 4.0), Traversability(0.4)
    )
    assert g.known.all()
    assert not witness_holds(g, [[0.0, 0.0], [6.0, 0.0]])
    detour = [[0.0, 0.0], [3.0, 1.6], [6.0, 0.0]]
    assert witness_holds(g, detour)
    bad = witness_violations(g, [[0.0, 0.0], [6.0, 0.0]])
    assert bad.shape[0] and np.all(np.abs(bad[:, 0] - 3.0) < 0.5)


def test_simplify_keeps_the_path_traversable() -> None:
    wall = [[3.0, e, 0.0] for e in np.arange(-3.0, 1.0, 0.05)]
    g = TraversableGrid.of_map(
        PointClearanceMap(wall, planar=True), (-4.0, -4.0), (8.0, 4.0), Traversability(0.4)
    )
    dense = np.array(
        [[0.0, 0.0]]
        + [[3.0 * t, 1.6 * t] for t in np.linspace(0.05, 1, 20)]
        + [[3.0 + 3.0 * t, 1.6 - 1.6 * t] for t in np.linspace(0.05, 1, 20)]
    )
    poly = simplify_polyline(g, dense)
    assert 2 <= poly.shape[0] < dense.shape[0]
    assert np.allclose(poly[0], dense[0]) and np.allclose(poly[-1], dense[-1])
    assert witness_holds(g, poly)


def test_array_map_reads_the_truth_cells() -> None:
    dist = np.array([[0.0, 0.5], [1.0, 2.0]])
    free = np.array([[False, True], [True, True]])
    m = ArrayMap(np.array([0.0, 0.0]), 1.0, dist, free)
    q = np.array([[0.5, 0.5], [1.5, 1.5], [9.0, 9.0]])
    assert m.distance_2d(q).tolist() == [0.0, 2.0, 0.0]
    assert m.occupancy_state_2d(q).tolist() == [UNKNOWN, FREE, UNKNOWN]
    assert OCCUPIED == 1
