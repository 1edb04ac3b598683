"""An implicit terrain grown one planar LIDAR scan at a time (online mapping of a ground robot).

:class:`ScanTerrain` wraps a planar :class:`~corobot_env.terrain.ImplicitTerrain` made with
:meth:`~corobot_env.terrain.ImplicitTerrain.empty`: :meth:`ScanTerrain.insert_scan` turns one
scan (ranges, validity, beam angles, the sensor's N-E position and yaw) into a one-scan
:class:`~corobot_env.fusion.cloud.PointCloud`, so the terrain's incremental ``insert`` carves the
scan's rays (free space up to each return, no-return beams up to ``no_return_free_m``) and adds
its returns. The wrapper offers the terrain's clearance queries (3-D and ``*_2d``), its
``isolevel``, ``len()`` (the in-band returns held) and ``raw_distance_within`` (the exact
distance to the returns, for scan matching), so a planner and a scan matcher can use it as
they use a point map.

>>> m = ScanTerrain(isolevel=0.05)
>>> beams = np.radians(np.linspace(-135.0, 135.0, 1081))
>>> ranges = np.full(1081, 3.0)
>>> m.insert_scan(ranges, np.ones(1081), beams, (0.0, 0.0, 0.0), range_max_m=30.0)
>>> len(m), int(m.occupancy_state_2d(np.array([[1.0, 0.0]]))[0])  # 1 m ahead: carved free
(1081, 0)
>>> int(m.occupancy_state_2d(np.array([[-2.0, 0.0]]))[0])  # behind: the 90° not scanned
-1
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.fusion.cloud import PointCloud
from corobot_env.fusion.types import Trajectory
from corobot_env.terrain.errors import TerrainError
from corobot_env.terrain.index import PointIndex
from corobot_env.terrain.terrain import ImplicitTerrain

F64 = npt.NDArray[np.float64]


class ScanTerrain:
    """A planar implicit terrain fed scan by scan (NED metres, yaw clockwise from North, rad).

    Args:
        min_cell_m: finest cell (carving and field), m.
        isolevel: distance of the surface from the returns, m (> 0; small: a planner adds
            its own margin to it, and the exact queries do not need it to cover field error).
        far_m: the distance field is exact up to this distance, m (0.8: above the planner's
            threshold d_s + footprint + isolevel + h/2 ≈ 0.45 m, so its point checks are
            decided by the field; 1.5 m, the terrain's default, costs 3× the insert time).
        no_return_free_m: a no-return beam carves free space up to this range, m.
        z_ref: NED z of the scanning plane, m (the LIDAR height the band is extruded about).
        backend: ``auto``, ``numba`` or ``numpy`` for the terrain's kernels.
        match_voxel_m: ``raw_distance_within`` keeps the first return of each cell of this
            size, m (0: every return, as the terrain).
    """

    def __init__(
        self,
        *,
        min_cell_m: float = 0.1,
        isolevel: float = 0.01,
        far_m: float = 0.8,
        no_return_free_m: float = 10.0,
        z_ref: float = 0.0,
        backend: str = "auto",
        match_voxel_m: float = 0.05,
    ) -> None:
        if not (np.isfinite(match_voxel_m) and match_voxel_m >= 0.0):
            raise TerrainError(f"match_voxel_m={match_voxel_m} m: use a finite value ≥ 0")
        self.terrain = ImplicitTerrain.empty(
            planar=True,
            z_ref=z_ref,
            backend=backend,
            min_cell_m=min_cell_m,
            isolevel=isolevel,
            far_m=far_m,
            no_return_free_m=no_return_free_m,
        )
        self.z_ref = float(z_ref)
        self.scans = 0
        self.match_voxel_m = float(match_voxel_m)
        self._match = PointIndex(2)
        self._keys = np.empty(0, dtype=np.int64)

    # ---------------------------------------------------------------- data
    def insert_scan(
        self,
        ranges: npt.ArrayLike,
        valid: npt.ArrayLike,
        beam_angles_rad: npt.ArrayLike,
        sensor_pose: tuple[float, float, float] | npt.ArrayLike,
        *,
        range_min_m: float = 0.0,
        range_max_m: float = np.inf,
    ) -> None:
        """Carve and add one scan.

        Args:
            ranges: (B,) ranges, m.
            valid: (B,) 1 where the beam returned.
            beam_angles_rad: (B,) ROS beam angles (counter-clockwise, left positive), rad.
            sensor_pose: the LIDAR's North m, East m and boresight yaw (rad, clockwise).
            range_min_m: returns at or below this are ignored (neither hit nor free), m.
            range_max_m: returns at or beyond this count as no return, m.

        Raises:
            TerrainError: mismatched shapes or a non-finite sensor pose.
        """
        d = np.asarray(ranges, dtype=np.float64).reshape(-1)
        alpha = np.asarray(beam_angles_rad, dtype=np.float64).reshape(-1)
        ok_shape = np.shape(valid) == d.shape == alpha.shape
        if not ok_shape:
            raise TerrainError(
                f"insert_scan: ranges {d.shape}, valid {np.shape(valid)} and beam angles "
                f"{alpha.shape} must have one shape (B,)"
            )
        n, e, yaw = (float(x) for x in np.asarray(sensor_pose, dtype=np.float64).reshape(3))
        if not all(np.isfinite([n, e, yaw])):
            raise TerrainError(f"insert_scan: sensor pose {(n, e, yaw)} is not finite")
        returned = (np.asarray(valid) > 0.5) & np.isfinite(d)
        hit = returned & (d > range_min_m) & (d < range_max_m)
        ang = yaw - alpha[hit]
        pts = np.column_stack(
            [n + d[hit] * np.cos(ang), e + d[hit] * np.sin(ang), np.full(ang.size, self.z_ref)]
        )
        self.terrain.insert(
            _one_scan(
                pts, alpha, ~returned | (returned & (d >= range_max_m)), (n, e, self.z_ref), yaw
            )
        )
        self._add_match_points(pts[:, :2])
        # Merge the new returns into the terrain's KD-trees now (an empty query flushes them),
        # so the merge is timed as map insertion, not inside the planner's next query.
        self.terrain.index2.nearest(np.empty((0, 2)), 0.0)
        self.scans += 1

    def _add_match_points(self, ne: F64) -> None:
        """Keep the returns whose ``match_voxel_m`` cell holds none yet (int64 keys)."""
        if self.match_voxel_m > 0.0 and len(ne):
            cells = np.floor(ne / self.match_voxel_m).astype(np.int64) + (1 << 30)
            key, first = np.unique(cells[:, 0] << 31 | cells[:, 1], return_index=True)
            pos = np.asarray(np.searchsorted(self._keys, key), dtype=np.intp)  # keys stay sorted
            held: npt.NDArray[np.bool_] = pos < self._keys.size
            held[held] = self._keys[pos[held]] == key[held]
            self._keys = np.insert(self._keys, pos[~held], key[~held])
            ne = ne[first[~held]]
        self._match.add(ne)

    def insert(self, cloud_or_points: PointCloud | npt.ArrayLike) -> None:
        """Forwarded to :meth:`ImplicitTerrain.insert` (bare points carve nothing)."""
        self.terrain.insert(cloud_or_points)

    def __len__(self) -> int:
        """In-band returns held by the map."""
        return len(self.terrain.index2)

    @property
    def isolevel(self) -> float:
        """Distance of the surface from the returns, m."""
        return self.terrain.isolevel

    @property
    def nbytes(self) -> int:
        """Bytes held by the terrain's grids and points."""
        return self.terrain.nbytes

    # ---------------------------------------------------------------- queries
    def raw_distance_within(self, points: npt.ArrayLike, upper_m: float) -> F64:
        """(..., 3) NED points → (...,) exact N-E metres to the nearest kept return, inf beyond.

        The returns of :meth:`insert_scan`, thinned to the first per ``match_voxel_m`` cell.
        """
        q = np.asarray(points, dtype=np.float64)
        if q.shape[-1:] != (3,):
            raise TerrainError(f"query points must be (..., 3) NED, got shape {q.shape}")
        if len(self._match) == 0:
            return np.full(q.shape[:-1], np.inf)
        d = self._match.nearest(q.reshape(-1, 3)[:, :2], float(upper_m))
        return d.reshape(q.shape[:-1])

    def distance(self, points: npt.ArrayLike) -> F64:
        """(..., 3) NED → (...,) m to the surface (inf with no data yet)."""
        return self._or_inf(points, 3, self.terrain.distance)

    def distance_2d(self, xy: npt.ArrayLike) -> F64:
        """(..., 2) N-E → (...,) m to the surface (inf with no data yet)."""
        return self._or_inf(xy, 2, self.terrain.distance_2d)

    def is_free(self, points: npt.ArrayLike, margin: float) -> npt.NDArray[np.bool_]:
        """(..., 3) NED → (...,) True where the surface is farther than ``margin`` m."""
        return self._or_true(points, 3, lambda q: self.terrain.is_free(q, margin))

    def is_free_2d(self, xy: npt.ArrayLike, margin: float) -> npt.NDArray[np.bool_]:
        """(..., 2) N-E → (...,) True where the surface is farther than ``margin`` m."""
        return self._or_true(xy, 2, lambda q: self.terrain.is_free_2d(q, margin))

    def segment_is_free(
        self, a: npt.ArrayLike, b: npt.ArrayLike, margin: float
    ) -> npt.NDArray[np.bool_]:
        """(..., 3) NED segment ends → (...,) True iff the whole segment clears ``margin``."""
        return self._or_true(a, 3, lambda q: self.terrain.segment_is_free(q, b, margin))

    def segment_is_free_2d(
        self, a: npt.ArrayLike, b: npt.ArrayLike, margin: float
    ) -> npt.NDArray[np.bool_]:
        """(..., 2) N-E segment ends → (...,) True iff the whole segment clears ``margin``."""
        return self._or_true(a, 2, lambda q: self.terrain.segment_is_free_2d(q, b, margin))

    def occupancy_state(self, points: npt.ArrayLike) -> npt.NDArray[np.int8]:
        """(..., 3) NED → (...,) FREE 0 / OCCUPIED 1 / UNKNOWN −1 from the carved rays."""
        return self.terrain.occupancy_state(points)

    def occupancy_state_2d(self, xy: npt.ArrayLike) -> npt.NDArray[np.int8]:
        """(..., 2) N-E → (...,) FREE 0 / OCCUPIED 1 / UNKNOWN −1 from the carved rays."""
        return self.terrain.occupancy_state_2d(xy)

    def _or_inf(self, q: npt.ArrayLike, dim: int, fn: Callable[[Any], Any]) -> F64:
        if len(self):
            return np.asarray(fn(q), dtype=np.float64)
        return np.full(_lead(q, dim), np.inf)

    def _or_true(
        self, q: npt.ArrayLike, dim: int, fn: Callable[[Any], Any]
    ) -> npt.NDArray[np.bool_]:
        if len(self):
            return np.asarray(fn(q), dtype=bool)
        return np.ones(_lead(q, dim), dtype=bool)


def _lead(q: npt.ArrayLike, dim: int) -> tuple[int, ...]:
    shape = np.shape(q)
    if not shape or shape[-1] != dim:
        raise TerrainError(f"query points must have shape (..., {dim}), got {shape}")
    return tuple(shape[:-1])


def _one_scan(
    pts: F64, beams: F64, no_return: npt.NDArray[np.bool_], origin: tuple, yaw: float
) -> PointCloud:
    """A one-scan cloud: returns ``pts`` seen from ``origin`` at ``yaw`` (level sensor)."""
    zero = np.zeros(1, dtype=np.int64)
    traj = Trajectory(zero, np.array([origin], float), np.array([[0.0, 0.0, yaw]]), (np.nan,) * 3)
    return PointCloud(
        points=pts,
        scan_index=np.zeros(len(pts), dtype=np.int64),
        t_ns=np.zeros(len(pts), dtype=np.int64),
        scan_t_ns=zero,
        scan_origin=np.array([origin], dtype=np.float64),
        scan_rpy=np.array([[0.0, 0.0, yaw]]),
        no_return=no_return.reshape(1, -1),
        beam_angles=beams,
        trajectory=traj,
    )
