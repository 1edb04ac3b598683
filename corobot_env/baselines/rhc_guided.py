"""The thesis RHC guided by a cost-to-go on the policy's map (registry name ``rhc``).

Everything of the thesis loop stays: the tree (Np, Nc, d, φh, Δφh), its point and segment
checks, the PI waypoint controller, the replan triggers (:class:`~.rhc_policy.RHCPolicy`). What
changes:

- **Leaf cost.** A path is ranked by the travel to the goal through the map,
  ``min_k((k+1)·d + ctg(P_k))`` (:func:`~.rhc_tree.guided_costs`), where ``ctg`` is the
  cost-to-go of the one global planner (:mod:`.global_plan`) on the policy's map under the
  shared traversability rule. The straight-line distance of the thesis sends the tree into any
  pocket that points at the goal; the cost-to-go knows the way round.
- **The same rule for the checks.** The tree's points and segments are checked against the
  map seen through the rule's grid (:class:`RuleView`): the surface at the thesis margin as
  before, and observed free space as the rule reads it (ray-carving gaps closed, a centre kept
  ``unknown_clearance_m`` from never-observed space), so the tree and the field agree on what
  is traversable.
- **Heading from the field.** When the field's way (``align_lookahead_m`` ahead) lies outside
  the tree's cone, the tree grows from that direction instead of the vehicle's heading: the PI
  controller turns on the spot to its first waypoint, where a tree grown from the heading
  would loop round (a start facing away from the way, a way that doubles back).
- **Fallback along the field.** When no tree path passes from the tree's heading (the thesis
  fallback would turn to the first other heading with a path, whichever way it leads), the
  next ``fallback_m`` of the field's descent path, as waypoints ``fallback_step_m`` apart (so
  the chords follow the path through a tight gap rather than cut its corners), go to the
  controller when they pass the same checks; only when they do not does the thesis fallback
  (turn, wait) run.
- **Progress.** The cost-to-go at the robot must fall by ``progress_m`` within
  ``progress_window_s``; if not, recovery: back off for ``backoff_s`` (when the space behind
  is clear), then plan with a cone widened to ``recovery_cone_deg`` for ``recovery_s``.
- **Online maps.** The field is rebuilt from the online map at most every
  ``GlobalParams.rebuild_period_s`` (and when the plan is blocked), over the same box.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.controller import PIParams
from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.global_plan import CostToGo, GlobalParams, GlobalPlanner
from corobot_env.baselines.maps import Occupancy, planar_view
from corobot_env.baselines.policy import Observation, PolicyContext
from corobot_env.baselines.rhc import PlanStatus, RHCPlanner
from corobot_env.baselines.rhc_params import RHCParams
from corobot_env.baselines.rhc_policy import RHCPolicy, RHCPolicyParams
from corobot_env.core.rotations import wrap_angle
from corobot_env.terrain.traversable import TraversableGrid

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class GuidedParams:
    """Guidance, fallback and recovery settings (SI units)."""

    global_plan: GlobalParams = dataclasses.field(default_factory=GlobalParams)
    fallback_m: float = 2.0  # field path handed to the controller when the tree finds none, m
    fallback_step_m: float = 0.2  # … as waypoints this far apart along it, m
    progress_window_s: float = 8.0  # the cost-to-go at the robot must fall within this, s
    progress_m: float = 0.3  # … by at least this, m
    backoff_s: float = 1.0  # recovery: reverse this long first (when clear behind), s
    backoff_speed: float = 0.3  # reverse wheel speed, fraction of v_max
    recovery_s: float = 6.0  # recovery: the widened cone is used this long, s
    recovery_cone_deg: float = 180.0  # the widened cone, deg
    # the field's way this far ahead sets the tree's heading when it lies outside the cone, m
    align_lookahead_m: float = 1.0

    def __post_init__(self) -> None:
        names = ["fallback_m", "fallback_step_m", "progress_window_s", "progress_m"]
        names += ["recovery_s", "align_lookahead_m"]
        for name in names:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise BaselineError(f"GuidedParams.{name}={value!r} must be a finite number > 0")
        if not (0.0 <= self.backoff_speed <= 1.0 and self.backoff_s >= 0.0):
            raise BaselineError("GuidedParams: backoff_speed in [0, 1] and backoff_s ≥ 0")
        if not (0.0 < self.recovery_cone_deg <= 360.0):
            raise BaselineError(
                f"GuidedParams.recovery_cone_deg={self.recovery_cone_deg} ∉ (0, 360]"
            )


class RuleView:
    """A planar map seen through the traversability rule's grid (N-E queries, ``*_2d``).

    Distances and segment tests are the map's own; a point counts as observed free only where
    the grid's cell is known and ``unknown_clearance_m`` from unknown space (off the grid: the
    map's own state).
    """

    def __init__(self, clearance_map: Any, grid: TraversableGrid) -> None:
        self.map = planar_view(clearance_map)
        self.grid = grid
        self.occupancy_informative = True
        ok = grid.known & (grid.unknown_m >= grid.rule.unknown_clearance_m)
        self._ok = ok

    def _ne(self, points: npt.ArrayLike) -> F64:
        return np.asarray(points, dtype=np.float64)[..., :2]

    def _3d(self, ne: F64) -> F64:
        return np.concatenate([ne, np.zeros(ne.shape[:-1] + (1,))], axis=-1)

    def distance(self, points: npt.ArrayLike) -> F64:
        """(..., 3) NED → (...,) the map's distance, m."""
        return np.asarray(self.map.distance(points), dtype=np.float64)

    def is_free(self, points: npt.ArrayLike, margin: float) -> npt.NDArray[np.bool_]:
        """(..., 3) NED → (...,) the map's test at ``margin`` m."""
        return np.asarray(self.map.is_free(points, margin), dtype=bool)

    def segment_is_free(
        self, a: npt.ArrayLike, b: npt.ArrayLike, margin: float
    ) -> npt.NDArray[np.bool_]:
        """(..., 3) NED segment ends → (...,) the map's segment test."""
        return np.asarray(self.map.segment_is_free(a, b, margin), dtype=bool)

    def occupancy_state(self, points: npt.ArrayLike) -> npt.NDArray[np.int8]:
        """(..., 3) NED → (...,) OCCUPIED where the map says so, else the rule's FREE/UNKNOWN."""
        ne = self._ne(points)
        own = np.asarray(self.map.occupancy_state(points), dtype=np.int8)
        ij = self.grid.cell(ne)
        inside = self.grid.inside(ij)
        h, w = self.grid.shape
        ok = self._ok[np.clip(ij[..., 0], 0, h - 1), np.clip(ij[..., 1], 0, w - 1)]
        rule = np.where(ok, Occupancy.FREE, Occupancy.UNKNOWN).astype(np.int8)
        state = np.where(inside, rule, own)
        return np.where(own == Occupancy.OCCUPIED, own, state).astype(np.int8)

    def insert(self, cloud: Any) -> Any:
        """Forwarded to the map."""
        return self.map.insert(cloud)


class GuidedRHCPolicy(RHCPolicy):
    """The thesis RHC with a cost-to-go leaf cost, rule-checked tree and recovery.

    Args:
        params: tree settings (thesis defaults).
        controller: PI settings.
        settings: closed-loop settings of :class:`~.rhc_policy.RHCPolicy`.
        guided: guidance, fallback and recovery settings.
        online_map_factory: as :class:`~.rhc_policy.RHCPolicy`.
    """

    tuning_name = "rhc"

    def __init__(
        self,
        params: RHCParams | None = None,
        controller: PIParams | None = None,
        settings: RHCPolicyParams | None = None,
        guided: GuidedParams | None = None,
        *,
        online_map_factory: Any = None,
    ) -> None:
        self.guided = guided if guided is not None else GuidedParams()
        self.global_planner = GlobalPlanner(self.guided.global_plan)
        super().__init__(params, controller, settings, online_map_factory=online_map_factory)

    def _start_episode(self, ctx: PolicyContext) -> None:
        super()._start_episode(ctx)
        self.global_planner.reset()
        self.field: CostToGo | None = None
        self._view: RuleView | None = None
        self._progress: list[tuple[float, float]] = []
        self._clock_s = 0.0
        self._field_due = False
        self._backoff_left = 0
        self._recovery_until = -1.0
        self.recoveries = 0
        wide = dataclasses.replace(self.planner.params, cone_deg=self.guided.recovery_cone_deg)
        self._wide = RHCPlanner(wide)

    # ---------------------------------------------------------------- protocol
    def act(self, observation: Observation) -> npt.NDArray[np.float32]:
        """One control period (see the module docstring)."""
        self._clock_s += self.context.control_period_s
        self._field_due = self.global_planner.due(self.context.control_period_s)
        if self._backoff_left > 0:
            self._backoff_left -= 1
            self._localized(observation)
            s = -self.guided.backoff_speed
            return np.array([s, s], dtype=np.float32)
        action = super().act(observation)
        if self.field is not None and self.last_pose is not None and not self.at_goal:
            self._check_progress(self.last_pose)
        return action

    # ---------------------------------------------------------------- guidance
    def _plan_map(self) -> Any:
        return self._view if self._view is not None else self.map

    def _ensure_field(self, pos: F64, goal: F64) -> None:
        online = self.context.map_access == "online"
        due = online and self._field_due
        if self.field is None or due:
            margin = self.planner.params.margin_m()
            self.field = self.global_planner.field(
                self.map, pos[:2], goal[:2], margin_m=margin, z_ned_m=self.context.z_ned_m
            )
            self._view = RuleView(self.map, self.field.grid)

    def _replan(self, pos: F64, psi: float, goal: F64) -> None:
        self._ensure_field(pos, goal)
        assert self.field is not None
        ctg = self.field.lookup
        sigma = self.context.position_sigma_m
        recovering = self._clock_s < self._recovery_until
        planner = self._wide if recovering else self.planner
        plan = planner.plan(
            self._plan_map(),
            pos,
            self._tree_heading(pos, psi),
            goal,
            position_sigma_m=sigma,
            cost_to_go=ctg,
        )
        fallback = plan.status is PlanStatus.TURN or not plan.status.moves
        if fallback and plan.status is not PlanStatus.AT_GOAL:
            follow = self._field_waypoints(pos)
            if follow is not None:
                self._record(plan)
                self.controller.set_waypoints(follow, final=False)
                self._executed.append(np.column_stack([follow, np.full(len(follow), pos[2])]))
                return
        self._record(plan)
        self._follow(plan)

    def _tree_heading(self, pos: F64, psi: float) -> float:
        """The heading (rad) the tree grows from: ``psi``, or the field's way outside the cone.

        The PI controller turns on the spot towards a waypoint behind, so a tree grown from
        the heading would only loop round to the way the field already knows.
        """
        assert self.field is not None
        ahead = descend(self.field, pos[:2], self.guided.align_lookahead_m)
        if ahead is None:
            return psi
        d = ahead - pos[:2]
        way = math.atan2(d[1], d[0])
        half_cone = math.radians(0.5 * self.planner.params.cone_deg)
        return way if abs(float(wrap_angle(way - psi))) > half_cone else psi

    def _field_waypoints(self, pos: F64) -> F64 | None:
        """The next ``fallback_m`` of the field's path from ``pos`` (N-E m), if it is clear."""
        assert self.field is not None
        path = self.field.path(pos[:2])
        if path.shape[0] < 2:
            return None
        step = np.hypot(*np.diff(path, axis=0).T)
        along = np.concatenate([[0.0], np.cumsum(step)])
        g = self.guided
        want = np.arange(g.fallback_step_m, g.fallback_m + 1e-9, g.fallback_step_m)
        idx = np.searchsorted(along, want).clip(0, path.shape[0] - 1)
        pts = path[np.unique(idx)]
        pts3 = np.column_stack([pts, np.full(len(pts), pos[2])])
        sigma = self.context.position_sigma_m
        if not self.planner.is_clear(self._plan_map(), pos, pts3, position_sigma_m=sigma):
            return None
        return np.asarray(pts3)

    def _check_progress(self, pose: F64) -> None:
        assert self.field is not None
        here = float(self.field.lookup(pose[None, :2])[0])
        if not math.isfinite(here):
            return
        g = self.guided
        self._progress.append((self._clock_s, here))
        while self._progress and self._progress[0][0] < self._clock_s - g.progress_window_s:
            self._progress.pop(0)
        first_t, first = self._progress[0]
        if self._clock_s - first_t < 0.9 * g.progress_window_s:
            return
        if first - here >= g.progress_m or self._clock_s < self._recovery_until:
            return
        self.recoveries += 1
        self._progress.clear()
        self._recovery_until = self._clock_s + g.backoff_s + g.recovery_s
        if self._behind_clear(pose):
            self._backoff_left = round(g.backoff_s / self.context.control_period_s)
        self.controller.set_waypoints(np.empty((0, 2)))
        self.last_plan = None  # replan at once when the back-off ends

    def _behind_clear(self, pose: F64) -> bool:
        """True when the disc 0.3 m straight behind keeps the footprint radius from the map."""
        back = self.guided.backoff_s * self.guided.backoff_speed * self.context.v_max_mps
        c, s = math.cos(pose[2]), math.sin(pose[2])
        pts = np.array(
            [[pose[0] - t * c, pose[1] - t * s, self.context.z_ned_m] for t in (back, 0.5 * back)]
        )
        cmap = self._plan_map()
        clear = np.asarray(cmap.distance(pts), dtype=np.float64)
        return bool((clear > self.context.footprint_radius_m + 0.05).all())


_NEIGHBOURS = np.array([[-1, -1], [-1, 0], [-1, 1], [0, -1], [0, 1], [1, -1], [1, 0], [1, 1]])
_STEP = np.hypot(_NEIGHBOURS[:, 0], _NEIGHBOURS[:, 1]).astype(np.float64)


def descend(field: CostToGo, start_ne: npt.ArrayLike, distance_m: float) -> F64 | None:
    """The first cell centre (N-E m) ``distance_m`` from ``start_ne`` down the field, or None.

    Steepest descent over the 8 neighbours of the cost-to-go, the largest drop per metre (the
    way :meth:`CostToGo.path` traces, up to ties, without tracing it to the goal: a few cells
    per call). None when the start's cell
    is cut off, or the goal is nearer than ``distance_m``.
    """
    g, ctg = field.grid, field.ctg_m
    a = np.asarray(start_ne, dtype=np.float64)[:2]
    c = g.cell(a)
    if not (g.inside(c) and np.isfinite(ctg[c[0], c[1]])):
        return None
    h, w = g.shape
    for _ in range(4 * math.ceil(distance_m / g.resolution_m) + 4):
        nb = c + _NEIGHBOURS
        ok = (nb[:, 0] >= 0) & (nb[:, 0] < h) & (nb[:, 1] >= 0) & (nb[:, 1] < w)
        drop = (ctg[c[0], c[1]] - ctg[nb[ok, 0], nb[ok, 1]]) / _STEP[ok]  # −inf: cut off
        k = int(np.argmax(drop))
        if not drop[k] > 0.0:
            return None  # at the goal's cell: nothing ahead
        c = nb[ok][k]
        centre = g.centre(c)
        if float(np.hypot(*(centre - a))) >= distance_m:
            return np.asarray(centre, dtype=np.float64)
    return None
