"""Hokuyo UTM-30LX ray model: beam geometry in DESIGN.md's scan order and a fast 2-D ray caster.

Scan order (DESIGN.md, everywhere): ``scan[i]`` is SCIP step i = ROS ``ranges[i]``, at the ROS
angle ``α_i = angle_min + i·increment`` (counter-clockwise, left positive); with the UTM-30LX
defaults ``α_i = −135° + 0.25°·i`` and ``i = 540`` is straight ahead, so a wall on the robot's
**right** shows at **low** indices. The thesis's scan angle (positive right) is ``ψaz = −α``, and
a beam's NED heading is ``yaw + mount_yaw + ψaz``.

:func:`cast_scan` intersects every beam with an :class:`~corobot_env.worlds.grid.OccupancyGrid2D`
(occupied cells are solid squares) in the N-E plane. It sphere-traces on the grid's distance
field while far from obstacles and walks cell by cell (Amanatides-Woo) near them, so the range
is the exact distance to the first occupied square along the beam. No return (nothing before
``range_max``, or outside the grid), a return nearer than ``range_min`` and a dropout all give
``range_max`` in ``ranges`` and ``False`` in ``valid`` (DESIGN.md no-return rule). Noise and
dropouts come only from the ``numpy.random.Generator`` passed in.

Backends (all exact, equal to rounding; ``docs/env-models.md`` has the measurements): by default
the boundary-cell cast of :mod:`.lidar_boundary` (numba; each nearby obstacle square projected
onto the beam fan, ~3× faster than marching on the campus world), the marching numba kernel
above (``backend="numba"``, the reference it is tested against), and a vectorised numpy version
of the marching rule (``backend="numpy"``, used automatically without numba).

>>> import numpy as np
>>> angles = np.degrees(beam_angles(LidarParams()))
>>> float(angles[0]), float(angles[540]), float(angles[1080])
(-135.0, 0.0, 135.0)
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from corobot_env.core.records import require_numbers
from corobot_env.envs.kinematics import ModelError
from corobot_env.worlds.grid import OccupancyGrid2D

try:  # numba is optional: the numpy fallback gives the same ranges, only slower.
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - exercised only where numba is absent
    HAVE_NUMBA = False

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

BACKENDS = ("auto", "boundary", "numba", "numpy")

__all__ = [
    "BACKENDS",
    "HAVE_NUMBA",
    "LidarParams",
    "beam_angles",
    "beam_directions_body",
    "cast_scan",
    "sensor_rays",
    "step_table",
]


@dataclass(frozen=True)
class LidarParams:
    """UTM-30LX scan geometry, limits, noise and mount (SI units, radians).

    Defaults (sources in ``docs/env-models.md``): 1081 beams over 270° at 0.25°, 40 Hz;
    ``range_min_m`` 0.1 m (the specified minimum; 0.01 m is only the device's minimum code);
    ``range_max_m`` 30 m (guaranteed range; the device reports up to 60 m); noise σ 10 mm up to
    10 m and 50/3 mm beyond (the datasheet's ±30 mm and ±50 mm accuracy read as 3σ bounds);
    dropouts off. Mount 0.15 m ahead of the CM, level, facing forward (CoroWare's
    ``corobot_state_tf`` base_link → laser transform); the env sets it from the rig.
    ``LidarParams.ros_driver_180()`` is the 180° scan the Corobot's old ROS driver produced.

    Attributes:
        n_beams: beams per scan.
        angle_min_rad: ROS angle of beam 0 (counter-clockwise, left positive), rad.
        angle_increment_rad: ROS angle step between beams, rad (> 0).
        rate_hz: scans per second.
        range_min_m: nearest valid return, m.
        range_max_m: farthest valid return, m; also the value of invalid beams.
        sigma_near_m: range noise σ up to ``near_far_split_m``, m.
        sigma_far_m: range noise σ beyond ``near_far_split_m``, m.
        near_far_split_m: where the noise σ changes, m.
        dropout_prob: probability that a valid return is lost, per beam and scan.
        mount_x_m: sensor position ahead of the CM, body x, m.
        mount_y_m: sensor position right of the CM, body y, m.
        mount_yaw_rad: sensor boresight relative to body x, rad, clockwise positive.
    """

    n_beams: int = 1081
    angle_min_rad: float = math.radians(-135.0)
    angle_increment_rad: float = math.radians(0.25)
    rate_hz: float = 40.0
    range_min_m: float = 0.1
    range_max_m: float = 30.0
    sigma_near_m: float = 0.010
    sigma_far_m: float = 0.050 / 3.0
    near_far_split_m: float = 10.0
    dropout_prob: float = 0.0
    mount_x_m: float = 0.15
    mount_y_m: float = 0.0
    mount_yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        require_numbers(
            self,
            ModelError,
            finite=("angle_min_rad", "mount_x_m", "mount_y_m", "mount_yaw_rad"),
            positive=("angle_increment_rad", "rate_hz", "range_max_m", "near_far_split_m"),
            non_negative=("range_min_m", "sigma_near_m", "sigma_far_m"),
        )
        if not (isinstance(self.n_beams, (int, np.integer)) and self.n_beams >= 1):
            raise ModelError(f"LidarParams.n_beams must be an integer ≥ 1, got {self.n_beams!r}")
        if self.range_min_m >= self.range_max_m:
            raise ModelError(
                f"LidarParams.range_min_m ({self.range_min_m}) must be below range_max_m "
                f"({self.range_max_m}); the UTM-30LX uses 0.1 and 30"
            )
        if self.field_of_view_rad > 2 * math.pi + 1e-9:
            raise ModelError(
                f"LidarParams: {self.n_beams} beams × {math.degrees(self.angle_increment_rad)}° "
                f"span {math.degrees(self.field_of_view_rad):.2f}° > 360°; reduce n_beams or the "
                "increment"
            )
        if not (0.0 <= self.dropout_prob <= 1.0):
            raise ModelError(
                f"LidarParams.dropout_prob must be in [0, 1], got {self.dropout_prob!r}"
            )

    @classmethod
    def ros_driver_180(cls, **overrides: float) -> LidarParams:
        """The 180° scan (721 beams, −90°…+90°) of the Corobot's old ROS ``hokuyo_node`` setup."""
        kwargs: dict = {"n_beams": 721, "angle_min_rad": math.radians(-90.0)}
        kwargs.update(overrides)
        return cls(**kwargs)

    @property
    def angle_max_rad(self) -> float:
        """ROS angle of the last beam, rad."""
        return self.angle_min_rad + (self.n_beams - 1) * self.angle_increment_rad

    @property
    def field_of_view_rad(self) -> float:
        """Angle between the first and last beam, rad (270° for the UTM-30LX)."""
        return (self.n_beams - 1) * self.angle_increment_rad

    @property
    def scan_period_s(self) -> float:
        """Time per scan, s (25 ms at 40 Hz)."""
        return 1.0 / self.rate_hz


def beam_angles(params: LidarParams) -> FloatArray:
    """(B,) ROS beam angles, rad, in scan order: ``angle_min + i·increment`` (left positive)."""
    idx = np.arange(params.n_beams, dtype=np.float64)
    return np.asarray(params.angle_min_rad + params.angle_increment_rad * idx, dtype=np.float64)


@functools.lru_cache(maxsize=16)
def _body_dirs(params: LidarParams) -> FloatArray:
    alpha = beam_angles(params)
    psi_az = -alpha + params.mount_yaw_rad  # thesis scan angle, positive right, plus the mount
    out = np.stack([np.cos(psi_az), np.sin(psi_az)], axis=-1)
    out.setflags(write=False)
    return out


def beam_directions_body(params: LidarParams) -> FloatArray:
    """(B, 2) unit beam directions in the body frame ``[x forward, y right]`` (with mount yaw)."""
    return _body_dirs(params).copy()


def _origins(p: FloatArray, c: FloatArray, s: FloatArray, params: LidarParams) -> FloatArray:
    mx, my = params.mount_x_m, params.mount_y_m
    return np.stack([p[..., 0] + c * mx - s * my, p[..., 1] + s * mx + c * my], axis=-1)


def sensor_rays(pose: npt.ArrayLike, params: LidarParams) -> tuple[FloatArray, FloatArray]:
    """Where each beam starts and points, in NED (for rendering, registration and tests).

    Args:
        pose: (…, 3) robot ``[N, E, yaw]``, NED m and rad.
        params: beam geometry and mount.

    Returns:
        ``(origins, directions)``: (…, 2) sensor ``[N, E]`` positions, m, and (…, B, 2) unit beam
        directions ``[dN, dE]`` in scan order.
    """
    p = np.asarray(pose, dtype=np.float64)
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    origins = _origins(p, c, s, params)
    body = _body_dirs(params)
    c, s = c[..., None], s[..., None]
    dn = c * body[:, 0] - s * body[:, 1]
    de = s * body[:, 0] + c * body[:, 1]
    return origins, np.stack([dn, de], axis=-1)


def cast_scan(
    grid: OccupancyGrid2D,
    pose: npt.ArrayLike,
    params: LidarParams,
    rng: np.random.Generator | None = None,
    *,
    backend: str = "auto",
) -> tuple[FloatArray, BoolArray]:
    """Simulate one UTM-30LX scan per pose against ``grid``.

    Args:
        grid: the truth, occupied cells in the N-E plane.
        pose: (…, 3) robot ``[N, E, yaw]`` (NED m, rad clockwise from North) of the CM; the
            sensor sits at the mount offset from it.
        params: beam geometry, limits, noise and mount.
        rng: the env's generator for noise and dropouts; ``None`` gives the exact ranges.
        backend: ``"auto"`` (``"boundary"`` if numba is available, else ``"numpy"``),
            ``"boundary"`` (the boundary-cell cast, :mod:`.lidar_boundary`), ``"numba"`` (the
            marching kernel) or ``"numpy"`` (the marching rule, vectorised); all exact.

    Returns:
        ``(ranges, valid)``: (…, B) float64 ranges, m, from the sensor origin along each beam,
        in scan order; (…, B) bool validity. Invalid beams read ``range_max_m``.
    """
    p = np.asarray(pose, dtype=np.float64)
    if p.shape[-1:] != (3,) or not np.all(np.isfinite(p)):
        raise ModelError(
            f"cast_scan pose must be finite with shape (..., 3) [N, E, yaw], got {p.shape}"
        )
    exact = _trace(grid, p.reshape(-1, 3), params, backend)
    ranges, valid = _finish(exact, params, rng)
    shape = p.shape[:-1] + (params.n_beams,)
    return ranges.reshape(shape), valid.reshape(shape)


def _trace(
    grid: OccupancyGrid2D, poses: FloatArray, params: LidarParams, backend: str
) -> FloatArray:
    """Exact first-hit distances (P, B), m, for (P, 3) poses; ``inf`` where nothing is hit."""
    if backend not in BACKENDS:
        raise ModelError(f"cast_scan backend must be one of {BACKENDS}, got {backend!r}")
    if backend in ("boundary", "numba") and not HAVE_NUMBA:
        raise ModelError(f"cast_scan backend={backend!r} needs numba installed (pip install numba)")
    res, t_max = grid.resolution_m, params.range_max_m
    if backend in ("auto", "boundary") and HAVE_NUMBA:
        from corobot_env.envs.lidar_boundary import trace_poses

        return trace_poses(grid, poses, params, _body_dirs(params))
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    rel = _origins(poses, c, s, params) - grid.origin_ne
    table = grid.cached("lidar_step_table", lambda: step_table(grid))
    if backend == "numpy" or not HAVE_NUMBA:
        origins, dirs = sensor_rays(poses, params)
        rel = origins - grid.origin_ne
        return _trace_numpy(rel, dirs.reshape(-1, 2), table, res, t_max).reshape(dirs.shape[:2])
    body = _body_dirs(params)
    out = np.empty((poses.shape[0], params.n_beams))
    for k in range(poses.shape[0]):
        _trace_pose(rel[k, 0], rel[k, 1], c[k], s[k], body, table, res, t_max, out[k])
    return out


def _finish(
    exact: FloatArray, params: LidarParams, rng: np.random.Generator | None
) -> tuple[FloatArray, BoolArray]:
    """Exact first hits (…, B) → (ranges, valid) with noise and dropouts drawn from ``rng``.

    Draws (when enabled): one normal per beam for the range noise, then one uniform per beam
    for dropouts; :func:`finish_ranges` does the arithmetic.
    """
    noise = rng is not None and (params.sigma_near_m > 0 or params.sigma_far_m > 0)
    drop = rng is not None and params.dropout_prob > 0
    flat = np.ascontiguousarray(exact, dtype=np.float64).reshape(-1)
    z = rng.standard_normal(flat.shape) if noise and rng is not None else _NO_DRAWS
    u = rng.random(flat.shape) if drop and rng is not None else _NO_DRAWS
    ranges = np.empty_like(flat)
    valid = np.empty(flat.shape, dtype=np.bool_)
    finish_ranges(flat, z, u, *finish_params(params), noise, drop, ranges, valid)
    return ranges.reshape(exact.shape), valid.reshape(exact.shape)


_NO_DRAWS = np.zeros(0)


def finish_params(params: LidarParams) -> tuple[float, float, float, float, float, float, float]:
    """:func:`finish_ranges`' scalar arguments of ``params``.

    ``(range_min, range_max, largest float below range_max, near/far split, σ near, σ far,
    dropout probability)``: m, m, m, m, m, m, —.
    """
    return (
        params.range_min_m,
        params.range_max_m,
        float(np.nextafter(params.range_max_m, 0.0)),
        params.near_far_split_m,
        params.sigma_near_m,
        params.sigma_far_m,
        params.dropout_prob,
    )


def finish_ranges(
    exact: np.ndarray,
    z: np.ndarray,
    u: np.ndarray,
    range_min: float,
    range_max: float,
    upper: float,
    split: float,
    sigma_near: float,
    sigma_far: float,
    dropout: float,
    noise: bool,
    drop: bool,
    out_ranges: np.ndarray,
    out_valid: np.ndarray,
) -> None:
    """Validity, range noise and dropouts of one flat run of beams, into ``out_*``.

    A beam is valid when ``range_min ≤ exact < range_max``; an invalid one reads
    ``range_max``. With ``noise``, a valid range gets ``σ·z[b]`` (σ near or far of ``split``)
    and is clipped into ``[range_min, upper]``; with ``drop``, a beam with ``u[b] < dropout``
    is invalid. ``z`` standard normals, ``u`` uniforms on [0, 1), one per beam (read only when
    used). The env (:mod:`.batch`) and :func:`cast_scan` both call this.
    """
    for b in range(exact.shape[0]):
        e = exact[b]
        ok = e >= range_min and e < range_max
        r = e if ok else range_max
        if noise:
            noisy = r + (sigma_near if r <= split else sigma_far) * z[b]
            if ok:
                r = min(max(noisy, range_min), upper)
        if drop:
            ok = ok and u[b] >= dropout
            if not ok:
                r = range_max
        out_ranges[b] = r
        out_valid[b] = ok


# Step table: per cell, a radius (in units of resolution/16) that is free around EVERY point
# of the cell: floor(16 (edt − √2 r) / r), so stepping by it can never enter an occupied square
# (a point is at most r/√2 from its cell centre, and a square's points at most r/√2 from its
# centre). OCCUPIED marks occupied cells; values below one cell (16) mean "walk cell by cell".
OCCUPIED = np.uint16(0xFFFF)
_UNITS = 16


def step_table(grid: OccupancyGrid2D) -> npt.NDArray[np.uint16]:
    """(H, W) uint16 ray-caster step table of ``grid`` (see the comment above); read-only.

    Built in row blocks (bounded memory); 1/1000 of a cell is taken off before rounding down,
    so the float32 distance field's rounding can never make a step too long.
    """
    r = grid.resolution_m
    dist = grid.distance_m
    q = np.empty(dist.shape, dtype=np.uint16)
    for i in range(0, dist.shape[0], 1024):
        block = dist[i : i + 1024].astype(np.float64)
        units = (block - math.sqrt(2.0) * r) * (_UNITS / r) - 1e-3 * _UNITS
        q[i : i + 1024] = np.floor(np.clip(units, 0.0, 0xFFFE))
    q[q < _UNITS] = 0
    q[grid.occupied] = OCCUPIED
    q.setflags(write=False)
    return q


def _box_span(
    on: float, oe: float, dn: float, de: float, n_hi: float, e_hi: float
) -> tuple[float, float]:
    """Ray parameters where a ray from (on, oe) (grid-relative, m) enters and leaves the grid."""
    t0, t1 = 0.0, math.inf
    if dn == 0.0:
        if on < 0.0 or on >= n_hi:
            return math.inf, -math.inf
    else:
        a, b = -on / dn, (n_hi - on) / dn
        t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
    if de == 0.0:
        if oe < 0.0 or oe >= e_hi:
            return math.inf, -math.inf
    else:
        a, b = -oe / de, (e_hi - oe) / de
        t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
    return t0, t1


def _cell(x: float, inv: float, n: int) -> int:
    return min(max(math.floor(x * inv), 0), n - 1)


def _ray_step(
    t: float,
    i: int,
    j: int,
    code: int,
    on: float,
    oe: float,
    lane: np.ndarray,
    res: float,
    inv: float,
) -> tuple[float, int, int]:
    """One step of a ray from cell (i, j) at parameter t: a sphere step or a cell walk.

    ``lane`` holds ``[t, t_end, dn, de, 1/dn, 1/de]`` (inverses inf for a zero component).
    """
    dn, de = lane[2], lane[3]
    if code >= _UNITS:  # sphere step: the table guarantees this much free space
        t += code * (res / _UNITS)
        return t, math.floor((on + t * dn) * inv), math.floor((oe + t * de) * inv)
    # cell walk (Amanatides-Woo): into the neighbour the ray enters next
    tn = ((i + (1 if dn > 0 else 0)) * res - on) * lane[4] if dn != 0.0 else math.inf
    te = ((j + (1 if de > 0 else 0)) * res - oe) * lane[5] if de != 0.0 else math.inf
    if tn < te:
        return max(t, tn), i + (1 if dn > 0 else -1), j
    return max(t, te), i, j + (1 if de > 0 else -1)


def _trace_pose(
    on: float,
    oe: float,
    c: float,
    s: float,
    body: np.ndarray,
    table: np.ndarray,
    res: float,
    t_max: float,
    out: np.ndarray,
) -> None:
    """Trace all beams of one pose into ``out`` (first-hit distance, m, or inf).

    ``(on, oe)`` is the sensor origin relative to the grid corner, ``(c, s)`` the cosine and
    sine of the sensor heading, ``body`` the (B, 2) body-frame beam directions. Rays go through
    in ``_LANES`` interleaved lanes, so the CPU overlaps their dependent memory loads; a lane
    takes the next beam when its ray ends.
    """
    h, w = table.shape
    inv = 1.0 / res
    fs = np.zeros((_LANES, 6))  # per lane: t, t_end, dn, de, 1/dn, 1/de
    ij = np.full((_LANES, 3), -1, np.int64)  # per lane: i, j, beam (-1 = idle)
    nxt, busy = 0, 0
    while nxt < body.shape[0] or busy > 0:
        busy = 0
        for k in range(_LANES):
            if ij[k, 2] < 0:
                nxt = _start_lane(fs[k], ij[k], nxt, on, oe, c, s, body, out, h, w, res, t_max)
                if ij[k, 2] < 0:
                    continue
            busy += 1
            code = table[ij[k, 0], ij[k, 1]]
            if code == OCCUPIED:
                out[ij[k, 2]] = fs[k, 0]
                ij[k, 2] = -1
                continue
            t, i, j = _ray_step(fs[k, 0], ij[k, 0], ij[k, 1], code, on, oe, fs[k], res, inv)
            if i < 0 or i >= h or j < 0 or j >= w or t >= fs[k, 1]:
                ij[k, 2] = -1
                continue
            fs[k, 0], ij[k, 0], ij[k, 1] = t, i, j


def _start_lane(
    lane: np.ndarray,
    cell: np.ndarray,
    nxt: int,
    on: float,
    oe: float,
    c: float,
    s: float,
    body: np.ndarray,
    out: np.ndarray,
    h: int,
    w: int,
    res: float,
    t_max: float,
) -> int:
    """Put the next beam that enters the grid into a lane; returns the next beam index."""
    inv = 1.0 / res
    while nxt < body.shape[0]:
        b = nxt
        nxt += 1
        dn = c * body[b, 0] - s * body[b, 1]
        de = s * body[b, 0] + c * body[b, 1]
        out[b] = math.inf
        t, t_end = _box_span(on, oe, dn, de, h * res, w * res)
        t_end = min(t_end, t_max)
        if t <= t_end:
            lane[0], lane[1], lane[2], lane[3] = t, t_end, dn, de
            lane[4] = 1.0 / dn if dn != 0.0 else math.inf
            lane[5] = 1.0 / de if de != 0.0 else math.inf
            cell[0], cell[1], cell[2] = _cell(on + t * dn, inv, h), _cell(oe + t * de, inv, w), b
            return nxt
    return nxt


_LANES = 8

if HAVE_NUMBA:  # compile the kernel; numba resolves the callees by their module-level names
    _jit = njit(cache=True, error_model="numpy")
    finish_ranges = _jit(finish_ranges)
    _box_span = _jit(_box_span)
    _cell = _jit(_cell)
    _ray_step = _jit(_ray_step)
    _start_lane = _jit(_start_lane)
    _trace_pose = _jit(_trace_pose)


def _trace_numpy(
    origins: FloatArray, dirs: FloatArray, table: np.ndarray, res: float, t_max: float
) -> FloatArray:
    """Vectorised numpy version of the same stepping rule over all (P·B) rays."""
    n_rays = dirs.shape[0]
    o = np.repeat(origins, n_rays // origins.shape[0], axis=0)
    h, w = table.shape
    st = _RayState.start(o[:, 0], o[:, 1], dirs[:, 0], dirs[:, 1], (h, w), t_max, res)
    out = np.full(n_rays, np.inf)
    while st.ids.size:
        code = table[st.i, st.j]
        hit = code == OCCUPIED
        out[st.ids[hit]] = st.t[hit]
        st = st.select(~hit).advance(code[~hit], res)
        st = st.select((st.t < st.t_end) & (st.i >= 0) & (st.i < h) & (st.j >= 0) & (st.j < w))
    return out


@dataclass
class _RayState:
    """Active rays of the numpy tracer: grid-relative origins, directions, parameter, cell."""

    ids: npt.NDArray[np.intp]
    on: FloatArray
    oe: FloatArray
    dn: FloatArray
    de: FloatArray
    t: FloatArray
    t_end: FloatArray
    i: npt.NDArray[np.int64]
    j: npt.NDArray[np.int64]

    @classmethod
    def start(
        cls,
        on: FloatArray,
        oe: FloatArray,
        dn: FloatArray,
        de: FloatArray,
        shape: tuple[int, int],
        t_max: float,
        res: float,
    ) -> _RayState:
        t0, t1 = np.zeros_like(on), np.full_like(on, t_max)
        with np.errstate(divide="ignore", invalid="ignore"):
            for o, d, hi in ((on, dn, shape[0] * res), (oe, de, shape[1] * res)):
                a, b = -o / d, (hi - o) / d
                moving = d != 0.0
                t0 = np.where(moving, np.maximum(t0, np.minimum(a, b)), t0)
                t1 = np.where(moving, np.minimum(t1, np.maximum(a, b)), t1)
                t1 = np.where(~moving & ((o < 0.0) | (o >= hi)), -np.inf, t1)
        keep = np.flatnonzero(t0 <= t1)
        t0, inv = t0[keep], 1.0 / res
        i = np.clip(np.floor((on[keep] + t0 * dn[keep]) * inv), 0, shape[0] - 1).astype(np.int64)
        j = np.clip(np.floor((oe[keep] + t0 * de[keep]) * inv), 0, shape[1] - 1).astype(np.int64)
        return cls(keep, on[keep], oe[keep], dn[keep], de[keep], t0, t1[keep], i, j)

    def select(self, mask: BoolArray) -> _RayState:
        return _RayState(*(getattr(self, f)[mask] for f in _RayState.__dataclass_fields__))

    def advance(self, code: np.ndarray, res: float) -> _RayState:
        """One step of every ray: a sphere step where the table allows, else a cell walk."""
        sphere = code >= _UNITS
        t_s = self.t + code * (res / _UNITS)
        pos_n, pos_e = self.dn > 0, self.de > 0
        inv = 1.0 / res
        with np.errstate(divide="ignore", invalid="ignore"):
            tn = np.where(
                self.dn != 0, ((self.i + pos_n) * res - self.on) * (1.0 / self.dn), np.inf
            )
            te = np.where(
                self.de != 0, ((self.j + pos_e) * res - self.oe) * (1.0 / self.de), np.inf
            )
        step_n = tn < te
        t_w = np.maximum(self.t, np.where(step_n, tn, te))
        i_s = np.floor((self.on + t_s * self.dn) * inv).astype(np.int64)
        j_s = np.floor((self.oe + t_s * self.de) * inv).astype(np.int64)
        self.t = np.where(sphere, t_s, t_w)
        self.i = np.where(sphere, i_s, self.i + np.where(step_n, np.where(pos_n, 1, -1), 0))
        self.j = np.where(sphere, j_s, self.j + np.where(step_n, 0, np.where(pos_e, 1, -1)))
        return self
