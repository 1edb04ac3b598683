"""core.grid_dijkstra: an early stop at a target keeps the target's cost and path exact."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from corobot_env.core.errors import GridError
from corobot_env.core.grid_dijkstra import dijkstra, trace


@pytest.mark.parametrize("spread", [1.0, 1e7])  # the bucket queue, and the heap (wide costs)
def test_stopping_at_the_target_keeps_its_cost_and_path(spread: float) -> None:
    rng = np.random.default_rng(5)
    cost = rng.uniform(1.0, 1.0 + spread, (50, 60))
    cost[rng.random(cost.shape) < 0.2] = np.inf
    cost[0, 0] = cost[45, 55] = 1.0
    full, _ = dijkstra(cost, [(0, 0)])
    cum, pred = dijkstra(cost, [(0, 0)], target=(45, 55))
    assert cum[45, 55] == full[45, 55]
    path = trace(pred, (45, 55))
    assert path[0] == (0, 0) and path[-1] == (45, 55)
    steps = np.diff(np.array(path), axis=0)
    lengths = np.where(np.abs(steps).sum(axis=1) == 2, np.sqrt(2.0), 1.0)
    edges = [cost[a] + cost[b] for a, b in itertools.pairwise(path)]
    assert np.isclose(np.sum(lengths * np.array(edges) / 2.0), full[45, 55])
    assert np.isinf(cum).sum() >= np.isinf(full).sum()  # it settled no more than the whole


def test_a_target_outside_the_grid_is_refused() -> None:
    with pytest.raises(GridError, match=r"target \(3, 0\) lies outside"):
        dijkstra(np.ones((3, 3)), [(0, 0)], target=(3, 0))
