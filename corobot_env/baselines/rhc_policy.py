"""The thesis closed loop as a :class:`~corobot_env.baselines.policy.Policy`: RHC + PI.

Each control period: correct the fused pose by matching the scan to the policy's own map
every ``localizer.every``-th period (:mod:`~corobot_env.baselines.localize`; ``localize=
"none"``: the fused pose as it is, as the thesis); (online mapping) register the scan into the
map at that pose; if
the controller has driven through the Nc executed points, or the rest of the plan is no
longer clear, or it is taking too long, replan from the fused pose; then one PI step. A
failed replan holds still (prior map) or turns on the spot to look (online map) for a few
periods before trying again. The policy sees only the observation and its context.

>>> policy = RHCPolicy()
>>> policy.reset()
>>> obs = {"scan": np.full(1081, 30.0, np.float32), "scan_valid": np.zeros(1081, np.float32),
...        "pose": np.zeros(3, np.float32), "velocity": np.zeros(2, np.float32),
...        "goal": np.array([5.0, 0.0], np.float32)}
>>> action = policy.act(obs)
>>> action.dtype.name, action.shape, policy.last_plan.status.value
('float32', (2,), 'ok')
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.controller import PIParams, WaypointController, command_to_action
from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.localize import LocalizeParams, Localizer
from corobot_env.baselines.maps import ClearanceMap, PointClearanceMap, add_points, scan_points_ned
from corobot_env.baselines.policy import Observation, Overlay, PolicyContext, goal_ned
from corobot_env.baselines.rhc import Plan, PlanStatus, RHCPlanner
from corobot_env.baselines.rhc_params import RHCParams
from corobot_env.core.rotations import wrap_angle
from corobot_env.terrain.online import ScanTerrain

_KEYS = ("scan", "scan_valid", "pose")


@dataclass(frozen=True)
class RHCPolicyParams:
    """Closed-loop settings around the planner and controller."""

    replan_timeout_s: float = 20.0  # replan when the executed points take longer than this, s
    wait_periods: int = 5  # control periods to hold / look after a failed replan
    look_speed: float = 0.3  # turn-to-look wheel speed, fraction of v_max (online map only)
    # online map: stop before turning on the spot to look (a turn commanded at speed keeps the
    # outer wheel driving the robot on towards what stopped the plan)
    brake_before_look: bool = False
    # online map: the speed towards the nearest mapped surface is capped so that it would
    # take at least this long to reach the footprint at that speed (0: off), s
    contact_time_s: float = 0.0
    voxel_m: float = 0.05  # online map keeps one scan point per voxel of this size, m
    check_blocked: bool = True  # replan as soon as the rest of the plan is no longer clear
    localize: Literal["scan", "none"] = "scan"  # correct the fused pose by scan-to-map matching
    localizer: LocalizeParams = field(default_factory=LocalizeParams)  # rate, gates, matcher
    # online, with localize="scan": which scans enter the map ("always": every period's, at
    # the corrected pose; "due": the matching periods' only; "accepted": only after an accepted
    # match, or after ``max_failed`` failed matches in a row, so new ground still gets mapped)
    insert: Literal["always", "due", "accepted"] = "accepted"
    max_failed: int = 2  # failed matches in a row after which "accepted" inserts anyway
    # online map: "points" (a planar PointClearanceMap of the scan returns, which knows no
    # free space) or "terrain" (the thesis's implicit terrain, ScanTerrain: each scan carved
    # along its rays by the terrain's incremental insert)
    online_map: Literal["points", "terrain"] = "points"
    terrain_cell_m: float = 0.1  # terrain online map: finest (carving) cell, m
    # terrain online map: surface offset from the returns, m. The planner keeps d_s + footprint
    # from the surface, i.e. + isolevel from the returns (as with the prior terrain); the
    # thesis goal's pocket leaves < 0.053 m for it (docs/demo.md), 0.05 stopped 2 of 6 seeds
    # 0.37 m short of B. The terrain needs > 0; its field error does not matter (the planner's
    # checks and the matcher's distances are exact).
    terrain_isolevel_m: float = 0.01
    # plan only through observed free space when the map records it: the terrain online map,
    # and a prior map that can tell never-observed space (ImplicitTerrain; not a point map).
    # The same information DWA, A* + PP and APF use (docs/benchmarks.md, "Unknown space").
    unknown_blocked: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.replan_timeout_s) and self.replan_timeout_s > 0.0):
            raise BaselineError(f"replan_timeout_s={self.replan_timeout_s} must be > 0")
        if not (isinstance(self.wait_periods, int) and self.wait_periods >= 1):
            raise BaselineError(f"wait_periods={self.wait_periods} must be an integer ≥ 1")
        if not (math.isfinite(self.contact_time_s) and self.contact_time_s >= 0.0):
            raise BaselineError(f"contact_time_s={self.contact_time_s} must be finite and ≥ 0")
        if not (0.0 <= self.look_speed <= 1.0):
            raise BaselineError(f"look_speed={self.look_speed} must be in [0, 1]")
        if not (math.isfinite(self.voxel_m) and self.voxel_m >= 0.0):
            raise BaselineError(f"voxel_m={self.voxel_m} must be finite and ≥ 0")
        if self.localize not in ("scan", "none"):
            raise BaselineError(f"localize={self.localize!r} must be 'scan' or 'none'")
        if self.insert not in ("always", "due", "accepted"):
            raise BaselineError(f"insert={self.insert!r}: 'always', 'due' or 'accepted'")
        if not (isinstance(self.max_failed, int) and self.max_failed >= 1):
            raise BaselineError(f"max_failed={self.max_failed} must be an integer ≥ 1")
        if self.online_map not in ("points", "terrain"):
            raise BaselineError(f"online_map={self.online_map!r} must be 'points' or 'terrain'")
        for name in ("terrain_cell_m", "terrain_isolevel_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise BaselineError(f"{name}={value} must be finite and > 0 m")


@dataclass
class RHCStats:
    """Counters of one episode (planning, map insertion and scan matching timed apart, ms)."""

    replans: int = 0
    plan_ms: list[float] = field(default_factory=list)
    insert_ms: list[float] = field(default_factory=list)
    statuses: Counter[str] = field(default_factory=Counter)
    blocked_replans: int = 0
    timeout_replans: int = 0
    match_ms: list[float] = field(default_factory=list)
    matches: int = 0
    matches_accepted: int = 0


class RHCPolicy:
    """Receding-horizon tree search + PI waypoint controller, constructible with no arguments.

    Args:
        params: planner settings (thesis defaults); the context's footprint replaces
            ``footprint_radius_m``.
        controller: PI settings; the context's speed/track/turn limits and period replace
            the matching fields, and ``final_radius_m`` is capped at the planner's
            ``goal_tolerance_m``.
        settings: closed-loop settings.
        online_map_factory: builds the empty map for online mapping (default: a planar
            :class:`PointClearanceMap` with ``settings.voxel_m`` voxels); it must accept
            ``insert_points`` or ``insert`` of (N, 3) NED points.
    """

    #: the key of the robot profile's ``tuning`` for :class:`RHCPolicyParams` (registry name)
    tuning_name = "rhc-thesis"

    def __init__(
        self,
        params: RHCParams | None = None,
        controller: PIParams | None = None,
        settings: RHCPolicyParams | None = None,
        *,
        online_map_factory: Callable[[], Any] | None = None,
    ) -> None:
        self._base_params = params if params is not None else RHCParams()
        self._base_pi = controller if controller is not None else PIParams()
        self._base_settings = settings if settings is not None else RHCPolicyParams()
        self.settings = self._base_settings
        self._factory = online_map_factory
        self.planner = RHCPlanner(self._base_params)
        self.localizer: Localizer | None = None
        self._start_episode(PolicyContext())

    # ---------------------------------------------------------------- protocol
    def reset(self, seed: int | None = None, *, context: PolicyContext | None = None) -> None:
        """Start an episode. The policy is deterministic: ``seed`` is accepted and unused."""
        self._start_episode(context if context is not None else PolicyContext())

    def _start_episode(self, ctx: PolicyContext) -> None:
        self.context = ctx
        # the robot profile's tuning of the closed-loop settings (``tuning[tuning_name]``)
        self.settings = ctx.tuned(self._base_settings, self.tuning_name)
        if self.settings.localize != "scan":
            self.localizer = None
        elif self.localizer is None or self.localizer.params != self.settings.localizer:
            self.localizer = Localizer(self.settings.localizer)
        self._last_fused: npt.NDArray[np.float64] | None = None
        self.speed_mps = 0.0  # the fused pose's speed over the last control period, m/s
        params = dataclasses.replace(
            self._base_params,
            footprint_radius_m=ctx.footprint_radius_m,
            safety_margin_m=ctx.margin_m(self._base_params.safety_margin_m),
        )
        if self.settings.unknown_blocked and self._map_knows_free_space(ctx):
            params = dataclasses.replace(params, unknown_blocked=True)
        if self.planner.params != params:
            self.planner = RHCPlanner(params)
        self.planner.reset()
        pi = dataclasses.replace(
            self._base_pi,
            v_max_mps=ctx.v_max_mps,
            v_cruise_mps=ctx.cruise_mps(self._base_pi.v_cruise_mps),
            track_m=ctx.track_m,
            omega_max_rps=ctx.omega_max_rps,
            period_s=ctx.control_period_s,
            # the controller never stops farther out than the policy's stop rule: with a
            # larger final radius a goal tolerance below it would leave the robot parked there
            final_radius_m=min(self._base_pi.final_radius_m, params.goal_tolerance_m),
        )
        self.controller = WaypointController(pi)
        self.map: ClearanceMap | Any = self._new_map(ctx)
        self.stats = RHCStats()
        if self.localizer is not None:
            self.localizer.reset()
            self.stats.match_ms = self.localizer.match_ms
        self.last_pose: npt.NDArray[np.float64] | None = None
        self.plans: list[Plan] = []
        self.last_plan: Plan | None = None
        self._executed: list[npt.NDArray[np.float64]] = []
        self._travelled: list[npt.NDArray[np.float64]] = []
        self._hold = 0
        self._look_sign = 1.0
        self._since_plan_s = 0.0
        self.at_goal = False
        self._target: npt.NDArray[np.float64] | None = None  # the last plan's goal

    def act(self, observation: Observation) -> npt.NDArray[np.float32]:
        """One control period: observation → float32 (2,) (left, right) / v_max in [−1, 1]."""
        pos, psi = self._localized(observation)
        self._travelled.append(pos)
        if self.context.map_access == "online" and self._insert_now():
            self._insert_scan(observation, pos, psi)
        goal = self._goal(observation)
        self._since_plan_s += self.context.control_period_s
        tol = self.planner.params.goal_tolerance_m
        if float(np.hypot(*(self._stop_point(goal)[:2] - pos[:2]))) <= tol:
            self.at_goal = True
            return np.zeros(2, dtype=np.float32)
        self.at_goal = False
        if self._hold > 0:
            self._hold -= 1
            return self._look_action()
        if self._needs_replan(pos):
            self._replan(pos, psi, goal)
            if self._hold > 0:
                return self._look_action()
        action = command_to_action(self.controller.step(pos, psi), self.context.v_max_mps)
        return self._contact_capped(action, pos, psi)

    def _contact_capped(
        self, action: npt.NDArray[np.float32], pos: npt.NDArray[np.float64], psi: float
    ) -> npt.NDArray[np.float32]:
        """``action`` scaled down (same curvature) to the speed ``contact_time_s`` allows.

        The closing speed on the nearest mapped surface, ``v·(−∂c/∂s)`` (c: the map's
        distance at the position, s: along the heading; a distance field's slope is in
        [−1, 1]), may be at most ``(c − footprint) / contact_time_s``: heading straight at a
        surface 0.1 m beyond the footprint at 0.5 s, 0.2 m/s; along a wall, no cap. So the
        last metres before a surface are driven slowly enough for the next plans, and a stop,
        to act on what the map and the pose get wrong by a few centimetres.
        """
        tau = self.settings.contact_time_s
        vmax = self.context.v_max_mps
        v = 0.5 * float(action[0] + action[1]) * vmax
        if tau <= 0.0 or v <= 0.0 or self.context.map_access != "online":
            return action
        h = self.planner.params.densify_step_m
        c, s = math.cos(psi), math.sin(psi)
        pts = np.array([pos, [pos[0] + h * c, pos[1] + h * s, pos[2]]], dtype=np.float64)
        d = np.asarray(self.map.distance(pts), dtype=np.float64).reshape(-1)
        slope = (d[1] - d[0]) / h
        if not (np.all(np.isfinite(d)) and slope < 0.0):
            return action
        room = max(float(d[0]) - self.planner.params.footprint_radius_m, 0.0)
        allowed = room / tau / -slope
        return action if v <= allowed else (action * (allowed / v)).astype(np.float32)

    def overlay(self) -> Overlay:
        """Planned (current plan), executed (all handed to the controller) and travelled."""
        planned = self.last_plan.points if self.last_plan is not None else np.empty((0, 3))
        status = self.last_plan.status.value if self.last_plan is not None else ""
        return Overlay(
            planned=planned.copy(),
            executed=_stack(self._executed),
            travelled=_stack([p[None, :] for p in self._travelled]),
            status=status,
        )

    # ---------------------------------------------------------------- steps
    def _new_map(self, ctx: PolicyContext) -> Any:
        if ctx.map_access == "prior":
            return ctx.prior_map
        if self._factory is not None:
            return self._factory()
        if self._terrain_online(ctx):
            s = self.settings
            return ScanTerrain(
                min_cell_m=s.terrain_cell_m, isolevel=s.terrain_isolevel_m, z_ref=ctx.z_ned_m
            )
        return PointClearanceMap(planar=True, voxel_m=self.settings.voxel_m)

    def _map_knows_free_space(self, ctx: PolicyContext) -> bool:
        """True when this episode's map tells never-observed space from observed free space."""
        if ctx.map_access == "prior":
            prior = ctx.prior_map
            has = prior is not None and hasattr(prior, "occupancy_state")
            return has and bool(getattr(prior, "occupancy_informative", True))
        return self._terrain_online(ctx)

    def _terrain_online(self, ctx: PolicyContext) -> bool:
        """True when this episode maps online into the default terrain map."""
        online = ctx.map_access == "online" and self._factory is None
        return online and self.settings.online_map == "terrain"

    def _localized(self, observation: Observation) -> tuple[npt.NDArray[np.float64], float]:
        """The planner's position (N, E, D m) and yaw (rad): fused, or scan-corrected."""
        pos, psi = self._pose(observation)
        if self._last_fused is not None:
            step = float(np.hypot(*(pos[:2] - self._last_fused[:2])))
            self.speed_mps = step / self.context.control_period_s
        self._last_fused = pos.copy()
        if self.localizer is not None:
            pose = self.localizer.correct(observation, self.context, self.map)
            pos, psi = np.array([pose[0], pose[1], pos[2]]), float(pose[2])
            self.stats.matches = self.localizer.matches
            self.stats.matches_accepted = self.localizer.accepted
        self.last_pose = np.array([pos[0], pos[1], psi])
        return pos, psi

    def _insert_now(self) -> bool:
        """Insert this period's scan? (``settings.insert``; always while the map is sparse)."""
        loc, mode = self.localizer, self.settings.insert
        if loc is None or mode == "always" or loc.last_ok:
            return True
        if _map_size(self.map) < loc.params.min_map_points:
            return True
        if mode == "due":
            return loc.last_due
        return loc.last_due and loc.failed_run >= self.settings.max_failed

    def _stop_point(self, goal: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The point the robot stops at (NED m): the last plan's goal, else B.

        The plan's goal is B, or the nearest reachable point to a B the map puts inside the
        margin (:meth:`RHCPlanner.plan`); it counts while within ``goal_search_m`` of B.
        """
        t = self._target
        if t is None or np.hypot(*(t[:2] - goal[:2])) > self.planner.params.goal_search_m:
            return goal
        return t

    def _pose(self, observation: Observation) -> tuple[npt.NDArray[np.float64], float]:
        missing = [k for k in _KEYS if k not in observation]
        if missing:
            raise BaselineError(f"RHCPolicy: observation lacks {missing} (has {list(observation)})")
        pose = np.asarray(observation["pose"], dtype=np.float64).reshape(-1)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise BaselineError(f"RHCPolicy: observation pose {pose.tolist()} is not finite (3,)")
        return np.array([pose[0], pose[1], self.context.z_ned_m]), float(pose[2])

    def _goal(self, observation: Observation) -> npt.NDArray[np.float64]:
        if "goal" in observation:
            goal = goal_ned(observation)
            if np.all(np.isfinite(goal)):
                return np.array([goal[0], goal[1], self.context.z_ned_m])
        return np.asarray(self.context.goal_ned, dtype=np.float64)

    def _insert_scan(self, observation: Observation, pos: npt.NDArray, psi: float) -> None:
        t0 = time.perf_counter()
        ctx = self.context
        if isinstance(self.map, ScanTerrain):
            mx, my, myaw = ctx.lidar_mount
            c, s = math.cos(psi), math.sin(psi)
            sensor = (pos[0] + mx * c - my * s, pos[1] + mx * s + my * c, psi + myaw)
            self.map.insert_scan(
                observation["scan"],
                observation["scan_valid"],
                ctx.beam_angles_rad,
                sensor,
                range_min_m=ctx.range_min_m,
                range_max_m=ctx.range_max_m,
            )
            self.stats.insert_ms.append(1e3 * (time.perf_counter() - t0))
            return
        pts = scan_points_ned(
            observation["scan"],
            observation["scan_valid"],
            ctx.beam_angles_rad,
            [pos[0], pos[1], psi],
            range_min_m=ctx.range_min_m,
            range_max_m=ctx.range_max_m,
            z_ned_m=ctx.z_ned_m,
            mount=ctx.lidar_mount,
        )
        add_points(self.map, pts)
        self.stats.insert_ms.append(1e3 * (time.perf_counter() - t0))

    def _needs_replan(self, pos: npt.NDArray[np.float64]) -> bool:
        if self.last_plan is None or self.controller.advance(pos):
            return True
        if self._since_plan_s > self.settings.replan_timeout_s:
            self.stats.timeout_replans += 1
            return True
        if self.settings.check_blocked:
            rest = self.controller.waypoints[self.controller.index :]
            rest3 = np.column_stack([rest, np.full(rest.shape[0], self.context.z_ned_m)])
            sigma = self.context.position_sigma_m
            if not self.planner.is_clear(self._plan_map(), pos, rest3, position_sigma_m=sigma):
                self.stats.blocked_replans += 1
                return True
        return False

    def _replan(self, pos: npt.NDArray[np.float64], psi: float, goal: npt.NDArray) -> None:
        sigma = self.context.position_sigma_m
        plan = self.planner.plan(self._plan_map(), pos, psi, goal, position_sigma_m=sigma)
        self._record(plan)
        self._follow(plan)
        if not plan.status.moves:  # holding: look toward the goal's side while waiting
            bearing = math.atan2(goal[1] - pos[1], goal[0] - pos[0])
            self._look_sign = 1.0 if float(wrap_angle(bearing - psi)) >= 0.0 else -1.0

    def _record(self, plan: Any) -> None:
        """Keep ``plan`` as the last one and count it in the statistics."""
        self.last_plan, self._since_plan_s = plan, 0.0
        self._target = getattr(plan, "goal", None)
        self.plans.append(plan)
        self.stats.replans += 1
        self.stats.plan_ms.append(plan.plan_ms)
        self.stats.statuses[plan.status.value] += 1

    def _follow(self, plan: Any) -> None:
        """Hand a moving plan's executed segment to the controller, else hold for a while."""
        if plan.status.moves:
            self.controller.set_waypoints(plan.executed, final=plan.status is PlanStatus.GOAL)
            self._executed.append(plan.executed.copy())
            return
        self.controller.set_waypoints(np.empty((0, 2)))
        self._hold = self.settings.wait_periods

    def _plan_map(self) -> Any:
        """The map the tree search checks against (the policy's map)."""
        return self.map

    def _look_action(self) -> npt.NDArray[np.float32]:
        """Hold still on a prior map; turn on the spot (towards the goal side) when online."""
        if self.context.map_access == "prior" or self.last_plan is None:
            return np.zeros(2, dtype=np.float32)
        if self.last_plan.status is PlanStatus.AT_GOAL:
            return np.zeros(2, dtype=np.float32)
        if self.settings.brake_before_look and self.speed_mps > _STILL_MPS:
            return np.zeros(2, dtype=np.float32)  # stop first, then turn on the spot
        s = self.settings.look_speed * self._look_sign
        return np.array([s, -s], dtype=np.float32)


#: below this fused speed the robot counts as standing (``brake_before_look``), m/s
_STILL_MPS = 0.05


def _map_size(cmap: Any) -> int:
    try:
        return len(cmap)
    except TypeError:
        return 1 << 30


def _stack(chunks: list[npt.NDArray[np.float64]]) -> npt.NDArray[np.float64]:
    return np.concatenate(chunks) if chunks else np.empty((0, 3))
