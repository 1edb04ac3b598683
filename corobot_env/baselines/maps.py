"""What a planner asks of a map, and a small exact map over raw points.

:class:`ClearanceMap` is the query interface the RHC planner codes against; the project's
:class:`corobot_env.terrain.ImplicitTerrain` offers it, and so does :class:`PointClearanceMap`,
an exact reference over a ``scipy.spatial.cKDTree`` of raw points (tests, benchmarks, and
online mapping from the policy's own scans). All points are local NED metres, shape (..., 3).

>>> m = PointClearanceMap([[2.0, 0.0, 0.0]])
>>> m.distance([[0.0, 0.0, 0.0], [2.0, 1.0, 0.0]]).tolist()
[2.0, 1.0]
>>> m.segment_is_free([[0.0, -1.0, 0.0]], [[0.0, 1.0, 0.0]], 1.5).tolist()
[True]
>>> m.segment_is_free([[0.0, 0.0, 0.0]], [[4.0, 0.0, 0.0]], 0.5).tolist()
[False]
"""

from __future__ import annotations

import itertools
from enum import IntEnum
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from corobot_env.baselines.errors import BaselineError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class Occupancy(IntEnum):
    """Values of ``occupancy_state`` (int8): observed free, occupied, or never observed."""

    UNKNOWN = -1
    FREE = 0
    OCCUPIED = 1


@runtime_checkable
class ClearanceMap(Protocol):
    """Clearance queries on a map of the world, vectorised over leading axes (NED metres).

    Optional: a map whose ``occupancy_state`` says nothing that ``distance`` does not (no
    observed free space, no inside) may set ``occupancy_informative = False``; planners then
    skip that query and read every point it would have asked about as UNKNOWN.
    """

    def distance(self, points: npt.ArrayLike) -> FloatArray:
        """(..., 3) points → (...,) metres to the surface, positive in free space."""
        ...

    def is_free(self, points: npt.ArrayLike, margin: float) -> BoolArray:
        """(..., 3) points → (...,) True where the surface is farther than ``margin`` m."""
        ...

    def segment_is_free(self, a: npt.ArrayLike, b: npt.ArrayLike, margin: float) -> BoolArray:
        """(..., 3) segment ends → (...,) True only if the whole segment clears ``margin`` m."""
        ...

    def occupancy_state(self, points: npt.ArrayLike) -> npt.NDArray[np.int8]:
        """(..., 3) points → (...,) :class:`Occupancy` values as int8."""
        ...

    def insert(self, cloud: Any) -> Any:
        """Add new data (a ``PointCloud`` or an (N, 3) NED array) to the map."""
        ...


_FAST_2D = ("distance_2d", "is_free_2d", "segment_is_free_2d", "occupancy_state_2d")


class PlanarView:
    """A map seen through its fast North-East queries (``*_2d``), with the 3-D signatures.

    For a ground vehicle planning in a plane: (..., 3) points lose their Down coordinate and
    go to ``distance_2d``, ``is_free_2d``, ``segment_is_free_2d``, ``occupancy_state_2d``
    (as :class:`corobot_env.terrain.ImplicitTerrain` offers). Use :func:`planar_view`.
    """

    def __init__(self, clearance_map: Any) -> None:
        self.map = clearance_map
        self.occupancy_informative = getattr(clearance_map, "occupancy_informative", True)

    def distance(self, points: npt.ArrayLike) -> FloatArray:
        """(..., 3) NED → (...,) m, from the map's 2-D distance."""
        return np.asarray(self.map.distance_2d(np.asarray(points, dtype=np.float64)[..., :2]))

    def is_free(self, points: npt.ArrayLike, margin: float) -> BoolArray:
        """(..., 3) NED → (...,) bool, from the map's 2-D test."""
        return np.asarray(
            self.map.is_free_2d(np.asarray(points, dtype=np.float64)[..., :2], margin)
        )

    def segment_is_free(self, a: npt.ArrayLike, b: npt.ArrayLike, margin: float) -> BoolArray:
        """(..., 3) NED segment ends → (...,) bool, from the map's 2-D segment test."""
        a2 = np.asarray(a, dtype=np.float64)[..., :2]
        return np.asarray(self.map.segment_is_free_2d(a2, np.asarray(b)[..., :2], margin))

    def occupancy_state(self, points: npt.ArrayLike) -> npt.NDArray[np.int8]:
        """(..., 3) NED → (...,) int8, from the map's 2-D (column) state."""
        pts = np.asarray(points, dtype=np.float64)[..., :2]
        return np.asarray(self.map.occupancy_state_2d(pts), dtype=np.int8)

    def insert(self, cloud: Any) -> Any:
        """Forwarded to the map."""
        return self.map.insert(cloud)


def planar_view(clearance_map: Any) -> Any:
    """The map's fast 2-D queries behind the 3-D API when it has all four, else the map."""
    if all(callable(getattr(clearance_map, name, None)) for name in _FAST_2D):
        return PlanarView(clearance_map)
    return clearance_map


def add_points(clearance_map: Any, points: npt.ArrayLike) -> None:
    """Insert (N, 3) NED points into a map: ``insert_points`` if it has one, else ``insert``."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] == 0:
        return
    insert = getattr(clearance_map, "insert_points", None) or clearance_map.insert
    insert(pts)


def scan_points_ned(
    scan: npt.ArrayLike,
    valid: npt.ArrayLike,
    beam_angles_rad: npt.ArrayLike,
    pose: npt.ArrayLike,
    *,
    range_min_m: float,
    range_max_m: float,
    z_ned_m: float = 0.0,
    mount: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> FloatArray:
    """Scan returns → (M, 3) NED points, from a fused planar pose of the CM.

    Args:
        scan: (B,) ranges, m.
        valid: (B,) 1 where the beam returned; beams outside ``(range_min_m, range_max_m)``
            are dropped too.
        beam_angles_rad: (B,) ROS beam angles (counter-clockwise, left positive), rad.
        pose: (3,) fused North m, East m, yaw rad (clockwise from North).
        range_min_m: shortest usable range, m.
        range_max_m: no-return range, m (returns at or beyond it are dropped).
        z_ned_m: Down coordinate given to every point, m.
        mount: sensor offset ahead of / right of the CM (m) and boresight yaw (rad, clockwise).

    Returns:
        With the sensor at (n_s, e_s) and heading ψ_s = ψ + mount yaw, a return at range d and
        ROS angle α lies at N = n_s + d cos(ψ_s − α), E = e_s + d sin(ψ_s − α).
    """
    d = np.asarray(scan, dtype=np.float64)
    alpha = np.asarray(beam_angles_rad, dtype=np.float64)
    if d.shape != alpha.shape:
        raise BaselineError(f"scan has {d.shape} beams but beam_angles_rad has {alpha.shape}")
    ok = (np.asarray(valid) > 0.5) & np.isfinite(d) & (d > range_min_m) & (d < range_max_m)
    n, e, psi = (float(x) for x in np.asarray(pose, dtype=np.float64)[:3])
    mx, my, myaw = (float(x) for x in mount)
    n, e = n + mx * np.cos(psi) - my * np.sin(psi), e + mx * np.sin(psi) + my * np.cos(psi)
    ang = psi + myaw - alpha[ok]
    out = np.empty((int(ok.sum()), 3))
    out[:, 0] = n + d[ok] * np.cos(ang)
    out[:, 1] = e + d[ok] * np.sin(ang)
    out[:, 2] = z_ned_m
    return out


class PointClearanceMap:
    """Exact clearance to raw points: the surface is every point's sphere of radius ``isolevel``.

    Args:
        points: (N, 3) NED points, m (may be empty).
        isolevel: the surface lies this far from the points, m (≥ 0).
        planar: measure distances in North-East only (points form a vertical band already).
        voxel_m: inserted points closer than this grid to one already kept are dropped, m
            (0 keeps all); bounds memory when a policy inserts every scan.

    New points go into a small second tree that is merged into the main one when it grows
    past a quarter of it, so inserting a scan per control step stays cheap. The map knows no
    observed free space: ``occupancy_state`` is OCCUPIED within ``isolevel`` of a point and
    UNKNOWN elsewhere, which ``distance`` already tells (``occupancy_informative = False``).
    """

    occupancy_informative = False

    def __init__(
        self,
        points: npt.ArrayLike = (),
        isolevel: float = 0.0,
        *,
        planar: bool = False,
        voxel_m: float = 0.0,
    ) -> None:
        if not (np.isfinite(isolevel) and isolevel >= 0.0):
            raise BaselineError(f"PointClearanceMap isolevel={isolevel} m: use a finite value ≥ 0")
        if not (np.isfinite(voxel_m) and voxel_m >= 0.0):
            raise BaselineError(f"PointClearanceMap voxel_m={voxel_m} m: use a finite value ≥ 0")
        self.isolevel = float(isolevel)
        self.planar = bool(planar)
        self.voxel_m = float(voxel_m)
        self._dim = 2 if planar else 3
        self._main = np.empty((0, self._dim))
        self._recent = np.empty((0, self._dim))
        self._pending: list[FloatArray] = []
        self._keys: set[int] = set()  # packed keys of the voxels kept
        self._main_tree: cKDTree | None = None
        self._recent_tree: cKDTree | None = None
        self.insert_points(points)

    # ---------------------------------------------------------------- data
    def insert_points(self, points: npt.ArrayLike) -> int:
        """Add (N, 3) NED points, m; returns how many were kept (after voxel de-duplication)."""
        pts = np.asarray(points, dtype=np.float64)
        if pts.size == 0:
            return 0
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise BaselineError(f"PointClearanceMap points must be (N, 3) NED, got {pts.shape}")
        pts = pts[np.all(np.isfinite(pts), axis=1)][:, : self._dim]
        if self.voxel_m > 0.0 and pts.shape[0]:
            pts = self._new_voxels(pts)
        if pts.shape[0]:
            self._pending.append(pts)
        return int(pts.shape[0])

    def insert(self, cloud: Any) -> None:
        """Add a ``PointCloud`` (its ``points``) or an (N, 3) NED array, m."""
        self.insert_points(getattr(cloud, "points", cloud))

    @property
    def points(self) -> FloatArray:
        """All kept points, (N, 2) if planar else (N, 3), NED m."""
        self._sync()
        return np.concatenate([self._main, self._recent])

    def __len__(self) -> int:
        self._sync()
        return int(self._main.shape[0] + self._recent.shape[0])

    def _new_voxels(self, pts: FloatArray) -> FloatArray:
        """Keep one point per voxel not yet occupied (keys packed into int64)."""
        cells = np.floor(pts / self.voxel_m).astype(np.int64) + (1 << 20)
        key = cells[:, 0] << 42 | cells[:, 1] << 21
        if self._dim == 3:
            key = key | cells[:, 2]
        key, first = np.unique(key, return_index=True)
        # the voxels kept so far in a set: a scan's few hundred look-ups, where a sorted array
        # was re-sorted whole (union1d) for every scan
        kept = self._keys
        fresh = np.fromiter((k not in kept for k in key.tolist()), dtype=bool, count=key.size)
        kept.update(key[fresh].tolist())
        return pts[first[fresh]]

    def _sync(self) -> None:
        """Move pending points into the recent tree, merging into the main tree when large."""
        if not self._pending:
            return
        self._recent = np.concatenate([self._recent, *self._pending])
        self._pending = []
        if self._recent.shape[0] > max(512, self._main.shape[0] // 4):
            self._main = np.concatenate([self._main, self._recent])
            self._recent = np.empty((0, self._dim))
            self._main_tree = cKDTree(self._main)
            self._recent_tree = None
        else:
            self._recent_tree = cKDTree(self._recent)

    # ---------------------------------------------------------------- queries
    def _raw_distance(self, q: FloatArray, upper: float = np.inf) -> FloatArray:
        """(M, dim) queries → (M,) distance to the nearest point, m.

        Distances beyond ``upper`` (and all of them with no points) come back as inf; a finite
        bound makes the tree search much faster.
        """
        out = np.full(q.shape[0], np.inf)
        bound = upper * (1.0 + 1e-9) + 1e-9 if np.isfinite(upper) else np.inf
        for tree in (self._main_tree, self._recent_tree):
            if tree is not None and tree.n:
                out = np.minimum(out, tree.query(q, k=1, distance_upper_bound=bound)[0])
        return out

    def _prep(self, points: npt.ArrayLike) -> tuple[FloatArray, tuple[int, ...]]:
        p = np.asarray(points, dtype=np.float64)
        if p.shape[-1:] != (3,):
            raise BaselineError(f"query points must be (..., 3) NED, got shape {p.shape}")
        self._sync()
        return p.reshape(-1, 3)[:, : self._dim], p.shape[:-1]

    def distance(self, points: npt.ArrayLike) -> FloatArray:
        """(..., 3) NED points → (...,) metres to the surface (``isolevel`` from the points)."""
        q, shape = self._prep(points)
        return (self._raw_distance(q) - self.isolevel).reshape(shape)

    def raw_distance_within(self, points: npt.ArrayLike, upper_m: float) -> FloatArray:
        """(..., 3) NED points → (...,) metres to the nearest point, inf beyond ``upper_m``.

        The distance to the data (not the surface: ``isolevel`` is not subtracted); the
        bound keeps the tree search short (the scan matcher gates far points out anyway).
        """
        q, shape = self._prep(points)
        return self._raw_distance(q, float(upper_m)).reshape(shape)

    def is_free(self, points: npt.ArrayLike, margin: float) -> BoolArray:
        """(..., 3) NED points → (...,) True where the surface is farther than ``margin`` m."""
        q, shape = self._prep(points)
        r = float(margin) + self.isolevel
        if r < 0.0:
            return np.ones(shape, dtype=bool)
        return np.asarray(self._raw_distance(q, r) > r).reshape(shape)

    def occupancy_state(self, points: npt.ArrayLike) -> npt.NDArray[np.int8]:
        """(..., 3) NED points → (...,) OCCUPIED within ``isolevel`` of a point, else UNKNOWN."""
        q, shape = self._prep(points)
        inside = self._raw_distance(q, self.isolevel) <= self.isolevel
        state = np.where(inside, Occupancy.OCCUPIED, Occupancy.UNKNOWN).astype(np.int8)
        return state.reshape(shape)

    def segment_is_free(self, a: npt.ArrayLike, b: npt.ArrayLike, margin: float) -> BoolArray:
        """(..., 3) NED segment ends → (...,) True iff every point of the segment clears margin.

        Exact: samples decide the clear-cut cases; segments whose samples come within half a
        sample spacing of the margin are settled by exact point-to-segment distances.
        """
        qa, shape = self._prep(a)
        qb, shape_b = self._prep(b)
        if shape != shape_b:
            raise BaselineError(f"segment ends have shapes {shape} and {shape_b}")
        r = float(margin) + self.isolevel
        length = np.linalg.norm(qb - qa, axis=1)
        n = max(2, int(np.ceil(float(length.max(initial=0.0)) / 0.1)) + 1)
        t = np.linspace(0.0, 1.0, n)
        samples = qa[:, None, :] + t[None, :, None] * (qb - qa)[:, None, :]
        upper = r + 0.5 * float(length.max(initial=0.0)) / (n - 1)
        d = self._raw_distance(samples.reshape(-1, self._dim), upper).reshape(-1, n)
        dmin = d.min(axis=1)
        free = dmin > r + 0.5 * length / (n - 1)
        unsure = np.flatnonzero((dmin > r) & ~free)
        if unsure.size:
            free[unsure] = self._exact_segment_clear(qa[unsure], qb[unsure], r)
        return free.reshape(shape)

    def _exact_segment_clear(self, qa: FloatArray, qb: FloatArray, r: float) -> BoolArray:
        """Exact test: no point within ``r`` m of segment ``qa``→``qb`` (rows)."""
        mid, half = 0.5 * (qa + qb), 0.5 * np.linalg.norm(qb - qa, axis=1)
        clear = np.ones(qa.shape[0], dtype=bool)
        pts = self.points
        for tree, base in ((self._main_tree, 0), (self._recent_tree, self._main.shape[0])):
            if tree is None or not tree.n:
                continue
            hits = tree.query_ball_point(mid, half + r)
            counts = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
            if counts.sum() == 0:
                continue
            seg = np.repeat(np.arange(qa.shape[0]), counts)
            idx = np.fromiter(itertools.chain.from_iterable(hits), dtype=np.int64) + base
            dist = _point_segment_distance(pts[idx], qa[seg], qb[seg])
            blocked = np.zeros(qa.shape[0], dtype=bool)
            np.logical_or.at(blocked, seg, dist <= r)
            clear &= ~blocked
        return clear


def _point_segment_distance(p: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise distance from points ``p`` to segments ``a``→``b`` (any dimension), m."""
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.einsum("ij,ij->i", p - a, ab) / np.where(denom > 0.0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)
    return np.asarray(np.linalg.norm(p - (a + t[:, None] * ab), axis=1))
