"""The exact squared Euclidean distance transform of a 2-D grid, in whole cells (numba).

:func:`squared_edt` gives, for every cell, the squared distance in cells² from its centre to
the nearest *blocked* cell's centre: an exact integer, the same number
``scipy.ndimage.distance_transform_edt(~blocked) ** 2`` rounds to, so ``np.sqrt`` of it is the
same float64 scipy returns (both are the correctly rounded root of one integer). It is the
separable algorithm of Felzenszwalb & Huttenlocher (2012, "Distance transforms of sampled
functions"): a column pass (the distance along the rows to the nearest blocked cell of each
column, two sweeps) and a row pass (the lower envelope of the parabolas ``(j − q)² + g(q)²``),
O(cells) in integers, about a tenth of scipy's feature-transform time on the truth grids of
:mod:`corobot_env.worlds` and without its (2, H, W) index arrays.

Grids are indexed ``[i, j]`` (rows, columns); the results do not depend on the cell size.
Where nothing is blocked every cell gets :data:`NOTHING_BLOCKED` (scipy has no answer there).

>>> import numpy as np
>>> b = np.zeros((3, 4), dtype=bool); b[0, 0] = True
>>> squared_edt(b).tolist()
[[0, 1, 4, 9], [1, 2, 5, 10], [4, 5, 8, 13]]
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.core.errors import GridError

I64 = npt.NDArray[np.int64]
#: The value of every cell of a grid with no blocked cell (and the largest value returned).
NOTHING_BLOCKED = np.iinfo(np.int64).max

try:  # numba is a core dependency; the fallback keeps the module importable without it
    from numba import njit
except ImportError:  # pragma: no cover

    def njit(*_a: Any, **_k: Any) -> Any:  # type: ignore[no-redef]
        """Without numba the kernels run as plain Python (slowly)."""
        return lambda f: f


@njit(cache=True, nogil=True)
def _columns(blocked: npt.NDArray[np.bool_], far: int) -> I64:  # pragma: no cover - numba
    """Rows (cells) from each cell to the nearest blocked cell of its column (``far``: none)."""
    h, w = blocked.shape
    g = np.empty((h, w), dtype=np.int64)
    for j in range(w):
        g[0, j] = 0 if blocked[0, j] else far
    for i in range(1, h):
        for j in range(w):
            g[i, j] = 0 if blocked[i, j] else min(g[i - 1, j] + 1, far)
    for i in range(h - 2, -1, -1):
        for j in range(w):
            below = g[i + 1, j] + 1
            if below < g[i, j]:
                g[i, j] = below
    return g


@njit(cache=True, nogil=True)
def _rows(g: I64, far: int, nothing: int) -> None:  # pragma: no cover - numba
    """Replace each row of ``g`` (column distances) by the squared distances, in place."""
    h, w = g.shape
    f = np.empty(w, dtype=np.int64)
    v = np.empty(w, dtype=np.int64)  # the envelope's parabolas (their columns)
    z = np.empty(w + 1, dtype=np.float64)  # where each starts
    for i in range(h):
        k = -1
        for q in range(w):
            gq = g[i, q]
            if gq >= far:
                f[q] = -1
                continue
            fq = gq * gq
            f[q] = fq
            s = -np.inf  # where parabola q starts to be the lowest
            while k >= 0:
                p = v[k]
                s = ((fq + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
                if s > z[k]:
                    break
                k -= 1
                s = -np.inf
            k += 1
            v[k] = q
            z[k] = s
            z[k + 1] = np.inf
        if k < 0:
            for q in range(w):
                g[i, q] = nothing
            continue
        m = 0
        for q in range(w):
            while z[m + 1] < q:
                m += 1
            p = v[m]
            g[i, q] = (q - p) * (q - p) + f[p]


def squared_edt(blocked: npt.ArrayLike) -> I64:
    """(H, W) int64 squared distance (cells²) from each cell centre to the nearest blocked one.

    0 on blocked cells; :data:`NOTHING_BLOCKED` everywhere when no cell is blocked.

    Raises:
        GridError: ``blocked`` is not a non-empty 2-D grid.
    """
    b = np.ascontiguousarray(blocked, dtype=bool)
    if b.ndim != 2 or b.size == 0:
        raise GridError(f"squared_edt: want a non-empty 2-D grid, got shape {b.shape}")
    far = b.shape[0] + b.shape[1] + 1  # more rows than any column distance
    g = _columns(b, far)
    _rows(g, far, NOTHING_BLOCKED)
    return g


def distance_cells(blocked: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """(H, W) float64 distance (cells) to the nearest blocked cell; inf when none is blocked.

    The same floats as ``scipy.ndimage.distance_transform_edt(~blocked)`` wherever a cell is
    blocked.
    """
    sq = squared_edt(blocked)
    out = np.sqrt(sq.astype(np.float64))
    if sq.size and sq.flat[0] == NOTHING_BLOCKED:
        out[:] = np.inf
    return out
