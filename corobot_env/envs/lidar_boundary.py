"""The exact UTM-30LX cast by boundary cells: each nearby obstacle square is projected onto the fan.

:func:`corobot_env.envs.lidar.cast_scan` marches every beam through the grid (sphere steps on
the distance field, cell walks near obstacles). On the 6244 × 6069 campus truth that is about
24,000 dependent table reads per 1081-beam scan, ~16 ns each in cache and ~30 ns out of it
(``docs/env-models.md`` gives the measurement): far from the 100 µs a batched simulator needs.
This module computes the same first-hit distances the other way round:

1. Once per grid, :func:`boundary_index` keeps only the row runs of occupied cells that hold a
   **boundary** cell (an occupied cell with a free 4-neighbour, or on the grid's edge), cut at
   every 16th column, and buckets them by 128 × 128-cell tiles: a ray from free space can only
   enter the occupied set through a boundary square, and the run holding it is a rectangle
   inside the occupied set entered at the same parameter. On the campus world that is 127,000
   runs (192,000 boundary cells; ~2.5 MB) instead of a 76 MB step table, in the CPU's cache.
2. Per scan, tiles are visited ring by ring outward from the sensor's tile. A tile whose
   angular span only holds beams already closer than the tile's nearest point is skipped
   (occlusion culling); otherwise each of its runs gives the beams inside its angular span
   (the circumscribed circle's, with a margin for the polynomial ``atan2``) and each such beam's
   exact slab entry parameter ``t`` into the run's rectangle replaces the beam's range when
   smaller. The slab test is branch-free (min/max pick each axis's near and far plane, a select
   keeps the nearer range) and runs in fixed four-beam blocks for the narrow spans of far runs;
   a scan with a beam exactly parallel to a grid axis (``1/d = inf``) takes the per-axis form.

The slab entry is computed with the same expression as the marching caster's cell crossing
(``((i + o)·r − origin)·(1/d)``), so the ranges agree to rounding (≤ 1e-12 m; tested against the
marching cast on many campus poses). A sensor inside an occupied cell reads 0 on every beam, as
the marching cast does. Frames: grid-relative N-E metres (the grid's origin corner at 0).
"""

from __future__ import annotations

import math
import os
import types
from collections.abc import Callable
from typing import Any, NamedTuple, Protocol

import numpy as np
import numpy.typing as npt

from corobot_env.worlds.grid import OccupancyGrid2D


class BeamGeometry(Protocol):
    """What the cast reads of :class:`corobot_env.envs.lidar.LidarParams` (m, rad; read-only)."""

    @property
    def n_beams(self) -> int: ...

    @property
    def mount_x_m(self) -> float: ...

    @property
    def mount_y_m(self) -> float: ...

    @property
    def mount_yaw_rad(self) -> float: ...

    @property
    def angle_min_rad(self) -> float: ...

    @property
    def angle_increment_rad(self) -> float: ...

    @property
    def range_max_m(self) -> float: ...


# numba's OpenMP pool would spin its workers after every parallel call; on a shared or loaded
# machine that burns the cores the other work needs (×64 batch at load ~11: 265 CPU-µs per
# env-step spinning, 183 passive, wall 1.3× faster). Passive waiting costs one wake-up per
# call. Set before the pool starts; a value the user set wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

try:  # numba is optional: without it the marching numpy caster is used (lidar.py)
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is absent
    HAVE_NUMBA = False

__all__ = [
    "TILE_CELLS",
    "BoundaryIndex",
    "boundary_index",
    "serial_and_parallel",
    "trace_boundary",
    "trace_poses",
]

TILE_CELLS = 128  # tile edge in cells (6.4 m at 5 cm); larger tiles mean fewer visits and occlusion
# tests; chosen by `python benchmarks/ab_cast.py` against 32 and 64 (docs/env-models.md)
BLOCK = 4  # beams per fixed-width slab block (four float64 lanes of AVX2)
RUN_CELLS = 16  # a row run never crosses a multiple of this many columns (spans stay narrow)
_ATAN_MARGIN_RAD = 1e-4  # ≫ the polynomial atan2's 1e-5 rad error


class BoundaryIndex(NamedTuple):
    """Boundary occupied cells bucketed by tile (see the module docstring).

    Attributes:
        starts: (n_tiles + 1,) int64: the runs of tile ``k = ti·tiles_e + tj`` are
            ``cells[starts[k]:starts[k + 1]]``.
        cells: (K, 3) int32 ``[i, j0, j1]``: row ``i``, columns ``j0..j1`` (inclusive) of a run
            of occupied cells along a row that holds at least one boundary cell, never
            crossing a multiple of :data:`RUN_CELLS` columns; grouped by tile.
        centres: (3, K) float64 N and E of each run's rectangle centre relative to the grid's
            corner and its half-diagonal (circumscribed radius), m.
        tiles_n: tile rows (North).
        tiles_e: tile columns (East).
        occupied: the grid's (H, W) occupancy (for the sensor-inside-an-obstacle case).
    """

    starts: npt.NDArray[np.int64]
    cells: npt.NDArray[np.int32]
    centres: npt.NDArray[np.float64]
    tiles_n: int
    tiles_e: int
    occupied: npt.NDArray[np.bool_]


def boundary_index(grid: OccupancyGrid2D) -> BoundaryIndex:
    """The grid's :class:`BoundaryIndex`, built once per grid object and cached on it."""
    key = f"lidar_boundary_runs_{TILE_CELLS}_{RUN_CELLS}"  # one index per layout
    return grid.cached(key, lambda: _build_index(grid.occupied, grid.resolution_m))


def _build_index(occ: npt.NDArray[np.bool_], res: float) -> BoundaryIndex:
    """Row runs of occupied cells holding a boundary cell, bucketed by tile.

    A ray from free space first enters the occupied set through a boundary square; the run
    holding that square is a rectangle inside the occupied set, entered at the same parameter
    (a ray cannot enter the rectangle earlier without entering an occupied square earlier).
    So the first hit is the nearest run entry, with fewer, larger primitives than single cells.
    """
    pad = np.pad(occ, 1, constant_values=False)
    inner = pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:]
    boundary = occ & ~inner
    first = occ.copy()  # a run starts after a free cell or at a multiple of RUN_CELLS
    first[:, 1:] &= ~occ[:, :-1]
    first[:, ::RUN_CELLS] |= occ[:, ::RUN_CELLS]
    run_id = np.cumsum(first.ravel()).reshape(occ.shape) - 1  # run of each occupied cell
    ii, jj = np.nonzero(first)
    last = np.zeros(len(ii), dtype=np.int64)  # last column of each run
    oi, oj = np.nonzero(occ)
    ids = run_id[oi, oj]
    np.maximum.at(last, ids, oj)
    keep = np.zeros(len(ii), dtype=bool)
    keep[run_id[boundary]] = True
    ii, j0, j1 = ii[keep], jj[keep], last[keep]
    tiles_n = -(-occ.shape[0] // TILE_CELLS)
    tiles_e = -(-occ.shape[1] // TILE_CELLS)
    tile = (ii // TILE_CELLS) * tiles_e + j0 // TILE_CELLS
    order = np.argsort(tile, kind="stable")
    counts = np.bincount(tile, minlength=tiles_n * tiles_e)
    starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    cells = np.column_stack([ii[order], j0[order], j1[order]]).astype(np.int32)
    length = (cells[:, 2] - cells[:, 1] + 1).astype(np.float64)
    centres = np.ascontiguousarray(
        np.stack(
            [
                (cells[:, 0] + 0.5) * res,
                (cells[:, 1] + 0.5 * length) * res,
                0.5 * res * np.sqrt(1.0 + length * length),
            ]
        )
    )
    for arr in (starts, cells, centres):
        arr.setflags(write=False)
    return BoundaryIndex(starts, cells, centres, int(tiles_n), int(tiles_e), occ)


def _atan2(y: float, x: float) -> float:
    """atan2 by a degree-11 odd minimax polynomial, |error| < 1e-5 rad (no libm call)."""
    ax, ay = abs(x), abs(y)
    big, small = max(ax, ay), min(ax, ay)
    if big == 0.0:
        return 0.0
    a = small / big
    s = a * a
    r = (((-0.0117212 * s + 0.05265332) * s - 0.11643287) * s + 0.19354346) * s - 0.33262347
    r = (r * s + 0.99997726) * a
    if ay > ax:
        r = 0.5 * math.pi - r
    if x < 0.0:
        r = math.pi - r
    return -r if y < 0.0 else r


def _half_angle(radius: float, dist: float) -> float:
    """An upper bound of asin(radius / dist), rad (π when the circle holds the sensor)."""
    if dist <= radius * 2.0:
        return math.pi
    x = radius / dist  # ≤ 0.5, where asin(x) ≤ x + 0.2·x³
    return x + 0.2 * x * x * x


def _span(
    theta: float, half: float, base: float, inc: float, n_beams: int, full: float
) -> tuple[int, int, int, int]:
    """Beam index ranges [a0, a1) and [b0, b1) whose directions may lie within theta ± half.

    Beam b points at ``base − b·inc`` (NED angle); ``full`` is 2π/inc beams.
    """
    if half >= math.pi:
        return 0, n_beams, 0, 0
    c = (base - theta) / inc
    c -= full * math.floor(c / full)  # the centre's beam index, in [0, full)
    w = (half + _ATAN_MARGIN_RAD) / inc
    a0, a1 = max(math.floor(c - w), 0), min(math.floor(c + w) + 1, n_beams)
    b0, b1 = 0, 0
    if c + w >= full:  # the part past 2π wraps to the first beams
        b1 = min(math.floor(c + w - full) + 1, n_beams)
    elif c - w < 0.0:  # the part below 0 wraps to the last beams
        b0, b1 = max(math.floor(c - w + full), 0), n_beams
    return a0, a1, b0, b1


def trace_boundary(
    on: float,
    oe: float,
    c: float,
    s: float,
    body: np.ndarray,
    heading: float,
    angle_min: float,
    inc: float,
    res: float,
    t_max: float,
    starts: np.ndarray,
    cells: np.ndarray,
    centres: np.ndarray,
    tiles_n: int,
    tiles_e: int,
    occupied: np.ndarray,
    scratch: np.ndarray,
    out: np.ndarray,
) -> None:
    """First-hit distance (m, ``inf`` for none) of every beam of one pose into ``out``.

    ``(on, oe)`` is the sensor origin relative to the grid corner, m; ``(c, s)`` the cosine and
    sine of the robot yaw; ``body`` the (B, 2) body-frame beam directions (with the mount yaw);
    ``heading`` the robot yaw + mount yaw, rad (beam b's NED angle is
    ``heading − angle_min − b·inc``, with ``angle_min`` and ``inc`` the ROS angle of beam 0 and
    the increment, rad); ``res`` and ``t_max`` the cell edge and the range limit, m;
    ``starts, cells, centres, tiles_n, tiles_e, occupied`` the :class:`BoundaryIndex`;
    ``scratch`` a (3, B + :data:`BLOCK`) float64 work array (per beam 1/dN, 1/dE and the
    running first hit); ``out`` the (B,) result.
    """
    n_beams = body.shape[0]
    h, w = occupied.shape
    inv_n, inv_e, best = scratch[0], scratch[1], scratch[2]
    aligned = False  # a beam parallel to a grid axis: the exact branchy slab test (_slabs)
    for b in range(n_beams):
        dn = c * body[b, 0] - s * body[b, 1]
        de = s * body[b, 0] + c * body[b, 1]
        aligned |= dn == 0.0 or de == 0.0
        inv_n[b] = 1.0 / dn if dn != 0.0 else math.inf
        inv_e[b] = 1.0 / de if de != 0.0 else math.inf
        best[b] = math.inf
    for b in range(n_beams, n_beams + BLOCK):  # the block path's spill-over lanes
        inv_n[b], inv_e[b], best[b] = 0.0, 0.0, math.inf
    si, sj = math.floor(on / res), math.floor(oe / res)
    if 0 <= si < h and 0 <= sj < w and occupied[si, sj]:
        for b in range(n_beams):
            out[b] = 0.0
        return
    base = heading - angle_min
    full = 2.0 * math.pi / inc
    tile_m = TILE_CELLS * res
    ti0, tj0 = math.floor(on / tile_m), math.floor(oe / tile_m)
    polar = np.empty((3, TILE_CELLS * TILE_CELLS))  # per tile: its runs' _polar values (bound)
    rings = math.ceil(t_max / tile_m) + 1
    for k in range(rings + 1):
        for ti in range(ti0 - k, ti0 + k + 1):
            if ti < 0 or ti >= tiles_n:
                continue
            edge = ti == ti0 - k or ti == ti0 + k
            step = 1 if edge else 2 * k
            tj = tj0 - k
            while tj <= tj0 + k:
                if 0 <= tj < tiles_e:
                    _tile(
                        on,
                        oe,
                        ti,
                        tj,
                        tiles_e,
                        tile_m,
                        base,
                        inc,
                        full,
                        res,
                        t_max,
                        starts,
                        cells,
                        centres,
                        scratch,
                        polar,
                        aligned,
                        n_beams,
                    )
                tj += step if step > 0 else 1
    for b in range(n_beams):
        out[b] = best[b]


def _culled(
    on: float,
    oe: float,
    lo_n: float,
    lo_e: float,
    size: float,
    base: float,
    inc: float,
    full: float,
    t_max: float,
    out: np.ndarray,
) -> bool:
    """Whether the box ``[lo_n, lo_n + size] × [lo_e, lo_e + size]`` (m) can change no beam.

    True when its nearest point is out of range, or when every beam of its angular span
    already hit nearer than that point (occlusion culling).
    """
    gap_n = max(lo_n - on, 0.0, on - (lo_n + size))
    gap_e = max(lo_e - oe, 0.0, oe - (lo_e + size))
    near = math.sqrt(gap_n * gap_n + gap_e * gap_e)  # the box's nearest point to the sensor
    if near >= t_max:
        return True
    if near == 0.0:
        return False
    cn, ce = lo_n + 0.5 * size - on, lo_e + 0.5 * size - oe
    a0, a1, b0, b1 = _span(
        _atan2(ce, cn),
        _half_angle(size * math.sqrt(0.5), math.sqrt(cn * cn + ce * ce)),
        base,
        inc,
        out.shape[0],
        full,
    )
    return _hidden(out, a0, a1, near) and _hidden(out, b0, b1, near)


def _tile(
    on: float,
    oe: float,
    ti: int,
    tj: int,
    tiles_e: int,
    tile_m: float,
    base: float,
    inc: float,
    full: float,
    res: float,
    t_max: float,
    starts: np.ndarray,
    cells: np.ndarray,
    centres: np.ndarray,
    scratch: np.ndarray,
    polar: np.ndarray,
    aligned: bool,
    n_beams: int,
) -> None:
    """Project the runs of tile (ti, tj) onto the beams unless it is culled (module docstring).

    (Culling 16-cell sub-tiles of a tile as well was measured slower: 200 vs 170 µs a scan.)
    """
    k = ti * tiles_e + tj
    first, last = starts[k], starts[k + 1]
    if first == last:
        return
    best = scratch[2, :n_beams]
    if _culled(on, oe, ti * tile_m, tj * tile_m, tile_m, base, inc, full, t_max, best):
        return
    _runs(
        first,
        last,
        on,
        oe,
        base,
        inc,
        full,
        res,
        t_max,
        cells,
        centres,
        scratch,
        polar,
        aligned,
        n_beams,
    )


def _runs(
    first: int,
    last: int,
    on: float,
    oe: float,
    base: float,
    inc: float,
    full: float,
    res: float,
    t_max: float,
    cells: np.ndarray,
    centres: np.ndarray,
    scratch: np.ndarray,
    polar: np.ndarray,
    aligned: bool,
    n_beams: int,
) -> None:
    """Runs ``first..last−1``: their candidate beams (:func:`_polar`), then the slab tests.

    A span of at most :data:`BLOCK` beams (most of them: a far run covers one to three beams)
    goes through :func:`_slab_block`, a fixed-width, branch-free block the compiler unrolls and
    vectorises; wider spans through :func:`_slab_span`. Testing a beam outside a run's span is
    harmless (the entry found is a true entry into an occupied rectangle, never nearer than the
    first hit), so the block may run past the span.
    """
    m = last - first
    _polar(
        centres[0, first:last],
        centres[1, first:last],
        centres[2, first:last],
        on,
        oe,
        base,
        inc,
        full,
        polar[0, :m],
        polar[1, :m],
        polar[2, :m],
    )
    inv_n, inv_e, best = scratch[0], scratch[1], scratch[2]
    for q in range(first, last):
        lo, hi, near_cell = polar[0, q - first], polar[1, q - first], polar[2, q - first]
        if near_cell >= t_max:
            continue
        i, j, j1 = cells[q, 0], cells[q, 1], cells[q, 2]
        a0, a1 = max(int(lo), 0), min(int(hi), n_beams)
        if aligned:
            _slabs(i, j, j1, on, oe, res, t_max, a0, a1, inv_n, inv_e, best)
        elif a1 - a0 <= BLOCK:
            if a0 < a1:
                _slab_block(i, j, j1, on, oe, res, t_max, a0, inv_n, inv_e, best)
        else:
            _slab_span(i, j, j1, on, oe, res, t_max, a0, a1, inv_n, inv_e, best)
        b0, b1 = 0, 0
        if hi >= full:  # the part past 2π wraps to the first beams
            b1 = min(math.floor(hi - full) + 1, n_beams)
        elif lo < 0.0:  # the part below 0 wraps to the last beams
            b0, b1 = max(math.floor(lo + full), 0), n_beams
        if b0 < b1:
            if aligned:
                _slabs(i, j, j1, on, oe, res, t_max, b0, b1, inv_n, inv_e, best)
            else:
                _slab_span(i, j, j1, on, oe, res, t_max, b0, b1, inv_n, inv_e, best)


def _hidden(out: np.ndarray, b0: int, b1: int, near: float) -> bool:
    """Whether beams b0..b1−1 all hit nearer than ``near`` already."""
    for b in range(b0, b1):  # noqa: SIM110 - a generator would not compile in numba
        if out[b] > near:
            return False
    return True


def _polar(
    cn_all: np.ndarray,
    ce_all: np.ndarray,
    radius: np.ndarray,
    on: float,
    oe: float,
    base: float,
    inc: float,
    full: float,
    plo: np.ndarray,
    phi: np.ndarray,
    pnear: np.ndarray,
) -> None:
    """Candidate beams of cells[first:last]: beam span ``[plo, phi)`` and nearest distance, m.

    The span is in beam indices, floored, before clipping to the fan and wrapping at 2π; the
    distance a lower bound of the run's.

    Branch-free and compiled with fast-math so the loop vectorises. The values only choose
    candidate beams and skip occluded ones, with margins for the approximations (the polynomial
    atan2's 1e-5 rad, fast-math rounding), never a range. A cell whose circumscribed circle holds
    the sensor gets a half-width of the whole fan.
    """
    inv_inc, inv_full = 1.0 / inc, 1.0 / full
    for q in range(cn_all.shape[0]):
        cn = cn_all[q] - on
        ce = ce_all[q] - oe
        ax, ay = abs(cn), abs(ce)
        big, small = max(ax, ay), min(ax, ay)
        a = small / (big + 1e-300)
        t = a * a
        r = (((-0.0117212 * t + 0.05265332) * t - 0.11643287) * t + 0.19354346) * t - 0.33262347
        r = (r * t + 0.99997726) * a
        r = 0.5 * math.pi - r if ay > ax else r
        r = math.pi - r if cn < 0.0 else r
        theta = -r if ce < 0.0 else r
        d = math.sqrt(cn * cn + ce * ce)
        rad = radius[q]
        x = rad / (d + 1e-300)  # asin(x) ≤ x + 0.2·x³ for x ≤ 0.5
        half = x + 0.2 * x * x * x if d > 2.0 * rad else 2.0 * math.pi
        c = (base - theta) * inv_inc
        c -= full * math.floor(c * inv_full)
        w = (half + _ATAN_MARGIN_RAD) * inv_inc
        plo[q] = math.floor(c - w)
        phi[q] = math.floor(c + w) + 1.0
        pnear[q] = d - rad - 1e-6 * (1.0 + d)


def _slabs(
    i: int,
    j: int,
    j1: int,
    on: float,
    oe: float,
    res: float,
    t_max: float,
    b0: int,
    b1: int,
    inv_n: np.ndarray,
    inv_e: np.ndarray,
    best: np.ndarray,
) -> None:
    """Beams b0..b1−1 against the closed rectangle of row i, columns j..j1: keep the nearer entry.

    The reference form, with a branch per axis: exact also for a beam parallel to an axis
    (``1/d = inf``), where the branch-free :func:`_slab_span` would form ``0·inf``.
    """
    for b in range(b0, b1):
        pn, pe = inv_n[b], inv_e[b]
        if pn != math.inf:
            ta = ((i + (0 if pn > 0 else 1)) * res - on) * pn
            tb = ((i + (1 if pn > 0 else 0)) * res - on) * pn
        elif i * res <= on <= (i + 1) * res:
            ta, tb = -math.inf, math.inf
        else:
            continue
        if pe != math.inf:
            tc = ((j if pe > 0 else j1 + 1) * res - oe) * pe
            td = ((j1 + 1 if pe > 0 else j) * res - oe) * pe
        elif j * res <= oe <= (j1 + 1) * res:
            tc, td = -math.inf, math.inf
        else:
            continue
        enter, leave = max(ta, tc, 0.0), min(tb, td)
        if enter <= leave and enter < best[b] and enter < t_max:
            best[b] = enter


def _slab_span(
    i: int,
    j: int,
    j1: int,
    on: float,
    oe: float,
    res: float,
    t_max: float,
    b0: int,
    b1: int,
    inv_n: np.ndarray,
    inv_e: np.ndarray,
    best: np.ndarray,
) -> None:
    """:func:`_slabs` without branches, for beams not parallel to an axis (finite 1/d).

    The same products as :func:`_slabs` (``((i + o)·r − origin)·(1/d)``), the near and far
    plane of each axis picked by min/max instead of by the sign of ``d``: bit-identical.
    """
    n_lo, n_hi = i * res - on, (i + 1) * res - on
    e_lo, e_hi = j * res - oe, (j1 + 1) * res - oe
    for b in range(b0, b1):
        _slab_one(n_lo, n_hi, e_lo, e_hi, t_max, b, inv_n, inv_e, best)


def _slab_block(
    i: int,
    j: int,
    j1: int,
    on: float,
    oe: float,
    res: float,
    t_max: float,
    b0: int,
    inv_n: np.ndarray,
    inv_e: np.ndarray,
    best: np.ndarray,
) -> None:
    """:func:`_slab_span` over exactly :data:`BLOCK` beams from ``b0`` (unrolled, vectorised)."""
    n_lo, n_hi = i * res - on, (i + 1) * res - on
    e_lo, e_hi = j * res - oe, (j1 + 1) * res - oe
    for b in range(b0, b0 + BLOCK):
        _slab_one(n_lo, n_hi, e_lo, e_hi, t_max, b, inv_n, inv_e, best)


def _slab_one(
    n_lo: float,
    n_hi: float,
    e_lo: float,
    e_hi: float,
    t_max: float,
    b: int,
    inv_n: np.ndarray,
    inv_e: np.ndarray,
    best: np.ndarray,
) -> None:
    """Beam b's entry into the box of sensor-relative planes n_lo < n_hi, e_lo < e_hi (m)."""
    t1, t2 = n_lo * inv_n[b], n_hi * inv_n[b]
    t3, t4 = e_lo * inv_e[b], e_hi * inv_e[b]
    enter = max(min(t1, t2), min(t3, t4), 0.0)
    leave = min(max(t1, t2), max(t3, t4))
    hit = enter if enter <= leave and enter < t_max else math.inf
    best[b] = min(best[b], hit)


if HAVE_NUMBA:  # numba resolves the callees by their module-level names
    _inline = njit(cache=True, error_model="numpy", inline="always")
    _atan2 = _inline(_atan2)
    _half_angle = _inline(_half_angle)
    _span = _inline(_span)
    _slabs = _inline(_slabs)
    _slab_one = _inline(_slab_one)
    _slab_span = _inline(_slab_span)
    _slab_block = _inline(_slab_block)
    _hidden = _inline(_hidden)
    _polar = njit(cache=True, error_model="numpy", fastmath=True)(_polar)
    _culled = _inline(_culled)
    _runs = _inline(_runs)
    _tile = _inline(_tile)
    trace_boundary = njit(cache=True, error_model="numpy")(trace_boundary)


def _trace_many(
    poses: np.ndarray,
    mount_x: float,
    mount_y: float,
    mount_yaw: float,
    origin_n: float,
    origin_e: float,
    body: np.ndarray,
    angle_min: float,
    inc: float,
    res: float,
    t_max: float,
    starts: np.ndarray,
    cells: np.ndarray,
    centres: np.ndarray,
    tiles_n: int,
    tiles_e: int,
    occupied: np.ndarray,
    out: np.ndarray,
) -> None:
    """:func:`trace_boundary` for P poses (rows of ``out``).

    Per pose, scalar arithmetic only (so a pose's ranges never depend on the others in the
    call). The parallel build spreads the poses over the cores (numba ``prange``, numba's thread
    pool), the serial one runs them in turn.
    """
    for k in _prange(poses.shape[0]):
        scratch = np.empty((3, body.shape[0] + BLOCK))
        yaw = poses[k, 2]
        c, s = math.cos(yaw), math.sin(yaw)
        on = poses[k, 0] + c * mount_x - s * mount_y - origin_n
        oe = poses[k, 1] + s * mount_x + c * mount_y - origin_e
        trace_boundary(
            on,
            oe,
            c,
            s,
            body,
            yaw + mount_yaw,
            angle_min,
            inc,
            res,
            t_max,
            starts,
            cells,
            centres,
            tiles_n,
            tiles_e,
            occupied,
            scratch,
            out[k],
        )


def serial_and_parallel(fn: Callable[..., Any]) -> tuple[Callable[..., Any], Callable[..., Any]]:
    """``fn`` compiled twice (numba, cached): one thread, and ``parallel=True`` (``prange``).

    Each build gets its own copy of the function under its own name, so numba's on-disk cache
    (keyed by the function's name and signature, not by ``parallel``) keeps them apart: with
    one name, one build would load the other's machine code. Without numba: ``fn`` twice.
    """
    if not HAVE_NUMBA:
        return fn, fn
    out = []
    for suffix, parallel in (("_serial", False), ("_parallel", True)):
        copy = types.FunctionType(
            fn.__code__, fn.__globals__, fn.__name__ + suffix, fn.__defaults__, fn.__closure__
        )
        copy.__qualname__ = fn.__qualname__ + suffix
        out.append(njit(cache=True, error_model="numpy", parallel=parallel)(copy))
    return out[0], out[1]


_prange = range
if HAVE_NUMBA:
    from numba import prange as _prange
_trace_serial, _trace_many = serial_and_parallel(_trace_many)
PARALLEL_MIN_POSES = 4  # fewer poses than this run on one thread (no thread-pool wake-up)


def trace_poses(
    grid: OccupancyGrid2D,
    poses: npt.NDArray[np.float64],
    params: BeamGeometry,
    body_dirs: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """Exact first-hit distances (P, B), m (``inf``: none), for (P, 3) robot poses at once.

    Args:
        grid: the truth.
        poses: (P, 3) robot ``[N, E, yaw]`` of the CM (NED m, rad); the sensor sits at the mount
            offset of ``params``.
        params: beam geometry, range limit and mount.
        body_dirs: (B, 2) unit beam directions in the body frame [x forward, y right], with
            the mount yaw (``lidar.beam_directions_body``).
    """
    ix = boundary_index(grid)
    out = np.empty((poses.shape[0], params.n_beams))
    kernel = _trace_many if poses.shape[0] >= PARALLEL_MIN_POSES else _trace_serial
    kernel(
        np.ascontiguousarray(poses, dtype=np.float64),
        params.mount_x_m,
        params.mount_y_m,
        params.mount_yaw_rad,
        float(grid.origin_ne[0]),
        float(grid.origin_ne[1]),
        body_dirs,
        params.angle_min_rad,
        params.angle_increment_rad,
        grid.resolution_m,
        params.range_max_m,
        *ix,  # the BoundaryIndex fields, in the kernel's order
        out,
    )
    return out
