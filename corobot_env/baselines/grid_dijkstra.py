"""The baselines' view of :mod:`corobot_env.core.grid_dijkstra` (8-connected grid Dijkstra).

The kernel lives in :mod:`corobot_env.core` so that the worlds' grid proofs
(:mod:`corobot_env.worlds.search`) and the planners here search with the same code; this
module keeps the baselines' names, and raises :class:`~corobot_env.baselines.errors.BaselineError`
for bad input as the planners' other checks do.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy.typing as npt

from corobot_env.baselines.errors import BaselineError
from corobot_env.core import grid_dijkstra as _core
from corobot_env.core.errors import GridError
from corobot_env.core.grid_dijkstra import F64, HAVE_NUMBA, I32, MAX_RING, njit, trace

__all__ = ["HAVE_NUMBA", "MAX_RING", "dijkstra", "njit", "trace"]


def dijkstra(cost: npt.ArrayLike, sources: Sequence[tuple[int, int]]) -> tuple[F64, I32]:
    """:func:`corobot_env.core.grid_dijkstra.dijkstra` (cumulative cost, predecessors).

    Raises:
        BaselineError: ``cost`` is not a 2-D grid or a source lies outside it.
    """
    try:
        return _core.dijkstra(cost, sources)
    except GridError as exc:
        raise BaselineError(str(exc)) from exc
