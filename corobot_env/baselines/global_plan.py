"""The one global planner of the map-based policies: a cost-to-go field on the policy's map.

The policy's map (the prior, or the policy's online map) is read under the shared rule of
:mod:`corobot_env.terrain.traversable` (centres ``footprint + d_s`` from the surface and
``unknown_clearance_m`` from never-observed space) on a lattice covering start and goal plus
``box_margin_m``; the box grows (up to ``max_box_margin_m``) while start and goal are not
connected in it (unless the start's part of the grid does not reach the box's edge,
:func:`enclosed`: no bigger box can connect it), or a way shorter than the one found could leave
it (half the cost-to-go of the start beyond the straight distance), so the field's way is the
best over the whole map. On traversable cells the cost per metre is ``1 + w_near·(1 − c/soft)²``
for centres within ``soft_clearance_m`` (c) beyond the margin or beyond the rule's clearance
from unknown space (a costmap inflation), and Dijkstra from the goal
(:func:`~corobot_env.baselines.grid_dijkstra.dijkstra`, 8 neighbours, the metric of
``skimage.graph.MCP_Geometric``) gives every cell its cost-to-go (m, weighted): both the cell
costs and the search are numba kernels, so a 40 m × 40 m window at 5 cm (640,000 cells) takes
tens of milliseconds (``benchmarks/bench_guided.py``) and an online map can be re-planned every
second. :meth:`CostToGo.lookup` reads it at points, :meth:`CostToGo.path` follows the search's
predecessors from a point to the goal.

>>> import numpy as np
>>> from corobot_env.baselines.maps import PointClearanceMap
>>> wall = [[3.0, e, 0.0] for e in np.arange(-3.0, 1.0, 0.05)]      # open at E > 1
>>> gp = GlobalPlanner(GlobalParams(box_margin_m=3.0))
>>> ctg = gp.field(PointClearanceMap(wall, planar=True), [0.0, 0.0], [6.0, 0.0], margin_m=0.4)
>>> straight = 6.0
>>> bool(ctg.lookup(np.array([[0.0, 0.0]]))[0] > straight)     # the detour round the wall
True
>>> bool(ctg.path([0.0, 0.0])[:, 1].max() > 1.0)                # passes the open end
True
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.grid_dijkstra import dijkstra, njit, trace
from corobot_env.core.records import require_numbers
from corobot_env.terrain.traversable import Traversability, TraversableGrid

F64 = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]
Bool2 = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class GlobalParams:
    """Settings of the cost-to-go field (SI units)."""

    resolution_m: float = 0.1  # lattice cell, m
    box_margin_m: float = 10.0  # the first grid covers start and goal plus this, m
    max_box_margin_m: float = 80.0  # the box grows while a better way may leave it, up to this
    unknown_clearance_m: float = 0.1  # centres keep this from never-observed space, m
    soft_clearance_m: float = 0.4  # beyond the margin, cost per metre rises within this, m
    w_near: float = 2.0  # extra cost per metre at the margin (× (1 − c/soft)²)
    rebuild_period_s: float = 1.0  # online map: the field is rebuilt at most this often, s

    def __post_init__(self) -> None:
        require_numbers(
            self,
            BaselineError,
            positive=("resolution_m", "box_margin_m", "max_box_margin_m", "rebuild_period_s"),
            non_negative=("unknown_clearance_m", "soft_clearance_m", "w_near"),
        )


@dataclass(frozen=True, eq=False)
class CostToGo:
    """Cost-to-go (m, weighted by the inflation) to ``goal_ne`` on the cells of ``grid``.

    Attributes:
        grid: the map under the rule (:class:`~corobot_env.terrain.traversable.TraversableGrid`).
        goal_ne: (2,) the goal, N-E m.
        ctg_m: (H, W) cost-to-go of each cell (inf: not traversable or cut off from the goal).
        build_ms: time to cost the cells and run Dijkstra, ms.
    """

    grid: TraversableGrid
    goal_ne: F64
    ctg_m: F64
    build_ms: float
    _pred: npt.NDArray[np.int32] | None = field(default=None, repr=False)

    def lookup(self, ne: npt.ArrayLike) -> F64:
        """(..., 2) N-E m → cost-to-go of the holding cell, m (inf off the grid or cut off)."""
        return np.asarray(self.grid.lookup(self.ctg_m, ne, np.inf), dtype=np.float64)

    def reachable(self, ne: npt.ArrayLike) -> bool:
        """True when the N-E point's cell has a finite cost-to-go."""
        return bool(np.isfinite(self.lookup(np.asarray(ne, dtype=np.float64)[None, :2])[0]))

    def nearest_reachable(self, ne: npt.ArrayLike, radius_m: float = 1.0) -> F64 | None:
        """The centre (N-E m) of the cheapest reachable cell within ``radius_m``, or None."""
        g = self.grid
        c = g.cell(np.asarray(ne, dtype=np.float64)[:2])
        r = max(1, math.ceil(radius_m / g.resolution_m))
        h, w = g.shape
        i0, i1 = max(0, c[0] - r), min(h, c[0] + r + 1)
        j0, j1 = max(0, c[1] - r), min(w, c[1] + r + 1)
        if i0 >= i1 or j0 >= j1:
            return None
        sub = self.ctg_m[i0:i1, j0:j1]
        if not np.isfinite(sub).any():
            return None
        k = np.unravel_index(int(np.argmin(sub)), sub.shape)
        return g.centre(np.array([i0 + k[0], j0 + k[1]]))

    def path(self, start_ne: npt.ArrayLike) -> F64:
        """(K, 2) N-E m: cell centres from ``start_ne``'s cell down the field to the goal.

        Empty when the start's cell is cut off (see :meth:`nearest_reachable`).
        """
        c = self.grid.cell(np.asarray(start_ne, dtype=np.float64)[:2])
        if self._pred is None or not (self.grid.inside(c) and np.isfinite(self.ctg_m[c[0], c[1]])):
            return np.empty((0, 2))
        cells = np.asarray(trace(self._pred, (int(c[0]), int(c[1]))), dtype=np.int64)
        return self.grid.centre(cells[::-1])


def cell_costs(grid: TraversableGrid, params: GlobalParams) -> F64:
    """(H, W) cost per metre of each cell (inf where not traversable), see the module docstring."""
    return _cell_costs(
        grid.clearance_m,
        grid.unknown_m,
        grid.traversable,
        float(grid.rule.margin_m),
        float(grid.rule.unknown_clearance_m),
        max(params.soft_clearance_m, 1e-9),
        float(params.w_near),
    )


@njit(cache=True, nogil=True)
def _cell_costs(
    clear: F32, unknown: F32, trav: Bool2, margin: float, unk: float, soft: float, w_near: float
) -> F64:  # pragma: no cover - numba
    """``1 + w_near·(1 − clip(c / soft, 0, 1))²`` on traversable cells (c: the nearer edge)."""
    h, w = clear.shape
    out = np.empty((h, w), dtype=np.float64)
    for i in range(h):
        for j in range(w):
            if not trav[i, j]:
                out[i, j] = np.inf
                continue
            # unknown space is an edge to keep off as well: its band starts at the rule's clearance
            c = min(np.float64(clear[i, j]) - margin, np.float64(unknown[i, j]) - unk)
            x = 1.0 - min(max(c / soft, 0.0), 1.0)
            out[i, j] = 1.0 + w_near * (x * x)
    return out


def cost_to_go(grid: TraversableGrid, goal_ne: npt.ArrayLike, params: GlobalParams) -> CostToGo:
    """Dijkstra from the goal's cell over ``grid`` (its nearest traversable cell within 1 m)."""
    t0 = time.perf_counter()
    goal = np.asarray(goal_ne, dtype=np.float64)[:2]
    costs = cell_costs(grid, params)
    g = grid.cell(goal)
    if not (grid.inside(g) and np.isfinite(costs[g[0], g[1]])):
        near = _nearest_finite(costs, g, max(1, math.ceil(1.0 / grid.resolution_m)))
        if near is None:
            ctg = np.full(grid.shape, np.inf)
            return CostToGo(grid, goal, ctg, 1e3 * (time.perf_counter() - t0))
        g = near
    cum, pred = dijkstra(costs, [(int(g[0]), int(g[1]))])
    cum *= grid.resolution_m
    return CostToGo(grid, goal, cum, 1e3 * (time.perf_counter() - t0), pred)


def _box_margin_needed(ctg: CostToGo, a: F64, b: F64) -> float:
    """The box margin (m) past start ``a`` and goal ``b`` that holds every shorter path.

    Every cell costs at least 1 per metre, so a path cheaper than the field's from ``a`` is
    shorter than its cost ``c``: it lies in the ellipse ``|x − a| + |x − b| < c``, within its
    semi-minor axis ``½·√(c² − |ab|²)`` of the segment ab (at the axis's ends the ellipse
    reaches only ``(c − |ab|)/2`` past a and b, across it that far), so a box with that margin
    makes the field's way the best on the whole map. ``inf`` when ``a`` is cut off.
    """
    here = ctg.nearest_reachable(a) if not ctg.reachable(a) else a
    if here is None:
        return math.inf
    c = float(ctg.lookup(np.asarray(here, dtype=np.float64)[None, :2])[0])
    ab = float(np.hypot(*(b - a)))
    return 0.5 * math.sqrt(max(c * c - ab * ab, 0.0))


def _nearest_finite(costs: F64, c: npt.NDArray[np.int64], r: int) -> npt.NDArray[np.int64] | None:
    h, w = costs.shape
    i0, i1 = max(0, c[0] - r), min(h, c[0] + r + 1)
    j0, j1 = max(0, c[1] - r), min(w, c[1] + r + 1)
    if i0 >= i1 or j0 >= j1:
        return None
    ii, jj = np.nonzero(np.isfinite(costs[i0:i1, j0:j1]))
    if ii.size == 0:
        return None
    d = (ii + i0 - c[0]) ** 2 + (jj + j0 - c[1]) ** 2
    k = int(np.argmin(d))
    return np.array([ii[k] + i0, jj[k] + j0])


def enclosed(grid: TraversableGrid, start_ne: npt.ArrayLike, radius_m: float = 1.0) -> bool:
    """True when no traversable cell within ``radius_m`` of the start joins the grid's border.

    Such a start is cut off inside the box, so no bigger box can connect it to the goal (a
    bigger box adds cells outside only): the doubling stops instead of building ever larger
    grids of the same map.
    """
    from scipy import ndimage

    trav = grid.traversable
    labels, _ = ndimage.label(trav, structure=np.ones((3, 3), dtype=bool))
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    border = border[border > 0]
    c = grid.cell(np.asarray(start_ne, dtype=np.float64)[:2])
    r = max(1, math.ceil(radius_m / grid.resolution_m))
    h, w = grid.shape
    near = labels[max(0, c[0] - r) : min(h, c[0] + r + 1), max(0, c[1] - r) : min(w, c[1] + r + 1)]
    mine = np.unique(near[near > 0])
    return not np.isin(mine, border).any()


class GlobalPlanner:
    """Builds and keeps the :class:`CostToGo` of one episode (see the module docstring).

    Args:
        params: settings (defaults when None).
    """

    def __init__(self, params: GlobalParams | None = None) -> None:
        self.params = params if params is not None else GlobalParams()
        self.reset()

    def reset(self) -> None:
        """Forget the field (a new episode)."""
        self.current: CostToGo | None = None
        self.build_ms: list[float] = []
        self._margin = self.params.box_margin_m
        self._since_s = math.inf

    def rule(self, margin_m: float) -> Traversability:
        """The shared traversability rule at ``margin_m`` (footprint + d_s) from the surface."""
        return Traversability(
            margin_m=margin_m, unknown_clearance_m=self.params.unknown_clearance_m
        )

    def field(
        self,
        clearance_map: Any,
        start_ne: npt.ArrayLike,
        goal_ne: npt.ArrayLike,
        *,
        margin_m: float,
        z_ned_m: float = 0.0,
    ) -> CostToGo:
        """A new field over start and goal (the box grows until they connect), kept as current."""
        p = self.params
        a = np.asarray(start_ne, dtype=np.float64)[:2]
        b = np.asarray(goal_ne, dtype=np.float64)[:2]
        while True:
            lo = np.minimum(a, b) - self._margin
            hi = np.maximum(a, b) + self._margin
            grid = TraversableGrid.of_map(
                clearance_map,
                lo,
                hi,
                self.rule(margin_m),
                resolution_m=p.resolution_m,
                z_ned_m=z_ned_m,
            )
            ctg = cost_to_go(grid, b, p)
            need = _box_margin_needed(ctg, a, b)
            cut_off = math.isinf(need) and enclosed(grid, a)
            if need <= self._margin or cut_off or self._margin >= p.max_box_margin_m:
                break
            # cut off: double (a bigger box may connect); connected: grow to what holds
            # every shorter way at once
            grow = 2.0 * self._margin if math.isinf(need) else max(need, 2.0 * self._margin)
            self._margin = min(p.max_box_margin_m, grow)
        self.current, self._since_s = ctg, 0.0
        self.build_ms.append(ctg.build_ms)
        return ctg

    def field_on(self, grid: TraversableGrid, goal_ne: npt.ArrayLike) -> CostToGo:
        """A new field on a grid already built (e.g. :func:`~.traversable.with_points`)."""
        ctg = cost_to_go(grid, goal_ne, self.params)
        self.current, self._since_s = ctg, 0.0
        self.build_ms.append(ctg.build_ms)
        return ctg

    def due(self, dt_s: float) -> bool:
        """Advance the clock by ``dt_s``; True when an online field may be rebuilt now."""
        self._since_s += dt_s
        return self._since_s >= self.params.rebuild_period_s
