"""Reachability on the prior map (what planners see), at a clearance from its surface.

A suite proves its scenarios on the truth; a planner with ``map_access="prior"`` sees the
prior map instead (:meth:`World.prior`, the implicit terrain whose surface lies ``isolevel``
outside the returns) and keeps its margin from *that* surface. :class:`PriorGrid` samples the
prior's distance (m, positive in free space) at the centres of a 0.1 m N-E lattice covering the
world, at the scan plane (NED z = 0); a cell is *prior-traversable at margin m* when its centre's
distance is at least m and the centre lies in the truth's observed free space. Reachability is
the 8-connected grid search of :mod:`.search` on those cells.

Discretisation slack. Two 8-connected neighbour centres are at most √2·res apart, so every point
of the segment between them is within √2·res/2 of one of them; the distance is 1-Lipschitz, so
centres at ``m + √2·res/2`` prove a polyline (the grid path) that keeps ``m`` everywhere, which
is what a planner that checks densified segments needs. :data:`PRIOR_SLACK_M` is that bound,
rounded up (0.071 m at 0.1 m cells).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from corobot_env.worlds import search

if TYPE_CHECKING:
    from corobot_env.terrain.terrain import ImplicitTerrain
    from corobot_env.worlds.world import World

F64 = npt.NDArray[np.float64]
#: Cell size of the prior-map lattice, m.
PRIOR_RES_M = 0.1
#: Added to a planner's clearance for the grid proof (see the module docstring), m.
PRIOR_SLACK_M = math.ceil(1000.0 * math.sqrt(2.0) * PRIOR_RES_M / 2.0) / 1000.0
#: Rows of the lattice queried at once (bounds the query's memory).
_CHUNK_ROWS = 200


@dataclass(frozen=True, eq=False)
class PriorGrid:
    """The prior map's distance at lattice cell centres (see the module docstring).

    Attributes:
        origin_ne: (n0, e0) south-west corner of cell (0, 0), m NED (a multiple of the cell).
        resolution_m: cell size, m.
        distance_m: (H, W) float32 distance of each centre to the prior's surface, m
            (positive in free space); ``-inf`` where the centre is outside observed free space.
    """

    origin_ne: F64
    resolution_m: float
    distance_m: npt.NDArray[np.float32]
    _memo: dict[str, Any] = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, world: World, resolution_m: float = PRIOR_RES_M) -> PriorGrid:
        """The grid of ``world`` (memoised on it; builds or loads the prior map on first use)."""
        return world.memoised(
            f"prior_grid:{resolution_m!r}", lambda: cls.build(world, world.prior(), resolution_m)
        )

    @classmethod
    def build(
        cls, world: World, prior: ImplicitTerrain, resolution_m: float = PRIOR_RES_M
    ) -> PriorGrid:
        """Sample ``prior.distance`` (m) over the world's extent at ``resolution_m`` cells."""
        (n0, n1), (e0, e1) = world.truth.extent_ne
        lo = np.floor(np.array([n0, e0]) / resolution_m) * resolution_m
        shape = (
            math.ceil((n1 - lo[0]) / resolution_m),
            math.ceil((e1 - lo[1]) / resolution_m),
        )
        dist = np.empty(shape, dtype=np.float32)
        east = lo[1] + (np.arange(shape[1]) + 0.5) * resolution_m
        for r0 in range(0, shape[0], _CHUNK_ROWS):
            north = lo[0] + (np.arange(r0, min(r0 + _CHUNK_ROWS, shape[0])) + 0.5) * resolution_m
            ne = np.stack(np.meshgrid(north, east, indexing="ij"), axis=-1)
            q = np.concatenate([ne, np.zeros(ne.shape[:2] + (1,))], axis=-1)
            d = np.asarray(prior.distance(q), dtype=np.float32)
            d[~np.asarray(world.in_free_space(ne))] = -np.inf
            dist[r0 : r0 + ne.shape[0]] = d
        return cls(lo, resolution_m, dist)

    def cell(self, ne: npt.ArrayLike) -> tuple[int, int] | None:
        """(i, j) of the cell holding the N-E point (m), or None off the lattice."""
        ij = np.floor((np.asarray(ne, dtype=np.float64) - self.origin_ne) / self.resolution_m)
        i, j = int(ij[0]), int(ij[1])
        h, w = self.distance_m.shape
        return (i, j) if 0 <= i < h and 0 <= j < w else None

    def traversable(self, margin_m: float) -> npt.NDArray[np.bool_]:
        """(H, W) cells whose centre keeps ``margin_m`` (m) from the prior surface (memoised)."""
        key = f"trav:{margin_m!r}"
        if key not in self._memo:
            self._memo[key] = self.distance_m >= margin_m
        trav: npt.NDArray[np.bool_] = self._memo[key]
        return trav

    def components(self, margin_m: float) -> npt.NDArray[np.integer]:
        """8-connected component labels of :meth:`traversable` (0: not traversable; memoised)."""
        key = f"comp:{margin_m!r}"
        if key not in self._memo:
            self._memo[key] = search.components(self.traversable(margin_m))[0]
        labels: npt.NDArray[np.integer] = self._memo[key]
        return labels

    def connected(self, start_ne: npt.ArrayLike, goal_ne: npt.ArrayLike, margin_m: float) -> bool:
        """True when start and goal (N-E m) are in one prior-traversable component at the margin."""
        s, g = self.cell(start_ne), self.cell(goal_ne)
        if s is None or g is None:
            return False
        labels = self.components(margin_m)
        return bool(labels[s] != 0 and labels[s] == labels[g])

    def shortest_m(self, start_ne: npt.ArrayLike, goal_ne: npt.ArrayLike, margin_m: float) -> float:
        """8-connected shortest path (m) between two N-E points at the margin; inf if none."""
        if not self.connected(start_ne, goal_ne, margin_m):
            return math.inf
        s, g = self.cell(start_ne), self.cell(goal_ne)
        assert s is not None and g is not None
        trav = self.traversable(margin_m)
        length, _ = search.windowed_shortest_path(trav, s, g, self.resolution_m)
        return length
