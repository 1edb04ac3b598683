"""MPPI (model predictive path integral) control, a modern peer of the thesis RHC (``mppi``).

As Nav2's MPPI controller (its default local controller in current releases): every control
period, ``batch`` control sequences of ``horizon`` steps of ``dt_s`` are sampled around the last
solution (Gaussian noise on the two wheel speeds, clipped to the Corobot's wheel limits and
per-step wheel accelerations), rolled out through the differential-drive model, scored by
critics and averaged with softmax weights ``exp(−(S − S_min)/λ)``; the first step is executed
and the sequence shifted. Defaults: 2,000 × 56 at 0.05 s (2.8 s), the Nav2 configuration its
PR 4352 measured at ~11.8 ms per cycle on a laptop CPU.

Critics, per rollout (weights in :class:`MPPIParams`):

- **obstacle**: from the map's distance field (the shared global planner's grid,
  :mod:`.global_plan`: the prior, or online the policy's scans, plus the scans seen):
  a rollout whose footprint touches an obstacle costs ``collision_cost`` from that step on;
  closer than ``footprint + d_s``, ``w_obstacle·(margin − c)²`` per step; never-observed
  space (the shared rule) costs as an obstacle at the footprint.
- **noise**: AR(1)-correlated in time (``noise_corr``), made in the kernel from standard
  normals: white noise per 0.05 s step averages out over a 2.8 s sequence and, clipped by the
  wheel accelerations, barely moves the robot; correlated noise explores whole manoeuvres.
- **path follow / goal**: the cost-to-go (m) of the global planner, its mean along the
  rollout and its value at the end, ``w_path·(mean ctg + ctg(end))``, and
  ``w_goal·mean min(|x − goal|, goal_near_m)`` (pulls onto the goal once near it).
- **twirling**: ``w_twirl·mean|ω|``; **speed**: ``w_speed·mean(v_ref − v)²`` and reversing
  costs ``w_reverse·mean(max(0, −v))``.

The rollouts run in one numba kernel parallel over the batch (``prange``), with a NumPy
fallback when numba is absent (the tests compare both).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.global_plan import CostToGo, GlobalParams, GlobalPlanner
from corobot_env.baselines.obstacles import ObstacleFieldParams, ObstacleFieldPolicy, _check
from corobot_env.baselines.policy import Observation, Overlay, PolicyContext
from corobot_env.core.margins import SAFETY_DISTANCE_M
from corobot_env.terrain.traversable import with_points

F64 = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]

try:  # numba is a core dependency; the fallback keeps the module importable without it
    from numba import njit, prange

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False
    prange = range  # type: ignore[misc]


@dataclass(frozen=True)
class MPPIParams(ObstacleFieldParams):
    """Sampling, critics and limits (SI units), on the baselines' shared parameter block."""

    batch: int = 2000  # sampled control sequences per cycle
    horizon: int = 56  # steps per sequence
    dt_s: float = 0.05  # step of the rollouts, s
    temperature: float = 0.3  # λ of the softmax weights
    sigma_wheel_mps: float = 0.15  # noise on each wheel speed, m/s
    noise_corr: float = 0.9  # AR(1) correlation of the noise from one step to the next
    max_wheel_accel_mps2: float = 1.0  # per-step wheel acceleration limit of the rollouts, m/s²
    v_ref_mps: float = 0.33  # preferred forward speed (capped at the context's v_max), m/s
    w_obstacle: float = 40.0  # per step, × (margin − clearance)² (1/m²)
    collision_cost: float = 1e4  # per step once the footprint touches an obstacle
    w_path: float = 5.0  # × cost-to-go at the rollout's end (1/m)
    w_goal: float = 5.0  # × distance of the end to the goal, within goal_near_m (1/m)
    goal_near_m: float = 1.5  # the goal critic applies this close to the goal, m
    w_twirl: float = 0.3  # × mean |ω| (s/rad)
    w_speed: float = 2.0  # × mean (v_ref − v)² (s²/m²)
    w_reverse: float = 10.0  # × mean backwards speed (s/m)
    field_period_s: float = 1.0  # the scans seen are folded into the fields this often, s
    footprint_discs: int = 1  # 1: the context's footprint disc; n ≥ 2: n discs cover the body
    field_box_m: float = 10.0  # the fields' grid covers start and goal plus this (it grows), m
    pose_margin_m: float = 0.0  # the fused pose's error the hard check allows for, m
    slow_band_m: float = 0.0  # speed cap: full speed this far beyond the hard check (0: off), m
    v_slow_mps: float = 0.5  # speed cap at the hard check's boundary, m/s
    check_plan: bool = False  # roll the averaged sequence out once more; hits → best or brake
    clear_period_s: float = 1.0  # the clearance field takes the scans seen this often, s
    seed: int = 0  # noise stream (reset(seed) overrides)

    def __post_init__(self) -> None:
        if not (isinstance(self.batch, int) and self.batch >= 1):
            raise BaselineError(f"MPPIParams.batch={self.batch!r} must be an integer ≥ 1")
        if not (0.0 <= self.noise_corr < 1.0):
            raise BaselineError(f"MPPIParams.noise_corr={self.noise_corr!r} must be in [0, 1)")
        if not (isinstance(self.footprint_discs, int) and 1 <= self.footprint_discs <= 8):
            raise BaselineError(f"MPPIParams.footprint_discs={self.footprint_discs!r} ∉ 1…8")
        if not (isinstance(self.horizon, int) and self.horizon >= 1):
            raise BaselineError(f"MPPIParams.horizon={self.horizon!r} must be an integer ≥ 1")
        positive = (
            *("dt_s", "temperature", "sigma_wheel_mps", "max_wheel_accel_mps2"),
            *("v_ref_mps", "goal_tolerance_m", "field_period_s", "goal_near_m", "field_box_m"),
            "clear_period_s",
        )
        nonneg = (
            *("w_obstacle", "collision_cost", "w_path", "w_goal", "w_twirl", "w_speed"),
            *("w_reverse", "voxel_m", "unknown_clearance_m", "pose_margin_m", "slow_band_m"),
            "v_slow_mps",
        )
        _check("MPPIParams", self, positive, nonneg)

    @property
    def unknown_border_m(self) -> float:
        """Border of the scan-fold unknown grid (unused: the field's own grid covers it), m."""
        return 8.0


#: Standard-normal quantiles at (i + 0.5) / (Q + 1), i = 0 … Q (Q = 4096), rescaled to unit
#: variance: the kernel's normals interpolate between two neighbours (tails cut at ±3.5σ).
_Q_BITS = 12


def _normal_table() -> F32:
    from scipy.special import ndtri

    q = 1 << _Q_BITS
    x = ndtri((np.arange(q + 1) + 0.5) / (q + 1))
    return np.asarray(x / x.std(), dtype=np.float32)


_QTAB = _normal_table()
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1, _M2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
_STAR = np.uint64(0x2545F4914F6CDD1D)
_S12, _S25, _S27 = np.uint64(12), np.uint64(25), np.uint64(27)
_S30, _S31, _S32, _S44 = np.uint64(30), np.uint64(31), np.uint64(32), np.uint64(44)
_LOW32, _FRAC = np.uint64(0xFFFFFFFF), np.uint64((1 << (32 - _Q_BITS)) - 1)
_QSHIFT = np.uint64(32 - _Q_BITS)


def _seed_stream(seed: np.uint64, k: int) -> np.uint64:  # pragma: no cover - numba
    """splitmix64 of ``seed`` and the rollout index: the rollout's own xorshift state (≠ 0)."""
    z = seed + np.uint64(k + 1) * _GOLDEN
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    z = z ^ (z >> _S31)
    return z | np.uint64(1)


def _next_pair(x: np.uint64, qtab: F32) -> tuple[np.uint64, float, float]:  # pragma: no cover
    """xorshift64* step; its 64 bits → two standard normals from the quantile table."""
    x ^= x >> _S12
    x ^= x << _S25
    x ^= x >> _S27
    r = x * _STAR
    a, b = r >> _S32, r & _LOW32
    ia, ib = a >> _QSHIFT, b >> _QSHIFT
    fa = np.float32(a & _FRAC) * np.float32(1.0 / (1 << (32 - _Q_BITS)))
    fb = np.float32(b & _FRAC) * np.float32(1.0 / (1 << (32 - _Q_BITS)))
    na = qtab[ia] + fa * (qtab[ia + np.uint64(1)] - qtab[ia])
    nb = qtab[ib] + fb * (qtab[ib + np.uint64(1)] - qtab[ib])
    return x, na, nb


if HAVE_NUMBA:
    _seed_stream = njit(cache=True)(_seed_stream)
    _next_pair = njit(cache=True)(_next_pair)


def _rollouts_py(
    pose: F64,
    now: F32,
    u: F32,
    seed: np.uint64,
    qtab: F32,
    sigma: float,
    corr: float,
    vmax: float,
    amax: float,
    track: float,
    dt: float,
    clear: F32,
    ctg: F32,
    origin: F64,
    res: float,
    goal: F64,
    w: F64,
    out_u: F32,
    cost: F64,
) -> None:  # pragma: no cover - the reference the numba kernel is compiled from
    """Roll out ``u + ε`` (K, T, 2 wheel speeds); fill the clipped controls and the costs.

    The rollouts start at ``pose`` with the wheel speeds ``now`` (m/s; the per-step
    acceleration limit starts from them). ``ε`` is AR(1) noise, ``ε_0 = σ·ξ_0``,
    ``ε_t = corr·ε_{t−1} + σ·√(1 − corr²)·ξ_t``, its standard normals ``ξ`` drawn in the
    kernel: rollout ``k``'s own xorshift64* stream seeded by splitmix64(``seed``, k), so the
    draws do not depend on how threads split the batch.
    Arithmetic in float32 (positions relative to the start pose).

    ``w``: footprint, margin, v_ref, w_obstacle, collision_cost, w_path, w_goal, goal_near,
    w_twirl, w_speed, w_reverse (the critics of the module docstring); optionally then the
    body's disc cover: a flag (1: read each disc's clearance as the cell's less the distance
    to the cell's centre, a bound that holds since a distance field is 1-Lipschitz), the
    number of discs and their offsets along the body axis (m, forward positive). Without it:
    one disc at the centre, the cell's clearance as it is.
    """
    k_n, t_n = out_u.shape[0], out_u.shape[1]
    h, wd = clear.shape
    f = np.float32
    sig = f(sigma)
    rho = f(corr)
    b = f(sigma * math.sqrt(1.0 - corr * corr))
    vm, dv, inv_tr, dtf = f(vmax), f(amax * dt), f(1.0 / track), f(dt)
    inv_res = f(1.0 / res)
    # the start in grid units, relative coordinates keep float32 exact enough (cm over 100 m)
    gi0, gj0 = f((pose[0] - origin[0]) / res), f((pose[1] - origin[1]) / res)
    gn, ge = f(goal[0] - pose[0]), f(goal[1] - pose[1])
    foot, margin, v_ref = f(w[0]), f(w[1]), f(w[2])
    w_obs, w_hit, w_path, near = f(w[3]), f(w[4]), f(w[5]), f(w[7])
    w_tw, w_sp, w_rev = f(w[8] / t_n), f(w[9] / t_n), f(w[10] / t_n)
    w_pm, w_gm = f(w[5] / t_n), f(w[6] / t_n)
    c0, s0 = f(math.cos(pose[2])), f(math.sin(pose[2]))
    near2 = near * near
    lip, n_disc = f(0.0), 1
    if w.shape[0] > 12:
        lip, n_disc = f(w[11]), int(w[12])
    offs = np.zeros(max(n_disc, 1), dtype=np.float32)  # the discs' offsets, m (forward +)
    for q in range(n_disc):
        offs[q] = f(w[13 + q]) if w.shape[0] > 13 + q else f(0.0)
    lip_res, half = lip * f(res), f(0.5)
    for k in prange(k_n):
        x = np.uint64(_seed_stream(seed, k))  # (np.uint64: a no-op compiled, a type in Python)
        x, xl, xr = _next_pair(x, qtab)
        el, er = sig * xl, sig * xr
        n, e, ch, sh = f(0.0), f(0.0), c0, s0  # position and the heading's cos, sin
        vl_prev, vr_prev = now[0], now[1]  # the wheel speeds commanded last
        s = f(0.0)
        hit = False
        g = f(0.0)
        for t in range(t_n):
            if t > 0:
                x, xl, xr = _next_pair(np.uint64(x), qtab)
                el = rho * el + b * xl
                er = rho * er + b * xr
            vl = min(max(u[t, 0] + el, -vm), vm)
            vr = min(max(u[t, 1] + er, -vm), vm)
            vl = min(max(vl, vl_prev - dv), vl_prev + dv)
            vr = min(max(vr, vr_prev - dv), vr_prev + dv)
            vl_prev, vr_prev = vl, vr
            out_u[k, t, 0] = vl
            out_u[k, t, 1] = vr
            v = f(0.5) * (vl + vr)
            om = (vl - vr) * inv_tr
            # turn the heading by a = ω·dt (|a| ≤ 2·v_max/track·dt ≈ 0.14 rad): sin and cos to
            # 5th / 6th order, error < 1e-6, no transcendental call per step
            a = om * dtf
            a2 = a * a
            ca = f(1.0) - a2 * (f(0.5) - a2 * f(1.0 / 24.0))
            sa = a * (f(1.0) - a2 * (f(1.0 / 6.0) - a2 * f(1.0 / 120.0)))
            ch, sh = ch * ca - sh * sa, sh * ca + ch * sa
            n += v * ch * dtf
            e += v * sh * dtf
            i = int(math.floor(gi0 + n * inv_res))  # noqa: RUF046 (numba wants the int)
            j = int(math.floor(gj0 + e * inv_res))  # noqa: RUF046
            ii = min(max(i, 0), h - 1)
            jj = min(max(j, 0), wd - 1)
            c = f(1e9)
            for q in range(n_disc):
                fi = gi0 + (n + offs[q] * ch) * inv_res
                fj = gj0 + (e + offs[q] * sh) * inv_res
                iq = int(math.floor(fi))  # noqa: RUF046
                jq = int(math.floor(fj))  # noqa: RUF046
                cq = f(0.0)
                if 0 <= iq < h and 0 <= jq < wd:
                    di, dj = fi - f(iq) - half, fj - f(jq) - half
                    cq = clear[iq, jq] - lip_res * f(math.sqrt(di * di + dj * dj))
                c = min(c, cq)
            if hit or c < foot:
                hit = True
                s += w_hit
            elif c < margin:
                s += w_obs * (margin - c) * (margin - c)
            s += w_tw * abs(om) + w_sp * (v_ref - v) * (v_ref - v) + w_rev * max(f(0.0), -v)
            g = ctg[ii, jj]
            s += w_pm * g  # the mean cost-to-go: sooner closer is better
            dg2 = (n - gn) * (n - gn) + (e - ge) * (e - ge)
            s += w_gm * (math.sqrt(dg2) if dg2 < near2 else near)  # continuous at the radius
        s += w_path * g  # and where the rollout ends
        cost[k] = s


def _weighted_py(out_u: F32, weights: F64, u: F32) -> None:  # pragma: no cover - numba
    """``u[t] = Σ_k weights[k]·out_u[k, t]`` (the softmax update; serial, row by row)."""
    k_n, t_n = out_u.shape[0], out_u.shape[1]
    acc = np.zeros((t_n, 2))
    for k in range(k_n):
        wk = weights[k]
        if wk == 0.0:
            continue
        for t in range(t_n):
            acc[t, 0] += wk * out_u[k, t, 0]
            acc[t, 1] += wk * out_u[k, t, 1]
    for t in range(t_n):
        u[t, 0] = acc[t, 0]
        u[t, 1] = acc[t, 1]


_rollouts: Any = None
_rollout_one: Any = None  # the same kernel serial: one noise-free rollout starts no threads
_weighted: Any = _weighted_py
if HAVE_NUMBA:
    _rollouts = njit(cache=True, parallel=True, fastmath=True)(_rollouts_py)
    _rollout_one = njit(cache=True, fastmath=True)(_rollouts_py)
    _weighted = njit(cache=True)(_weighted_py)


def _rollouts_numpy(*args: Any) -> None:
    """The same rollouts without numba (plain Python loops; ``prange`` runs as ``range``)."""
    with np.errstate(over="ignore"):  # the xorshift's uint64 products wrap by design
        _rollouts_py(*args)


def filled_ctg(ctg: CostToGo) -> F32:
    """The field with every cut-off cell given its nearest finite cell's value + 10 × distance.

    The rollouts read it everywhere: a rollout ending off the traversable cells still ranks by
    how far it is from them.
    """
    finite = np.isfinite(ctg.ctg_m)
    if not finite.any():
        return np.zeros(ctg.ctg_m.shape, dtype=np.float32)
    dist, idx = ndimage.distance_transform_edt(
        ~finite, sampling=ctg.grid.resolution_m, return_indices=True
    )
    near = ctg.ctg_m[idx[0], idx[1]]
    return np.asarray(np.where(finite, ctg.ctg_m, near + 10.0 * dist), dtype=np.float32)


def body_discs(context: PolicyContext, n: int) -> tuple[float, list[float]]:
    """The discs the rollouts check: (radius m, offsets along the body axis m, forward +).

    ``n == 1`` or a robot without a profile rectangle: the context's footprint disc at the
    centre. Otherwise ``n`` equal discs centred on the axis cover the profile's footprint
    rectangle (length L, width W): offsets ``L/2·((2k + 1)/n − 1)``, radius
    ``√((L/2n)² + (W/2)²)`` (0.231 m for the Jackal with 3, against its 0.333 m circumscribed
    disc: a narrow gap the body fits through lengthwise is not refused).
    """
    if n <= 1 or context.robot == "corobot":
        return float(context.footprint_radius_m), [0.0]
    from corobot_env.envs.robots import robot_profile

    drive = robot_profile(context.robot).drive
    length, width = drive.length_m, drive.width_m
    offsets = [0.5 * length * ((2 * k + 1) / n - 1.0) for k in range(n)]
    return math.hypot(0.5 * length / n, 0.5 * width), offsets


class _Within:
    """Sensed points (isolevel 0) read as ``min(distance, upper_m)``: a bounded tree search.

    The fields need the clearance only up to ``upper_m`` (every cell beyond costs the same and
    passes every check), and a bounded nearest-neighbour search over a grid of queries is
    several times cheaper than an unbounded one on a cluttered map.
    """

    def __init__(self, points: Any, upper_m: float) -> None:
        self.points, self.upper_m = points, float(upper_m)

    def distance(self, ned: F64) -> F64:
        """(..., 3) NED points → (...,) the distance to the nearest point, at most ``upper_m``."""
        within = getattr(self.points, "raw_distance_within", None)
        d = within(ned, self.upper_m) if within is not None else self.points.distance(ned)
        return np.asarray(np.minimum(d, self.upper_m), dtype=np.float64)


class MPPIPolicy(ObstacleFieldPolicy):
    """MPPI over the shared global planner's fields (see the module docstring).

    Args:
        params: settings (defaults when None); limits come from the context.
    """

    params: MPPIParams

    def __init__(self, params: MPPIParams | None = None) -> None:
        self.params = params if params is not None else MPPIParams()
        self.reset()

    def reset(self, seed: int | None = None, *, context: PolicyContext | None = None) -> None:
        """Start an episode; ``seed`` (default ``params.seed``) seeds the noise.

        The robot profile's ``tuning["mppi"]`` replaces the settings of ``params`` still
        at their defaults, for this episode (:meth:`PolicyContext.tuned`).
        """
        self._start_episode(context)
        if not hasattr(self, "_base_params"):
            self._base_params = self.params
        self.params = self.context.tuned(self._base_params, "mppi")
        p = self.params
        self._discs = body_discs(self.context, p.footprint_discs)
        self.rng = np.random.default_rng(p.seed if seed is None else seed)
        self.u = np.zeros((p.horizon, 2), dtype=np.float32)
        self._out_u = np.empty((p.batch, p.horizon, 2), dtype=np.float32)
        self._now = np.zeros(2, dtype=np.float32)
        gp = GlobalParams(unknown_clearance_m=p.unknown_clearance_m, box_margin_m=p.field_box_m)
        self.global_planner = GlobalPlanner(gp)
        self.field: CostToGo | None = None
        self._clear: F32 | None = None
        self._ctg: F32 | None = None
        self._since_field_s = math.inf
        self._since_clear_s = math.inf
        self.cycle_ms: list[float] = []
        self._best = np.empty((0, 2))

    def act(self, observation: Observation) -> npt.NDArray[np.float32]:
        """One control period: observation → float32 (2,) wheel speeds / v_max in [−1, 1]."""
        step = self._begin_step(observation)
        if step is None:
            self.u[:] = 0.0
            self._now[:] = 0.0
            return np.zeros(2, dtype=np.float32)
        pose, goal = step
        dt = self.context.control_period_s
        self._since_field_s += dt
        self._since_clear_s += dt
        if self._since_field_s >= self.params.field_period_s:
            self._fields(pose, goal)
        elif self._since_clear_s >= self.params.clear_period_s:
            self._clearance()
        t0 = time.perf_counter()
        wheels = self.optimise(pose, goal)
        self.cycle_ms.append(1e3 * (time.perf_counter() - t0))
        return np.clip(wheels / self.context.v_max_mps, -1.0, 1.0).astype(np.float32)

    def overlay(self) -> Overlay:
        """The optimal rollout (planned) and the poses seen (travelled), NED m."""
        z = self.context.z_ned_m
        planned = np.column_stack([self._best, np.full(len(self._best), z)])
        return Overlay(planned, np.empty((0, 3)), self._travelled_ned(), self.status)

    # ---------------------------------------------------------------- fields
    def _hard_m(self) -> float:
        """The hard check, m: each disc of the cover plus the pose error allowed for."""
        return self._discs[0] + self.params.pose_margin_m

    def _margin_m(self) -> float:
        """The hard check plus d_s (the profile's, else the thesis's), m."""
        return self._hard_m() + self.context.margin_m(SAFETY_DISTANCE_M)

    def body_clearance_m(self, pose: F64) -> float:
        """Clearance of the body's discs at ``pose`` on the current field, less the hard check, m.

        Each disc reads its cell's clearance less the distance to the cell's centre (the
        kernel's bound); a disc off the grid reads 0.
        """
        assert self._clear is not None and self.field is not None
        grid = self.field.grid
        res = grid.resolution_m
        h, w = self._clear.shape
        c, s = math.cos(float(pose[2])), math.sin(float(pose[2]))
        worst = math.inf
        for off in self._discs[1]:
            fi = (float(pose[0]) + off * c - grid.origin_ne[0]) / res
            fj = (float(pose[1]) + off * s - grid.origin_ne[1]) / res
            i, j = math.floor(fi), math.floor(fj)
            cq = 0.0
            if 0 <= i < h and 0 <= j < w:
                cq = float(self._clear[i, j]) - res * math.hypot(fi - i - 0.5, fj - j - 0.5)
            worst = min(worst, cq)
        return worst - self._hard_m()

    def _speed_cap(self, pose: F64, wheels: F64) -> F64:
        """``wheels`` scaled down (same curvature) where the body is near the hard check.

        The cap rises linearly from ``v_slow_mps`` at the hard check to the drive's v_max at
        ``slow_band_m`` beyond it: where a pose error of a few cm matters, the robot is slow
        enough for the next cycle to correct it; in the open it is not slowed.
        """
        p = self.params
        if p.slow_band_m <= 0.0:
            return wheels
        vmax = float(self.context.v_max_mps)
        room = min(max(self.body_clearance_m(pose) / p.slow_band_m, 0.0), 1.0)
        cap = p.v_slow_mps + (vmax - p.v_slow_mps) * room
        v = 0.5 * abs(float(wheels[0] + wheels[1]))
        return wheels * (cap / v) if v > cap else wheels

    def _field_reach_m(self) -> float:
        """How far the fields need the clearance, m: every cell beyond looks the same to them.

        The cost-to-go's inflation ends ``soft_clearance_m`` beyond the margin, the speed cap
        ``slow_band_m`` beyond the hard check; two cells more for the lattice.
        """
        gp = self.global_planner.params
        band = max(gp.soft_clearance_m, self.params.slow_band_m)
        return self._margin_m() + band + 2.0 * gp.resolution_m

    def _fields(self, pose: F64, goal: F64) -> None:
        margin = self._margin_m()
        online = self.context.map_access == "online"
        if self.field is None or online:
            from corobot_env.baselines.astar_pp import _NoUnknown

            prior = self.obstacles.prior
            use_prior = prior is not None and self.params.unknown_blocked
            cmap: Any = prior if use_prior else _NoUnknown(prior)
            if online and len(self.obstacles.sensed):  # the field knows the scans seen
                cmap = _NoUnknown(_Within(self.obstacles.sensed, self._field_reach_m()))
            self.field = self.global_planner.field(
                cmap, pose[:2], goal, margin_m=margin, z_ned_m=self.context.z_ned_m
            )
            self._ctg = filled_ctg(self.field)
        self._clearance()
        self._since_field_s = 0.0

    def _clearance(self) -> None:
        """The clearance field on the current field's grid with every scan seen so far.

        Cheaper than the cost-to-go (one distance transform of the box), so it can follow the
        scans every control period: a cylinder that comes out from behind another is in the
        hard check at once, not at the next cost-to-go rebuild.
        """
        assert self.field is not None
        grid = self.field.grid
        sensed = self.obstacles.sensed.points if len(self.obstacles.sensed) else np.empty((0, 2))
        seen = with_points(grid, sensed[:, :2])
        unknown = ~(grid.known & (grid.unknown_m >= grid.rule.unknown_clearance_m))
        clear = np.where(unknown, 0.0, seen.clearance_m).astype(np.float32)
        self._clear = clear
        self._since_clear_s = 0.0

    # ---------------------------------------------------------------- optimisation
    def optimise(self, pose: F64, goal: F64) -> F64:
        """One MPPI cycle from ``pose`` (N, E, yaw) towards ``goal``; returns wheels (2,) m/s."""
        p, ctx = self.params, self.context
        assert self._clear is not None and self._ctg is not None and self.field is not None
        vmax = float(ctx.v_max_mps)
        out_u = self._out_u
        cost = np.empty(p.batch)
        margin = self._margin_m()
        v_ref = min(p.v_ref_mps, vmax)
        radius, offsets = self._discs
        radius += p.pose_margin_m
        cover = [1.0, float(len(offsets)), *offsets] if len(offsets) > 1 else []
        w = np.array(
            [radius, margin, v_ref, p.w_obstacle, p.collision_cost, p.w_path]
            + [p.w_goal, p.goal_near_m, p.w_twirl, p.w_speed, p.w_reverse, *cover],
            dtype=np.float64,
        )
        grid = self.field.grid
        seed = np.uint64(self.rng.integers(0, 2**63))
        args = (
            *(np.asarray(pose, dtype=np.float64), self._now, self.u, seed, _QTAB),
            *(p.sigma_wheel_mps, p.noise_corr),
            *(vmax, p.max_wheel_accel_mps2, float(ctx.track_m), p.dt_s),
            *(self._clear, self._ctg, grid.origin_ne, grid.resolution_m),
            *(np.asarray(goal, dtype=np.float64)[:2], w, out_u, cost),
        )
        kernel: Any = _rollouts if _rollouts is not None else _rollouts_numpy
        kernel(*args)
        s = cost - cost.min()
        weights = np.exp(-s / p.temperature)
        weights /= weights.sum()
        _weighted(out_u, weights, self.u)
        best = int(np.argmin(cost))
        self._best = self._trace(pose, out_u[best])
        fix = self._check_plan(args, out_u[best].copy(), float(cost[best])) if p.check_plan else ""
        # the control period spans `shift` steps: command their mean, then warm-start the next
        # cycle from the solution shifted by them (its last step repeated)
        shift = min(max(1, round(ctx.control_period_s / p.dt_s)), p.horizon)
        first = self._speed_cap(pose, self.u[:shift].mean(axis=0).astype(np.float64))
        self.u[:-shift] = self.u[shift:].copy()
        self.u[-shift:] = self.u[-1]
        self._now = first.astype(np.float32)
        self.status = fix or ("ok" if cost.min() < p.collision_cost else "blocked")
        return first

    def _roll(self, args: tuple[Any, ...], u: F32) -> tuple[F32, float]:
        """``u`` (T, 2) rolled out without noise: its clipped controls and its cost."""
        one_u = np.empty((1, *u.shape), dtype=np.float32)
        one_cost = np.empty(1)
        kernel: Any = _rollout_one if _rollout_one is not None else _rollouts_numpy
        kernel(
            *args[:2],
            np.ascontiguousarray(u, dtype=np.float32),
            *args[3:5],
            0.0,
            *args[6:-2],
            one_u,
            one_cost,
        )
        return one_u[0], float(one_cost[0])

    def _check_plan(self, args: tuple[Any, ...], best_u: F32, best_cost: float) -> str:
        """Make ``self.u`` a sequence whose noise-free rollout does not hit the hard check.

        The softmax average of rollouts that pass an obstacle on either side can run into it;
        then the best sampled sequence (collision-free when its cost is under
        ``collision_cost``) replaces it ("swerve"), else a stop at the wheel-acceleration
        limit ("brake"); "" when the average was clear.
        """
        hit = self.params.collision_cost
        u, c = self._roll(args, self.u)
        if c < hit:
            self.u[:] = u
            return ""
        if best_cost < hit:
            self.u[:] = best_u
            return "swerve"
        self.u[:] = self._roll(args, np.zeros_like(self.u))[0]
        return "brake"

    def _trace(self, pose: F64, u: F64) -> F64:
        """(T, 2) N-E positions of one rollout (for the overlay)."""
        n, e, psi = (float(x) for x in pose[:3])
        out = np.empty((u.shape[0], 2))
        dt, track = self.params.dt_s, float(self.context.track_m)
        for t in range(u.shape[0]):
            v, om = 0.5 * (u[t, 0] + u[t, 1]), (u[t, 0] - u[t, 1]) / track
            psi += om * dt
            n, e = n + v * math.cos(psi) * dt, e + v * math.sin(psi) * dt
            out[t] = (n, e)
        return out
