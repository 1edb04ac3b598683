"""The truth a world simulates, from a registered cloud (pure functions on arrays).

The truth is the occupancy of the raw returns and the space observed free by carving the rays
of each scan: every returned ray up to its return (or a caller's cut, ``max_m``); beams that
returned nothing are not carved (no return says nothing about where free space ends).

Grids are indexed ``[i, j]`` with ``i`` along North and ``j`` along East; cell ``(i, j)``
covers ``N ∈ [n0 + i·res, n0 + (i+1)·res)``, ``E ∈ [e0 + j·res, e0 + (j+1)·res)``. A return is
an obstacle of the truth when its height above the LIDAR lies in the band ``[lo, hi]`` m (NED
Down inverted: height = origin_z − point_z), so ground hits of a pitched scanner are not walls.
No isolevel inflates anything: a cell is occupied iff a return fell in it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from corobot_env.core.edt import distance_cells
from corobot_env.worlds.errors import WorldError

F64 = npt.NDArray[np.float64]
Bool2 = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class Raster:
    """Geometry of a N-E grid.

    Attributes:
        origin_ne: (n0, e0), the south-west corner of cell (0, 0), m NED.
        resolution_m: cell size, m.
        shape: (rows along North, columns along East).
    """

    origin_ne: tuple[float, float]
    resolution_m: float
    shape: tuple[int, int]

    @classmethod
    def covering(cls, lo_ne: F64, hi_ne: F64, resolution_m: float) -> Raster:
        """The cells of the lattice ``k·res`` (anchored at the NED origin) holding [lo, hi]."""
        lo = np.floor(np.asarray(lo_ne) / resolution_m)
        hi = np.floor(np.asarray(hi_ne) / resolution_m)
        shape = (int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1)
        return cls((float(lo[0] * resolution_m), float(lo[1] * resolution_m)), resolution_m, shape)

    def to_cell(self, ne: npt.ArrayLike) -> F64:
        """(..., 2) N-E positions (m) → fractional cell coordinates (..., 2)."""
        return (np.asarray(ne, dtype=np.float64) - np.asarray(self.origin_ne)) / self.resolution_m

    def contains(self, ij: npt.NDArray[np.int64]) -> npt.NDArray[np.bool_]:
        """(..., 2) integer cells → inside the grid."""
        return (
            (ij[..., 0] >= 0)
            & (ij[..., 0] < self.shape[0])
            & (ij[..., 1] >= 0)
            & (ij[..., 1] < self.shape[1])
        )


def obstacle_mask(points: F64, origins: F64, band_m: tuple[float, float]) -> npt.NDArray[np.bool_]:
    """(N,) True for returns whose height above their scan's LIDAR lies in ``band_m`` (m)."""
    height = origins[:, 2] - points[:, 2]
    return (height >= band_m[0]) & (height <= band_m[1])


def rasterize(raster: Raster, ne: F64) -> Bool2:
    """Cells (H, W) holding at least one of the (N, 2) N-E points (m); others are ignored."""
    grid = np.zeros(raster.shape, dtype=bool)
    ij = np.floor(raster.to_cell(ne)).astype(np.int64)
    ij = ij[raster.contains(ij)]
    grid[ij[:, 0], ij[:, 1]] = True
    return grid


def carve_free(raster: Raster, origins_ne: F64, ends_ne: F64, max_m: float) -> Bool2:
    """Cells (H, W) crossed by the rays ``origin → end`` (m, N-E), each cut at ``max_m`` m.

    ``max_m`` may be ``math.inf``: every ray is carved up to its end.

    The terrain's exact grid traversal (:func:`corobot_env.terrain.carving.carve_rays`) walks
    each ray; a cell is observed free when at least one ray passed through it. The cell of a
    return is a hit, not a pass (it is occupied in the truth anyway).
    """
    from corobot_env.terrain.carving import GridSpec, carve_rays

    d = ends_ne - origins_ne
    length = np.hypot(d[:, 0], d[:, 1])
    scale = np.minimum(1.0, max_m / np.maximum(length, 1e-12))
    ends = origins_ne + d * scale[:, None]
    spec = GridSpec(raster.origin_ne, raster.resolution_m, raster.shape)
    _, passes = carve_rays(spec, origins_ne, ends, scale >= 1.0)
    return np.asarray(passes > 0)


def close_gaps(free: Bool2, occupied: Bool2, radius_cells: int) -> Bool2:
    """Fill holes of up to ``2·radius_cells`` cells between diverging rays (never over returns)."""
    if radius_cells <= 0:
        return free & ~occupied
    from scipy import ndimage

    size = 2 * radius_cells + 1  # a square structuring element; separable max/min filters
    grown = ndimage.maximum_filter(free.view(np.uint8), size=size, mode="constant", cval=0)
    closed = ndimage.minimum_filter(grown, size=size, mode="constant", cval=0).astype(bool)
    return (closed | free) & ~occupied


def fill_beam_gaps(
    free: Bool2,
    occupied: Bool2,
    origins_ne: F64,
    raster: Raster,
    spacing_rad: float,
    return_dist_m: npt.NDArray[np.floating] | None = None,
) -> Bool2:
    """Mark observed free the unknown holes a scan's beam spacing leaves, (H, W) bool.

    Adjacent beams ``spacing_rad`` apart are ``r·spacing_rad`` m apart at range ``r``, so
    in a hall seen from afar the rays leave thin unvisited slivers between them. A connected
    (8-neighbour) unknown component is such a gap, and becomes free, when all of:

    * it touches neither the grid's border nor a return: every cell around it is observed
      free, so rays passed on all sides and none ended inside it;
    * it is no wider than the beam spacing at its range plus one cell (twice its largest
      distance to a known cell, minus a cell, ≤ ``spacing_rad·r + res``), ``r`` the distance
      from its nearest cell to the nearest scan origin (the nearest origin gives the smallest
      spacing, so the bound is strict);
    * it is farther than that spacing from every return, so it is no shadow at a surface's
      edge (a door frame, a post).

    Filling a hole ringed by one free component never joins two free components, so no
    closed door or wall is opened (occupied cells are never touched).

    Args:
        free: (H, W) observed free cells.
        occupied: (H, W) cells holding a return.
        origins_ne: (S, 2) scan origins, m N-E.
        raster: the grid's geometry.
        spacing_rad: the LIDAR's angle between adjacent beams, rad (≤ 0: nothing is filled).
        return_dist_m: optional (H, W) distance from each cell to the nearest return, m
            (computed when None).
    """
    from scipy import ndimage
    from scipy.spatial import cKDTree

    res = raster.resolution_m
    unknown = ~free & ~occupied
    if spacing_rad <= 0 or len(origins_ne) == 0 or not unknown.any():
        return free
    labels, n = ndimage.label(unknown, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return free
    cand = np.ones(n + 1, dtype=bool)
    cand[0] = False
    for edge in (labels[0], labels[-1], labels[:, 0], labels[:, -1]):
        cand[edge] = False
    touches = ndimage.binary_dilation(occupied, structure=np.ones((3, 3), dtype=bool))
    cand &= np.bincount(labels[touches], minlength=n + 1) == 0  # O(cells), no per-label sort
    cand[0] = False
    rows, cols = np.nonzero(cand[labels])
    if rows.size == 0:
        return free
    inside = distance_cells(~unknown) * res  # to the nearest known cell
    width_all = np.zeros(n + 1)
    np.maximum.at(width_all, labels[rows, cols], inside[rows, cols])
    width = 2.0 * width_all[1:] - res
    tree = cKDTree(np.asarray(origins_ne, dtype=np.float64))
    centres = (np.column_stack([rows, cols]) + 0.5) * res + np.asarray(raster.origin_ne)
    r = np.full(n + 1, np.inf)
    np.minimum.at(r, labels[rows, cols], tree.query(centres)[0])
    if return_dist_m is None:
        return_dist_m = distance_cells(occupied) * res
    near = np.full(n + 1, np.inf)
    np.minimum.at(near, labels[rows, cols], np.asarray(return_dist_m)[rows, cols])
    spacing = spacing_rad * r + res
    ok = cand.copy()
    ok[1:] &= (width <= spacing[1:]) & (near[1:] > spacing[1:])
    return free | ok[labels]


def beam_spacing_rad(beam_angles: npt.ArrayLike) -> float:
    """The angle between adjacent beams of a scan, rad (median step; 0 for < 2 beams)."""
    a = np.asarray(beam_angles, dtype=np.float64)
    return float(np.median(np.abs(np.diff(a)))) if a.size >= 2 else 0.0


def check_band(band_m: tuple[float, float]) -> None:
    """Raise :class:`WorldError` unless ``band_m`` is a finite ``(lo, hi)`` with lo ≤ 0 ≤ hi."""
    lo, hi = band_m
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= 0.0 <= hi):
        raise WorldError(
            f"height band {band_m} m: expected finite (lo, hi) with lo ≤ 0 ≤ hi (heights above "
            "the LIDAR; the scan plane itself must be inside the band)"
        )
