"""Grid A* global path + regulated pure pursuit (Macenski et al. 2023), behind ``Policy``.

Global layer: the one global planner of the map-based policies
(:mod:`~corobot_env.baselines.global_plan`, shared with guided RHC and MPPI): the policy's map
under the shared traversability rule (:mod:`corobot_env.terrain.traversable`: centres
footprint + d_s from the surface and ``unknown_clearance_m`` from never-observed space, with
``unknown_blocked``) on a grid over start and goal that grows until they connect, so it
covers the whole scenario; the points of the scans the policy has seen are obstacles on top
(:func:`~corobot_env.terrain.traversable.with_points`). Dijkstra from the goal over it with a
costmap inflation gives the cheapest path from the robot (the 8-connected optimum A* would
find); a line-of-sight shortcut pass (as Theta* would) removes grid zig-zags without lowering
the path's clearance. Replan: when the rest of the path is blocked in the current field or the
arc ahead is, and every ``replan_period_s`` when mapping online; never more often than that,
and with a doubling back-off after a search that found no path (the straight line to the goal
is followed meanwhile). :func:`astar` (the grid A* this policy used before the shared planner)
stays as a reference the tests compare Dijkstra against.

Local layer: regulated pure pursuit (Macenski, Singh, Martín & Ginés 2023, Autonomous Robots
47: "Regulated Pure Pursuit for Robot Path Tracking"): a lookahead point ``L = clip(v·t_L,
L_min, L_max)`` ahead on the path, curvature ``κ = 2y/L²`` (y to the right, so κ > 0 turns
right, clockwise, as ω does), speed regulated by curvature (``R < r_min``), proximity to
obstacles and the distance left; rotate on the spot first when the lookahead point is more than
``rotate_deg`` off the heading; stop when the arc of the next ``collision_horizon_s`` would touch
an obstacle.

>>> cost = np.ones((5, 7)); cost[1:5, 3] = np.inf          # a wall with a gap at row 0
>>> path = astar(cost, (4, 0), (4, 6))
>>> path[0].tolist(), path[-1].tolist(), int(path[:, 0].min())   # over the wall's gap, row 0
([4, 0], [4, 6], 0)
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.ndimage import distance_transform_edt

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.global_plan import GlobalParams, GlobalPlanner
from corobot_env.baselines.obstacles import (
    ObstacleField,
    ObstacleFieldParams,
    ObstacleFieldPolicy,
    _check,
    grid_lookup,
)
from corobot_env.baselines.policy import Observation, Overlay, PolicyContext
from corobot_env.core.margins import SAFETY_DISTANCE_M
from corobot_env.envs.kinematics import apply_wheel_limits, diff_drive_step, wheel_speeds_from_twist
from corobot_env.terrain.traversable import TraversableGrid, with_points

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
_SQRT2 = math.sqrt(2.0)
_MOVES = [(-1, -1, _SQRT2), (-1, 0, 1.0), (-1, 1, _SQRT2), (0, -1, 1.0), (0, 1, 1.0)]
_MOVES += [(1, -1, _SQRT2), (1, 0, 1.0), (1, 1, _SQRT2)]


@dataclass(frozen=True)
class AStarPPParams(ObstacleFieldParams):
    """Global grid and regulated pure pursuit settings (SI units; tuned, docs/benchmarks.md)."""

    resolution_m: float = 0.1  # global grid cell, m
    grid_margin_m: float = 8.0  # the grid covers start and goal plus this border, m
    safety_margin_m: float = 0.1  # hard clearance beyond the footprint radius, m
    soft_clearance_m: float = 0.5  # beyond the hard limit, cost rises within this distance, m
    w_near: float = 6.0  # extra cost per cell at the hard limit (× (1 − c/soft)²)
    w_inscribed: float = 60.0  # extra cost per cell between the footprint and the hard limit
    replan_period_s: float = 1.0  # replans at most this often (online: this often), s
    lookahead_time_s: float = 1.5  # t_L: lookahead distance per speed, s
    lookahead_min_m: float = 0.4  # L_min, m
    lookahead_max_m: float = 0.9  # L_max, m
    v_desired_mps: float = 0.33  # cruise speed (capped at the context's v_max), m/s
    r_min_m: float = 0.6  # curvature regulation: slow down on arcs tighter than this, m
    proximity_m: float = 0.4  # proximity regulation: slow down with less clearance, m
    v_min_mps: float = 0.06  # regulated speed never drops below this while tracking, m/s
    approach_m: float = 0.6  # slow down over the last this many metres of the path, m
    rotate_deg: float = 50.0  # rotate on the spot first when the lookahead is this far off, deg
    collision_horizon_s: float = 1.0  # the arc checked for collisions ahead, s

    def __post_init__(self) -> None:
        positive = (
            *("resolution_m", "grid_margin_m", "replan_period_s", "lookahead_time_s"),
            *("lookahead_min_m", "lookahead_max_m", "v_desired_mps", "r_min_m"),
            *("approach_m", "rotate_deg", "collision_horizon_s", "goal_tolerance_m"),
        )
        nonneg = (
            *("safety_margin_m", "soft_clearance_m", "w_near", "w_inscribed"),
            *("proximity_m", "v_min_mps", "voxel_m", "unknown_clearance_m"),
        )
        _check("AStarPPParams", self, positive, nonneg)
        if self.lookahead_min_m > self.lookahead_max_m:
            raise BaselineError("AStarPPParams.lookahead_min_m must not exceed lookahead_max_m")

    @property
    def unknown_border_m(self) -> float:
        """Border of the unknown grid around start and goal, m: ``grid_margin_m``."""
        return self.grid_margin_m


def astar(cost: FloatArray, start: tuple[int, int], goal: tuple[int, int]) -> IntArray | None:
    """8-connected A* on a cell-cost grid; (K, 2) cells start → goal, or None when cut off.

    Args:
        cost: (H, W) cost per cell length of each cell (≥ 1; inf = lethal). A step costs its
            length (1 or √2 cells) times the mean of the two cells' costs, as in
            ``skimage.graph.MCP_Geometric``.
        start: (i, j) start cell (a lethal start counts as cost 1, so the robot can leave it).
        goal: (i, j) goal cell.
    """
    h, w = cost.shape
    if not (0 <= goal[0] < h and 0 <= goal[1] < w and np.isfinite(cost[goal])):
        return None
    g = np.full(h * w, np.inf)
    parent = np.full(h * w, -1, dtype=np.int64)
    closed = np.zeros(h * w, dtype=bool)
    flat = np.array(cost, dtype=np.float64).ravel()
    s, t = start[0] * w + start[1], goal[0] * w + goal[1]
    if not np.isfinite(flat[s]):
        flat[s] = 1.0
    g[s] = 0.0
    heap = [(0.0, s)]
    gi, gj = goal
    while heap:
        _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        if u == t:
            break
        closed[u] = True
        ui, uj = divmod(u, w)
        for di, dj, step in _MOVES:
            vi, vj = ui + di, uj + dj
            if not (0 <= vi < h and 0 <= vj < w):
                continue
            v = vi * w + vj
            nd = g[u] + step * 0.5 * (flat[u] + flat[v])
            if nd < g[v]:
                g[v], parent[v] = nd, u
                a, b = abs(vi - gi), abs(vj - gj)
                heapq.heappush(heap, (nd + max(a, b) + (_SQRT2 - 1.0) * min(a, b), v))
    if not np.isfinite(g[t]):
        return None
    cells = [t]
    while cells[-1] != s:
        cells.append(int(parent[cells[-1]]))
    return np.array([divmod(c, w) for c in reversed(cells)], dtype=np.int64)


@dataclass(frozen=True, eq=False)
class ClearanceGrid:
    """Clearance (m) at cell centres of an N-E box: ``origin`` is cell [0, 0]'s SW corner."""

    origin: FloatArray
    resolution_m: float
    clearance: FloatArray

    def cell(self, ne: npt.ArrayLike) -> tuple[int, int]:
        """(2,) N-E m → the (i, j) cell holding it, clipped into the grid."""
        ij = np.floor((np.asarray(ne, dtype=np.float64) - self.origin) / self.resolution_m)
        h, w = self.clearance.shape
        return int(np.clip(ij[0], 0, h - 1)), int(np.clip(ij[1], 0, w - 1))

    def centres(self, cells: IntArray) -> FloatArray:
        """(K, 2) cells → (K, 2) N-E centres, m."""
        return self.origin + (np.asarray(cells, dtype=np.float64) + 0.5) * self.resolution_m

    def lookup(self, ne: npt.ArrayLike) -> FloatArray:
        """(..., 2) N-E m → clearance of the holding cell (0 outside the grid), m."""
        return grid_lookup(self.clearance, self.origin, self.resolution_m, ne)


def clearance_grid(
    field: ObstacleField, lo_ne: FloatArray, hi_ne: FloatArray, res: float
) -> ClearanceGrid:
    """Clearance grid over [lo, hi] (N-E m): prior map queries, and an EDT of sensed points."""
    origin = np.floor(lo_ne / res) * res
    shape = tuple(int(x) for x in np.ceil((hi_ne - origin) / res))
    centres = origin + (np.moveaxis(np.indices(shape), 0, -1) + 0.5) * res
    clear = np.full(shape, np.inf)
    if field.prior is not None:
        clear = np.asarray(field.distance_prior(centres), dtype=np.float64)
    pts = field.sensed.points if len(field.sensed) else np.empty((0, 2))
    ij = np.floor((pts[:, :2] - origin) / res).astype(np.int64)
    ij = ij[(ij[:, 0] >= 0) & (ij[:, 0] < shape[0]) & (ij[:, 1] >= 0) & (ij[:, 1] < shape[1])]
    if ij.shape[0]:
        occ = np.zeros(shape, dtype=bool)
        occ[ij[:, 0], ij[:, 1]] = True
        # centre-to-centre distance, less half a cell: a lower bound on the distance to a point
        edt = distance_transform_edt(~occ, sampling=res) - 0.5 * res * _SQRT2
        clear = np.minimum(clear, np.maximum(edt, 0.0))
    return ClearanceGrid(origin, res, clear)


def p_unknown(params: AStarPPParams) -> bool:
    """True when never-observed space of the prior counts (``unknown_blocked``)."""
    return bool(params.unknown_blocked)


class _NoUnknown:
    """A map (or none) read with everything observed: its distance only (inf without a map)."""

    occupancy_informative = False

    def __init__(self, inner: object | None) -> None:
        self.inner = inner

    def distance_2d(self, ne: FloatArray) -> FloatArray:
        if self.inner is None:
            return np.full(ne.shape[:-1], np.inf)
        from corobot_env.terrain.traversable import map_distance

        return map_distance(self.inner, ne)


def shortcut(path: FloatArray, grid: ClearanceGrid, floor_m: float, sample_m: float) -> FloatArray:
    """Greedy line-of-sight pruning of a polyline (N-E m) that never lowers its clearance.

    From each kept vertex, jump to the farthest later vertex whose straight segment keeps the
    smaller of ``floor_m`` and the least clearance of the path section it replaces.
    """
    if path.shape[0] <= 2:
        return path
    on_path = grid.lookup(path)
    keep, i, n = [0], 0, path.shape[0]
    while i < n - 1:
        js = np.arange(i + 1, n)
        seg_len = np.hypot(*(path[js] - path[i]).T)
        k = max(2, math.ceil(float(seg_len.max()) / sample_m) + 1)
        t = np.linspace(0.0, 1.0, k)
        pts = path[i] + t[None, :, None] * (path[js] - path[i])[:, None, :]
        seg_clear = grid.lookup(pts).min(axis=1)
        need = np.minimum(floor_m, np.minimum.accumulate(on_path[i + 1 :]))
        good = np.flatnonzero(seg_clear >= need - 1e-9)
        i = int(js[good[-1]]) if good.size else i + 1
        keep.append(i)
    return path[keep]


def densify(path: FloatArray, step_m: float) -> FloatArray:
    """Points at most ``step_m`` apart along a polyline (N-E m), ends kept."""
    out = [path[:1]]
    for a, b in itertools.pairwise(path):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / step_m))
        out.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.concatenate(out)


class AStarPPPolicy(ObstacleFieldPolicy):
    """Grid A* + regulated pure pursuit (see the module docstring).

    Args:
        params: settings (defaults when None); limits come from the context.
    """

    params: AStarPPParams

    def __init__(self, params: AStarPPParams | None = None) -> None:
        self.params = params if params is not None else AStarPPParams()
        self.reset()

    def reset(self, seed: int | None = None, *, context: PolicyContext | None = None) -> None:
        """Start an episode. Deterministic: ``seed`` is accepted and unused."""
        self._start_episode(context)
        self.path = np.empty((0, 2))
        self.grid: ClearanceGrid | None = None
        self._base: TraversableGrid | None = None  # the map under the rule, before the scans
        self.global_planner = GlobalPlanner(
            GlobalParams(
                resolution_m=self.params.resolution_m,
                box_margin_m=self.params.grid_margin_m,
                unknown_clearance_m=self.params.unknown_clearance_m,
                soft_clearance_m=self.params.soft_clearance_m,
            )
        )
        self._index, self._since_plan_s = 0, 0.0
        self._retry_s, self._want_plan = self.params.replan_period_s, False
        self.plan_ms: list[float] = []

    def act(self, observation: Observation) -> npt.NDArray[np.float32]:
        """One control period: observation → float32 (2,) wheel speeds / v_max in [−1, 1]."""
        step = self._begin_step(observation)
        if step is None:
            return np.zeros(2, dtype=np.float32)
        pose, goal = step
        self._since_plan_s += self.context.control_period_s
        if self._needs_plan(pose):
            self._plan(pose, goal)
        v, omega = self._track(pose, goal)
        if v > 0.0 and self._arc_collides(pose, v, omega):
            self.status, v = "blocked", 0.0
            self._want_plan = True  # replan (when allowed) with what the scan shows
        wheels = wheel_speeds_from_twist(v, omega, self.vehicle)
        wheels = apply_wheel_limits(wheels, wheels, 1.0, self.vehicle)
        return np.clip(wheels / self.context.v_max_mps, -1.0, 1.0).astype(np.float32)

    def overlay(self) -> Overlay:
        """The global path (planned) and the poses seen (travelled), NED m."""
        z = self.context.z_ned_m
        planned = np.column_stack([self.path, np.full(len(self.path), z)])
        return Overlay(planned, np.empty((0, 3)), self._travelled_ned(), self.status)

    # ---------------------------------------------------------------- global layer
    def _needs_plan(self, pose: FloatArray) -> bool:
        """First plan; then, at most every ``_retry_s``: periodic (online), blocked path."""
        if self.path.shape[0] == 0:
            return True
        if self._since_plan_s < self._retry_s:
            return False
        if self.context.map_access == "online" or self._want_plan:
            return True
        rest = self.path[self._index :: 3]
        return bool(rest.size and (self.obstacles.distance(rest) < self._hard_m).any())

    @property
    def _hard_m(self) -> float:
        return self.context.footprint_radius_m + self.context.margin_m(self.params.safety_margin_m)

    def _plan(self, pose: FloatArray, goal: FloatArray) -> None:
        t0 = time.perf_counter()
        p = self.params
        margin = self.context.footprint_radius_m + self.context.margin_m(SAFETY_DISTANCE_M)
        if self._base is None or self.context.map_access == "online":
            base = self.global_planner.field(
                self._rule_map(), pose[:2], goal, margin_m=margin, z_ned_m=self.context.z_ned_m
            )
            self._base = base.grid
        sensed = self.obstacles.sensed.points if len(self.obstacles.sensed) else np.empty((0, 2))
        grid = with_points(self._base, sensed[:, :2])
        field = self.global_planner.field_on(grid, goal)
        # the shortcut pass and the tracker read clearance; unknown space has none (the rule)
        unknown = ~(grid.known & (grid.unknown_m >= grid.rule.unknown_clearance_m))
        clear = np.where(unknown, 0.0, grid.clearance_m.astype(np.float64))
        self.grid = ClearanceGrid(grid.origin_ne, grid.resolution_m, clear)
        start = pose[:2] if field.reachable(pose[:2]) else field.nearest_reachable(pose[:2])
        cells = field.path(start) if start is not None else np.empty((0, 2))
        if cells.shape[0] == 0:  # follow the straight line; back off before trying again
            self.status, path = "no_path", np.vstack([pose[:2], goal])
            self._retry_s = min(2.0 * self._retry_s, 8.0 * p.replan_period_s)
        else:
            self.status, self._retry_s = "ok", p.replan_period_s
            coarse = np.vstack([pose[:2], cells[1:-1], goal])
            floor = self._hard_m + p.soft_clearance_m
            path = shortcut(coarse, self.grid, floor, 0.5 * p.resolution_m)
        self.path, self._index, self._since_plan_s = densify(path, 0.05), 0, 0.0
        self._want_plan = False
        self.plan_ms.append(1e3 * (time.perf_counter() - t0))

    def _rule_map(self) -> object:
        """The map the rule reads: the prior (when the suite gives one), else no obstacles.

        Online, the scans kept are the obstacles (added by :func:`with_points`); with
        ``unknown_blocked`` off the prior's never-observed space is free.
        """
        prior = self.obstacles.prior
        if prior is not None and p_unknown(self.params):
            return prior
        return _NoUnknown(prior)

    def _cost(self, clearance: FloatArray) -> FloatArray:
        """Cell costs (≥ 1, inf lethal) from clearance (m), a costmap-style inflation."""
        p, r = self.params, self.context.footprint_radius_m
        soft = np.clip((clearance - self._hard_m) / max(p.soft_clearance_m, 1e-9), 0.0, 1.0)
        cost = 1.0 + p.w_near * (1.0 - soft) ** 2
        cost = np.where(clearance < self._hard_m, 1.0 + p.w_inscribed, cost)
        return np.where(clearance < r, np.inf, cost)

    # ---------------------------------------------------------------- local layer
    def _track(self, pose: FloatArray, goal: FloatArray) -> tuple[float, float]:
        """Regulated pure pursuit: (v m/s, ω rad/s clockwise) towards the lookahead point."""
        p, veh = self.params, self.vehicle
        ahead = self.path[self._index : self._index + 200]
        self._index += int(np.argmin(np.hypot(*(ahead - pose[:2]).T)))
        v_top = min(self.context.cruise_mps(p.v_desired_mps), veh.max_speed_mps)
        look = float(np.clip(v_top * p.lookahead_time_s, p.lookahead_min_m, p.lookahead_max_m))
        rest = self.path[self._index :]
        dist = np.hypot(*(rest - pose[:2]).T)
        beyond = np.flatnonzero(dist >= look)
        carrot = rest[beyond[0]] if beyond.size else rest[-1]
        d = carrot - pose[:2]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        x, y = c * d[0] + s * d[1], -s * d[0] + c * d[1]
        if abs(math.atan2(y, x)) > math.radians(p.rotate_deg):
            return 0.0, math.copysign(0.6 * veh.max_yaw_rate_rps, y)
        l2 = max(x * x + y * y, 1e-6)
        kappa = 2.0 * y / l2
        v = v_top
        if abs(kappa) > 1.0 / p.r_min_m:
            v *= 1.0 / (p.r_min_m * abs(kappa))
        clear = float(self.obstacles.distance(pose[None, :2])[0]) - self.context.footprint_radius_m
        if p.proximity_m > 0 and clear < p.proximity_m:
            v *= max(clear, 0.0) / p.proximity_m
        left = float(np.hypot(*np.diff(rest, axis=0).T).sum()) + float(dist[0])
        v = min(v, v_top * left / p.approach_m)
        v = max(v, p.v_min_mps)
        omega = v * kappa
        if abs(omega) > veh.max_yaw_rate_rps:
            v *= veh.max_yaw_rate_rps / abs(omega)
            omega = math.copysign(veh.max_yaw_rate_rps, omega)
        return v, omega

    def _arc_collides(self, pose: FloatArray, v: float, omega: float) -> bool:
        """True when the footprint disc on the (v, ω) arc of the next horizon hits an obstacle."""
        t = np.arange(1, int(self.params.collision_horizon_s / 0.1) + 1) * 0.1
        wheels = wheel_speeds_from_twist(v, omega, self.vehicle)
        arc = diff_drive_step(pose[None, :], wheels[0], wheels[1], t, self.vehicle)
        here = float(self.obstacles.distance(pose[None, :2])[0])
        d = self.obstacles.distance(arc[:, :2])
        r = self.context.footprint_radius_m
        return bool(np.any((d < r) & (d < here)))
