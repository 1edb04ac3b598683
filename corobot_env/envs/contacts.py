"""Contacts of the Corobot's chassis rectangle with the occupied cells of an occupancy grid.

Two exact paths that agree (tested against each other):

- :func:`footprint_collides` — the per-step test. A distance-field lookup at the CM rejects
  every pose whose circumscribed circle is clear (one table read); otherwise the rotated
  rectangle is tested against each occupied cell square in its bounding window with the
  separating-axis theorem. Closed sets: touching counts as a collision.
- :func:`check_contact` — the same decision, plus *where*: when the footprint meets an occupied
  cell, the occupied cells near the robot are merged into a few boxes (:func:`merge_cells`),
  turned into static pymunk polygons, and pymunk's shape query against the chassis polygon
  gives the contact points, normal and penetration depth. Shapes are built only around the
  robot and only on contact (a collision ends the episode), so nothing large is kept and the
  checker pickles trivially.

Frames: NED ``[N, E]`` m, yaw rad clockwise from North; pymunk runs in the same (N, E)
coordinates with its angle equal to the yaw (a positive pymunk rotation turns N towards E).
The footprint is ``DiffDriveParams.length_m × width_m`` centred on the CM, optionally grown by a
margin on every side.

>>> import numpy as np
>>> from corobot_env.worlds.grid import OccupancyGrid2D
>>> from corobot_env.envs.kinematics import DiffDriveParams
>>> occ = np.zeros((40, 40), bool); occ[:, 30] = True          # a wall at E = 0.5 m
>>> g = OccupancyGrid2D(np.array([-1.0, -1.0]), 0.05, occ)
>>> bool(footprint_collides(g, [0.0, 0.0, 0.0], DiffDriveParams()))
False
>>> c = check_contact(g, [0.0, 0.4, 0.0], DiffDriveParams())    # right side 0.045 m into it
>>> c.collided, round(float(c.depth_m), 3)
(True, 0.045)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from corobot_env.envs.kinematics import DiffDriveParams, ModelError
from corobot_env.worlds.grid import OccupancyGrid2D

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

__all__ = [
    "Contact",
    "check_contact",
    "footprint_collides",
    "footprint_corners",
    "merge_cells",
]

_NAN2 = np.array([np.nan, np.nan])
_NAN2.setflags(write=False)


@dataclass(frozen=True)
class Contact:
    """Result of :func:`check_contact`.

    Attributes:
        collided: whether the footprint meets an occupied cell (touching included).
        point_ne: (2,) NED contact point, m: pymunk's deepest contact point, midway between
            the chassis and obstacle surfaces (the mean of equally deep ones, e.g. the middle of
            a flat side); NaN when not collided.
        normal_ne: (2,) unit vector from the chassis towards the obstacle at that point; NaN
            when not collided.
        depth_m: deepest penetration, m (0 for touching or no contact).
    """

    collided: bool
    point_ne: FloatArray
    normal_ne: FloatArray
    depth_m: float


def footprint_corners(
    pose: npt.ArrayLike, params: DiffDriveParams, margin_m: float = 0.0
) -> FloatArray:
    """(…, 4, 2) NED corners of the footprint rectangle at ``pose`` (…, 3), m, clockwise."""
    p = np.asarray(pose, dtype=np.float64)
    hx, hy = 0.5 * params.length_m + margin_m, 0.5 * params.width_m + margin_m
    body = np.array([[hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]])
    c, s = np.cos(p[..., 2])[..., None], np.sin(p[..., 2])[..., None]
    n = p[..., 0, None] + c * body[:, 0] - s * body[:, 1]
    e = p[..., 1, None] + s * body[:, 0] + c * body[:, 1]
    return np.stack([n, e], axis=-1)


def _pose3(pose: npt.ArrayLike) -> tuple[float, float, float]:
    p = np.asarray(pose, dtype=np.float64)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ModelError(f"contact pose must be 3 finite numbers [N, E, yaw], got {pose!r}")
    n, e, yaw = p.tolist()
    return n, e, yaw


def _overlapping_cells(
    grid: OccupancyGrid2D, n: float, e: float, yaw: float, hx: float, hy: float
) -> tuple[FloatArray, BoolArray]:
    """Centres (K, 2) of occupied cells in the footprint's window and whether each overlaps."""
    r = grid.resolution_m
    n0, e0 = grid.origin_ne.tolist()
    h, w = grid.shape
    rad = math.hypot(hx, hy)
    i0, i1 = max(math.floor((n - rad - n0) / r), 0), min(math.floor((n + rad - n0) / r), h - 1)
    j0, j1 = max(math.floor((e - rad - e0) / r), 0), min(math.floor((e + rad - e0) / r), w - 1)
    if i0 > i1 or j0 > j1:
        return np.zeros((0, 2)), np.zeros(0, dtype=bool)
    ii, jj = np.nonzero(grid.occupied[i0 : i1 + 1, j0 : j1 + 1])
    centres = np.column_stack([n0 + (ii + i0 + 0.5) * r, e0 + (jj + j0 + 0.5) * r])
    c, s = math.cos(yaw), math.sin(yaw)
    d = centres - [n, e]
    half = 0.5 * r
    # Separating axes: grid N, grid E, body x (forward), body y (right). Closed sets: a gap of
    # exactly 0 is contact.
    sep = (np.abs(d[:, 0]) > half + hx * abs(c) + hy * abs(s)) | (
        np.abs(d[:, 1]) > half + hx * abs(s) + hy * abs(c)
    )
    sep |= np.abs(d[:, 0] * c + d[:, 1] * s) > hx + half * (abs(c) + abs(s))
    sep |= np.abs(-d[:, 0] * s + d[:, 1] * c) > hy + half * (abs(c) + abs(s))
    return centres, ~sep


def _clear_by_distance(grid: OccupancyGrid2D, n: float, e: float, radius: float) -> bool:
    """True when the distance field proves the disc of ``radius`` about (n, e) free."""
    r = grid.resolution_m
    n0, e0 = grid.origin_ne.tolist()
    h, w = grid.shape
    i = min(max(math.floor((n - n0) / r), 0), h - 1)
    j = min(max(math.floor((e - e0) / r), 0), w - 1)
    off = math.hypot(n - n0 - (i + 0.5) * r, e - e0 - (j + 0.5) * r)
    return float(grid.distance_m[i, j]) - off - r * math.sqrt(0.5) > radius


def footprint_collides(
    grid: OccupancyGrid2D, pose: npt.ArrayLike, params: DiffDriveParams, margin_m: float = 0.0
) -> bool | BoolArray:
    """Whether the footprint (grown by ``margin_m`` on every side) meets an occupied cell.

    Args:
        grid: the occupancy (space outside it is free).
        pose: ``[N, E, yaw]`` (NED m, rad), or (…, 3) for many poses.
        params: footprint size.
        margin_m: extra clearance on every side, m (≥ 0).

    Returns:
        A bool for one pose, a (…,) bool array for many.
    """
    if not (math.isfinite(margin_m) and margin_m >= 0):
        raise ModelError(f"footprint_collides: margin_m must be ≥ 0 m, got {margin_m!r}")
    p = np.asarray(pose, dtype=np.float64)
    if p.ndim > 1:
        flat = p.reshape(-1, 3)
        out = np.array([footprint_collides(grid, q, params, margin_m) for q in flat], dtype=bool)
        return out.reshape(p.shape[:-1])
    n, e, yaw = _pose3(p)
    hx, hy = 0.5 * params.length_m + margin_m, 0.5 * params.width_m + margin_m
    if _clear_by_distance(grid, n, e, math.hypot(hx, hy)):
        return False
    return bool(_overlapping_cells(grid, n, e, yaw, hx, hy)[1].any())


def merge_cells(occupied: BoolArray) -> list[tuple[int, int, int, int]]:
    """Cover the True cells of a 2-D mask with few disjoint rectangles.

    Runs along each row are merged with identical runs of the rows above. Returns
    ``(i0, i1, j0, j1)`` half-open index ranges ``[i0, i1) × [j0, j1)``; their union is exactly
    the True cells.
    """
    occ = np.asarray(occupied, dtype=bool)
    if occ.ndim != 2:
        raise ModelError(f"merge_cells wants a 2-D mask, got shape {occ.shape}")
    boxes: list[tuple[int, int, int, int]] = []
    open_runs: dict[tuple[int, int], int] = {}  # (j0, j1) → first row
    for i in range(occ.shape[0] + 1):
        runs: set[tuple[int, int]] = set()
        if i < occ.shape[0]:
            edges = np.flatnonzero(np.diff(np.concatenate([[0], occ[i].view(np.int8), [0]])))
            runs = {(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)}
        for run in [k for k in open_runs if k not in runs]:
            boxes.append((open_runs.pop(run), i, run[0], run[1]))
        for run in runs - open_runs.keys():
            open_runs[run] = i
    return boxes


def check_contact(
    grid: OccupancyGrid2D, pose: npt.ArrayLike, params: DiffDriveParams, margin_m: float = 0.0
) -> Contact:
    """Exact contact of the footprint at ``pose`` ``[N, E, yaw]`` with the grid, with its point.

    The decision is :func:`footprint_collides`'s; on contact, pymunk computes the points, the
    normal and the depth from the chassis polygon and the merged boxes of nearby cells.
    """
    n, e, yaw = _pose3(pose)
    hx, hy = 0.5 * params.length_m + margin_m, 0.5 * params.width_m + margin_m
    if footprint_collides(grid, (n, e, yaw), params, margin_m) is False:
        return Contact(False, _NAN2, _NAN2, 0.0)
    centres, hits = _overlapping_cells(grid, n, e, yaw, hx, hy)
    point, normal, depth = _pymunk_contact(grid, n, e, yaw, hx, hy)
    if point is None:  # degenerate touching that pymunk rounds away: nearest touching cell
        q = centres[np.flatnonzero(hits)[0]]
        half = 0.5 * grid.resolution_m
        point = np.clip([n, e], q - half, q + half)
        normal = (q - [n, e]) / max(math.hypot(*(q - [n, e])), 1e-12)
        depth = 0.0
    return Contact(True, np.asarray(point, dtype=np.float64), np.asarray(normal), depth)


def _pymunk_contact(
    grid: OccupancyGrid2D, n: float, e: float, yaw: float, hx: float, hy: float
) -> tuple[FloatArray | None, FloatArray, float]:
    import pymunk  # the exact-contact path only

    r = grid.resolution_m
    n0, e0 = grid.origin_ne.tolist()
    rad = math.hypot(hx, hy) + r
    h, w = grid.shape
    i0, i1 = max(math.floor((n - rad - n0) / r), 0), min(math.floor((n + rad - n0) / r) + 1, h)
    j0, j1 = max(math.floor((e - rad - e0) / r), 0), min(math.floor((e + rad - e0) / r) + 1, w)
    space = pymunk.Space()
    for a, b, c, d in merge_cells(grid.occupied[i0:i1, j0:j1]):
        lo_n, hi_n = n0 + (i0 + a) * r, n0 + (i0 + b) * r
        lo_e, hi_e = e0 + (j0 + c) * r, e0 + (j0 + d) * r
        verts = [(lo_n, lo_e), (hi_n, lo_e), (hi_n, hi_e), (lo_n, hi_e)]
        space.add(pymunk.Poly(space.static_body, verts))
    body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    body.position, body.angle = (n, e), yaw
    chassis = pymunk.Poly.create_box(body, (2.0 * hx, 2.0 * hy))
    found = []  # (depth, point, normal) of every contact point
    for info in space.shape_query(chassis):
        cps = info.contact_point_set
        for cp in cps.points:
            mid = ((cp.point_a.x + cp.point_b.x) / 2, (cp.point_a.y + cp.point_b.y) / 2)
            found.append((-cp.distance, mid, (cps.normal.x, cps.normal.y)))
    if not found:
        return None, _NAN2, 0.0
    depth = max(f[0] for f in found)
    deepest = [f for f in found if f[0] >= depth - 1e-9]
    point = np.mean([f[1] for f in deepest], axis=0)
    normal = np.mean([f[2] for f in deepest], axis=0)
    norm = math.hypot(*normal)
    normal = normal / norm if norm > 1e-9 else np.asarray(deepest[0][2], dtype=np.float64)
    return point, normal, max(depth, 0.0)
