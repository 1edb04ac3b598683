"""A 2-D occupancy grid in the N-E plane: what the LIDAR model and the contact checker read.

Indexing (DESIGN.md frames, NED): ``occupied[i, j]`` is the cell whose **row i counts North** and
whose **column j counts East** from the grid's origin corner. With ``(N0, E0) = origin_ne`` and
``r = resolution_m``, cell ``[i, j]`` covers ``N ∈ [N0 + i·r, N0 + (i+1)·r)`` and
``E ∈ [E0 + j·r, E0 + (j+1)·r)``; its centre is ``(N0 + (i+½)r, E0 + (j+½)r)``. So ``[0, 0]`` is
the South-West corner cell. (An image viewer that puts row 0 at the top shows South up: plot
with ``origin="lower"`` and swap axes, or flip rows, to see North up.)

``distance_m[i, j]`` is the Euclidean distance transform (``scipy.ndimage.distance_transform_edt``)
from cell ``[i, j]``'s centre to the nearest occupied cell's centre, in metres (0 on occupied
cells). A point ``p`` in cell ``c`` is therefore at least
``distance_m[c] − |p − centre(c)| − r/√2`` from every occupied cell's square: the bound the ray
caster steps by. Space outside the grid holds no obstacles.

>>> import numpy as np
>>> g = OccupancyGrid2D.from_points(np.array([[2.0, 0.0]]), resolution_m=0.5, margin_m=1.0)
>>> g.origin_ne.tolist(), g.shape
([1.0, -1.0], (5, 5))
>>> bool(g.is_occupied([[2.2, 0.1]])[0]), float(g.distance_m[0, 2])
(True, 1.0)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import InitVar, dataclass, field
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt
from scipy.ndimage import distance_transform_edt

from corobot_env.worlds.errors import WorldError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

__all__ = ["OccupancyGrid2D"]

_T = TypeVar("_T")


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class OccupancyGrid2D:
    """Occupied and observed-free cells on a regular N-E lattice (see the module docstring).

    Arrays are copied and made read-only at construction, so a grid cannot change under a
    simulator that shares it. Derived tables (the distance field, the ray caster's step table,
    the contact checker's boxes) are built on first use and kept in a per-grid cache that is not
    pickled: a pickled grid carries only its occupancy and rebuilds them where it lands.

    Attributes:
        origin_ne: (2,) NED ``[N, E]`` of the South-West corner of cell ``[0, 0]``, m.
        resolution_m: cell edge, m.
        occupied: (H, W) bool; rows count North, columns count East.
        known_free: optional (H, W) bool: cells observed free (ray carving). ``None`` means
            every unoccupied cell counts as free.
        distance: init-only: a precomputed (H, W) distance field, m (e.g. from a world cache), to
            skip computing :attr:`distance_m`.
    """

    origin_ne: FloatArray
    resolution_m: float
    occupied: BoolArray
    known_free: BoolArray | None = None
    distance: InitVar[npt.ArrayLike | None] = None
    _cache: dict[str, Any] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self, distance: npt.ArrayLike | None) -> None:
        origin = np.array(self.origin_ne, dtype=np.float64).reshape(-1)
        if origin.shape != (2,) or not np.all(np.isfinite(origin)):
            raise WorldError(
                "OccupancyGrid2D.origin_ne must be 2 finite numbers [N, E] m, "
                f"got {self.origin_ne!r}"
            )
        res = float(self.resolution_m)
        if not (math.isfinite(res) and res > 0):
            raise WorldError(
                f"OccupancyGrid2D.resolution_m must be > 0 m, got {self.resolution_m!r}"
            )
        occ = np.array(self.occupied, dtype=bool)
        if occ.ndim != 2 or 0 in occ.shape:
            raise WorldError(
                f"OccupancyGrid2D.occupied must be a non-empty (H, W) array, got shape {occ.shape}"
            )
        set_ = object.__setattr__
        set_(self, "origin_ne", _readonly(origin))
        set_(self, "resolution_m", res)
        set_(self, "occupied", _readonly(occ))
        if self.known_free is not None:
            free = np.array(self.known_free, dtype=bool)
            if free.shape != occ.shape:
                raise WorldError(
                    f"OccupancyGrid2D.known_free has shape {free.shape}, occupied has {occ.shape}"
                )
            if np.any(free & occ):
                raise WorldError("OccupancyGrid2D: some cells are both occupied and known_free")
            set_(self, "known_free", _readonly(free))
        if distance is not None:
            dist = np.array(distance, dtype=np.float32)
            if dist.shape != occ.shape:
                raise WorldError(
                    f"OccupancyGrid2D distance has shape {dist.shape}, occupied has {occ.shape}"
                )
            self._cache["distance_m"] = _readonly(np.ascontiguousarray(dist))

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "_cache"}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for key, value in state.items():
            if isinstance(value, np.ndarray):
                value = _readonly(value)
            object.__setattr__(self, key, value)
        object.__setattr__(self, "_cache", {})

    def cached(self, key: str, build: Callable[[], _T]) -> _T:
        """Return the derived table ``key``, building it with ``build()`` on first use.

        For the models that read this grid (distance field, ray-caster tables, contact
        shapes): each is built once per grid object and dropped when the grid is pickled.
        """
        if key not in self._cache:
            self._cache[key] = build()
        value: _T = self._cache[key]
        return value

    @property
    def distance_m(self) -> npt.NDArray[np.float32]:
        """(H, W) float32 distance transform, m, computed on first use (~1 s per 10 M cells).

        From each cell's centre to the nearest occupied cell's centre: 0 on occupied cells,
        larger than the grid's diagonal where nothing is occupied.
        """
        dist: npt.NDArray[np.float32] = self.cached(
            "distance_m", lambda: _readonly(_distance_field(self.occupied, self.resolution_m))
        )
        return dist

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``: cells along North, cells along East."""
        return self.occupied.shape

    @property
    def extent_ne(self) -> FloatArray:
        """(2, 2) ``[[N_min, N_max], [E_min, E_max]]`` of the grid's outer edges, m."""
        h, w = self.shape
        n0, e0 = self.origin_ne
        r = self.resolution_m
        return np.array([[n0, n0 + h * r], [e0, e0 + w * r]])

    @classmethod
    def from_points(
        cls,
        points_ne: npt.ArrayLike,
        resolution_m: float,
        margin_m: float,
        *,
        known_free: BoolArray | None = None,
    ) -> OccupancyGrid2D:
        """Grid whose occupied cells are those holding at least one point.

        The lattice is anchored at the NED origin (cell edges at multiples of ``resolution_m``),
        so two grids of the same resolution always align. The grid spans the points' bounding
        box plus ``margin_m`` on every side.

        Args:
            points_ne: (N, 2) NED ``[N, E]`` positions, m (e.g. ``cloud.points[:, :2]`` after a
                height-band selection). N ≥ 1.
            resolution_m: cell edge, m.
            margin_m: free border added around the points, m (≥ 0).
            known_free: optional (H, W) observed-free mask for the resulting shape.
        """
        pts = np.asarray(points_ne, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] == 0:
            raise WorldError(
                f"from_points wants (N, 2) [N, E] points with N ≥ 1, got shape {pts.shape}"
            )
        if not np.all(np.isfinite(pts)):
            raise WorldError("from_points: points_ne contains NaN or inf")
        if not (math.isfinite(resolution_m) and resolution_m > 0):
            raise WorldError(f"from_points: resolution_m must be > 0 m, got {resolution_m!r}")
        if not (math.isfinite(margin_m) and margin_m >= 0):
            raise WorldError(f"from_points: margin_m must be ≥ 0 m, got {margin_m!r}")
        lo = np.floor((pts.min(axis=0) - margin_m) / resolution_m).astype(np.int64)
        hi = np.floor((pts.max(axis=0) + margin_m) / resolution_m).astype(np.int64)
        h, w = (hi - lo + 1).tolist()
        idx = np.floor(pts / resolution_m).astype(np.int64) - lo
        occ = np.zeros((h, w), dtype=bool)
        occ[idx[:, 0], idx[:, 1]] = True
        return cls(lo * resolution_m, resolution_m, occ, known_free)

    def cell_index(self, points_ne: npt.ArrayLike) -> IntArray:
        """(…, 2) NED ``[N, E]`` m → (…, 2) int64 ``[i, j]`` (may lie outside the grid)."""
        pts = np.asarray(points_ne, dtype=np.float64)
        return np.floor((pts - self.origin_ne) / self.resolution_m).astype(np.int64)

    def in_bounds(self, index: npt.ArrayLike) -> BoolArray:
        """(…, 2) cell indices → (…,) whether each lies inside the grid."""
        idx = np.asarray(index)
        h, w = self.shape
        return (idx[..., 0] >= 0) & (idx[..., 0] < h) & (idx[..., 1] >= 0) & (idx[..., 1] < w)

    def _lookup(self, table: np.ndarray, points_ne: npt.ArrayLike, outside: bool) -> np.ndarray:
        idx = self.cell_index(points_ne)
        inside = self.in_bounds(idx)
        h, w = self.shape
        i = np.clip(idx[..., 0], 0, h - 1)
        j = np.clip(idx[..., 1], 0, w - 1)
        return np.where(inside, table[i, j], outside)

    def is_occupied(self, points_ne: npt.ArrayLike) -> BoolArray:
        """(…, 2) NED points, m → (…,) whether each lies in an occupied cell (outside: False)."""
        return self._lookup(self.occupied, points_ne, False).astype(bool)

    def is_known_free(self, points_ne: npt.ArrayLike) -> BoolArray:
        """(…, 2) NED points, m → (…,) whether each lies in observed free space.

        Outside the grid is never known free. Without a ``known_free`` mask, every unoccupied
        cell inside the grid counts as known free.
        """
        table = self.known_free if self.known_free is not None else ~self.occupied
        return self._lookup(table, points_ne, False).astype(bool)

    def clearance_m(self, points_ne: npt.ArrayLike) -> FloatArray:
        """(…, 2) NED points, m → (…,) a lower bound on the distance to any occupied cell, m.

        ``distance_m`` of the point's cell minus ``|p − centre| + r/√2``, floored at 0; inside an
        occupied cell it is 0. Outside the grid the bound uses the nearest edge cell's value
        minus the distance to that cell.
        """
        pts = np.asarray(points_ne, dtype=np.float64)
        h, w = self.shape
        r = self.resolution_m
        idx = self.cell_index(pts)
        i = np.clip(idx[..., 0], 0, h - 1)
        j = np.clip(idx[..., 1], 0, w - 1)
        centre = self.origin_ne + (np.stack([i, j], axis=-1) + 0.5) * r
        off = np.hypot(*np.moveaxis(pts - centre, -1, 0))
        bound = self.distance_m[i, j].astype(np.float64) - off - r / math.sqrt(2.0)
        return np.maximum(bound, 0.0)


def _distance_field(occupied: BoolArray, resolution_m: float) -> npt.NDArray[np.float32]:
    if not occupied.any():
        big = (occupied.shape[0] + occupied.shape[1] + 2) * resolution_m
        return np.full(occupied.shape, big, dtype=np.float32)
    dist = distance_transform_edt(~occupied, sampling=resolution_m)
    return np.asarray(dist, dtype=np.float32)
