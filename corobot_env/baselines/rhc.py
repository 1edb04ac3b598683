"""The receding-horizon tree search of the thesis (ch. 4.2), vectorised over the whole tree.

One replan: place the template tree at the current point and heading; check every node with
the map (one vectorised query); rank the paths whose nodes all pass by cost; verify the
densified segments of the cheapest paths in growing batches and take the first that passes.
When none passes, turn to look (the same tree from other headings), then stay and gather
data; after ``max_fallback_tries`` consecutive failures the status is STUCK.

>>> from corobot_env.baselines.maps import PointClearanceMap
>>> wall = [[3.0, e, 0.0] for e in np.arange(-3.0, 0.5, 0.05)]   # wall ahead, open at E > 0.5
>>> plan = RHCPlanner().plan(PointClearanceMap(wall), [0, 0, 0], 0.0, [6.0, 0.0, 0.0])
>>> plan.status.value, plan.points.shape, plan.candidates
('ok', (3, 3), 343)
>>> bool(plan.points[-1, 1] > 0.45)   # it passes the wall's open end
True
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.maps import ClearanceMap, Occupancy, planar_view
from corobot_env.baselines.rhc_params import RHCParams
from corobot_env.baselines.rhc_tree import (
    CandidateTree,
    build_tree,
    guided_costs,
    look_headings,
    path_costs,
)

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Spacing of the candidate goals around an unreachable B (``RHCParams.goal_search_m``), m.
_GOAL_LATTICE_M = 0.02


class PlanStatus(str, Enum):
    """What a replan produced."""

    OK = "ok"  # a tree path passed every check
    GOAL = "goal"  # the goal is within the horizon and in clear line of sight: go straight
    AT_GOAL = "at_goal"  # already within goal_tolerance_m
    ESCAPE = "escape"  # started inside the margin; the first segment only gets no closer
    TURN = "turn"  # fallback: no path from this heading; turn in place, then follow
    WAIT = "wait"  # fallback: no path from any heading; stay and gather data
    STUCK = "stuck"  # more than max_fallback_tries consecutive failures

    @property
    def moves(self) -> bool:
        """True when the plan has points to drive to."""
        return self in (PlanStatus.OK, PlanStatus.GOAL, PlanStatus.ESCAPE, PlanStatus.TURN)


@dataclass(frozen=True, eq=False)
class Plan:
    """One replan's result and diagnostics (NED metres, radians, milliseconds).

    Attributes:
        status: see :class:`PlanStatus`.
        start: (3,) the current point P0, NED m.
        heading_rad: heading the tree was grown from (the target heading for TURN), rad.
        points: (n, 3) planned new points after P0, NED m (empty unless ``status.moves``).
        n_execute: how many of ``points`` go to the controller before replanning.
        cost: J of the chosen path (nan when none).
        candidates: paths in the tree (per heading searched).
        feasible: paths whose points all passed the point check (last heading searched).
        verified: paths whose densified segments were checked (all headings searched).
        plan_ms: wall time of the replan, ms.
        start_clearance_m: map distance at P0, m.
        margin_m: the clearance required of every planned point, m.
        fallback_tries: consecutive failed replans so far (0 after a success).
        goal: (3,) the point planned to, NED m: B, or with the thesis's cost and B failing
            the point check on the map, the nearest point within ``goal_search_m`` that
            passes it (:meth:`RHCPlanner.plan`).
    """

    status: PlanStatus
    start: FloatArray
    heading_rad: float
    points: FloatArray
    n_execute: int
    cost: float
    candidates: int
    feasible: int
    verified: int
    plan_ms: float
    start_clearance_m: float
    margin_m: float
    fallback_tries: int
    goal: FloatArray

    @property
    def executed(self) -> FloatArray:
        """(n_execute, 3) the points handed to the waypoint controller, NED m."""
        return self.points[: self.n_execute]

    @property
    def polyline(self) -> FloatArray:
        """(n + 1, 3) P0 followed by the planned points, NED m."""
        return np.concatenate([self.start[None, :], self.points])


@dataclass(frozen=True)
class _Search:
    """Internal: outcome of one tree search from one heading."""

    points: FloatArray | None
    cost: float
    feasible: int
    verified: int


_NONE = _Search(None, np.nan, 0, 0)


class RHCPlanner:
    """The thesis tree search with its fallback; keeps only the count of failed replans.

    Args:
        params: search settings (thesis defaults when None).
    """

    def __init__(self, params: RHCParams | None = None) -> None:
        self.params = params if params is not None else RHCParams()
        self.tree: CandidateTree = build_tree(self.params)
        self._tries = 0
        self._ctg: Callable[[FloatArray], FloatArray] | None = None
        p = self.params
        self._t = np.linspace(0.0, 1.0, int(np.ceil(p.step_m / p.densify_step_m)) + 1)

    def reset(self) -> None:
        """Forget the failed-replan count (a new episode)."""
        self._tries = 0

    def plan(
        self,
        clearance_map: ClearanceMap,
        position: npt.ArrayLike,
        heading_rad: float,
        goal: npt.ArrayLike,
        *,
        position_sigma_m: float = 0.0,
        cost_to_go: Callable[[FloatArray], FloatArray] | None = None,
    ) -> Plan:
        """Plan from ``position`` (3,) NED m and heading (rad, clockwise from North) to ``goal``.

        With the thesis's cost (no ``cost_to_go``) and B failing the point check on the map
        (inside the margin, or never observed with ``unknown_blocked``), the plan aims at the
        nearest lattice point within ``goal_search_m`` of B that passes it (``Plan.goal``):
        B is then unreachable on this map, and the tree's leaves, ranked by the distance to B,
        would circle it for ever.

        Args:
            clearance_map: the map to check against (prior or online); for a planar tree,
                its ``*_2d`` queries when it has them (:func:`~.maps.planar_view`).
            position: (3,) current point P0, NED m.
            heading_rad: vehicle heading, rad.
            goal: (3,) or (2,) goal B, NED m (a 2-vector gets P0's Down).
            position_sigma_m: 1-σ position uncertainty, m; adds ``k_sigma``·σ to the margin.
            cost_to_go: N-E points (…, 2) → cost-to-go to the goal on the policy's map (m, inf
                where cut off): paths are ranked by :func:`~.rhc_tree.guided_costs` instead of
                the thesis's cost (None: the thesis's cost, exactly).
        """
        self._ctg = cost_to_go
        t0 = time.perf_counter()
        p0, goal3 = _as_points(position, goal)
        if not np.isfinite(heading_rad):
            raise BaselineError(f"heading_rad={heading_rad} is not finite")
        p = self.params
        margin = p.margin_m(max(0.0, float(position_sigma_m)))
        if p.planar:  # a ground vehicle: the map's fast N-E queries when it has them
            clearance_map = planar_view(clearance_map)
        d0 = float(np.asarray(clearance_map.distance(p0[None, :]))[0])
        if cost_to_go is None and p.goal_search_m > 0.0:
            goal3 = self._reachable_goal(clearance_map, goal3, margin)
        info: dict[str, Any] = {"start_clearance_m": d0, "margin_m": margin, "t0": t0}
        info["goal"] = goal3
        # A start closer than margin + h/2 cannot pass the sampled check of its own first
        # segment: escape then only asks the first segment to stay within h of d0.
        band = margin + 0.5 * p.densify_step_m
        escaping = d0 <= band and p.escape and d0 > 0.0
        first = margin if d0 > band else min(margin, d0 - p.densify_step_m)
        to_goal = float(np.linalg.norm((goal3 - p0)[: 2 if p.planar else 3]))
        if to_goal <= p.goal_tolerance_m:
            return self._finish(PlanStatus.AT_GOAL, p0, heading_rad, _NONE, 0, info)
        if to_goal <= p.n_layers * p.step_m and d0 > band:
            direct = self._direct(clearance_map, p0, goal3, margin, first, to_goal)
            if direct is not None:
                found = _Search(direct, 0.0, 1, 1)
                return self._finish(PlanStatus.GOAL, p0, heading_rad, found, len(direct), info)
        if d0 <= band and not escaping:
            return self._fail(p0, heading_rad, 0, info)
        found = self._search(clearance_map, p0, heading_rad, goal3, margin, first)
        verified = found.verified
        if found.points is not None:
            status = PlanStatus.ESCAPE if escaping else PlanStatus.OK
            return self._finish(status, p0, heading_rad, found, p.n_c, info)
        for psi in look_headings(heading_rad, p0, goal3, p.fallback_turn_deg):  # nearest first
            found = self._search(clearance_map, p0, psi, goal3, margin, first)
            verified += found.verified
            if found.points is not None:
                found = _Search(found.points, found.cost, found.feasible, verified)
                return self._finish(PlanStatus.TURN, p0, psi, found, p.n_c, info)
        return self._fail(p0, heading_rad, verified, info)

    def is_clear(
        self,
        clearance_map: ClearanceMap,
        start: npt.ArrayLike,
        points: npt.ArrayLike,
        *,
        position_sigma_m: float = 0.0,
    ) -> bool:
        """True if the polyline start → points (NED m) still passes the plan's checks.

        The same checks as :meth:`plan`: every point clears the margin, every densified
        segment too, except that from a start inside the margin the first segment need
        only stay within ``densify_step_m`` of the start's clearance.
        """
        p0 = np.asarray(start, dtype=np.float64).reshape(3)
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if pts.shape[0] == 0:
            return True
        p = self.params
        margin = p.margin_m(max(0.0, float(position_sigma_m)))
        if p.planar:
            clearance_map = planar_view(clearance_map)
        d0 = float(np.asarray(clearance_map.distance(p0[None, :]))[0])
        first = margin if d0 > margin + 0.5 * p.densify_step_m else d0 - p.densify_step_m
        if not self._nodes_ok(clearance_map, pts, margin).all():
            return False
        need = np.full(pts.shape[0], margin)
        need[0] = min(margin, first)
        a = np.concatenate([p0[None, :], pts[:-1]])
        return bool(self._clear(clearance_map, a, pts, need, p0).all())

    def _reachable_goal(self, cmap: ClearanceMap, goal: FloatArray, margin: float) -> FloatArray:
        """``goal``, or the nearest point within ``goal_search_m`` that a plan can end at.

        A plan can end at a point that passes the node check and whose densified last sample
        (need + h/2) clears the margin too. Candidates: a horizontal lattice ``_GOAL_LATTICE_M``
        apart around B, nearest first; B itself when none passes.
        """
        p = self.params
        need = margin + 0.5 * p.densify_step_m
        if self._nodes_ok(cmap, goal[None, :], need)[0]:
            return goal
        k = int(np.floor(p.goal_search_m / _GOAL_LATTICE_M))
        g = np.arange(-k, k + 1) * _GOAL_LATTICE_M
        dn, de = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
        r = np.hypot(dn, de)
        inside = (r <= p.goal_search_m) & (r > 0.0)
        order = np.argsort(r[inside], kind="stable")
        cand = goal + np.column_stack([dn, de, np.zeros_like(dn)])[inside][order]
        ok = self._nodes_ok(cmap, cand, need)
        return cand[int(np.argmax(ok))] if ok.any() else goal

    # ---------------------------------------------------------------- search
    def _search(
        self,
        cmap: ClearanceMap,
        p0: FloatArray,
        psi: float,
        goal: FloatArray,
        margin: float,
        first: float,
    ) -> _Search:
        """Point check of all nodes, cost ranking, batched segment verification."""
        tree, p = self.tree, self.params
        nodes = tree.place(p0, psi)
        ok = self._nodes_ok(cmap, nodes, margin)
        feasible = np.flatnonzero(ok[tree.paths].all(axis=1))
        if feasible.size == 0:
            return _Search(None, np.nan, 0, 0)
        clearance = None
        if p.w_clearance:
            clearance = np.asarray(cmap.distance(nodes), dtype=np.float64) - margin
        if self._ctg is not None:
            cost = guided_costs(p, tree, nodes, feasible, self._ctg, clearance)
            finite = np.isfinite(cost)
            feasible, cost = feasible[finite], cost[finite]
            if feasible.size == 0:
                return _Search(None, np.nan, 0, 0)
        else:
            cost = path_costs(p, tree, nodes, goal, feasible, clearance)
        rank = np.argsort(cost, kind="stable")
        order, cost = feasible[rank], cost[rank]
        seg = np.zeros(tree.n_nodes, dtype=np.int8)  # 0 unchecked, 1 free, −1 blocked
        start, batch, verified = 0, p.batch_size, 0
        while start < order.size:
            cand = np.arange(start, min(start + batch, order.size))
            cand = cand[(seg[tree.paths[order[cand]]] >= 0).all(axis=1)]
            need = np.unique(tree.paths[order[cand]])
            need = need[seg[need] == 0]
            if need.size:
                free = self._segments_free(cmap, nodes, p0, need, margin, first)
                seg[need] = np.where(free, 1, -1)
            verified += cand.size
            good = (seg[tree.paths[order[cand]]] == 1).all(axis=1)
            if good.any():
                j = cand[int(np.argmax(good))]
                return _Search(nodes[tree.paths[order[j]]], float(cost[j]), feasible.size, verified)
            start, batch = start + batch, 2 * batch
        return _Search(None, np.nan, feasible.size, verified)

    def _nodes_ok(self, cmap: ClearanceMap, nodes: FloatArray, margin: float) -> npt.NDArray:
        """(n,) True where a node clears the margin (and is not inside / unknown if asked)."""
        ok = np.asarray(cmap.is_free(nodes, margin), dtype=bool).copy()
        if self.params.use_occupancy and ok.any():
            if not getattr(cmap, "occupancy_informative", True):
                if self.params.unknown_blocked:  # all it could say is UNKNOWN
                    ok[:] = False
                return ok
            state = np.asarray(cmap.occupancy_state(nodes[ok]))
            good = state != Occupancy.OCCUPIED
            if self.params.unknown_blocked:
                good &= state != Occupancy.UNKNOWN
            ok[ok] = good
        return ok

    def _segments_free(
        self,
        cmap: ClearanceMap,
        nodes: FloatArray,
        p0: FloatArray,
        idx: IntArray,
        margin: float,
        first: float,
    ) -> npt.NDArray[np.bool_]:
        """(k,) True where the segment into node ``idx`` clears its margin everywhere."""
        a, b = self.tree.segment_starts(nodes, p0, idx), nodes[idx]
        need = np.where(self.tree.layer[idx] == 0, first, margin)
        return self._clear(cmap, a, b, need, p0)

    def _clear(
        self, cmap: ClearanceMap, a: FloatArray, b: FloatArray, need: FloatArray, p0: FloatArray
    ) -> npt.NDArray[np.bool_]:
        """Segments ``a``→``b`` (k, 3) clear ``need`` (k,) m: densified or by the map.

        With ``unknown_blocked=True`` on a map that observes free space, every segment must
        also run through observed space only (:meth:`_known`).
        """
        out = self._clear_of_obstacles(cmap, a, b, need)
        if out.any() and self._checks_unknown(cmap):
            out[out] = self._known(cmap, a[out], b[out], p0)
        return out

    def _checks_unknown(self, cmap: ClearanceMap) -> bool:
        p = self.params
        informative = getattr(cmap, "occupancy_informative", True)
        return p.use_occupancy and p.unknown_blocked and bool(informative)

    def _known(
        self, cmap: ClearanceMap, a: FloatArray, b: FloatArray, p0: FloatArray
    ) -> npt.NDArray[np.bool_]:
        """(k,) True where no sample of segment ``a``→``b`` lies in never-observed space.

        Samples within the footprint radius of the start P0 are exempt: the robot's own body
        is there (its cell and the LIDAR's blind cone behind the sensor are never carved).
        """
        samples = a[:, None, :] + self._t[None, :, None] * (b - a)[:, None, :]
        state = np.asarray(cmap.occupancy_state(samples)).reshape(samples.shape[:2])
        d = np.linalg.norm((samples - p0)[..., : 2 if self.params.planar else 3], axis=-1)
        unknown = (state == Occupancy.UNKNOWN) & (d > self.params.footprint_radius_m)
        return np.asarray(~unknown.any(axis=1))

    def _clear_of_obstacles(
        self, cmap: ClearanceMap, a: FloatArray, b: FloatArray, need: FloatArray
    ) -> npt.NDArray[np.bool_]:
        """Segments ``a``→``b`` (k, 3) clear ``need`` (k,) m of the map's surface."""
        if self.params.segment_check == "map":
            out = np.ones(a.shape[0], dtype=bool)
            for m in np.unique(need):
                sel = need == m
                out[sel] = np.asarray(cmap.segment_is_free(a[sel], b[sel], float(m)))
            return out
        # Samples at most h apart: every point of the segment is within h/2 of one, so with a
        # 1-Lipschitz distance all samples clearing need + h/2 proves the segment clears need.
        t = self._t
        half = 0.5 * np.linalg.norm(b - a, axis=1).max(initial=0.0) / (t.size - 1)
        samples = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
        out = np.ones(a.shape[0], dtype=bool)
        for m in np.unique(need):
            sel = need == m
            free = np.asarray(cmap.is_free(samples[sel], float(m) + half), dtype=bool)
            out[sel] = free.all(axis=1)
        return out

    def _direct(
        self,
        cmap: ClearanceMap,
        p0: FloatArray,
        goal: FloatArray,
        margin: float,
        first: float,
        to_goal: float,
    ) -> FloatArray | None:
        """Waypoints ≤ d apart on the straight line to the goal, if it is all clear."""
        n = max(1, int(np.ceil(to_goal / self.params.step_m - 1e-9)))
        pts = p0 + (goal - p0) * (np.arange(1, n + 1) / n)[:, None]
        if not self._nodes_ok(cmap, pts, margin).all():
            return None
        a = np.concatenate([p0[None, :], pts[:-1]])
        need = np.full(n, margin)
        need[0] = first
        return pts if self._clear(cmap, a, pts, need, p0).all() else None

    # ---------------------------------------------------------------- results
    def _fail(self, p0: FloatArray, psi: float, verified: int, info: dict[str, Any]) -> Plan:
        self._tries += 1
        stuck = self._tries > self.params.max_fallback_tries
        status = PlanStatus.STUCK if stuck else PlanStatus.WAIT
        found = _Search(None, np.nan, 0, verified)
        return self._finish(status, p0, psi, found, 0, info, reset=False)

    def _finish(
        self,
        status: PlanStatus,
        p0: FloatArray,
        psi: float,
        found: _Search,
        n_execute: int,
        info: dict[str, Any],
        *,
        reset: bool = True,
    ) -> Plan:
        if reset:
            self._tries = 0
        pts = np.empty((0, 3)) if found.points is None else np.array(found.points, dtype=float)
        return Plan(
            status=status,
            start=p0,
            heading_rad=float(psi),
            points=pts,
            n_execute=min(n_execute, pts.shape[0]),
            cost=float(found.cost),
            candidates=self.params.n_paths,
            feasible=int(found.feasible),
            verified=int(found.verified),
            plan_ms=1e3 * (time.perf_counter() - info["t0"]),
            start_clearance_m=float(info["start_clearance_m"]),
            margin_m=float(info["margin_m"]),
            fallback_tries=self._tries,
            goal=np.asarray(info["goal"], dtype=np.float64),
        )


def _as_points(position: npt.ArrayLike, goal: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Validate P0 (3,) and B (2,) or (3,), NED m."""
    p0 = np.asarray(position, dtype=np.float64).reshape(-1)
    g = np.asarray(goal, dtype=np.float64).reshape(-1)
    if p0.shape != (3,) or not np.all(np.isfinite(p0)):
        raise BaselineError(f"position must be a finite (3,) NED point, got {p0.tolist()}")
    if g.shape not in ((2,), (3,)) or not np.all(np.isfinite(g)):
        raise BaselineError(f"goal must be a finite (2,) or (3,) NED point, got {g.tolist()}")
    return p0, np.append(g, p0[2]) if g.size == 2 else g
