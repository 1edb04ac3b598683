"""Grid proofs of reachability and shortest paths on the inflated truth (pure, on arrays).

A cell is *traversable* when it is observed free and its centre is at least ``inflation_m``
(footprint circumscribed radius + safety margin) from the centre of every occupied or
unobserved cell, so a disc of that radius around the robot's centre touches no obstacle at any
heading. Shortest paths are 8-connected on traversable cells (edge lengths ``res`` and
``√2·res``), computed by :func:`corobot_env.core.grid_dijkstra.dijkstra` (the lengths are the
floats of ``skimage.graph.MCP_Geometric(…, fully_connected=True)``). Grids are indexed
``[i, j]`` with ``i`` along North and ``j`` along East; lengths are metres.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from corobot_env.core.edt import distance_cells
from corobot_env.core.grid_dijkstra import dijkstra, trace

Bool2 = npt.NDArray[np.bool_]
F64 = npt.NDArray[np.float64]


def clearance_m(blocked: Bool2, resolution_m: float) -> F64:
    """Distance (m) from each cell centre to the nearest blocked cell centre (0 on blocked).

    Exact (:func:`corobot_env.core.edt.distance_cells`: the floats scipy's
    ``distance_transform_edt`` gives); inf everywhere when nothing is blocked.
    """
    d = distance_cells(blocked)
    return d if resolution_m == 1.0 else d * resolution_m


def traversable(occupied: Bool2, free: Bool2, resolution_m: float, inflation_m: float) -> Bool2:
    """Cells whose centre keeps ``inflation_m`` (m) from every occupied or unobserved cell."""
    blocked = occupied | ~free
    return np.asarray(clearance_m(blocked, resolution_m) >= inflation_m)


def components(trav: Bool2) -> tuple[npt.NDArray[np.integer], int]:
    """8-connected component labels of traversable cells (0 = not traversable) and their count.

    Labels are uint16 when there are fewer than 65,535 components (half the memory), else int32.
    """
    labels, n = ndimage.label(trav, structure=np.ones((3, 3), dtype=bool))
    return labels.astype(np.uint16 if n < 0xFFFF else np.int32), int(n)


def path_lengths_m(trav: Bool2, start: tuple[int, int], resolution_m: float) -> F64:
    """8-connected shortest path length (m) from ``start`` to every cell; inf where unreachable.

    Args:
        trav: (H, W) traversable cells.
        start: (i, j) start cell; it must be traversable.
        resolution_m: cell size, m.
    """
    costs = np.where(trav, resolution_m, np.inf)
    cum, _ = dijkstra(costs, [start])
    return np.where(trav, cum, np.inf)


def shortest_path(
    trav: Bool2, start: tuple[int, int], goal: tuple[int, int], resolution_m: float
) -> tuple[float, npt.NDArray[np.int64]]:
    """Shortest 8-connected path length (m) and its cells (K, 2) from ``start`` to ``goal``.

    Returns ``(inf, empty)`` when the goal is not reachable. Cost = length: each step between
    cells of size ``res`` costs ``res`` (straight) or ``√2·res`` (diagonal).
    """
    if not (trav[start] and trav[goal]):
        return float("inf"), np.zeros((0, 2), dtype=np.int64)
    costs = np.where(trav, resolution_m, np.inf)
    cum, pred = dijkstra(costs, [start], target=goal)
    length = float(cum[goal])
    if not np.isfinite(length):
        return float("inf"), np.zeros((0, 2), dtype=np.int64)
    return length, np.asarray(trace(pred, goal), dtype=np.int64)


def segment_cells(a_ij: npt.ArrayLike, b_ij: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Cells (K, 2) a straight segment between two fractional cell positions passes through.

    Sampled at a quarter cell, so every cell the segment crosses by more than a corner is listed.
    """
    a, b = np.asarray(a_ij, dtype=np.float64), np.asarray(b_ij, dtype=np.float64)
    n = max(int(np.ceil(4.0 * np.abs(b - a).max())), 1) + 1
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    return np.unique(np.floor(pts).astype(np.int64), axis=0)


def segment_is_clear(trav: Bool2, a_ij: npt.ArrayLike, b_ij: npt.ArrayLike) -> bool:
    """True when every cell on the straight segment is inside the grid and traversable."""
    cells = segment_cells(a_ij, b_ij)
    h, w = trav.shape
    inside = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
    return bool(inside.all() and trav[cells[:, 0], cells[:, 1]].all())


def windowed_shortest_path(
    trav: Bool2, start: tuple[int, int], goal: tuple[int, int], resolution_m: float
) -> tuple[float, npt.NDArray[np.int64]]:
    """:func:`shortest_path` of the whole grid, searched on a window that grows as needed.

    A path of length L lies inside the disc of radius L/2 about the midpoint of start and goal
    (the ellipse ``|p−s| + |p−g| ≤ L`` does), so when the window holds that disc its shortest
    path is the whole grid's; otherwise the window doubles (or grows to hold the disc).

    Returns:
        ``(length m, cells (K, 2) in whole-grid indices)``, ``(inf, empty)`` if unreachable.
    """
    s, g, res = start, goal, resolution_m
    h, w = trav.shape
    half = 0.675 * math.hypot(g[0] - s[0], g[1] - s[1]) + 2.0 / res  # cells: ratio 1.35 fits
    while True:
        mid = ((s[0] + g[0]) / 2.0, (s[1] + g[1]) / 2.0)
        lo = (max(0, math.floor(mid[0] - half)), max(0, math.floor(mid[1] - half)))
        hi = (min(h, math.ceil(mid[0] + half) + 1), min(w, math.ceil(mid[1] + half) + 1))
        sub = trav[lo[0] : hi[0], lo[1] : hi[1]]
        length, cells = shortest_path(
            sub, (s[0] - lo[0], s[1] - lo[1]), (g[0] - lo[0], g[1] - lo[1]), res
        )
        whole = lo == (0, 0) and hi == (h, w)
        if math.isfinite(length) and (whole or 0.5 * length / res <= half - 1):
            return length, cells + np.asarray(lo)
        if whole:
            return float("inf"), np.zeros((0, 2), dtype=np.int64)
        half = max(2.0 * half, 0.5 * length / res + 2) if math.isfinite(length) else 2.0 * half
