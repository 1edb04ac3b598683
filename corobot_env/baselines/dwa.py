"""Dynamic Window Approach (Fox, Burgard & Thrun 1997) with the env's own kinematics and limits.

Each control period: the wheel speeds reachable within one period (``max_wheel_accel_mps2``)
and inside the feasible set (:func:`~corobot_env.envs.kinematics.apply_wheel_limits`'s speed
and turn-rate limits) form the dynamic window; a grid of (v, ω) samples over it is rolled out
at constant wheel speeds along the exact ICC arcs of
:func:`~corobot_env.envs.kinematics.diff_drive_step`, all candidates and all horizon times in
one broadcast call. A rollout is admissible when the footprint disc keeps ``safety_margin_m``
from every obstacle over the horizon (from a start already inside the margin: when it never
gets closer). The admissible rollout of least cost

    J = w_heading·|ψ_goal − ψ_end|/π − w_progress·(d₀ − d_end)/(v_max·T)
        − w_clearance·min(c, c_cap)/c_cap − w_speed·v/v_max

is driven for one period. Obstacles (:class:`ObstacleField`): the prior map when the context
has one, plus the current scan; with ``map_access="online"`` every scan is kept in a map of
the policy's own. With a prior map that knows what was never observed (``occupancy_state``
UNKNOWN) and ``unknown_is_obstacle`` (default), unknown cells are obstacles too
(:class:`UnknownGrid`). No admissible rollout: turn on the spot towards the goal.

>>> from corobot_env.baselines.policy import PolicyContext
>>> policy = DWAPolicy()
>>> policy.reset()
>>> obs = {"scan": np.full(1081, 30.0, np.float32), "scan_valid": np.zeros(1081, np.float32),
...        "pose": np.zeros(3, np.float32), "velocity": np.zeros(2, np.float32),
...        "goal": np.array([5.0, 0.0], np.float32)}
>>> a = policy.act(obs)
>>> a.dtype.name, bool(a[0] > 0 and abs(a[0] - a[1]) < 1e-6)   # open space, goal ahead
('float32', True)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.maps import Occupancy, PointClearanceMap, scan_points_ned
from corobot_env.baselines.policy import Observation, Overlay, PolicyContext, goal_ned
from corobot_env.core.rotations import wrap_angle
from corobot_env.envs.kinematics import (
    DiffDriveParams,
    apply_wheel_limits,
    diff_drive_step,
    wheel_speeds_from_twist,
)
from corobot_env.envs.lidar import LidarParams

FloatArray = npt.NDArray[np.float64]
_DEFAULT_LIDAR = LidarParams()
#: Pose sources of the map-based baselines: RHC's scan-to-map localizer, or the fused pose.
LOCALIZE = ("scan", "none")


def _check(cls_name: str, params: Any, positive: tuple[str, ...], nonneg: tuple[str, ...]) -> None:
    """Raise :class:`BaselineError` naming the first field that is not finite and > 0 / ≥ 0."""
    for name in positive:
        value = getattr(params, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise BaselineError(f"{cls_name}.{name}={value!r} must be a finite number > 0")
    for name in nonneg:
        value = getattr(params, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise BaselineError(f"{cls_name}.{name}={value!r} must be a finite number ≥ 0")
    localize = getattr(params, "localize", "none")
    if localize not in LOCALIZE:
        raise BaselineError(f"{cls_name}.localize={localize!r} must be one of {LOCALIZE}")


@dataclass(frozen=True)
class DWAParams:
    """DWA settings (SI units); the defaults are the tuned values of ``docs/benchmarks.md``."""

    horizon_s: float = 2.5  # rollout length T, s
    rollout_dt_s: float = 0.1  # spacing of the rollout samples checked for clearance, s
    n_v: int = 7  # forward-speed samples across the window
    n_omega: int = 21  # turn-rate samples across the window
    window_periods: float = 1.0  # the window spans what the wheels reach in this many periods
    safety_margin_m: float = 0.1  # clearance kept beyond the footprint radius, m
    w_heading: float = 0.6  # weight of the end heading error towards the goal (per π rad)
    w_progress: float = 1.0  # weight of the progress towards the goal (per v_max·T m)
    w_clearance: float = 0.5  # weight of the rollout clearance (per clearance_cap_m)
    w_speed: float = 0.2  # weight of the forward speed (per v_max)
    clearance_cap_m: float = 1.0  # clearance beyond the margin that still earns reward, m
    v_min_mps: float = 0.0  # slowest forward speed sampled, m/s (0: no reversing)
    goal_tolerance_m: float = 0.15  # stop this close to the goal (half the env's 0.3 m radius), m
    voxel_m: float = 0.05  # online map keeps one scan point per voxel of this size, m
    localize: str = "scan"  # "scan": correct the fused pose by scan-to-map matching; "none"
    unknown_is_obstacle: bool = True  # prior map: never-observed cells count as obstacles
    unknown_margin_m: float = 8.0  # the unknown grid covers start and goal plus this border, m
    unknown_clearance_m: float = 0.1  # the centre keeps this from unknown cells (+ margin), m

    def __post_init__(self) -> None:
        positive: tuple[str, ...] = ("horizon_s", "rollout_dt_s", "window_periods")
        positive += ("clearance_cap_m", "unknown_margin_m")
        nonneg: tuple[str, ...] = ("safety_margin_m", "w_heading", "w_progress", "w_clearance")
        nonneg += ("w_speed", "unknown_clearance_m")
        _check("DWAParams", self, positive + ("goal_tolerance_m",), nonneg + ("voxel_m",))
        for name in ("n_v", "n_omega"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 2):
                raise BaselineError(f"DWAParams.{name}={value!r} must be an integer ≥ 2")
        if not math.isfinite(self.v_min_mps):
            raise BaselineError(f"DWAParams.v_min_mps={self.v_min_mps!r} must be finite")
        if self.rollout_dt_s > self.horizon_s:
            raise BaselineError("DWAParams.rollout_dt_s must not exceed horizon_s")


def vehicle_params(context: PolicyContext) -> DiffDriveParams:
    """The env's :class:`DiffDriveParams` with the context's speed, track and turn limits."""
    base = DiffDriveParams()
    return DiffDriveParams(
        track_m=context.track_m,
        max_wheel_speed_mps=context.v_max_mps,
        max_yaw_rate_rps=context.omega_max_rps,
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
    ``resolution_m``: one vectorised ``occupancy_state`` query of every cell centre, then an
    exact Euclidean distance transform, less half a cell diagonal (a lower bound on the
    distance to the unknown cell's area). Outside the box everything counts as unknown (0 m).
    """

    def __init__(
        self, prior: Any, lo_ne: FloatArray, hi_ne: FloatArray, resolution_m: float, z: float
    ) -> None:
        res = resolution_m
        self.origin = np.floor(np.asarray(lo_ne, dtype=np.float64) / res) * res
        self.resolution_m = res
        shape = tuple(int(x) for x in np.ceil((np.asarray(hi_ne) - self.origin) / res))
        centres = self.origin + (np.moveaxis(np.indices(shape), 0, -1) + 0.5) * res
        unknown = prior_state(prior, centres, z) == Occupancy.UNKNOWN
        self.unknown_fraction = float(unknown.mean()) if unknown.size else 0.0
        if unknown.any():
            edt = distance_transform_edt(~unknown, sampling=res) - 0.5 * res * math.sqrt(2.0)
            self.distance = np.maximum(edt, 0.0)
        else:
            self.distance = np.full(shape, np.inf)

    def lookup(self, points_ne: npt.ArrayLike) -> FloatArray:
        """(..., 2) N-E m → (...,) distance to the nearest unknown cell (0 outside the box), m."""
        q = np.asarray(points_ne, dtype=np.float64)
        ij = np.floor((q - self.origin) / self.resolution_m).astype(np.int64)
        h, w = self.distance.shape
        inside = (ij[..., 0] >= 0) & (ij[..., 0] < h) & (ij[..., 1] >= 0) & (ij[..., 1] < w)
        vals = self.distance[np.clip(ij[..., 0], 0, h - 1), np.clip(ij[..., 1], 0, w - 1)]
        return np.where(inside, vals, 0.0)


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
        unknown_is_obstacle: with a prior map that knows what was never observed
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
        unknown_is_obstacle: bool = False,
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
            unknown_is_obstacle and self.prior is not None and knows_unknown(self.prior)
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

    params: Any

    def _start_episode(self, context: PolicyContext | None) -> None:
        self.context = context if context is not None else PolicyContext()
        self.vehicle = vehicle_params(self.context)
        online = self.context.map_access == "online"
        self.obstacles = ObstacleField(
            self.context,
            remember=online,
            voxel_m=self.params.voxel_m,
            unknown_is_obstacle=getattr(self.params, "unknown_is_obstacle", False),
            unknown_margin_m=getattr(
                self.params, "unknown_margin_m", getattr(self.params, "grid_margin_m", 8.0)
            ),
            unknown_clearance_m=getattr(self.params, "unknown_clearance_m", 0.1),
        )
        self.localizer: Any = None
        if getattr(self.params, "localize", "none") == "scan":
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


class DWAPolicy(ObstacleFieldPolicy):
    """The Dynamic Window Approach behind the :class:`Policy` protocol.

    Args:
        params: DWA settings (defaults when None); limits come from the context.
    """

    def __init__(self, params: DWAParams | None = None) -> None:
        self.params = params if params is not None else DWAParams()
        self.reset()

    def reset(self, seed: int | None = None, *, context: PolicyContext | None = None) -> None:
        """Start an episode. DWA is deterministic: ``seed`` is accepted and unused."""
        self._start_episode(context)
        n_t = round(self.params.horizon_s / self.params.rollout_dt_s)
        self._t = np.arange(1, n_t + 1, dtype=np.float64) * self.params.rollout_dt_s
        self._best = np.empty((0, 3))

    def act(self, observation: Observation) -> npt.NDArray[np.float32]:
        """One control period: observation → float32 (2,) wheel speeds / v_max in [−1, 1]."""
        step = self._begin_step(observation)
        if step is None:
            return np.zeros(2, dtype=np.float32)
        pose, goal = step
        wheels = self._choose(pose, goal, _wheels_now(observation, self.vehicle))
        return (np.clip(wheels / self.context.v_max_mps, -1.0, 1.0)).astype(np.float32)

    def overlay(self) -> Overlay:
        """The chosen rollout (planned) and the poses seen (travelled), NED m."""
        return Overlay(self._best.copy(), np.empty((0, 3)), self._travelled_ned(), self.status)

    # ---------------------------------------------------------------- steps
    def window(self, wheels_now: FloatArray) -> FloatArray:
        """(K, 2) sampled wheel speeds [V_l, V_r] m/s of the dynamic window, feasible."""
        p, veh = self.params, self.vehicle
        v0, w0 = 0.5 * (wheels_now[0] + wheels_now[1]), (wheels_now[0] - wheels_now[1])
        w0 /= veh.effective_track_m
        reach = veh.max_wheel_accel_mps2 * self.context.control_period_s * p.window_periods
        v_lo = max(p.v_min_mps, v0 - reach)
        v_hi = max(v_lo, min(veh.max_speed_mps, v0 + reach))
        w_reach = 2.0 * reach / veh.effective_track_m
        w_lim = veh.max_yaw_rate_rps
        w_lo, w_hi = max(-w_lim, w0 - w_reach), min(w_lim, w0 + w_reach)
        v, w = np.meshgrid(np.linspace(v_lo, v_hi, p.n_v), np.linspace(w_lo, w_hi, p.n_omega))
        cmd = wheel_speeds_from_twist(v.ravel(), w.ravel(), veh)
        # project onto the feasible set (speed and turn-rate limits), as the env does
        return apply_wheel_limits(cmd, cmd, 1.0, veh)

    def rollouts(self, pose: FloatArray, wheels: FloatArray) -> FloatArray:
        """(K, T, 3) poses along each candidate's arc at the horizon sample times."""
        return diff_drive_step(
            pose[None, None, :], wheels[:, 0:1], wheels[:, 1:2], self._t[None, :], self.vehicle
        )

    def _choose(self, pose: FloatArray, goal: FloatArray, wheels_now: FloatArray) -> FloatArray:
        cand = self.window(wheels_now)
        traj = self.rollouts(pose, cand)
        r, margin = self.context.footprint_radius_m, self.params.safety_margin_m
        # clearance beyond margin + cap changes neither admissibility nor cost: cap the queries
        upper = r + margin + self.params.clearance_cap_m
        c_min = self.obstacles.distance(traj[..., :2], upper).min(axis=1) - r
        c0 = float(self.obstacles.distance(pose[None, :2], upper)[0]) - r
        ok = c_min > margin if c0 > margin else c_min >= c0 - 1e-3
        if not ok.any():
            self.status = "turn"
            self._best = np.empty((0, 3))
            return self._turn_towards(pose, goal)
        cost = self.costs(pose, goal, cand, traj, c_min - margin)
        cost[~ok] = np.inf
        k = int(np.argmin(cost))
        self.status = "ok"
        z = np.full((traj.shape[1], 1), self.context.z_ned_m)
        self._best = np.hstack([traj[k, :, :2], z])
        return np.asarray(cand[k], dtype=np.float64)

    def costs(
        self,
        pose: FloatArray,
        goal: FloatArray,
        wheels: FloatArray,
        traj: FloatArray,
        clearance: FloatArray,
    ) -> FloatArray:
        """(K,) cost J of each rollout (see the module docstring); lower is better."""
        p, vmax = self.params, self.vehicle.max_speed_mps
        end = traj[:, -1, :]
        to_goal = goal[None, :] - end[:, :2]
        heading_err = np.abs(wrap_angle(np.arctan2(to_goal[:, 1], to_goal[:, 0]) - end[:, 2]))
        d0 = float(np.hypot(*(goal - pose[:2])))
        progress = (d0 - np.hypot(to_goal[:, 0], to_goal[:, 1])) / (vmax * p.horizon_s)
        c = np.minimum(np.maximum(clearance, 0.0), p.clearance_cap_m) / p.clearance_cap_m
        v = 0.5 * (wheels[:, 0] + wheels[:, 1]) / vmax
        return np.asarray(
            p.w_heading * heading_err / np.pi
            - p.w_progress * progress
            - p.w_clearance * c
            - p.w_speed * v
        )

    def _turn_towards(self, pose: FloatArray, goal: FloatArray) -> FloatArray:
        """Turn on the spot (half the turn-rate limit) towards the goal's bearing."""
        bearing = math.atan2(goal[1] - pose[1], goal[0] - pose[0])
        sign = 1.0 if float(wrap_angle(bearing - pose[2])) >= 0.0 else -1.0
        return wheel_speeds_from_twist(
            0.0, sign * 0.5 * self.vehicle.max_yaw_rate_rps, self.vehicle
        )


def _pose(observation: Observation) -> FloatArray:
    """(3,) finite fused pose N m, E m, yaw rad from the observation."""
    if "pose" not in observation or "goal" not in observation:
        raise BaselineError(f"observation needs 'pose' and 'goal', has {list(observation)}")
    pose = np.asarray(observation["pose"], dtype=np.float64).reshape(-1)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise BaselineError(f"observation pose {pose.tolist()} is not a finite (3,) N, E, yaw")
    return pose


def _wheels_now(observation: Observation, vehicle: DiffDriveParams) -> FloatArray:
    """(2,) current wheel speeds m/s from the fused (v, ω), projected into the limits."""
    vel = np.asarray(observation.get("velocity", (0.0, 0.0)), dtype=np.float64).reshape(-1)
    if vel.shape != (2,) or not np.all(np.isfinite(vel)):
        vel = np.zeros(2)
    wheels = wheel_speeds_from_twist(vel[0], vel[1], vehicle)
    return apply_wheel_limits(wheels, wheels, 1.0, vehicle)
