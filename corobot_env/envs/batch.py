"""The batched Corobot simulator: N robots' state and one step for all of them.

:class:`RobotBatch` is the one implementation of the ``Corobot-RHC-v0`` dynamics: the single
env (:class:`~corobot_env.envs.corobot_rhc.CorobotRHCEnv`) is a batch of one, the vector env
(:class:`~corobot_env.envs.vector.CorobotVectorEnv`) a batch of N. Robot ``i`` owns its
``numpy.random.Generator`` (``rngs[i]``) and draws from it, and only from it, in the same order
as a batch of one, so a robot's episode does not depend on the rest of the batch.

What one :meth:`RobotBatch.step` does, and how it runs (the only per-robot Python is one
generator call per robot, and the exact contact test where the distance field cannot clear the
footprint):

1. the draws: every robot fills its row of a (N, K) buffer with the standard normals its step
   needs, in one ``rng.standard_normal(out=...)`` call (layout below);
2. one numba call per world over its robots, spread over the cores (``prange``;
   :func:`_step_world`), each iteration one robot's whole step: action → wheel speeds, wheel
   limits, exact ICC arc; encoders, INS and GPS at their own rates and the causal EKF fed in
   time order (the shared arithmetic of :mod:`.sensors` and the kernels of
   :mod:`corobot_env.fusion.estimator`); the UTM-30LX cast of the scan the LIDAR finished in
   the step at its pose on the arc (exact first hits,
   :func:`~corobot_env.envs.lidar_boundary.trace_boundary`), range noise and validity
   (:func:`~corobot_env.envs.lidar.finish_ranges`) into the float32 scan buffers; the
   free-space test and the distance-field rejection of footprint contacts; the distance to the
   goal, the reward terms and the reward;
3. for the robots the rejection did not clear (rare: next to an obstacle), the exact SAT +
   pymunk contact; a collision fixes up that robot's flags, terms and reward.

Draws of one step, in this order (a row of the buffer): 2 normals for the wheel slip, then per
sensor sample in time order (INS first at equal times) 2 for an INS sample (bias walk, yaw
noise) or 5 for a GPS fix (2 error process, 2 white, 1 mapped to the dropout's uniform by the
normal CDF), then, when a scan finished, one per beam for the range noise and, with
dropouts, one more per beam (again through the CDF). A reset draws the INS bias (1), the GPS
error (2, when enabled), the EKF's start (3) and the first scan's noise.

Frames: NED ``[N, E]`` m, yaw rad clockwise from North; times int64 ns from the episode start.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from corobot_env.envs.contacts import check_contact
from corobot_env.envs.errors import EnvError
from corobot_env.envs.kinematics import DiffDriveParams
from corobot_env.envs.lidar import _body_dirs, _origins, _trace, finish_params, finish_ranges
from corobot_env.envs.lidar_boundary import (
    BLOCK,
    HAVE_NUMBA,
    boundary_index,
    serial_and_parallel,
    trace_boundary,
)
from corobot_env.envs.rewards import TERMS
from corobot_env.envs.sensors import (
    GpsSim,
    InsSim,
    encoder_advance,
    estimator_params_for,
    gps_advance,
    ins_yaw_sample,
)
from corobot_env.fusion.estimator import (
    CorobotEkf,
    ekf_predict,
    ekf_update_gps,
    ekf_update_ins_yaw,
    model_vector,
)

if TYPE_CHECKING:
    from corobot_env.envs.corobot_rhc import EnvConfig
    from corobot_env.worlds import World

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

__all__ = ["RobotBatch", "check_actions"]


def check_actions(actions: Any, n: int, *, single: bool = False) -> F64:
    """Actions validated exactly, clipped to [−1, 1], float64; :class:`EnvError` if bad.

    Accepted: a real numeric array (a list or tuple of numbers counts) of shape (n, 2), or (2,)
    when ``single`` (the single env's one action). Shapes such as (1, 2) or (2, 1) for one
    robot, complex, boolean, string or object values and NaN/inf raise, naming the robot whose
    action is bad; nothing is changed by a rejected batch (callers validate before stepping).
    """
    want = (2,) if single else (n, 2)
    what = "action" if single else "actions"
    if isinstance(actions, (str, bytes)):
        raise EnvError(f"step: {what} must be numbers (left, right), got {actions!r}")
    try:
        raw = np.asarray(actions)
    except (TypeError, ValueError) as exc:
        raise EnvError(f"step: {what} must be numbers of shape {want}, got {actions!r}") from exc
    if raw.dtype.kind not in "iuf":
        raise EnvError(
            f"step: {what} must be real numbers (an int or float array), got dtype {raw.dtype}"
        )
    if raw.shape != want:
        raise EnvError(
            f"step: {what} must have shape {want} (one [left, right] per robot), "
            f"got shape {raw.shape}"
        )
    a = raw.astype(np.float64).reshape(-1, 2)
    bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
    if bad.size:
        i = int(bad[0])
        who = "" if single else f" of robot {i}"
        raise EnvError(
            f"step: action{who} is {a[i].tolist()} (NaN or inf); actions must be finite"
            + ("" if single else f" (robots with non-finite actions: {bad.tolist()})")
            + "; nothing was stepped"
        )
    clipped = np.minimum(np.maximum(a, -1.0), 1.0)
    return clipped[0] if single else clipped


# ----------------------------------------------------------------------------- kernels
# Scalar parameters of the step kernel, one float64 vector (indices below).
_VMAX, _DMAX, _ACCEL, _TRACK, _DT = 0, 1, 2, 3, 4
_SLIP_VAR, _SLIP_BIAS, _TICKS_L, _TICKS_R = 5, 6, 7, 8
_INS_PERIOD, _INS_WALK, _INS_SIGMA, _GATE_1 = 9, 10, 11, 12
_GPS_ON, _GPS_PERIOD, _GPS_SIGMA, _GPS_TAU, _GPS_WHITE, _GPS_DROP, _GATE_2 = (
    13,
    14,
    15,
    16,
    17,
    18,
    19,
)
_N_PRM = 20
_SQRT_HALF = math.sqrt(0.5)


def _project(vl: float, vr: float, vmax: float, dmax: float) -> tuple[float, float]:
    vl, vr = min(max(vl, -vmax), vmax), min(max(vr, -vmax), vmax)
    mean, half = 0.5 * (vl + vr), 0.5 * min(max(vl - vr, -dmax), dmax)
    return mean + half, mean - half


def _arc(
    n0: float, e0: float, psi0: float, vl: float, vr: float, dt: float, track: float
) -> tuple[float, float, float]:
    """The exact ICC arc (:func:`~corobot_env.envs.kinematics.diff_drive_step`'s formula)."""
    dpsi = (vl - vr) / track * dt
    half = 0.5 * dpsi
    chord = 0.5 * (vl + vr) * dt * (math.sin(half) / half if half != 0.0 else 1.0)
    heading = psi0 + half
    yaw = (psi0 + dpsi + math.pi) % (2.0 * math.pi) - math.pi
    return n0 + chord * math.cos(heading), e0 + chord * math.sin(heading), yaw


def _span(t0: int, t1: int, period: float) -> tuple[int, int]:
    """Indices [a, b] of a sensor's samples ``k·period`` ns in (t0, t1] (``due_times``' rule)."""
    return math.floor(t0 / period) + 1, math.floor(t1 / period)


def _draw_counts(
    t_ns: I64, period_ns: int, prm: F64, scan_ns: int, scan_draws: int, out: I64
) -> None:
    """Normals each robot's next step needs (the module docstring's layout), into ``out``."""
    for k in range(t_ns.shape[0]):
        t0, t1 = t_ns[k], t_ns[k] + period_ns
        a, b = _span(t0, t1, prm[_INS_PERIOD])
        count = 2 + 2 * max(b - a + 1, 0)
        if prm[_GPS_ON] > 0.0:
            a, b = _span(t0, t1, prm[_GPS_PERIOD])
            count += 5 * max(b - a + 1, 0)
        if (t1 // scan_ns) * scan_ns > t0:
            count += scan_draws
        out[k] = count


def _advance_one(
    k: int,
    actions: F64,
    prm: F64,
    model: F64,
    period_ns: int,
    scan_ns: int,
    z: F64,
    wheels: F64,
    pose: F64,
    t_ns: I64,
    travel: F64,
    counts: I64,
    ins_bias: F64,
    ins_t: I64,
    gps_err: F64,
    gps_t: I64,
    ekf_x: F64,
    ekf_P: F64,
    ekf_t: I64,
    scan_at: F64,
    scan_due: npt.NDArray[np.bool_],
    zoff: I64,
) -> None:
    """One control period of robot ``k`` (row ``k``), in place (module docstring, step 2).

    Wheel limits (:func:`~corobot_env.envs.kinematics.apply_wheel_limits`' arithmetic: project
    the command onto the feasible set, rate-limit from the previous wheel speeds, project
    again) and the arc; the sensors and the EKF over ``(t0, t1]`` from robot ``k``'s draws
    ``z[k]``; where a scan finished in the step, its pose on the arc (``scan_at``,
    ``scan_due``) and the offset of its noise draws in ``z[k]`` (``zoff``).
    """
    vmax, dmax, accel, track, dt = prm[_VMAX], prm[_DMAX], prm[_ACCEL], prm[_TRACK], prm[_DT]
    tl, tr = _project(actions[k, 0] * vmax, actions[k, 1] * vmax, vmax, dmax)
    pl, pr = wheels[k, 0], wheels[k, 1]
    ol = pl + min(max(tl - pl, -accel), accel)
    orr = pr + min(max(tr - pr, -accel), accel)
    vl, vr = _project(ol, orr, vmax, dmax)
    wheels[k, 0], wheels[k, 1] = vl, vr
    n0, e0, psi0 = pose[k, 0], pose[k, 1], pose[k, 2]
    pose[k, 0], pose[k, 1], pose[k, 2] = _arc(n0, e0, psi0, vl, vr, dt, track)
    t0 = t_ns[k]
    t1 = t0 + period_ns
    c = _sense(
        k,
        prm,
        model,
        z[k],
        n0,
        e0,
        psi0,
        vl,
        vr,
        t0,
        t1,
        travel,
        counts,
        ins_bias,
        ins_t,
        gps_err,
        gps_t,
        ekf_x[k],
        ekf_P[k],
        ekf_t,
    )
    t_ns[k] = t1
    tick = (t1 // scan_ns) * scan_ns
    scan_due[k] = tick > t0
    zoff[k] = c
    if tick == t1:
        scan_at[k, 0], scan_at[k, 1], scan_at[k, 2] = pose[k, 0], pose[k, 1], pose[k, 2]
    elif tick > t0:  # the scan ended inside the step: its pose on the arc
        scan_at[k, 0], scan_at[k, 1], scan_at[k, 2] = _arc(
            n0, e0, psi0, vl, vr, (tick - t0) * 1e-9, track
        )


def _sense(
    k: int,
    prm: F64,
    model: F64,
    zk: F64,
    n0: float,
    e0: float,
    psi0: float,
    vl: float,
    vr: float,
    t0: int,
    t1: int,
    travel: F64,
    counts: I64,
    ins_bias: F64,
    ins_t: I64,
    gps_err: F64,
    gps_t: I64,
    x: F64,
    P: F64,
    ekf_t: I64,
) -> int:
    """Encoders, INS and GPS of robot ``k`` over ``(t0, t1]`` and its EKF; returns draws used.

    The wheels turn at ``vl``, ``vr`` m/s from ``(n0, e0, psi0)`` along the exact arc. The EKF
    is predicted to every sample with the step's mean encoder wheel speeds, updated, and
    finally predicted to ``t1``.
    """
    dt = (t1 - t0) * 1e-9
    before_l, before_r = counts[k, 0], counts[k, 1]
    tl_, tr_ = prm[_TICKS_L], prm[_TICKS_R]
    encoder_advance(
        travel[k], counts[k], vl, vr, dt, zk[0], zk[1], prm[_SLIP_VAR], prm[_SLIP_BIAS], tl_, tr_
    )
    wl = (counts[k, 0] - before_l) / tl_ / dt
    wr = (counts[k, 1] - before_r) / tr_ / dt
    track = prm[_TRACK]
    rate = (vl - vr) / track  # yaw rate of the arc, rad/s
    ia, ib = _span(t0, t1, prm[_INS_PERIOD])
    ga, gb = 1, 0
    if prm[_GPS_ON] > 0.0:
        ga, gb = _span(t0, t1, prm[_GPS_PERIOD])
    c = 2
    while ia <= ib or ga <= gb:
        t_ins = int(np.rint(ia * prm[_INS_PERIOD])) if ia <= ib else 0
        t_gps = int(np.rint(ga * prm[_GPS_PERIOD])) if ga <= gb else 0
        if ia <= ib and (ga > gb or t_ins <= t_gps):  # at equal times the INS goes first
            t = t_ins
            ia += 1
            ekf_predict(x, P, (t - ekf_t[k]) / 1e9, wl, wr, model)
            ekf_t[k] = t
            dpsi = rate * ((t - t0) * 1e-9)
            yaw = (psi0 + dpsi + math.pi) % (2.0 * math.pi) - math.pi
            sigma = prm[_INS_SIGMA]
            meas, bias = ins_yaw_sample(
                ins_bias[k], ins_t[k], t, yaw, zk[c], zk[c + 1], prm[_INS_WALK], sigma
            )
            ins_bias[k], ins_t[k] = bias, t
            c += 2
            ekf_update_ins_yaw(x, P, meas, sigma * sigma, prm[_GATE_1])
        else:
            t = t_gps
            ga += 1
            ekf_predict(x, P, (t - ekf_t[k]) / 1e9, wl, wr, model)
            ekf_t[k] = t
            tn, te, _ = _arc(n0, e0, psi0, vl, vr, (t - t0) * 1e-9, track)
            u = 0.5 * math.erfc(-zk[c + 4] * _SQRT_HALF)  # the normal's CDF: a uniform
            white = prm[_GPS_WHITE]
            ok, fn, fe = gps_advance(
                gps_err[k],
                gps_t[k],
                t,
                zk[c],
                zk[c + 1],
                zk[c + 2],
                zk[c + 3],
                u,
                prm[_GPS_SIGMA],
                prm[_GPS_TAU],
                white,
                prm[_GPS_DROP],
                tn,
                te,
            )
            gps_t[k] = t
            c += 5
            if ok:
                ekf_update_gps(x, P, fn, fe, white * white, prm[_GATE_2])
    if ekf_t[k] != t1:
        ekf_predict(x, P, (t1 - ekf_t[k]) / 1e9, wl, wr, model)
        ekf_t[k] = t1
    return c


def _noise_scans(
    rows: npt.NDArray[np.intp],
    exact: F64,
    z: F64,
    zoff: I64,
    fin: F64,
    noise: bool,
    drop: bool,
    scan: F32,
    valid: F32,
) -> None:
    """Range noise and validity of the scans ``exact[k]`` of robots ``rows[k]``, in place.

    The reset path (a robot's first scan); a step's scans are finished inside
    :func:`_step_world`.
    """
    for k in _prange(rows.shape[0]):
        _noise_one(rows[k], exact[k], z, zoff, fin, noise, drop, scan, valid)


def _noise_one(
    i: int,
    exact: F64,
    z: F64,
    zoff: I64,
    fin: F64,
    noise: bool,
    drop: bool,
    scan: F32,
    valid: F32,
) -> None:
    """Range noise and validity of robot ``i``'s exact scan ``exact`` (B,), into its rows.

    :func:`~corobot_env.envs.lidar.finish_ranges` with robot ``i``'s draws from
    ``z[i, zoff[i]:]`` (noise, then dropouts through the normal's CDF).
    """
    n_beams = exact.shape[0]
    off = zoff[i]
    zn = z[i, off : off + n_beams]
    u = np.empty(n_beams if drop else 0)
    if drop:
        off_u = off + (n_beams if noise else 0)
        for b in range(n_beams):
            u[b] = 0.5 * math.erfc(-z[i, off_u + b] * _SQRT_HALF)
    r = np.empty(n_beams)
    ok = np.empty(n_beams, dtype=np.bool_)
    finish_ranges(
        exact, zn, u, fin[0], fin[1], fin[2], fin[3], fin[4], fin[5], fin[6], noise, drop, r, ok
    )
    for b in range(n_beams):
        scan[i, b] = r[b]
        valid[i, b] = 1.0 if ok[b] else 0.0


# Scalars of the fused step (:func:`_step_world`), one float64 vector.
_MX, _MY, _MYAW, _AMIN, _AINC, _TMAX, _ON0, _OE0, _RES, _TOL, _RADIUS = range(11)
_W0 = 11  # the reward weights, in TERMS order, follow
_N_WORLD = _W0 + len(TERMS)


def _step_world(
    rows: npt.NDArray[np.intp],
    actions: F64,
    prm: F64,
    model: F64,
    period_ns: int,
    scan_ns: int,
    z: F64,
    wheels: F64,
    pose: F64,
    t_ns: I64,
    travel: F64,
    counts: I64,
    ins_bias: F64,
    ins_t: I64,
    gps_err: F64,
    gps_t: I64,
    ekf_x: F64,
    ekf_P: F64,
    ekf_t: I64,
    scan_at: F64,
    scan_due: npt.NDArray[np.bool_],
    zoff: I64,
    wprm: F64,
    body: F64,
    fin: F64,
    noise: bool,
    drop: bool,
    starts: I64,
    cells: npt.NDArray[np.int32],
    centres: F64,
    tiles_n: int,
    tiles_e: int,
    occupied: npt.NDArray[np.bool_],
    dist: F32,
    free: npt.NDArray[np.bool_],
    goal: F64,
    distance: F64,
    scan: F32,
    valid: F32,
    terms: F64,
    reward: F64,
    reached: npt.NDArray[np.bool_],
    left: npt.NDArray[np.bool_],
    suspect: npt.NDArray[np.bool_],
) -> None:
    """The whole step of the robots ``rows`` of one world, one robot per loop iteration.

    Per robot: :func:`_advance_one`; the scan it finished (the boundary-run cast
    :func:`~corobot_env.envs.lidar_boundary.trace_boundary`, then :func:`_noise_one`); the
    free-space test and the distance-field rejection of contacts (``suspect``: the footprint
    may touch an obstacle, :meth:`RobotBatch.step` runs the exact test for those); the distance
    to the goal, ``reached`` and the reward terms (``terms`` (5, N) in TERMS order) and reward
    assuming no collision. Each iteration reads and writes only its robot's rows.
    """
    n_beams = body.shape[0]
    h, w = occupied.shape
    res = wprm[_RES]
    for k in _prange(rows.shape[0]):
        i = rows[k]
        _advance_one(
            i,
            actions,
            prm,
            model,
            period_ns,
            scan_ns,
            z,
            wheels,
            pose,
            t_ns,
            travel,
            counts,
            ins_bias,
            ins_t,
            gps_err,
            gps_t,
            ekf_x,
            ekf_P,
            ekf_t,
            scan_at,
            scan_due,
            zoff,
        )
        if scan_due[i]:
            yaw = scan_at[i, 2]
            c, sn = math.cos(yaw), math.sin(yaw)
            mx, my = wprm[_MX], wprm[_MY]
            on = scan_at[i, 0] + c * mx - sn * my - wprm[_ON0]
            oe = scan_at[i, 1] + sn * mx + c * my - wprm[_OE0]
            exact = np.empty(n_beams)
            scratch = np.empty((3, n_beams + BLOCK))
            trace_boundary(
                on,
                oe,
                c,
                sn,
                body,
                yaw + wprm[_MYAW],
                wprm[_AMIN],
                wprm[_AINC],
                res,
                wprm[_TMAX],
                starts,
                cells,
                centres,
                tiles_n,
                tiles_e,
                occupied,
                scratch,
                exact,
            )
            _noise_one(i, exact, z, zoff, fin, noise, drop, scan, valid)
        # free space and the contact rejection (RobotBatch._contacts' arithmetic)
        fi = math.floor((pose[i, 0] - wprm[_ON0]) / res)
        fj = math.floor((pose[i, 1] - wprm[_OE0]) / res)
        inside = 0 <= fi < h and 0 <= fj < w
        ic, jc = min(max(fi, 0), h - 1), min(max(fj, 0), w - 1)
        left[i] = not (inside and free[ic, jc])
        off_n = pose[i, 0] - wprm[_ON0] - (ic + 0.5) * res
        off_e = pose[i, 1] - wprm[_OE0] - (jc + 0.5) * res
        off = math.hypot(off_n, off_e)
        suspect[i] = not (dist[ic, jc] - off - res * _SQRT_HALF > wprm[_RADIUS])
        prev = distance[i]
        d = math.hypot(goal[i, 0] - pose[i, 0], goal[i, 1] - pose[i, 1])
        distance[i] = d
        reached[i] = d <= wprm[_TOL]
        a0, a1 = actions[i, 0], actions[i, 1]
        terms[0, i] = prev - d
        terms[1, i] = 1.0 if reached[i] else 0.0
        terms[2, i] = 0.0
        terms[3, i] = prm[_DT]
        terms[4, i] = (a0 * a0 + a1 * a1) / 2.0
        r = 0.0
        for m in range(terms.shape[0]):
            r += wprm[_W0 + m] * terms[m, i]
        reward[i] = r


_prange = range
if HAVE_NUMBA:
    from numba import njit
    from numba import prange as _prange  # the compiled kernels below read it

    _jit = njit(cache=True, error_model="numpy")
    _project = _jit(_project)
    _arc = _jit(_arc)
    _span = _jit(_span)
    _draw_counts = _jit(_draw_counts)
    _sense = _jit(_sense)
    _advance_one = _jit(_advance_one)
    _noise_one = _jit(_noise_one)
_noise_serial, _ = serial_and_parallel(_noise_scans)  # a reset's first scan: one robot
_step_serial, _step_parallel = serial_and_parallel(_step_world)
PARALLEL_MIN_ROBOTS = 4  # smaller batches run on one thread (no thread-pool wake-up)


# ----------------------------------------------------------------------------- the batch
class RobotBatch:
    """State of N robots (one world each, shared or not) and their step (module docstring).

    Args:
        config: the env configuration (models, period, goal tolerance, reward weights).
        worlds: one :class:`~corobot_env.worlds.World` per robot (the same object for robots
            that share a world: its truth and tables are then held once).

    Attributes (row ``i`` is robot ``i``): ``pose`` (N, 3) true ``[N, E, yaw]``; ``wheels``
    (N, 2) ``[V_l, V_r]`` m/s; ``t_ns`` (N,) int64 episode time; ``goal`` (N, 2); ``distance``
    (N,) true centre-to-goal distance, m; ``scan``/``valid`` (N, B) float32 latest scan;
    after a step ``reward`` (N,), ``terms`` (name → (N,)), ``reached``/``collided``/``left``
    (N,) bool, ``contact`` (N, 2) contact point N-E m (NaN where none); the EKF's ``ekf_x``
    (N, 8) states (:data:`~corobot_env.fusion.estimator.STATE_NAMES`), ``ekf_P`` (N, 8, 8)
    covariances and ``ekf_t`` (N,) clocks, ns; the sensors' state (``travel``, ``counts``,
    ``ins_bias``, ``ins_t``, ``gps_err``, ``gps_t``; −1: no sample yet); ``rngs`` per robot.
    """

    def __init__(self, config: EnvConfig, worlds: Sequence[World]) -> None:
        n = len(worlds)
        if n < 1:
            raise EnvError("RobotBatch: at least one robot (one world per robot)")
        if not config.ins.yaw_sigma_rad > 0:
            raise EnvError("Corobot-RHC-v0: ins.yaw_sigma_rad must be > 0 (the EKF divides by it)")
        if config.gps.enabled and not config.gps.white_sigma_m > 0:
            raise EnvError("Corobot-RHC-v0: gps.white_sigma_m must be > 0 (the EKF divides by it)")
        self.config = config
        self.n = n
        self.worlds = list(worlds)
        self._groups_cache: list[tuple[World, npt.NDArray[np.intp], F64]] | None = None
        b = config.lidar.n_beams
        self.pose = np.zeros((n, 3))
        self.wheels = np.zeros((n, 2))
        self.t_ns = np.zeros(n, dtype=np.int64)
        self.goal = np.zeros((n, 2))
        self.distance = np.zeros(n)
        self.scan = np.zeros((n, b), dtype=np.float32)
        self.valid = np.zeros((n, b), dtype=np.float32)
        self.reward = np.zeros(n)
        self._terms = np.zeros((len(TERMS), n))  # rows in TERMS order; ``terms`` views them
        self.reached = np.zeros(n, dtype=bool)
        self.collided = np.zeros(n, dtype=bool)
        self.left = np.zeros(n, dtype=bool)
        self.contact = np.full((n, 2), np.nan)
        self.travel = np.zeros((n, 2))
        self.counts = np.zeros((n, 2), dtype=np.int64)
        self.ins_bias = np.zeros(n)
        self.ins_t = np.full(n, -1, dtype=np.int64)
        self.gps_err = np.zeros((n, 2))
        self.gps_t = np.full(n, -1, dtype=np.int64)
        self.ekf_x = np.zeros((n, 8))
        self.ekf_P = np.zeros((n, 8, 8))
        self.ekf_t = np.zeros(n, dtype=np.int64)
        self.rngs: list[np.random.Generator | None] = [None] * n
        self._period_ns = round(config.control_period_s * 1e9)
        self._scan_ns = round(1e9 / config.lidar.rate_hz)
        lidar = config.lidar
        self._noise = lidar.sigma_near_m > 0 or lidar.sigma_far_m > 0
        self._drop = lidar.dropout_prob > 0
        self._scan_draws = b * (int(self._noise) + int(self._drop))
        self._fin = np.array(finish_params(lidar))
        self._est = estimator_params_for(config.drive, config.encoders, config.ins, config.gps)
        self._model = model_vector(self._est)
        self._prm = self._kernel_params()
        per = self._period_ns  # the most draws of a step: sample counts rounded up, + 1
        most = 2 + 2 * (math.ceil(per / self._prm[_INS_PERIOD]) + 1) + self._scan_draws
        if config.gps.enabled:
            most += 5 * (math.ceil(per / self._prm[_GPS_PERIOD]) + 1)
        self._z = np.zeros((n, most))
        self._need = np.zeros(n, dtype=np.int64)
        self._zoff = np.zeros(n, dtype=np.int64)
        self._scan_at = np.zeros((n, 3))
        self._scan_due = np.zeros(n, dtype=bool)
        self._suspect = np.zeros(n, dtype=bool)
        self._body = _body_dirs(lidar)

    def _kernel_params(self) -> F64:
        cfg = self.config
        d, enc, ins, gps = cfg.drive, cfg.encoders, cfg.ins, cfg.gps
        prm = np.zeros(_N_PRM)
        prm[_VMAX] = d.max_wheel_speed_mps
        prm[_DMAX] = d.max_yaw_rate_rps * d.effective_track_m
        prm[_ACCEL] = d.max_wheel_accel_mps2 * self._period_ns * 1e-9
        prm[_TRACK] = d.effective_track_m
        prm[_DT] = self._period_ns * 1e-9
        prm[_SLIP_VAR], prm[_SLIP_BIAS] = enc.slip_var_per_m, enc.slip_bias
        prm[_TICKS_L], prm[_TICKS_R] = enc.ticks_per_m_left, enc.ticks_per_m_right
        prm[_INS_PERIOD] = 1e9 / ins.rate_hz  # due_times' period, ns
        prm[_INS_WALK], prm[_INS_SIGMA] = ins.yaw_bias_walk_rad_per_sqrt_s, ins.yaw_sigma_rad
        prm[_GATE_1], prm[_GATE_2] = self._est.gate_1dof, self._est.gate_2dof
        prm[_GPS_ON] = 1.0 if gps.enabled else 0.0
        prm[_GPS_PERIOD] = 1e9 / gps.rate_hz
        prm[_GPS_SIGMA], prm[_GPS_TAU] = gps.markov_sigma_m, gps.markov_tau_s
        prm[_GPS_WHITE], prm[_GPS_DROP] = gps.white_sigma_m, gps.dropout_prob
        return prm

    # ------------------------------------------------------------------------- reset
    def set_world(self, i: int, world: World) -> None:
        """Robot ``i`` drives in ``world`` from its next reset on."""
        self.worlds[i] = world
        self._groups_cache = None

    def reset_robot(self, i: int, start: F64, goal: F64, rng: np.random.Generator) -> None:
        """Start robot ``i``'s episode at ``start`` [N, E, yaw] towards ``goal`` [N, E].

        Draws, from ``rng`` (robot ``i``'s generator from now on): the INS bias (1 normal), the
        GPS error (2, when enabled), the EKF's start off the truth by its prior σ (3), then the
        first scan's noise (module docstring).
        """
        cfg = self.config
        self.rngs[i] = rng
        self.pose[i] = start
        self.goal[i] = goal
        self.wheels[i] = 0.0
        self.t_ns[i] = 0
        ins, gps = InsSim(cfg.ins), GpsSim(cfg.gps)
        ins.reset(rng)
        gps.reset(rng)
        est = self._est
        sigma = np.array([est.initial_sigma_ne_m] * 2 + [est.initial_sigma_yaw_rad])
        ekf = CorobotEkf(est, self.pose[i] + sigma * rng.standard_normal(3), sigma)
        self.ekf_x[i], self.ekf_P[i], self.ekf_t[i] = ekf.x, ekf.P, ekf.t_ns
        self.travel[i] = 0.0
        self.counts[i] = 0
        self.ins_bias[i], self.ins_t[i] = ins.yaw_bias, -1
        self.gps_err[i], self.gps_t[i] = gps.error_ne, -1
        exact = _trace(self.worlds[i].truth, self.pose[i : i + 1], cfg.lidar, "auto")
        if self._scan_draws:
            rng.standard_normal(out=self._z[i, : self._scan_draws])
        self._zoff[i] = 0
        _noise_serial(
            np.array([i], dtype=np.intp),
            exact,
            self._z,
            self._zoff,
            self._fin,
            self._noise,
            self._drop,
            self.scan,
            self.valid,
        )
        self.distance[i] = np.hypot(*(self.goal[i] - self.pose[i, :2]))
        self.reward[i] = 0.0
        for k in TERMS:
            self.terms[k][i] = 0.0
        self.reached[i] = self.distance[i] <= cfg.goal_tolerance_m
        self.collided[i] = self.left[i] = False
        self.contact[i] = np.nan

    # -------------------------------------------------------------------------- step
    def step(self, actions: F64) -> None:
        """Advance every robot by one control period with ``actions`` (N, 2), clipped, finite.

        Validate with :func:`check_actions` first: this method assumes good input. One
        compiled call per world (:func:`_step_world`, over the cores for 4 robots or more),
        then the exact contact test for the robots the distance field could not clear.
        """
        parallel = self.n >= PARALLEL_MIN_ROBOTS
        _draw_counts(
            self.t_ns, self._period_ns, self._prm, self._scan_ns, self._scan_draws, self._need
        )
        z = self._z
        for i, (rng, k) in enumerate(zip(self.rngs, self._need.tolist(), strict=True)):
            assert rng is not None  # reset_robot ran (the envs check)
            rng.standard_normal(out=z[i, :k])
        a = np.ascontiguousarray(actions, dtype=np.float64)
        kernel = _step_parallel if parallel else _step_serial
        for world, rows, wprm in self._groups():
            g = world.truth
            ix = boundary_index(g)
            kernel(
                rows,
                a,
                self._prm,
                self._model,
                self._period_ns,
                self._scan_ns,
                z,
                self.wheels,
                self.pose,
                self.t_ns,
                self.travel,
                self.counts,
                self.ins_bias,
                self.ins_t,
                self.gps_err,
                self.gps_t,
                self.ekf_x,
                self.ekf_P,
                self.ekf_t,
                self._scan_at,
                self._scan_due,
                self._zoff,
                wprm,
                self._body,
                self._fin,
                self._noise,
                self._drop,
                *ix,  # the BoundaryIndex fields, in the kernel's order
                g.distance_m,
                world.free,
                self.goal,
                self.distance,
                self.scan,
                self.valid,
                self._terms,
                self.reward,
                self.reached,
                self.left,
                self._suspect,
            )
        self._collisions()

    def _collisions(self) -> None:
        """The exact footprint test (SAT + pymunk) for the robots the kernel flagged.

        A collision sets ``collided`` and ``contact``, clears ``reached`` and the goal term,
        sets the collision term and recomputes the reward (the kernel's sum, in TERMS order).
        """
        self.collided[:] = False
        self.contact[:] = np.nan
        suspects = np.flatnonzero(self._suspect)
        if suspects.size == 0:
            return
        d: DiffDriveParams = self.config.drive
        weights = [float(getattr(self.config.reward, k)) for k in TERMS]
        t = self._terms
        for i in suspects.tolist():
            contact = check_contact(self.worlds[i].truth, self.pose[i], d)
            if not contact.collided:
                continue
            self.collided[i] = True
            self.contact[i] = contact.point_ne
            self.reached[i] = False
            t[TERMS.index("goal"), i] = 0.0
            t[TERMS.index("collision"), i] = 1.0
            r = 0.0
            for m, w in enumerate(weights):
                r += w * t[m, i]
            self.reward[i] = r

    @property
    def terms(self) -> dict[str, F64]:
        """Reward terms after the last step: name → (N,) view of the kernel's (5, N) rows."""
        return {k: self._terms[m] for m, k in enumerate(TERMS)}

    @property
    def terminated(self) -> npt.NDArray[np.bool_]:
        """(N,) goal reached, collision or left the observed free space, after the last step."""
        return self.reached | self.collided | self.left

    def _groups(self) -> list[tuple[World, npt.NDArray[np.intp], F64]]:
        """Per world (by identity): its robots and the fused kernel's scalars (cached)."""
        if self._groups_cache is None:
            rows: dict[int, tuple[World, list[int]]] = {}
            for i, w in enumerate(self.worlds):
                rows.setdefault(id(w), (w, []))[1].append(i)
            self._groups_cache = [
                (w, np.asarray(r, dtype=np.intp), self._world_params(w)) for w, r in rows.values()
            ]
        return self._groups_cache

    def _world_params(self, world: World) -> F64:
        cfg, lidar, g = self.config, self.config.lidar, world.truth
        wprm = np.zeros(_N_WORLD)
        wprm[_MX], wprm[_MY], wprm[_MYAW] = lidar.mount_x_m, lidar.mount_y_m, lidar.mount_yaw_rad
        wprm[_AMIN], wprm[_AINC] = lidar.angle_min_rad, lidar.angle_increment_rad
        wprm[_TMAX] = lidar.range_max_m
        wprm[_ON0], wprm[_OE0] = float(g.origin_ne[0]), float(g.origin_ne[1])
        wprm[_RES] = g.resolution_m
        wprm[_TOL], wprm[_RADIUS] = cfg.goal_tolerance_m, cfg.drive.footprint_radius_m
        for m, k in enumerate(TERMS):
            wprm[_W0 + m] = getattr(cfg.reward, k)
        return wprm

    # -------------------------------------------------------------------------- info
    def info(self, i: int, *, stepped: bool) -> dict[str, Any]:
        """Robot ``i``'s ``info`` dict (the env contract's keys; copies, Python scalars)."""
        wl, wr = float(self.wheels[i, 0]), float(self.wheels[i, 1])
        track = self.config.drive.effective_track_m
        info: dict[str, Any] = {
            "pose_true": self.pose[i].copy(),
            "velocity_true": np.array([0.5 * (wl + wr), (wl - wr) / track]),
            "pose_fused": self.ekf_x[i, :3].copy(),
            "pose_cov": self.ekf_P[i, :3, :3].copy(),
            "wheel_speeds": self.wheels[i].copy(),
            "goal_ne": self.goal[i].copy(),
            "distance_to_goal_m": float(self.distance[i]),
            "time_s": int(self.t_ns[i]) * 1e-9,
            "reward_terms": {k: float(self.terms[k][i]) for k in TERMS},
            "is_success": bool(self.reached[i]),
            "collision": bool(self.collided[i]),
            "left_map": bool(self.left[i]) if stepped else False,
        }
        if self.collided[i]:  # only on a collision (NaN placeholders would break equality)
            info["contact_point"] = self.contact[i].copy()
        return info

    def fused_states(self) -> F64:
        """(N, 8) EKF states (NED m, rad, m/s, rad/s, …) of every robot (a copy)."""
        return self.ekf_x.copy()

    def sensor_origin(self, i: int) -> F64:
        """Robot ``i``'s LIDAR origin [N, E], m (for rendering)."""
        p = self.pose[i : i + 1]
        return _origins(p, np.cos(p[:, 2]), np.sin(p[:, 2]), self.config.lidar)[0]

    def beam_directions_body(self) -> F64:
        """(B, 2) body-frame beam directions (with the mount yaw)."""
        return _body_dirs(self.config.lidar)
