"""Narrow passages on a proved path: gaps between obstacles on both sides of the robot.

A path cell *passes a gap* of width ``c1 + c2`` when its nearest occupied cell is ``c1`` away
and another occupied cell lies ``c2`` away on the opposite side (inside a ±30° fan about the
direction away from the nearest one), so the robot drives between the two. Only occupied cells
(returns) count, not unobserved space: a wall facing a hole between rays is no passage. Path
cells within :data:`END_CLEARANCE_M` of the start or the goal are ignored, so a start or goal
beside a wall is no passage either. Distances are metres between cell centres (the far one to
the first sample, at half-cell steps, inside the occupied cell); grids are indexed ``[i, j]``
with ``i`` along North.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from scipy import ndimage

if TYPE_CHECKING:
    from corobot_env.worlds.world import World


#: A passage is narrower than this between its two obstacles, m.
NARROW_GAP_M = 1.2
#: Path cells nearer than this (straight line) to the start or the goal are not searched, m.
END_CLEARANCE_M = 1.0
#: Directions searched for the opposite obstacle, about the one away from the nearest, rad.
FAN_RAD = np.deg2rad([-30.0, -15.0, 0.0, 15.0, 30.0])


def narrowest_gap_m(
    world: World, path_cells: npt.ArrayLike, start_ne: npt.ArrayLike, goal_ne: npt.ArrayLike
) -> float:
    """Narrowest gap (m) between obstacles on both sides that the path passes; inf if none.

    Only gaps whose near side is closer than :data:`NARROW_GAP_M` are searched, so the result
    is either below ``2·NARROW_GAP_M`` or inf; compare it with :data:`NARROW_GAP_M`.

    Args:
        world: the :class:`~corobot_env.worlds.world.World` (its truth's ``occupied`` grid).
        path_cells: (K, 2) path cells ``(i, j)`` of the truth grid.
        start_ne: the path's start, N-E m.
        goal_ne: the path's goal, N-E m.
    """
    g = world.truth
    res = float(g.resolution_m)
    all_cells: npt.NDArray[np.int64] = np.asarray(path_cells, dtype=np.int64).reshape(-1, 2)
    centres = np.asarray(g.origin_ne) + (all_cells + 0.5) * res
    away = (np.hypot(*(centres - np.asarray(start_ne)).T) >= END_CLEARANCE_M) & (
        np.hypot(*(centres - np.asarray(goal_ne)).T) >= END_CLEARANCE_M
    )
    cells = all_cells[away]
    if cells.size == 0:
        return math.inf
    pad = math.ceil(NARROW_GAP_M / res) + 1
    lo = np.maximum(cells.min(axis=0) - pad, 0)
    hi = np.minimum(cells.max(axis=0) + pad + 1, np.asarray(g.occupied.shape))
    occ = np.asarray(g.occupied[lo[0] : hi[0], lo[1] : hi[1]], dtype=bool)
    if not occ.any():
        return math.inf
    dist, nearest = ndimage.distance_transform_edt(~occ, return_indices=True)
    local = cells - lo
    c1 = dist[local[:, 0], local[:, 1]] * res
    near = local[c1 < NARROW_GAP_M]
    if near.size == 0:
        return math.inf
    c1 = c1[c1 < NARROW_GAP_M]
    from_obstacle = near - np.stack([nearest[0][tuple(near.T)], nearest[1][tuple(near.T)]], -1)
    return _min_gap(occ, near, from_obstacle, c1, res)


def _min_gap(
    occ: npt.NDArray[np.bool_],
    cells: npt.NDArray[np.int64],
    from_obstacle: npt.NDArray[np.int64],
    c1: npt.NDArray[np.float64],
    res: float,
) -> float:
    """Smallest ``c1 + c2`` (m) over the cells, c2 the first occupied sample in the fan."""
    base = np.arctan2(from_obstacle[:, 1], from_obstacle[:, 0])  # (K,), rad, i→j
    ang = base[:, None] + FAN_RAD[None, :]  # (K, A)
    steps = np.arange(1, int(NARROW_GAP_M / (0.5 * res)) + 1) * 0.5  # cells
    di = np.cos(ang)[..., None] * steps  # (K, A, T)
    dj = np.sin(ang)[..., None] * steps
    i = np.floor(cells[:, 0, None, None] + 0.5 + di).astype(np.int64)
    j = np.floor(cells[:, 1, None, None] + 0.5 + dj).astype(np.int64)
    inside = (i >= 0) & (i < occ.shape[0]) & (j >= 0) & (j < occ.shape[1])
    hit = np.zeros(i.shape, dtype=bool)
    hit[inside] = occ[i[inside], j[inside]]
    c2 = np.where(hit, steps * res, np.inf).min(axis=(1, 2))  # (K,) m
    return float((c1 + c2).min())
