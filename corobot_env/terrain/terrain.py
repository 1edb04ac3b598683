"""The implicit terrain map (thesis ch. 4.1): build, insert, clearance queries.

See ``docs/terrain.md`` for the design. In short: an adaptive 2:1-balanced occupancy tree of
the obstacle returns on a dyadic lattice anchored at the NED origin; the unsigned distance to
the returns sampled at the finest lattice's vertices (exact up to ``far_m``); the isosurface at
``isolevel``; per-cell hit/pass counts from carving each scan's rays. A planar cloud (a
horizontal 2-D LIDAR) keeps 2-D structures and is extruded over the robot's height band in
3-D queries; a 3-D cloud keeps a 3-D tree and field (and a 2-D field of its in-band returns
for the fast ground-vehicle queries).
"""

from __future__ import annotations

import copy
import os
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.fusion.cloud import PointCloud
from corobot_env.terrain import queries
from corobot_env.terrain.carving import UNKNOWN, GridSpec, carve_into, occupancy_from_counts
from corobot_env.terrain.errors import TerrainError
from corobot_env.terrain.field import DistanceField, hypot_dz
from corobot_env.terrain.index import PointIndex
from corobot_env.terrain.inputs import (
    Observations,
    estimate_bytes,
    is_planar,
    observe,
    reference_z,
    validate,
)
from corobot_env.terrain.io import load_terrain, save_terrain
from corobot_env.terrain.lattice import GIB, DenseGrid, cell_index, check_memory
from corobot_env.terrain.mesh import export_mesh, terrain_mesh
from corobot_env.terrain.params import TerrainParams
from corobot_env.terrain.tree import OccupancyTree

F64 = npt.NDArray[np.float64]
Bool = npt.NDArray[np.bool_]
Progress = Callable[[str], None]
#: Extra cells kept on each side when the carving grid grows.
CARVE_SLACK = 512
#: Batches with at least this many rays are carved in a second thread (numba, no GIL).
PARALLEL_RAYS = 100_000


class ImplicitTerrain:
    """Obstacle map of one robot's world from registered LIDAR returns (NED metres).

    Build with :meth:`build`, grow with :meth:`insert`. Queries take (..., 3) NED points
    (the 3-D API is authoritative) or (..., 2) N-E points (``*_2d``, for ground vehicles) and
    vectorise over the leading axes. Distances are to the isosurface: the unsigned distance to
    the obstacle returns minus ``isolevel``, positive in free space. The field is two-sided:
    :meth:`occupancy_state` tells observed free space from a building's unseen inside;
    whether UNKNOWN counts as free is the caller's decision.
    """

    def __init__(self, params: TerrainParams, planar: bool, z_ref: float, backend: str = "auto"):
        self.params, self.planar, self.z_ref, self.backend = params, planar, float(z_ref), backend
        h, far, mb = params.min_cell_m, params.far_m, params.max_bytes
        self.tree = OccupancyTree(2 if planar else 3, params.depth, params.occupancy)
        self.field2, self.index2 = DistanceField(2, h, far, mb, backend), PointIndex(2)
        self.field3 = None if planar else DistanceField(3, h, far, mb, backend)
        self.index3 = None if planar else PointIndex(3)
        self.hits: DenseGrid | None = None
        self.passes: DenseGrid | None = None
        self.origin_z_range = (np.inf, -np.inf)
        self._query_offset_m: float | None = None  # set by clearance_view
        self.counts: dict[str, int] = dict.fromkeys(
            ("points", "ground", "overhead", "scans", "no_return", "rays"), 0
        )

    # ----------------------------------------------------------------- building
    @classmethod
    def build(
        cls,
        cloud_or_points: PointCloud | npt.ArrayLike,
        *,
        min_cell_m: float | None = None,
        occupancy: int = 8,
        isolevel: float = 0.3,
        depth: int | None = None,
        height_band: tuple[float, float] = (-0.25, 0.30),
        ground: str = "band",
        root_cell_m: float | None = None,
        progress: Progress | None = None,
        backend: str = "auto",
        **options: Any,
    ) -> ImplicitTerrain:
        """Build the map of a cloud (or of bare (N, 3) NED points, m).

        Args:
            cloud_or_points: a :class:`PointCloud` (CLOUD.npz) or (N, 3) points, NED m.
            min_cell_m: finest cell, m (default 0.1; see :class:`TerrainParams`).
            occupancy: a cell with more points than this is subdivided (≥ 1).
            isolevel: distance of the isosurface from the data, m (> 0).
            depth: the thesis's depth: ``min_cell_m = root_cell_m / 2**depth``.
            height_band: (top, bottom) of the robot relative to each scan's LIDAR, m NED.
            ground: ``band`` (returns below the band are ground) or ``none``.
            root_cell_m: root cell, m (12.8 when only ``depth`` is given).
            progress: called with the name of each stage as it starts.
            backend: ``auto``, ``numba`` or ``numpy`` for the fill and carving kernels.
            **options: other :class:`TerrainParams` fields (``far_m``, ``no_return_free_m``,
                ``planar``, ``min_hit_fraction``, ``max_bytes``).

        Raises:
            TerrainError: empty cloud, NaN/inf, invalid parameters, or a grid that would
                not fit in ``max_bytes`` (the message gives the estimate).
        """
        params = TerrainParams.resolve(
            min_cell_m=min_cell_m,
            depth=depth,
            root_cell_m=root_cell_m,
            occupancy=occupancy,
            isolevel=isolevel,
            height_band=tuple(height_band),
            ground=ground,
            **options,
        )
        src = validate(cloud_or_points)
        n = src.n_points if isinstance(src, PointCloud) else len(src)
        if n == 0:
            raise TerrainError("cannot build a terrain map from an empty cloud (no points)")
        planar = is_planar(src) if params.planar is None else bool(params.planar)
        _stage(progress, "classify")
        obs = observe(src, params, planar)
        if len(obs.obstacles) == 0 and len(obs.origin_z) == 0:
            raise TerrainError(f"no obstacle points: all {n} returns are below the height band")
        check_memory(estimate_bytes(obs, params, planar), "this map", params.max_bytes)
        terrain = cls(params, planar, reference_z(src, planar), backend)
        terrain._integrate(obs, progress)
        return terrain

    @classmethod
    def empty(
        cls, *, planar: bool, z_ref: float = 0.0, backend: str = "auto", **params: Any
    ) -> ImplicitTerrain:
        """A map with no data yet, to grow by :meth:`insert` (online mapping).

        ``planar`` fixes the kind of clouds it takes; ``z_ref`` is the LIDAR height (NED z, m)
        a planar map is extruded about; ``params`` as for :meth:`build`.
        """
        return cls(TerrainParams.resolve(planar=planar, **params), planar, z_ref, backend)

    def insert(self, cloud_or_points: PointCloud | npt.ArrayLike) -> None:
        """Add a cloud (e.g. one scan) to the map, updating only the cells it touches.

        The result equals :meth:`build` on all the data at once, query for query.
        """
        if getattr(self, "_query_offset_m", None) is not None:
            raise TerrainError("insert: a clearance view is read-only; insert into its terrain")
        src = validate(cloud_or_points, "insert")
        n = src.n_points if isinstance(src, PointCloud) else len(src)
        if n and is_planar(src) != self.planar:
            kind = "planar" if self.planar else "3-D"
            raise TerrainError(f"insert: this map is {kind}; the inserted cloud is not")
        self._integrate(observe(src, self.params, self.planar), None)

    def _integrate(self, obs: Observations, progress: Progress | None) -> None:
        h = self.params.min_cell_m
        carver = _Carver(self, obs) if len(obs.ray_start) >= PARALLEL_RAYS else None
        try:
            _stage(progress, "tree")
            self.tree.add(cell_index(obs.band_xy if self.planar else obs.obstacles, h))
            _stage(progress, "field")
            self.field2.add_points(obs.band_xy)
            self.index2.add(obs.band_xy)
            if self.field3 is not None and self.index3 is not None:
                self.field3.add_points(obs.obstacles)
                self.index3.add(obs.obstacles)
            _stage(progress, "carve")
        finally:
            if carver is not None:
                carver.join()  # re-raises what the carving thread raised
        if carver is None:
            self._carve(obs)
        for key, value in obs.counts.items():
            self.counts[key] += value
        if obs.origin_z.size:
            lo, hi = self.origin_z_range
            self.origin_z_range = (min(lo, obs.origin_z.min()), max(hi, obs.origin_z.max()))

    def _carve(self, obs: Observations) -> None:
        if len(obs.ray_start) == 0:
            return
        h, mb = self.params.min_cell_m, self.params.max_bytes
        ends = np.concatenate([obs.ray_start, obs.ray_end])
        lo, hi = cell_index(ends.min(axis=0), h), cell_index(ends.max(axis=0), h)
        if self.hits is None or self.passes is None:
            self.hits = DenseGrid.covering(lo, hi, np.int32, 0, max_bytes=mb, what="hit counts")
            self.passes = DenseGrid(self.hits.lo, self.hits.data.shape, np.int32, 0)
        else:
            self.hits.ensure(lo, hi, slack=CARVE_SLACK, max_bytes=mb, what="hit counts")
            self.passes.ensure(lo, hi, slack=CARVE_SLACK, max_bytes=mb, what="pass counts")
        spec = self.carve_grid
        carve_into(
            self.hits.data,
            self.passes.data,
            spec,
            obs.ray_start,
            obs.ray_end,
            obs.ray_hit,
            backend=self.backend,
        )

    # ----------------------------------------------------------------- queries
    @property
    def isolevel(self) -> float:
        """What the queries measure from, m off the data (the isosurface's level).

        0 for a :meth:`clearance_view`, whose mesh keeps ``params.isolevel``.
        """
        offset = getattr(self, "_query_offset_m", None)  # maps saved before views: none
        return self.params.isolevel if offset is None else float(offset)

    def clearance_view(self) -> ImplicitTerrain:
        """This map with every query measured from the returns themselves (read-only view).

        The thesis's ``isolevel`` shapes the isosurface and the mesh; a planner's clearance is
        the distance to the in-band returns (within the field's accuracy, one finest cell),
        so ``d_s`` + footprint from the returns is not inflated by ``isolevel`` again: with
        isolevel 0.3 m the surface alone would close a 1.2 m corridor to a 0.6 m slot. The
        view shares the arrays; :meth:`insert` on it is refused.
        """
        view = copy.copy(self)
        view._query_offset_m = 0.0
        return view

    @property
    def band_z(self) -> tuple[float, float]:
        """(top, bottom) NED z of the band a planar map is extruded over, m."""
        top, bottom = self.params.height_band
        return self.z_ref + top, self.z_ref + bottom

    @property
    def carve_grid(self) -> GridSpec:
        """The N-E grid of the hit/pass counts (cells of ``min_cell_m``)."""
        h = self.params.min_cell_m
        if self.hits is None:
            return GridSpec((0.0, 0.0), h, (0, 0))
        shape = self.hits.data.shape
        return GridSpec((self.hits.lo[0] * h, self.hits.lo[1] * h), h, (shape[0], shape[1]))

    def _dz(self, z: F64) -> F64:
        """Height of NED z values outside the extrusion band, m."""
        top, bottom = self.band_z
        return np.maximum(0.0, np.maximum(top - z, z - bottom))

    def distance(self, points: npt.ArrayLike, *, exact: bool = False) -> F64:
        """Metres from (..., 3) NED points to the isosurface, positive in free space.

        From the field by default (multilinear; within ``min_cell_m·√D/2`` of the exact
        value up to ``far_m − isolevel`` and a lower bound beyond); ``exact=True`` asks the
        raw points (exact, 1-Lipschitz, slower).
        """
        q, shape = _points(points, 3)
        if self.planar and exact:
            d = hypot_dz(self.index2.nearest(q[:, :2], np.inf), self._dz(q[:, 2]))
        elif self.planar:
            d = self.field2.interp(q, self.band_z)
        else:
            assert self.field3 is not None and self.index3 is not None
            d = self.index3.nearest(q, np.inf) if exact else self.field3.interp(q)
        return (d - self.isolevel).reshape(shape)

    def distance_2d(self, xy: npt.ArrayLike, *, exact: bool = False) -> F64:
        """Metres from (..., 2) N-E points to the in-band obstacles' isoline (2-D)."""
        q, shape = _points(xy, 2)
        d = self.index2.nearest(q, np.inf) if exact else self.field2.interp(q)
        return (d - self.isolevel).reshape(shape)

    def is_free(self, points: npt.ArrayLike, margin: float | npt.ArrayLike) -> Bool:
        """True where the exact distance of (..., 3) NED points exceeds ``margin`` m."""
        q, shape = _points(points, 3)
        thr = self._threshold(margin, shape)
        if self.planar:
            free = queries.free_points(self.field2, self.index2, q, thr, self.band_z)
        else:
            assert self.field3 is not None and self.index3 is not None
            free = queries.free_points(self.field3, self.index3, q, thr, None)
        return free.reshape(shape)

    def is_free_2d(self, xy: npt.ArrayLike, margin: float | npt.ArrayLike) -> Bool:
        """True where the exact 2-D distance of (..., 2) N-E points exceeds ``margin`` m."""
        q, shape = _points(xy, 2)
        thr = self._threshold(margin, shape)
        return queries.free_points(self.field2, self.index2, q, thr, None).reshape(shape)

    def segment_is_free(
        self, a: npt.ArrayLike, b: npt.ArrayLike, margin: float | npt.ArrayLike
    ) -> Bool:
        """True where every point of the (..., 3) NED segments a–b is farther than ``margin``.

        Conservative and exact: no obstacle closer than ``margin`` (to any point of a
        segment) is missed, and a free verdict is never off by interpolation error.
        """
        pa, shape = _points(a, 3)
        pb, _ = _points(np.broadcast_to(np.asarray(b, np.float64), np.shape(a)), 3)
        thr = np.broadcast_to(self._threshold(margin, shape), len(pa)).copy()
        if self.planar:
            top, bottom = self.band_z
            exact = queries.exact_column_segments(self.index2, top, bottom)
            free = queries.free_segments(self.field2, pa, pb, thr, exact, self.band_z)
        else:
            assert self.field3 is not None and self.index3 is not None
            exact = queries.exact_point_segments(self.index3)
            free = queries.free_segments(self.field3, pa, pb, thr, exact)
        return free.reshape(shape)

    def segment_is_free_2d(
        self, a: npt.ArrayLike, b: npt.ArrayLike, margin: float | npt.ArrayLike
    ) -> Bool:
        """:meth:`segment_is_free` for (..., 2) N-E segments against the in-band obstacles."""
        pa, shape = _points(a, 2)
        pb, _ = _points(np.broadcast_to(np.asarray(b, np.float64), np.shape(a)), 2)
        thr = np.broadcast_to(self._threshold(margin, shape), len(pa)).copy()
        exact = queries.exact_point_segments(self.index2)
        return queries.free_segments(self.field2, pa, pb, thr, exact).reshape(shape)

    @property
    def occupancy_informative(self) -> bool:
        """True once a scan's rays were carved: only then does UNKNOWN mean "never observed".

        A map built from bare points (no sensor origins, so no scans) knows surfaces but no
        free space; planners then treat UNKNOWN as free (``ClearanceMap``'s
        ``occupancy_informative``).
        """
        return self.counts["scans"] > 0

    def occupancy_state(self, points: npt.ArrayLike) -> npt.NDArray[np.int8]:
        """FREE (0), OCCUPIED (1) or UNKNOWN (−1) at (..., 3) NED points, from ray carving.

        The state is that of the point's N-E cell (carving is 2.5-D, over the height band);
        points above or below every scan's band are UNKNOWN.
        """
        q, shape = _points(points, 3)
        top, bottom = self.params.height_band
        lo, hi = self.origin_z_range if self.counts["scans"] else (self.z_ref, self.z_ref)
        inside = (q[:, 2] >= lo + top) & (q[:, 2] <= hi + bottom)
        state = self._state_2d(q[:, :2])
        return np.where(inside, state, np.int8(UNKNOWN)).astype(np.int8).reshape(shape)

    def occupancy_state_2d(self, xy: npt.ArrayLike) -> npt.NDArray[np.int8]:
        """:meth:`occupancy_state` of (..., 2) N-E points (the column over the band)."""
        q, shape = _points(xy, 2)
        return self._state_2d(q).reshape(shape)

    def _state_2d(self, q: F64) -> npt.NDArray[np.int8]:
        if self.hits is None or self.passes is None:
            return np.full(len(q), UNKNOWN, np.int8)
        cells = cell_index(q, self.params.min_cell_m)
        hits, passes = self.hits.gather(cells), self.passes.gather(cells)
        return occupancy_from_counts(hits, passes, self.params.min_hit_fraction)

    def _threshold(self, margin: float | npt.ArrayLike, shape: tuple[int, ...]) -> F64:
        """``isolevel + margin`` as (1,) for a scalar margin, else (M,), m."""
        m = np.asarray(margin, np.float64)
        if not np.all(np.isfinite(m)) or np.any(m < 0):
            raise TerrainError(f"margin must be finite and ≥ 0 m, got {margin!r}")
        if m.ndim == 0:
            return np.array([float(m) + self.isolevel])
        return np.broadcast_to(m + self.isolevel, shape).reshape(-1).copy()

    # ----------------------------------------------------------------- output
    @property
    def nbytes(self) -> int:
        """Bytes held by the grids (fields, counts) and the raw points."""
        grids = [self.field2.nbytes, 0 if self.field3 is None else self.field3.nbytes]
        grids += [0 if g is None else g.nbytes for g in (self.hits, self.passes)]
        pts = len(self.index2) * 16 + (0 if self.index3 is None else len(self.index3) * 24)
        return int(sum(grids) + pts)

    def mesh(self, isolevel: float | None = None) -> Any:
        """The isosurface as a ``trimesh.Trimesh`` (NED m); see :mod:`.mesh`."""
        return terrain_mesh(self, self.params.isolevel if isolevel is None else isolevel)

    def export_mesh(self, path: str | os.PathLike[str], isolevel: float | None = None) -> Any:
        """Write the isosurface to ``.ply``, ``.obj`` or ``.glb``; returns the mesh."""
        return export_mesh(self.mesh(isolevel), path)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the whole map to a versioned ``.npz`` (see :mod:`.io`); returns the path."""
        return save_terrain(self, path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> ImplicitTerrain:
        """Read a map written by :meth:`save`."""
        return load_terrain(path, cls)


class _Carver(threading.Thread):
    """Carves a batch's rays in a second thread (the numba kernels release the GIL)."""

    def __init__(self, terrain: ImplicitTerrain, obs: Observations) -> None:
        super().__init__(name="terrain-carve", daemon=True)
        self.terrain, self.obs = terrain, obs
        self.error: BaseException | None = None
        self.start()

    def run(self) -> None:
        try:
            self.terrain._carve(self.obs)
        except BaseException as exc:  # handed to the building thread by join()
            self.error = exc

    def join(self, timeout: float | None = None) -> None:
        super().join(timeout)
        if self.error is not None:
            raise self.error


def _points(points: npt.ArrayLike, dim: int) -> tuple[F64, tuple[int, ...]]:
    q = np.asarray(points, dtype=np.float64)
    if q.ndim == 0 or q.shape[-1] != dim:
        raise TerrainError(f"query points must have shape (..., {dim}), got {q.shape}")
    return q.reshape(-1, dim), q.shape[:-1]


def _stage(progress: Progress | None, name: str) -> None:
    if progress is not None:
        progress(name)


__all__ = ["GIB", "ImplicitTerrain"]
