"""The demo's ``summary.json`` and its printed report, from one episode's truth and policy stats.

Clearances come from the truth (:mod:`corobot_env.evaluation.clearance`): ``min_clearance_m``
is the smallest distance from the true footprint rectangle to an occupied truth cell over the
run (the evaluation loop's metric), ``min_centre_clearance_m`` the smallest distance from the
true centre to an occupied cell. ``replan_ms_*`` time the planner only (``Plan.plan_ms``);
``map_insert_ms_median`` times the online map insertion apart (None with a prior map, which
the policy never inserts into).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from corobot_env.demo.config import DemoConfig
from corobot_env.demo.trace import DemoTrace

#: Simulated time of the thesis's closed loop to B (its figures), s.
THESIS_TIME_S = 110.0


def _stat(values: list[float], q: float) -> float:
    return round(float(np.percentile(values, q)), 4) if values else math.nan


def summarize(
    result: Any, policy: Any, trace: DemoTrace, truth: Any, config: DemoConfig
) -> dict[str, Any]:
    """The summary of one run (see the module doc); NaN where a value does not exist."""
    stats, params = policy.stats, policy.planner.params
    n = min(trace.fused.shape[0], trace.true.shape[0])
    err = np.hypot(*(trace.fused[:n, :2] - trace.true[:n, :2]).T) if n else np.zeros(0)
    used = np.hypot(*(trace.used[:n, :2] - trace.true[:n, :2]).T) if n else np.zeros(0)
    centre = truth.centre_clearance(trace.true[:, :2]) - 0.5 * truth.cell_m
    return {
        "success": bool(result.success),
        "collisions": int(result.collision),
        "time_s": round(float(result.time_s), 3),
        "path_length_m": round(float(result.path_length_m), 3),
        "min_clearance_m": round(float(result.min_clearance_m), 4),
        "min_centre_clearance_m": round(float(np.min(centre)), 4),
        "replans": int(stats.replans),
        "replan_ms_median": _stat(stats.plan_ms, 50.0),
        "replan_ms_p95": _stat(stats.plan_ms, 95.0),
        "map_insert_ms_median": _stat(stats.insert_ms, 50.0),
        "map_insert_ms_p95": _stat(stats.insert_ms, 95.0),
        "act_ms_mean": round(float(result.plan_ms_mean), 4),
        "left_map": bool(result.left_map),
        "timeout": bool(result.timeout),
        "final_goal_m": round(float(result.final_goal_m), 4),
        "shortest_m": float(result.shortest_m),
        "path_ratio": round(float(result.path_ratio), 4),
        "steps": int(result.steps),
        "estimator_error_m_median": _rounded(_stat(list(err), 50.0)),
        "estimator_error_m_max": _rounded(float(err.max()) if err.size else math.nan),
        "localize": config.localize,
        "online_map": config.online_map if result.map_access == "online" else None,
        "online_map_bytes": _map_bytes(policy) if result.map_access == "online" else None,
        "planner_pose_error_m_median": _rounded(_stat(list(used), 50.0)),
        "planner_pose_error_m_max": _rounded(float(used.max()) if used.size else math.nan),
        "plan_goal_offset_m": _goal_offset(policy, trace),
        "plan_statuses": dict(sorted(stats.statuses.items())),
        "blocked_replans": int(stats.blocked_replans),
        "timeout_replans": int(stats.timeout_replans),
        "world": trace.extra.get("world", ""),
        "suite": result.suite,
        "scenario": result.scenario,
        "map_access": result.map_access,
        "prior_map": config.prior_map if result.map_access == "prior" else None,
        "seed": int(result.seed),
        "max_steps": config.max_steps,
        "start": [float(v) for v in trace.start],
        "goal": [float(v) for v in trace.goal],
        "planner": _planner(params),
        "thesis_time_s": THESIS_TIME_S,
    }


def _goal_offset(policy: Any, trace: DemoTrace) -> float:
    """N-E m from B to the last plan's goal (0: it planned to B; NaN: no plan)."""
    plan = getattr(policy, "last_plan", None)
    goal = getattr(plan, "goal", None)
    if goal is None:
        return math.nan
    return round(float(np.hypot(*(np.asarray(goal)[:2] - trace.goal[:2]))), 4)


def _rounded(value: float) -> float:
    return round(value, 4) if math.isfinite(value) else value


def _map_bytes(policy: Any) -> int | None:
    """Bytes of the online map: the terrain's grids and points; a point map's points."""
    cmap = policy.map
    if hasattr(cmap, "nbytes"):
        return int(cmap.nbytes)
    points = getattr(cmap, "points", None)
    return None if points is None else int(np.asarray(points).nbytes)


def _planner(params: Any) -> dict[str, Any]:
    return {
        "n_p": params.n_p,
        "n_c": params.n_c,
        "step_m": params.step_m,
        "cone_deg": params.cone_deg,
        "resolution_deg": params.resolution_deg,
        "paths": params.n_paths,
        "safety_margin_m": params.safety_margin_m,
        "footprint_radius_m": round(params.footprint_radius_m, 4),
        "margin_m": round(params.margin_m(), 4),
        "goal_tolerance_m": params.goal_tolerance_m,
        "goal_search_m": params.goal_search_m,
        "unknown_blocked": bool(params.unknown_blocked),
    }


def _ms(value: Any) -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value:.2f} ms"


def report_lines(summary: dict[str, Any]) -> list[str]:
    """A short human-readable report of a summary."""
    s = summary
    outcome = "reached B" if s["success"] else _failure(s)
    p = s["planner"]
    return [
        f"corobot demo: {s['suite'] or s['world']} / {s['scenario']}, {s['map_access']} map"
        f"{' (' + s['online_map'] + ')' if s.get('online_map') else ''}, seed {s['seed']}",
        f"  planner  Np={p['n_p']} Nc={p['n_c']} d={p['step_m']:g} m φh={p['cone_deg']:g}° "
        f"Δφh={p['resolution_deg']:g}° ({p['paths']} paths), margin {p['margin_m']:.3f} m"
        f"{', unknown space blocked' if p.get('unknown_blocked', False) else ''}",
        f"  outcome  {outcome} in {s['time_s']:.1f} s (thesis: ~{s['thesis_time_s']:.0f} s), "
        f"path {s['path_length_m']:.1f} m (shortest {s['shortest_m']:.1f} m), "
        f"collisions {s['collisions']}",
        f"  truth    min footprint clearance {s['min_clearance_m']:.3f} m, "
        f"min centre clearance {s['min_centre_clearance_m']:.3f} m, "
        f"final distance to B {s['final_goal_m']:.2f} m",
        f"  planner  {s['replans']} replans, median {_ms(s['replan_ms_median'])}, "
        f"p95 {_ms(s['replan_ms_p95'])}; map insert median {_ms(s['map_insert_ms_median'])}",
        f"  pose     EKF error median {s['estimator_error_m_median']:.3f} m, "
        f"max {s['estimator_error_m_max']:.3f} m; planner's pose ({s['localize']}) "
        f"median {s['planner_pose_error_m_median']:.3f} m, "
        f"max {s['planner_pose_error_m_max']:.3f} m"
        + (
            f"; matching median {_ms(s['localize_ms_median'])}" if "localize_ms_median" in s else ""
        ),
    ]


def _failure(s: dict[str, Any]) -> str:
    if s["collisions"]:
        return "COLLIDED"
    if s["left_map"]:
        return "LEFT the observed free space"
    return "did NOT reach B (time limit)"
