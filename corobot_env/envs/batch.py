"""The batched Corobot simulator: N robots' state and one step for all of them.

:class:`RobotBatch` is the one implementation of the ``Corobot-RHC-v0`` dynamics: the single
env (:class:`~corobot_env.envs.corobot_rhc.CorobotRHCEnv`) is a batch of one, the vector env
(:class:`~corobot_env.envs.vector.CorobotVectorEnv`) a batch of N. Robot ``i`` owns its
``numpy.random.Generator`` (``rngs[i]``) and draws from it, and only from it, in the same order
as a batch of one, so a robot's episode does not depend on the rest of the batch.

What one :meth:`RobotBatch.step` does, and how it runs:

- action → wheel speeds, wheel limits, exact ICC arc: one numba call over the batch
  (:func:`_drive`);
- the UTM-30LX cast (exact first hits): one numba call per world over its robots, spread over
  the cores (``prange``; :func:`~corobot_env.envs.lidar_boundary.trace_poses`);
- range noise and validity: NumPy per robot row (its own generator's draws);
- encoders, INS, GPS and the causal EKF: per robot, the sensor simulators and the numba EKF
  kernels (:func:`nav_step`);
- footprint contacts: the distance-field rejection vectorised over each world's robots, the
  exact SAT + pymunk contact only for robots that fail it;
- free space, distance to the goal, reward terms, termination: NumPy over the batch.

Frames: NED ``[N, E]`` m, yaw rad clockwise from North; times int64 ns from the episode start.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from corobot_env.envs.contacts import check_contact
from corobot_env.envs.errors import EnvError
from corobot_env.envs.kinematics import DiffDriveParams, diff_drive_step
from corobot_env.envs.lidar import _body_dirs, _finish, _origins, _trace
from corobot_env.envs.lidar_boundary import HAVE_NUMBA
from corobot_env.envs.rewards import TERMS
from corobot_env.envs.sensors import (
    GpsSim,
    InsSim,
    WheelEncoderSim,
    due_times,
    estimator_params_for,
)
from corobot_env.fusion.estimator import CorobotEkf

if TYPE_CHECKING:
    from corobot_env.envs.corobot_rhc import EnvConfig
    from corobot_env.worlds import World

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

__all__ = ["Nav", "RobotBatch", "check_actions", "nav_reset", "nav_step"]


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


# ------------------------------------------------------------------------- sensors and EKF
@dataclass
class Nav:
    """One robot's wheel encoders, INS, GPS and the EKF they feed."""

    encoders: WheelEncoderSim
    ins: InsSim
    gps: GpsSim
    ekf: CorobotEkf
    ticks_per_m: tuple[float, float]


def nav_reset(cfg: EnvConfig, pose: F64, rng: np.random.Generator) -> Nav:
    """Fresh sensors and EKF; the estimate starts off the truth by a draw of its prior σ.

    Draws: the INS bias (1 normal), the GPS error (2 normals when enabled), the EKF's start (3).
    """
    ins, gps = InsSim(cfg.ins), GpsSim(cfg.gps)
    ins.reset(rng)
    gps.reset(rng)
    params = estimator_params_for(cfg.drive, cfg.encoders, cfg.ins, cfg.gps)
    sigma = np.array([params.initial_sigma_ne_m] * 2 + [params.initial_sigma_yaw_rad])
    ekf = CorobotEkf(params, pose + sigma * rng.standard_normal(3), sigma)
    ticks = (cfg.encoders.ticks_per_m_left, cfg.encoders.ticks_per_m_right)
    return Nav(WheelEncoderSim(cfg.encoders), ins, gps, ekf, ticks)


def nav_step(
    cfg: EnvConfig, nav: Nav, pose0: F64, vl: float, vr: float, t0_ns: int, t1_ns: int,
    rng: np.random.Generator,
) -> None:  # fmt: skip
    """Simulate encoders, INS (its rate) and GPS (its rate) over ``(t0, t1]``; run the EKF.

    The wheels turn at ``vl``, ``vr`` m/s from ``pose0`` along the exact arc. The true yaw at an
    INS sample is the arc's (:func:`diff_drive_step`'s formula, inline: the INS needs no
    position); the full arc is evaluated only for a GPS fix.
    """
    ekf = nav.ekf
    dt = (t1_ns - t0_ns) * 1e-9
    before = nav.encoders.counts.copy()
    counts = nav.encoders.step(vl, vr, dt, rng)
    wl, wr = ((counts - before) / np.asarray(nav.ticks_per_m) / dt).tolist()
    times = [(t, True) for t in due_times(t0_ns, t1_ns, cfg.ins.rate_hz).tolist()]
    if cfg.gps.enabled:
        gps = due_times(t0_ns, t1_ns, cfg.gps.rate_hz).tolist()
        if gps:  # stable sort: at equal times the INS sample goes first
            times = sorted(times + [(t, False) for t in gps], key=lambda item: item[0])
    rate = (vl - vr) / cfg.drive.effective_track_m  # yaw rate of the arc, rad/s
    yaw0 = float(pose0[2])
    yaw_sigma = cfg.ins.yaw_sigma_rad
    for t, is_ins in times:
        ekf.predict_to(t, wl, wr)
        if is_ins:
            dpsi = rate * ((t - t0_ns) * 1e-9)
            yaw = (yaw0 + dpsi + math.pi) % (2.0 * math.pi) - math.pi
            ekf.update_ins_yaw(nav.ins.sample_yaw(t, yaw, rng), yaw_sigma)
        else:
            truth = diff_drive_step(pose0, vl, vr, (t - t0_ns) * 1e-9, cfg.drive)
            fix = nav.gps.sample(t, truth[:2], rng)
            if fix is not None:
                ekf.update_gps(fix.ne, fix.sigma_m)
    if ekf.t_ns != t1_ns:
        ekf.predict_to(t1_ns, wl, wr)


# ----------------------------------------------------------------------------- kinematics
def _drive(
    actions: np.ndarray, wheels: np.ndarray, pose: np.ndarray, pose0: np.ndarray, dt: float,
    vmax: float, dmax: float, accel_step: float, track: float,
) -> None:  # fmt: skip
    """Wheel limits and the exact ICC arc for every robot, in place.

    The same arithmetic as :func:`~corobot_env.envs.kinematics.apply_wheel_limits` (project the
    command onto the feasible set, rate-limit from the previous wheel speeds, project again) and
    :func:`~corobot_env.envs.kinematics.diff_drive_step` (chord of the arc), one robot per row.
    """
    for k in range(actions.shape[0]):
        tl, tr = _project(actions[k, 0] * vmax, actions[k, 1] * vmax, vmax, dmax)
        pl, pr = wheels[k, 0], wheels[k, 1]
        ol = pl + min(max(tl - pl, -accel_step), accel_step)
        orr = pr + min(max(tr - pr, -accel_step), accel_step)
        vl, vr = _project(ol, orr, vmax, dmax)
        wheels[k, 0], wheels[k, 1] = vl, vr
        n0, e0, psi0 = pose[k, 0], pose[k, 1], pose[k, 2]
        pose0[k, 0], pose0[k, 1], pose0[k, 2] = n0, e0, psi0
        dpsi = (vl - vr) / track * dt
        half = 0.5 * dpsi
        chord = 0.5 * (vl + vr) * dt * (math.sin(half) / half if half != 0.0 else 1.0)
        heading = psi0 + half
        pose[k, 0] = n0 + chord * math.cos(heading)
        pose[k, 1] = e0 + chord * math.sin(heading)
        pose[k, 2] = (psi0 + dpsi + math.pi) % (2.0 * math.pi) - math.pi


def _project(vl: float, vr: float, vmax: float, dmax: float) -> tuple[float, float]:
    vl, vr = min(max(vl, -vmax), vmax), min(max(vr, -vmax), vmax)
    mean, half = 0.5 * (vl + vr), 0.5 * min(max(vl - vr, -dmax), dmax)
    return mean + half, mean - half


if HAVE_NUMBA:
    from numba import njit

    _project = njit(cache=True, inline="always")(_project)
    _drive = njit(cache=True, error_model="numpy")(_drive)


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
    (N,) bool, ``contact`` (N, 2) contact point N-E m (NaN where none); ``nav`` and ``rngs``
    per robot.
    """

    def __init__(self, config: EnvConfig, worlds: Sequence[World]) -> None:
        n = len(worlds)
        if n < 1:
            raise EnvError("RobotBatch: at least one robot (one world per robot)")
        self.config = config
        self.n = n
        self.worlds = list(worlds)
        b = config.lidar.n_beams
        self.pose = np.zeros((n, 3))
        self.pose0 = np.zeros((n, 3))
        self.wheels = np.zeros((n, 2))
        self.t_ns = np.zeros(n, dtype=np.int64)
        self.goal = np.zeros((n, 2))
        self.distance = np.zeros(n)
        self.scan = np.zeros((n, b), dtype=np.float32)
        self.valid = np.zeros((n, b), dtype=np.float32)
        self.reward = np.zeros(n)
        self.terms = {k: np.zeros(n) for k in TERMS}
        self.reached = np.zeros(n, dtype=bool)
        self.collided = np.zeros(n, dtype=bool)
        self.left = np.zeros(n, dtype=bool)
        self.contact = np.full((n, 2), np.nan)
        self.nav: list[Nav | None] = [None] * n
        self.rngs: list[np.random.Generator | None] = [None] * n
        self._period_ns = round(config.control_period_s * 1e9)
        self._scan_ns = round(1e9 / config.lidar.rate_hz)
        d = config.drive
        self._drive_args = (
            d.max_wheel_speed_mps,
            d.max_yaw_rate_rps * d.effective_track_m,
            d.max_wheel_accel_mps2 * self._period_ns * 1e-9,
            d.effective_track_m,
        )

    # ------------------------------------------------------------------------- reset
    def set_world(self, i: int, world: World) -> None:
        """Robot ``i`` drives in ``world`` from its next reset on."""
        self.worlds[i] = world

    def reset_robot(self, i: int, start: F64, goal: F64, rng: np.random.Generator) -> None:
        """Start robot ``i``'s episode at ``start`` [N, E, yaw] towards ``goal`` [N, E].

        Draws, from ``rng`` (robot ``i``'s generator from now on): the sensors' and the EKF's
        start (:func:`nav_reset`), then the first scan's noise.
        """
        self.rngs[i] = rng
        self.pose[i] = start
        self.goal[i] = goal
        self.wheels[i] = 0.0
        self.t_ns[i] = 0
        self.nav[i] = nav_reset(self.config, self.pose[i].copy(), rng)
        exact = _trace(self.worlds[i].truth, self.pose[i : i + 1], self.config.lidar, "auto")
        self._set_scan(i, exact[0])
        self.distance[i] = np.hypot(*(self.goal[i] - self.pose[i, :2]))
        self.reward[i] = 0.0
        for k in TERMS:
            self.terms[k][i] = 0.0
        self.reached[i] = self.distance[i] <= self.config.goal_tolerance_m
        self.collided[i] = self.left[i] = False
        self.contact[i] = np.nan

    # -------------------------------------------------------------------------- step
    def step(self, actions: F64) -> None:
        """Advance every robot by one control period with ``actions`` (N, 2), clipped, finite.

        Validate with :func:`check_actions` first: this method assumes good input.
        """
        cfg = self.config
        dt = self._period_ns * 1e-9
        t0 = self.t_ns.copy()
        _drive(actions, self.wheels, self.pose, self.pose0, dt, *self._drive_args)
        self.t_ns += self._period_ns
        for i in range(self.n):
            vl, vr = float(self.wheels[i, 0]), float(self.wheels[i, 1])
            nav, rng = self.nav[i], self.rngs[i]
            assert nav is not None and rng is not None  # reset_robot ran (the envs check)
            nav_step(cfg, nav, self.pose0[i], vl, vr, int(t0[i]), int(self.t_ns[i]), rng)
        self._scan_all(t0)
        self._contacts()
        prev = self.distance.copy()
        gap = self.goal - self.pose[:, :2]
        self.distance = np.hypot(gap[:, 0], gap[:, 1])
        self.reached = (self.distance <= cfg.goal_tolerance_m) & ~self.collided
        t = self.terms
        t["progress"] = prev - self.distance
        t["goal"] = self.reached.astype(np.float64)
        t["collision"] = self.collided.astype(np.float64)
        t["time"] = np.full(self.n, dt)
        t["effort"] = (actions[:, 0] * actions[:, 0] + actions[:, 1] * actions[:, 1]) / 2.0
        w = cfg.reward
        self.reward = sum((getattr(w, k) * t[k] for k in TERMS), start=np.zeros(self.n))

    @property
    def terminated(self) -> npt.NDArray[np.bool_]:
        """(N,) goal reached, collision or left the observed free space, after the last step."""
        return self.reached | self.collided | self.left

    def _groups(self) -> dict[int, tuple[World, list[int]]]:
        groups: dict[int, tuple[World, list[int]]] = {}
        for i, w in enumerate(self.worlds):
            groups.setdefault(id(w), (w, []))[1].append(i)
        return groups

    def _scan_all(self, t0: npt.NDArray[np.int64]) -> None:
        """Cast the scans the LIDAR finished during the step (one kernel call per world)."""
        tick = (self.t_ns // self._scan_ns) * self._scan_ns
        for world, rows in self._groups().values():
            idx = np.array([i for i in rows if tick[i] > t0[i]], dtype=np.intp)
            if idx.size == 0:
                continue
            at = self.pose[idx].copy()
            for k, i in enumerate(idx):
                if tick[i] != self.t_ns[i]:  # the scan ended inside the step: its pose on the arc
                    vl, vr = self.wheels[i]
                    at[k] = diff_drive_step(
                        self.pose0[i], vl, vr, (tick[i] - t0[i]) * 1e-9, self.config.drive
                    )
            exact = _trace(world.truth, at, self.config.lidar, "auto")
            for k, i in enumerate(idx):
                self._set_scan(int(i), exact[k])

    def _set_scan(self, i: int, exact: F64) -> None:
        ranges, valid = _finish(exact, self.config.lidar, self.rngs[i])
        self.scan[i] = ranges
        self.valid[i] = valid

    def _contacts(self) -> None:
        """Collision flags, contact points and the free-space test for every robot."""
        d: DiffDriveParams = self.config.drive
        radius = d.footprint_radius_m
        self.collided[:] = False
        self.contact[:] = np.nan
        for world, rows in self._groups().values():
            g = world.truth
            idx = np.asarray(rows, dtype=np.intp)
            p = self.pose[idx]
            h, w = g.shape
            r = g.resolution_m
            fi = np.floor((p[:, 0] - g.origin_ne[0]) / r)
            fj = np.floor((p[:, 1] - g.origin_ne[1]) / r)
            inside = (fi >= 0) & (fi < h) & (fj >= 0) & (fj < w)
            i_c = np.clip(fi, 0, h - 1).astype(np.intp)
            j_c = np.clip(fj, 0, w - 1).astype(np.intp)
            self.left[idx] = ~(inside & world.free[i_c, j_c])
            off_n = p[:, 0] - g.origin_ne[0] - (i_c + 0.5) * r
            off = np.hypot(off_n, p[:, 1] - g.origin_ne[1] - (j_c + 0.5) * r)
            clear = g.distance_m[i_c, j_c] - off - r * math.sqrt(0.5) > radius
            for k in np.flatnonzero(~clear):
                i = int(idx[k])
                contact = check_contact(g, self.pose[i], d)
                if contact.collided:
                    self.collided[i] = True
                    self.contact[i] = contact.point_ne

    # -------------------------------------------------------------------------- info
    def info(self, i: int, *, stepped: bool) -> dict[str, Any]:
        """Robot ``i``'s ``info`` dict (the env contract's keys; copies, Python scalars)."""
        nav = self.nav[i]
        assert nav is not None
        wl, wr = float(self.wheels[i, 0]), float(self.wheels[i, 1])
        track = self.config.drive.effective_track_m
        info: dict[str, Any] = {
            "pose_true": self.pose[i].copy(),
            "velocity_true": np.array([0.5 * (wl + wr), (wl - wr) / track]),
            "pose_fused": nav.ekf.pose,
            "pose_cov": nav.ekf.pose_covariance,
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
        """(N, 8) EKF states (NED m, rad, m/s, rad/s, …) of every robot."""
        return np.stack([nav.ekf.x for nav in self.nav if nav is not None])

    def sensor_origin(self, i: int) -> F64:
        """Robot ``i``'s LIDAR origin [N, E], m (for rendering)."""
        p = self.pose[i : i + 1]
        return _origins(p, np.cos(p[:, 2]), np.sin(p[:, 2]), self.config.lidar)[0]

    def beam_directions_body(self) -> F64:
        """(B, 2) body-frame beam directions (with the mount yaw)."""
        return _body_dirs(self.config.lidar)
