"""The numba squared EDT gives scipy's exact distances (the same float64 after the root)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from corobot_env.core.edt import NOTHING_BLOCKED, distance_cells, squared_edt
from corobot_env.core.errors import GridError


@pytest.mark.parametrize(
    ("shape", "p"),
    [((1, 1), 0.5), ((1, 9), 0.3), ((9, 1), 0.3), ((40, 70), 0.01), ((120, 90), 5e-4)],
)
def test_distances_are_scipys_floats(shape: tuple[int, int], p: float) -> None:
    rng = np.random.default_rng(sum(shape))
    for _ in range(10):
        blocked = rng.random(shape) < p
        blocked[rng.integers(shape[0]), rng.integers(shape[1])] = True
        ref = ndimage.distance_transform_edt(~blocked)
        assert np.array_equal(distance_cells(blocked), ref)
        assert np.array_equal(squared_edt(blocked), np.rint(ref**2).astype(np.int64))


def test_a_single_blocked_corner_gives_the_squared_offsets() -> None:
    b = np.zeros((5, 7), dtype=bool)
    b[4, 6] = True
    i, j = np.indices(b.shape)
    assert np.array_equal(squared_edt(b), (4 - i) ** 2 + (6 - j) ** 2)


def test_nothing_blocked_is_marked_and_bad_shapes_are_refused() -> None:
    free = np.zeros((3, 4), dtype=bool)
    assert (squared_edt(free) == NOTHING_BLOCKED).all()
    assert np.isinf(distance_cells(free)).all()
    with pytest.raises(GridError, match="2-D"):
        squared_edt(np.zeros(5, dtype=bool))
    with pytest.raises(GridError, match="2-D"):
        squared_edt(np.zeros((0, 3), dtype=bool))
