"""What the local baselines (DWA, A* + pure pursuit, APF) know about obstacles, and their base.

:class:`ObstacleField` answers clearance queries from the prior map (when the context has one)
plus the current scan, or with ``map_access="online"`` from every scan kept in a map of the
policy's own; with a prior map that knows what was never observed (``occupancy_state``
UNKNOWN) and ``unknown_blocked``, unknown cells count as obstacles too
(:class:`UnknownGrid`). :class:`ObstacleFieldPolicy` is the episode start and step prologue
the three share (context, vehicle limits, localizer, goal tolerance).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.maps import PointClearanceMap, scan_points_ned
from corobot_env.baselines.policy import Observation, PolicyContext, goal_ned
from corobot_env.core.records import require_numbers
from corobot_env.envs.kinematics import (
    DiffDriveParams,
)
from corobot_env.envs.lidar import LidarParams

FloatArray = npt.NDArray[np.float64]
_DEFAULT_LIDAR = LidarParams()
#: Pose sources of the map-based baselines: RHC's scan-to-map localizer, or the fused pose.
LOCALIZE = ("scan", "none")


@dataclass(frozen=True)
class ObstacleFieldParams:
    """Settings the obstacle-field baselines (DWA, A* + PP, APF) share (SI units).

    Each planner's parameter class extends this block with its own fields; the block is what
    :class:`ObstacleFieldPolicy` reads to build the :class:`ObstacleField` and the localizer.

    Attributes:
        goal_tolerance_m: stop this close to the goal (half the env's 0.3 m radius), m.
        voxel_m: the online map keeps one scan point per voxel of this size, m.
        localize: ``"scan"``: correct the fused pose by scan-to-map matching; ``"none"``.
        unknown_blocked: with a prior map that knows what was never observed, those cells
            are obstacles (DWA, A* + PP: lethal; APF: they repel).
        unknown_clearance_m: the centre keeps this from unknown cells (plus the margin), m.
    """

    goal_tolerance_m: float = 0.15
    voxel_m: float = 0.05
    localize: str = "scan"
    unknown_blocked: bool = True
    unknown_clearance_m: float = 0.1

    @property
    def unknown_border_m(self) -> float:
        """Border of the unknown grid around start and goal, m (each planner says which)."""
        raise NotImplementedError


def _check(
    cls_name: str, params: ObstacleFieldParams, positive: tuple[str, ...], nonneg: tuple[str, ...]
) -> None:
    """Raise :class:`BaselineError` naming the first field that is not finite and > 0 / ≥ 0."""
    require_numbers(params, BaselineError, positive=positive, non_negative=nonneg, owner=cls_name)
    if params.localize not in LOCALIZE:
        raise BaselineError(f"{cls_name}.localize={params.localize!r} must be one of {LOCALIZE}")


def vehicle_params(context: PolicyContext) -> DiffDriveParams:
    """The env's :class:`DiffDriveParams` with the context's speed, track and turn limits."""
    base = DiffDriveParams()
    accel = getattr(context, "max_wheel_accel_mps2", None)
    return DiffDriveParams(
        track_m=context.track_m,
        max_wheel_speed_mps=context.v_max_mps,
        max_yaw_rate_rps=context.omega_max_rps,
        max_wheel_accel_mps2=base.max_wheel_accel_mps2 if accel is None else accel,
        width_m=max(base.width_m, context.track_m),
    )


def sensor_pose(pose: npt.ArrayLike, context: PolicyContext) -> FloatArray:
    """(3,) LIDAR pose (N m, E m, yaw rad) from the CM pose and the mount in the context.

    The context's ``lidar_mount`` (x forward m, y right m, yaw rad) when it has one, else the
    env's default UTM-30LX mount (:class:`~corobot_env.envs.lidar.LidarParams`).
    """
    n, e, psi = (float(x) for x in np.asarray(pose, dtype=np.float64)[:3])
    mount = getattr(context, "lidar_mount", None)
    if mount is None:
        mount = (_DEFAULT_LIDAR.mount_x_m, _DEFAULT_LIDAR.mount_y_m, _DEFAULT_LIDAR.mount_yaw_rad)
    mx, my, myaw = (float(x) for x in mount)
    c, s = math.cos(psi), math.sin(psi)
    return np.array([n + c * mx - s * my, e + s * mx + c * my, psi + myaw])


class UnknownGrid:
    """Distance (m) from N-E cell centres to the prior map's never-observed (UNKNOWN) cells.

    Built once per episode over the box around start and goal (``margin_m`` border) at
    ``resolution_m`` by the shared traversability rule
    (:class:`~corobot_env.terrain.traversable.TraversableGrid`: one vectorised
    ``occupancy_state`` query of every cell centre, ray-carving gaps closed as the truth closes
    them, then an exact Euclidean distance transform between cell centres), so these policies
    read unknown space as the suites' witnesses and the global planner do. Outside the box
    everything counts as unknown (0 m).
    """

    def __init__(
        self, prior: Any, lo_ne: FloatArray, hi_ne: FloatArray, resolution_m: float, z: float
    ) -> None:
        from corobot_env.terrain.traversable import Traversability, TraversableGrid

        rule = Traversability(margin_m=0.0, unknown_clearance_m=0.0)
        grid = TraversableGrid.of_map(
            prior, lo_ne, hi_ne, rule, resolution_m=resolution_m, z_ned_m=z
        )
        self.origin = grid.origin_ne
        self.resolution_m = grid.resolution_m
        self.unknown_fraction = float((~grid.known).mean()) if grid.known.size else 0.0
        self.distance = grid.unknown_m.astype(np.float64)

    def lookup(self, points_ne: npt.ArrayLike) -> FloatArray:
        """(..., 2) N-E m → (...,) distance to the nearest unknown cell (0 outside the box), m."""
        return grid_lookup(self.distance, self.origin, self.resolution_m, points_ne)


def grid_lookup(
    grid: FloatArray, origin: FloatArray, resolution_m: float, points_ne: npt.ArrayLike
) -> FloatArray:
    """(..., 2) N-E m → the value of the holding cell of ``grid`` (0 outside it).

    ``grid[i, j]`` covers N ∈ [origin_N + i·res, +res), E ∈ [origin_E + j·res, +res), m.
    """
    q = np.asarray(points_ne, dtype=np.float64)
    ij = np.floor((q - origin) / resolution_m).astype(np.int64)
    h, w = grid.shape
    inside = (ij[..., 0] >= 0) & (ij[..., 0] < h) & (ij[..., 1] >= 0) & (ij[..., 1] < w)
    vals = grid[np.clip(ij[..., 0], 0, h - 1), np.clip(ij[..., 1], 0, w - 1)]
    return np.asarray(np.where(inside, vals, 0.0), dtype=np.float64)


def prior_state(prior: Any, points_ne: FloatArray, z: float) -> npt.NDArray[np.int8]:
    """(..., 2) N-E m → (...,) :class:`Occupancy` of the prior map (its 2-D query if it has one)."""
    fast = getattr(prior, "occupancy_state_2d", None)
    if callable(fast):
        return np.asarray(fast(points_ne), dtype=np.int8)
    ned = np.concatenate([points_ne, np.full(points_ne.shape[:-1] + (1,), z)], axis=-1)
    return np.asarray(prior.occupancy_state(ned), dtype=np.int8)


def knows_unknown(prior: Any) -> bool:
    """True when a prior map tells never-observed space apart (an informative occupancy)."""
    has = callable(getattr(prior, "occupancy_state_2d", None)) or callable(
        getattr(prior, "occupancy_state", None)
    )
    return has and bool(getattr(prior, "occupancy_informative", True))


class ObstacleField:
    """Distance to the nearest known obstacle in the N-E plane, from what a policy may know.

    Args:
        context: gives the prior map (when ``map_access == "prior"``), beams and range limits.
        remember: keep every scan (online mapping) instead of only the latest one.
        voxel_m: voxel size of the kept scan points, m.
        unknown_blocked: with a prior map that knows what was never observed
            (:func:`knows_unknown`), those cells are obstacles too (see :meth:`prepare`).
        unknown_margin_m: border of the unknown grid around start and goal, m.
        unknown_clearance_m: the robot's centre keeps this from never-observed cells, m.
            Unknown space is the map's edge, not a body: the env ends an episode when the
            centre (not the footprint) leaves observed free space, so the distance to it is
            reported as ``d_unknown + footprint_radius − unknown_clearance_m`` and each
            policy's footprint rule then keeps the centre that far (plus its own margin) out.
    """

    def __init__(
        self,
        context: PolicyContext,
        *,
        remember: bool,
        voxel_m: float = 0.05,
        unknown_blocked: bool = False,
        unknown_margin_m: float = 8.0,
        unknown_clearance_m: float = 0.1,
    ):
        self.context = context
        self.prior = context.prior_map if context.map_access == "prior" else None
        self.remember = remember
        self.voxel_m = voxel_m
        self.sensed = PointClearanceMap(planar=True, voxel_m=voxel_m)
        self._scan_tree: cKDTree | None = None  # the latest scan's N-E points (not remembering)
        self.use_unknown = bool(
            unknown_blocked and self.prior is not None and knows_unknown(self.prior)
        )
        self.unknown_margin_m = unknown_margin_m
        self.unknown_offset_m = context.footprint_radius_m - unknown_clearance_m
        self.unknown: UnknownGrid | None = None

    def prepare(self, pose_ne: npt.ArrayLike, goal_ne: npt.ArrayLike, res: float = 0.1) -> None:
        """Build the unknown grid (once) over start and goal ± the margin, N-E m, cell ``res`` m."""
        if not self.use_unknown or self.unknown is not None:
            return
        a, b = np.asarray(pose_ne, np.float64)[:2], np.asarray(goal_ne, np.float64)[:2]
        lo = np.minimum(a, b) - self.unknown_margin_m
        hi = np.maximum(a, b) + self.unknown_margin_m
        self.unknown = UnknownGrid(self.prior, lo, hi, res, self.context.z_ned_m)

    def update(self, observation: Observation, pose: npt.ArrayLike | None = None) -> None:
        """Add the observation's scan (NED points from the LIDAR pose).

        Args:
            observation: the env's observation (``scan``, ``scan_valid``, ``pose``).
            pose: (3,) the CM pose (N m, E m, yaw rad) to place the scan from; default the
                observation's fused pose (a localizing policy passes its corrected one).
        """
        if "scan" not in observation or "scan_valid" not in observation:
            return
        ctx = self.context
        pts = scan_points_ned(
            observation["scan"],
            observation["scan_valid"],
            ctx.beam_angles_rad,
            sensor_pose(observation["pose"] if pose is None else pose, ctx),
            range_min_m=ctx.range_min_m,
            range_max_m=ctx.range_max_m,
            z_ned_m=ctx.z_ned_m,
        )
        if not self.remember:
            self.sensed = PointClearanceMap(planar=True, voxel_m=0.0)
            self._scan_tree = cKDTree(pts[:, :2]) if pts.shape[0] else None
        self.sensed.insert_points(pts)

    def _ned(self, points_ne: npt.ArrayLike) -> FloatArray:
        ne = np.asarray(points_ne, dtype=np.float64)
        return np.concatenate([ne, np.full(ne.shape[:-1] + (1,), self.context.z_ned_m)], axis=-1)

    def distance_prior(self, points_ne: npt.ArrayLike) -> FloatArray:
        """(..., 2) N-E points, m → (...,) distance to the prior map's surface (inf: none), m.

        With the unknown grid built (:meth:`prepare`), the distance to never-observed space
        (offset as the class docstring says) when that is nearer.
        """
        pts = self._ned(points_ne)
        if self.prior is None:
            return np.full(pts.shape[:-1], np.inf)
        d = np.asarray(self.prior.distance(pts), dtype=np.float64).reshape(pts.shape[:-1])
        if self.unknown is not None:
            d = np.minimum(d, self.unknown.lookup(points_ne) + self.unknown_offset_m)
        return d

    def distance(self, points_ne: npt.ArrayLike, upper_m: float = math.inf) -> FloatArray:
        """(..., 2) N-E points, m → (...,) distance to the nearest obstacle, m (inf if none).

        Args:
            points_ne: query points, N-E m.
            upper_m: distances beyond this come back as ``upper_m`` (exact up to it, m); a
                caller that needs no more (DWA's clearance cap) makes the tree search short.
        """
        d = self.distance_prior(points_ne)
        q = np.asarray(points_ne, dtype=np.float64)
        query = self._sensed_query()
        if query is not None:
            flat = q.reshape(-1, 2)
            near = (
                query(flat, math.inf)
                if not math.isfinite(upper_m)
                else _capped(query, flat, upper_m)
            )
            d = np.minimum(d, near.reshape(q.shape[:-1]))
        return np.minimum(d, upper_m) if math.isfinite(upper_m) else d

    def _sensed_query(self) -> Callable[[FloatArray, float], FloatArray] | None:
        """``query(ne (M, 2), bound) -> (M,)`` exact distance to the sensed points (inf beyond)."""
        if not self.remember:
            tree = self._scan_tree
            if tree is None or not tree.n:
                return None
            return lambda ne, bound: np.asarray(tree.query(ne, distance_upper_bound=bound)[0])
        if not len(self.sensed):
            return None
        bounded = getattr(self.sensed, "raw_distance_within", None)  # isolevel is 0 here
        if bounded is None:
            return lambda ne, bound: np.asarray(self.sensed.distance(self._ned(ne)))
        return lambda ne, bound: np.asarray(bounded(self._ned(ne), bound), dtype=np.float64)


def _capped(
    query: Callable[[FloatArray, float], FloatArray], ne: FloatArray, upper: float
) -> FloatArray:
    """(M,) ``min(distance, upper)`` to a point set, exactly, asking the tree only where needed.

    With c the points' mean, d(p) ≥ d(c) − |p − c| (the triangle inequality for the distance to
    a set), so points with d(c) − |p − c| ≥ upper are at ``upper`` without a query.
    """
    c = ne.mean(axis=0)
    d_c = float(query(c[None, :], math.inf)[0])
    todo = d_c - np.hypot(ne[:, 0] - c[0], ne[:, 1] - c[1]) < upper
    out = np.full(ne.shape[0], upper)
    if todo.any():
        bound = upper * (1.0 + 1e-9) + 1e-9
        out[todo] = np.minimum(query(ne[todo], bound), upper)
    return out


class ObstacleFieldPolicy:
    """Episode bookkeeping shared by the baselines that read an :class:`ObstacleField`.

    DWA, A* + pure pursuit and APF all start an episode the same way (context, vehicle
    limits, obstacle field for the suite's map access) and begin each ``act`` the same way
    (pose, goal, stop inside the goal tolerance, fold the scan into the field). Subclasses
    set ``self.params`` (with ``voxel_m`` and ``goal_tolerance_m``) before calling these.
    """

    params: ObstacleFieldParams

    def _start_episode(self, context: PolicyContext | None) -> None:
        self.context = context if context is not None else PolicyContext()
        self.vehicle = vehicle_params(self.context)
        online = self.context.map_access == "online"
        self.obstacles = ObstacleField(
            self.context,
            remember=online,
            voxel_m=self.params.voxel_m,
            unknown_blocked=self.params.unknown_blocked,
            unknown_margin_m=self.params.unknown_border_m,
            unknown_clearance_m=self.params.unknown_clearance_m,
        )
        self.localizer: Any = None
        if self.params.localize == "scan":
            from corobot_env.baselines.localize import Localizer  # RHC's, same defaults

            self.localizer = Localizer()
        self._travelled: list[FloatArray] = []
        self.status = ""

    def _begin_step(self, observation: Observation) -> tuple[FloatArray, FloatArray] | None:
        """(pose, goal NED m) of this step, or None when inside the goal tolerance.

        The pose is the fused one, or (``localize="scan"``) the localizer's correction of it by
        matching the scan to the policy's own map: the prior map, or online the scans kept.
        """
        pose = _pose(observation)
        if self.localizer is not None:
            field = self.obstacles
            cmap = field.sensed if field.remember else field.prior
            pose = np.asarray(self.localizer.correct(observation, self.context, cmap))
        self._travelled.append(pose.copy())
        goal = goal_ned(observation)  # the observation's goal is relative to the fused pose
        if float(np.hypot(*(goal - pose[:2]))) <= self.params.goal_tolerance_m:
            self.status = "at_goal"
            return None
        self.obstacles.prepare(pose[:2], goal)
        self.obstacles.update(observation, pose)
        return pose, goal

    def _travelled_ned(self) -> FloatArray:
        """(n, 3) poses seen so far, NED m, at the context's planning height."""
        z = self.context.z_ned_m
        return np.array([[p[0], p[1], z] for p in self._travelled]).reshape(-1, 3)


def _pose(observation: Observation) -> FloatArray:
    """(3,) finite fused pose N m, E m, yaw rad from the observation."""
    if "pose" not in observation or "goal" not in observation:
        raise BaselineError(f"observation needs 'pose' and 'goal', has {list(observation)}")
    pose = np.asarray(observation["pose"], dtype=np.float64).reshape(-1)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise BaselineError(f"observation pose {pose.tolist()} is not a finite (3,) N, E, yaw")
    return pose
