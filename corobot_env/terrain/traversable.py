"""One definition of "traversable for this robot on this map", for generator, check and planners.

A map (the prior :class:`~corobot_env.terrain.ImplicitTerrain`, an online map, or a world's
truth seen through :class:`ArrayMap`) is sampled at the cell centres of an N-E lattice
(:class:`TraversableGrid`); a cell is **traversable** under a :class:`Traversability` rule when

1. its centre is at least ``margin_m`` (footprint circumscribed radius + d_s) from the map's
   surface (``distance_2d``, positive in free space), and
2. its centre is observed free and at least ``unknown_clearance_m`` from never-observed space.
   "Observed free" is the map's ``occupancy_state_2d`` FREE after closing the gaps that
   diverging rays leave between them (holes up to ``close_gap_m`` wide, never over a return),
   as the worlds' truth closes them (:func:`close_gaps`): without it the prior's carving leaves
   stripes of UNKNOWN across open ground far from the sensor, and a start or a passage that the
   truth calls free reads as unknown to every policy. A map that observes no free space
   (``occupancy_informative`` False) treats nothing as unknown unless
   ``unknown_blocked_without_free_space`` asks it to.

The suites' generator proves every scenario with it (a *witness* polyline through traversable
cells, :func:`witness_holds`), ``corobot worlds check`` re-proves the witnesses with it, and the
map-based policies plan on the same grid, so a scenario a suite calls reachable is reachable
for the policies that read the same map at the same margin.

>>> import numpy as np
>>> dist = np.full((5, 9), 1.0); dist[1:4, 4] = -0.1            # a post in the middle
>>> g = TraversableGrid.from_arrays((0.0, 0.0), 0.5, dist, np.ones((5, 9), bool),
...                                 Traversability(margin_m=0.4))
>>> int(g.traversable.sum()), bool(g.traversable[2, 4]), bool(g.traversable[0, 4])
(42, False, True)
>>> witness_holds(g, [[0.25, 0.25], [0.25, 4.25]])            # along the open south row
True
>>> witness_holds(g, [[1.25, 0.25], [1.25, 4.25]])            # through the post
False
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from corobot_env.terrain.carving import FREE, OCCUPIED, UNKNOWN
from corobot_env.terrain.errors import TerrainError

F64 = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]
Bool2 = npt.NDArray[np.bool_]
#: Width of the ray-carving gaps closed before reading unknown space, m (as the truth's 2 × 2
#: cells of 5 cm).
CLOSE_GAP_M = 0.2
#: Cell size of the planners' and the witnesses' lattice, m.
GRID_RES_M = 0.1
#: Rows of the lattice queried at once (bounds the map query's memory).
_CHUNK_ROWS = 256


@dataclass(frozen=True)
class Traversability:
    """The rule (see the module docstring); lengths in metres.

    Attributes:
        margin_m: a traversable centre's least distance from the map's surface (footprint
            circumscribed radius + d_s for the Corobot: 0.4086 m).
        unknown_clearance_m: a traversable centre's least distance from never-observed space,
            m (the env ends an episode when the centre leaves observed free space).
        close_gap_m: ray-carving gaps up to this wide are closed before reading unknown space.
        unknown_blocked: never-observed space is not traversable (False: it is free).
    """

    margin_m: float
    unknown_clearance_m: float = 0.1
    close_gap_m: float = CLOSE_GAP_M
    unknown_blocked: bool = True

    def __post_init__(self) -> None:
        for name in ("margin_m", "unknown_clearance_m", "close_gap_m"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise TerrainError(f"Traversability.{name}={value!r} must be a finite number ≥ 0")


def close_gaps(free: Bool2, occupied: Bool2, radius_cells: int) -> Bool2:
    """Fill holes of up to ``2·radius_cells`` cells between diverging rays (never over returns).

    A morphological closing of ``free`` by a square of side ``2·radius_cells + 1``, less the
    occupied cells; ``radius_cells = 0`` returns ``free & ~occupied``.
    """
    if radius_cells <= 0:
        return free & ~occupied
    size = 2 * radius_cells + 1  # a square structuring element; separable max/min filters
    grown = ndimage.maximum_filter(free.view(np.uint8), size=size, mode="constant", cval=0)
    closed = ndimage.minimum_filter(grown, size=size, mode="constant", cval=0).astype(bool)
    return np.asarray((closed | free) & ~occupied)


@dataclass(frozen=True, eq=False)
class TraversableGrid:
    """A map under a rule on an N-E lattice (cell ``[i, j]`` covers N ∈ [n0 + i·res, +res)).

    Attributes:
        origin_ne: (2,) south-west corner of cell [0, 0], N-E m.
        resolution_m: cell size, m.
        clearance_m: (H, W) float32 distance of each centre from the map's surface, m.
        known: (H, W) centres observed free (gaps closed; all True when unknown is free).
        unknown_m: (H, W) float32 distance of each centre to the nearest unknown centre, m
            (inf when none).
        rule: the :class:`Traversability` rule.
    """

    origin_ne: F64
    resolution_m: float
    clearance_m: F32
    known: Bool2
    unknown_m: F32
    rule: Traversability
    _memo: dict[str, Any] = field(default_factory=dict, repr=False)

    # ---------------------------------------------------------------- building
    @classmethod
    def from_arrays(
        cls,
        origin_ne: npt.ArrayLike,
        resolution_m: float,
        clearance_m: npt.ArrayLike,
        known: npt.ArrayLike,
        rule: Traversability,
    ) -> TraversableGrid:
        """From a sampled distance (m) and observed-free mask on a lattice (gaps already closed)."""
        clear = np.asarray(clearance_m, dtype=np.float32)
        kn = np.asarray(known, dtype=bool)
        if clear.shape != kn.shape or clear.ndim != 2:
            raise TerrainError(f"clearance {clear.shape} and known {kn.shape}: one (H, W) grid")
        if not rule.unknown_blocked:
            kn = np.ones_like(kn)
        if kn.all():
            unk = np.full(kn.shape, np.inf, dtype=np.float32)
        else:
            unk = np.asarray(ndimage.distance_transform_edt(kn, sampling=resolution_m), np.float32)
        org = np.asarray(origin_ne, dtype=np.float64).reshape(2)
        return cls(org, float(resolution_m), clear, kn, unk, rule)

    @classmethod
    def of_map(
        cls,
        clearance_map: Any,
        lo_ne: npt.ArrayLike,
        hi_ne: npt.ArrayLike,
        rule: Traversability,
        *,
        resolution_m: float = GRID_RES_M,
        z_ned_m: float = 0.0,
        unknown_blocked_without_free_space: bool = False,
    ) -> TraversableGrid:
        """Sample a map over the box [lo, hi] (N-E m; origin snapped to the lattice).

        Args:
            clearance_map: anything with ``distance_2d`` (or ``distance`` of (..., 3) NED) and
                ``occupancy_state_2d`` (or ``occupancy_state``); see the module docstring.
            lo_ne: the box's south-west corner, N-E m.
            hi_ne: the box's north-east corner, N-E m.
            rule: the rule.
            resolution_m: cell size, m.
            z_ned_m: Down of the queries of a 3-D-only map, m.
            unknown_blocked_without_free_space: a map that observes no free space
                (``occupancy_informative`` False) has everything unknown (else everything known).
        """
        res = float(resolution_m)
        if not (math.isfinite(res) and res > 0.0):
            raise TerrainError(f"TraversableGrid resolution_m={resolution_m!r} must be > 0")
        lo = np.floor(np.asarray(lo_ne, dtype=np.float64) / res) * res
        hi = np.asarray(hi_ne, dtype=np.float64)
        shape = tuple(max(1, math.ceil((hi[k] - lo[k]) / res)) for k in range(2))
        clear = np.empty(shape, dtype=np.float32)
        state = np.empty(shape, dtype=np.int8)
        informative = bool(getattr(clearance_map, "occupancy_informative", True))
        east = lo[1] + (np.arange(shape[1]) + 0.5) * res
        for r0 in range(0, shape[0], _CHUNK_ROWS):
            north = lo[0] + (np.arange(r0, min(r0 + _CHUNK_ROWS, shape[0])) + 0.5) * res
            ne = np.stack(np.meshgrid(north, east, indexing="ij"), axis=-1)
            clear[r0 : r0 + ne.shape[0]] = map_distance(clearance_map, ne, z_ned_m)
            if informative:
                state[r0 : r0 + ne.shape[0]] = map_state(clearance_map, ne, z_ned_m)
        if not informative:
            fill = UNKNOWN if unknown_blocked_without_free_space else FREE
            state[:] = np.where(clear <= 0.0, OCCUPIED, fill)
        radius = round(rule.close_gap_m / (2.0 * res))
        known = close_gaps(state == FREE, state == OCCUPIED, radius)
        return cls.from_arrays(lo, res, clear, known, rule)

    # ---------------------------------------------------------------- queries
    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) cells."""
        return (int(self.clearance_m.shape[0]), int(self.clearance_m.shape[1]))

    @property
    def traversable(self) -> Bool2:
        """(H, W) cells traversable under the rule (memoised)."""
        if "trav" not in self._memo:
            r = self.rule
            ok = (self.clearance_m >= r.margin_m) & self.known
            self._memo["trav"] = ok & (self.unknown_m >= r.unknown_clearance_m)
        trav: Bool2 = self._memo["trav"]
        return trav

    def cell(self, ne: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """(..., 2) N-E m → (..., 2) (i, j) of the holding cell (may lie off the grid)."""
        q = np.asarray(ne, dtype=np.float64)
        return np.floor((q - self.origin_ne) / self.resolution_m).astype(np.int64)

    def inside(self, ij: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """(..., 2) cells → True on the grid."""
        c = np.asarray(ij)
        h, w = self.shape
        return np.asarray((c[..., 0] >= 0) & (c[..., 0] < h) & (c[..., 1] >= 0) & (c[..., 1] < w))

    def centre(self, ij: npt.ArrayLike) -> F64:
        """(..., 2) cells → (..., 2) their centres, N-E m."""
        return self.origin_ne + (np.asarray(ij, dtype=np.float64) + 0.5) * self.resolution_m

    def lookup(self, table: npt.NDArray[Any], ne: npt.ArrayLike, outside: Any) -> npt.NDArray[Any]:
        """(..., 2) N-E m → ``table`` at the holding cell (``outside`` off the grid)."""
        ij = self.cell(ne)
        h, w = self.shape
        vals = table[np.clip(ij[..., 0], 0, h - 1), np.clip(ij[..., 1], 0, w - 1)]
        return np.where(self.inside(ij), vals, outside)

    def is_traversable(self, ne: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """(..., 2) N-E m → True where the holding cell is traversable (False off the grid)."""
        return np.asarray(self.lookup(self.traversable, ne, False), dtype=bool)

    def covers(self, ne: npt.ArrayLike) -> bool:
        """True when every (..., 2) N-E point lies on the grid."""
        return bool(self.inside(self.cell(ne)).all())


def with_points(grid: TraversableGrid, points_ne: npt.ArrayLike) -> TraversableGrid:
    """The grid with the N-E points (m) as obstacles too (a sensed scan on top of a map).

    The clearance of every centre becomes the smaller of the map's and the distance to the
    nearest point's cell centre less half a cell diagonal (a lower bound on the distance to the
    point itself); points off the grid are ignored.
    """
    pts = np.asarray(points_ne, dtype=np.float64).reshape(-1, 2)
    ij = grid.cell(pts)
    ij = ij[grid.inside(ij)]
    if ij.shape[0] == 0:
        return grid
    occ = np.zeros(grid.shape, dtype=bool)
    occ[ij[:, 0], ij[:, 1]] = True
    res = grid.resolution_m
    edt = ndimage.distance_transform_edt(~occ, sampling=res) - 0.5 * res * math.sqrt(2.0)
    clear = np.minimum(grid.clearance_m, np.maximum(edt, 0.0).astype(np.float32))
    out = TraversableGrid(grid.origin_ne, res, clear, grid.known, grid.unknown_m, grid.rule)
    return out


def map_distance(clearance_map: Any, ne: F64, z_ned_m: float = 0.0) -> F64:
    """(..., 2) N-E m → (...,) the map's distance to its surface (its 2-D query if it has one)."""
    fast = getattr(clearance_map, "distance_2d", None)
    if callable(fast):
        return np.asarray(fast(ne), dtype=np.float64)
    ned = np.concatenate([ne, np.full(ne.shape[:-1] + (1,), z_ned_m)], axis=-1)
    return np.asarray(clearance_map.distance(ned), dtype=np.float64).reshape(ne.shape[:-1])


def map_state(clearance_map: Any, ne: F64, z_ned_m: float = 0.0) -> npt.NDArray[np.int8]:
    """(..., 2) N-E m → (...,) the map's occupancy state (its 2-D query if it has one)."""
    fast = getattr(clearance_map, "occupancy_state_2d", None)
    if callable(fast):
        return np.asarray(fast(ne), dtype=np.int8)
    query = getattr(clearance_map, "occupancy_state", None)
    if not callable(query):
        return np.full(ne.shape[:-1], FREE, dtype=np.int8)
    ned = np.concatenate([ne, np.full(ne.shape[:-1] + (1,), z_ned_m)], axis=-1)
    return np.asarray(query(ned), dtype=np.int8).reshape(ne.shape[:-1])


def densify(polyline: npt.ArrayLike, step_m: float) -> F64:
    """Points at most ``step_m`` apart along a polyline (K, 2) N-E m, both ends kept."""
    pts = np.asarray(polyline, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] < 2:
        return pts
    out = [pts[:1]]
    for a, b in itertools.pairwise(pts):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / step_m))
        out.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.concatenate(out)


def witness_violations(grid: TraversableGrid, polyline: npt.ArrayLike) -> F64:
    """(M, 2) N-E points (m) of the polyline, sampled at a quarter cell, on no traversable cell."""
    pts = densify(polyline, 0.25 * grid.resolution_m)
    return pts[~grid.is_traversable(pts)]


def witness_holds(grid: TraversableGrid, polyline: npt.ArrayLike) -> bool:
    """True when the polyline (K ≥ 1 vertices, N-E m) runs through traversable cells only."""
    pts = np.asarray(polyline, dtype=np.float64).reshape(-1, 2)
    return bool(pts.shape[0] > 0 and witness_violations(grid, pts).shape[0] == 0)


def simplify_polyline(grid: TraversableGrid, polyline: npt.ArrayLike) -> F64:
    """A dense path (K, 2) N-E m (a grid path's centres) → few of its vertices, ends kept.

    Greedy line of sight: from each kept vertex, the farthest later vertex whose straight
    segment passes :func:`witness_holds` (the very samples the check takes); candidates are
    ranked by a vectorised pre-test and confirmed one by one. The result holds whenever the
    dense path does.
    """
    pts = np.asarray(polyline, dtype=np.float64).reshape(-1, 2)
    if pts.shape[0] <= 2:
        return pts
    keep, i, n = [0], 0, pts.shape[0]
    step = 0.25 * grid.resolution_m
    while i < n - 1:
        js = np.arange(i + 1, min(n, i + 400))
        seg = np.hypot(*(pts[js] - pts[i]).T)
        k = max(2, math.ceil(float(seg.max()) / step) + 1)
        t = np.linspace(0.0, 1.0, k)
        samples = pts[i] + t[None, :, None] * (pts[js] - pts[i])[:, None, :]
        good = np.flatnonzero(grid.is_traversable(samples).all(axis=1))
        nxt = i + 1
        for j in js[good[::-1]][:8]:
            if witness_holds(grid, pts[[i, int(j)]]):
                nxt = int(j)
                break
        keep.append(nxt)
        i = nxt
    return pts[keep]


@dataclass(frozen=True)
class ArrayMap:
    """A 2-D map from lattice arrays (a world's truth): distance and state at the holding cell.

    Attributes:
        origin_ne: (2,) south-west corner of cell [0, 0], N-E m.
        resolution_m: cell size, m.
        distance: (H, W) distance of each centre to the nearest blocked centre, m.
        known_free: (H, W) observed free cells.
    """

    origin_ne: F64
    resolution_m: float
    distance: npt.NDArray[Any]
    known_free: Bool2

    def _cells(self, ne: npt.ArrayLike) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
        ij = np.floor((np.asarray(ne, dtype=np.float64) - self.origin_ne) / self.resolution_m)
        ij = ij.astype(np.int64)
        h, w = self.distance.shape
        inside = (ij[..., 0] >= 0) & (ij[..., 0] < h) & (ij[..., 1] >= 0) & (ij[..., 1] < w)
        return np.stack([np.clip(ij[..., 0], 0, h - 1), np.clip(ij[..., 1], 0, w - 1)], -1), inside

    def distance_2d(self, ne: npt.ArrayLike) -> F64:
        """(..., 2) N-E m → (...,) distance at the holding cell's centre (0 off the grid), m."""
        ij, inside = self._cells(ne)
        d = self.distance[ij[..., 0], ij[..., 1]].astype(np.float64)
        return np.asarray(np.where(inside, d, 0.0))

    def occupancy_state_2d(self, ne: npt.ArrayLike) -> npt.NDArray[np.int8]:
        """(..., 2) N-E m → FREE on observed-free cells, else UNKNOWN (off the grid too)."""
        ij, inside = self._cells(ne)
        free = self.known_free[ij[..., 0], ij[..., 1]] & inside
        return np.where(free, FREE, UNKNOWN).astype(np.int8)
