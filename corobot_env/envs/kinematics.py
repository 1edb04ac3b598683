"""Differential-drive kinematics of the Corobot (thesis ch. 5.1), pure and batched.

Frames (DESIGN.md): the pose is ``[N, E, yaw]`` in local NED, metres and radians, yaw clockwise
from North seen from above (so a right turn makes yaw grow). Wheel speeds are the ground speeds
of the left and right wheel sets, m/s, forward positive.

The model is the thesis's instantaneous centre of curvature (ICC) with the clockwise-positive
sign that NED needs (Singh 2015, vehicle model): ``ω = (V_l − V_r) / l_eff`` and
``R = (l_eff / 2)(V_l + V_r) / (V_l − V_r)``, where ``l_eff = track × skid_factor`` is the
effective track of a skid-steered chassis. Over ``dt`` the pose turns about the ICC by ``ω dt``;
:func:`diff_drive_step` integrates that arc exactly through the chord form
``Δ = v dt · sinc(ω dt / 2)`` along ``yaw + ω dt / 2``, which equals the ICC rotation for every
``ω`` and stays finite and smooth as ``V_l → V_r`` (``R → ∞``).

This module is the one place actions become wheel speeds (:func:`action_to_wheel_speeds`) and
the one place wheel limits are applied (:func:`apply_wheel_limits`).

>>> import numpy as np
>>> p = DiffDriveParams()
>>> pose = diff_drive_step(np.zeros(3), 0.2, 0.1, 1.0, p)   # left faster: a right turn
>>> bool(pose[2] > 0)                                      # yaw grows (clockwise, NED)
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from corobot_env.core import robot
from corobot_env.core.rotations import wrap_angle
from corobot_env.envs.errors import EnvError

FloatArray = npt.NDArray[np.float64]

__all__ = [
    "DiffDriveParams",
    "ModelError",
    "action_to_wheel_speeds",
    "apply_wheel_limits",
    "body_twist",
    "diff_drive_step",
    "wheel_speeds_from_twist",
    "wheel_speeds_to_action",
]


class ModelError(EnvError):
    """Impossible parameters or inputs for a vehicle or sensor model in :mod:`corobot_env.envs`.

    A kind of :class:`~corobot_env.envs.EnvError` (the package's one error type), so
    ``except EnvError`` catches the env's and its models' errors alike. The message names the
    parameter or input and says how to fix it.
    """


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ModelError(message)


def _finite_positive(name: str, value: float, unit: str) -> None:
    _require(
        isinstance(value, (int, float)) and math.isfinite(value) and value > 0,
        f"DiffDriveParams.{name} must be a finite number > 0 {unit}, got {value!r}",
    )


@dataclass(frozen=True)
class DiffDriveParams:
    """The Corobot's drive geometry and limits (SI units).

    Defaults and their sources:

    - ``track_m`` 0.238 m: the CoroWare Corobot 2WD track (Singh 2015, vehicle model). CoroWare's
      own odometry node (``corobot_state_tf``) defaults to 0.254 m and multiplies it by 1.5 on
      the 4WD (skid-steer) Corobot; that is what ``skid_factor`` models.
    - ``wheel_radius_m`` 0.0525 m (105 mm wheels).
    - ``max_wheel_speed_mps`` 0.33 m/s and ``max_yaw_rate_rps`` π/2 rad/s, as used on real Corobots.
    - ``max_wheel_accel_mps2`` 1.0 m/s²: an assumption (no public figure found); full speed in
      0.33 s.
    - Footprint 0.30 m × 0.29 m: CoroWare's ``corobot.h`` (corobot_teleop) approximates the robot
      as a 0.30 m circle, and its URDF (corobot_urdf) puts the front camera 0.143 m ahead of the
      centre: length 0.30 m; width = the 0.238 m track plus about 0.05 m of wheel width.
      ``docs/env-models.md`` gives the details.

    Attributes:
        track_m: distance between the left and right wheel contact lines, m.
        wheel_radius_m: wheel radius, m (turns wheel angle into ground speed).
        max_wheel_speed_mps: largest wheel ground speed, m/s, forward or back.
        max_yaw_rate_rps: largest yaw rate, rad/s, either direction.
        max_wheel_accel_mps2: largest change of a wheel's speed per second, m/s².
        skid_factor: effective track / track (≥ 1; 1 = ideal differential drive).
        length_m: chassis length along body x (forward), m; the rectangle is centred on the CM.
        width_m: chassis width along body y (right), m.
    """

    track_m: float = 0.238
    wheel_radius_m: float = 0.0525
    max_wheel_speed_mps: float = robot.MAX_WHEEL_SPEED_MPS
    max_yaw_rate_rps: float = math.pi / 2
    max_wheel_accel_mps2: float = 1.0
    skid_factor: float = 1.0
    length_m: float = robot.LENGTH_M
    width_m: float = robot.WIDTH_M

    def __post_init__(self) -> None:
        _finite_positive("track_m", self.track_m, "m (the CoroWare 2WD track is 0.238)")
        _finite_positive("wheel_radius_m", self.wheel_radius_m, "m (Corobot: 0.0525)")
        _finite_positive("max_wheel_speed_mps", self.max_wheel_speed_mps, "m/s (Corobot: 0.33)")
        _finite_positive("max_yaw_rate_rps", self.max_yaw_rate_rps, "rad/s (Corobot: π/2)")
        _finite_positive(
            "max_wheel_accel_mps2", self.max_wheel_accel_mps2, "m/s² (a large value disables it)"
        )
        _finite_positive("length_m", self.length_m, "m (Corobot: 0.30)")
        _finite_positive("width_m", self.width_m, "m (Corobot: 0.29)")
        _require(
            isinstance(self.skid_factor, (int, float))
            and math.isfinite(self.skid_factor)
            and self.skid_factor >= 1.0,
            f"DiffDriveParams.skid_factor must be ≥ 1 (skid steering turns less than its track "
            f"predicts; 1 = ideal differential drive), got {self.skid_factor!r}",
        )
        _require(
            self.width_m >= self.track_m,
            f"DiffDriveParams.width_m ({self.width_m} m) must be at least track_m "
            f"({self.track_m} m): the wheels are part of the footprint",
        )

    @property
    def effective_track_m(self) -> float:
        """Track used in the kinematics, m: ``track_m × skid_factor``."""
        return self.track_m * self.skid_factor

    @property
    def footprint_radius_m(self) -> float:
        """Radius of the circle about the CM that contains the footprint rectangle, m."""
        return robot.footprint_radius_m(self.length_m, self.width_m)

    @property
    def max_speed_mps(self) -> float:
        """Largest forward speed of the CM, m/s (both wheels at the wheel-speed limit)."""
        return self.max_wheel_speed_mps

    def footprint_corners_body(self) -> FloatArray:
        """(4, 2) footprint corners in the body frame (x forward, y right), m.

        Clockwise seen from above, starting front-left.
        """
        hx, hy = 0.5 * self.length_m, 0.5 * self.width_m
        return np.array([[hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]], dtype=np.float64)


def _as_float(name: str, value: npt.ArrayLike) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ModelError(f"{name} contains NaN or inf: {value!r}")
    return arr


def body_twist(
    v_left: npt.ArrayLike, v_right: npt.ArrayLike, params: DiffDriveParams
) -> tuple[FloatArray, FloatArray]:
    """Wheel speeds (m/s) → body twist ``(v, ω)``: forward speed m/s, yaw rate rad/s.

    ``ω = (V_l − V_r) / l_eff`` is positive clockwise seen from above (a right turn in NED).
    Broadcasts over leading axes; inputs are not modified.
    """
    vl = np.asarray(v_left, dtype=np.float64)
    vr = np.asarray(v_right, dtype=np.float64)
    return 0.5 * (vl + vr), (vl - vr) / params.effective_track_m


def wheel_speeds_from_twist(
    v: npt.ArrayLike, omega: npt.ArrayLike, params: DiffDriveParams
) -> FloatArray:
    """Inverse of :func:`body_twist`: ``(v m/s, ω rad/s clockwise)`` → (…, 2) ``[V_l, V_r]`` m/s."""
    v_arr = np.asarray(v, dtype=np.float64)
    half = 0.5 * params.effective_track_m * np.asarray(omega, dtype=np.float64)
    return np.stack(np.broadcast_arrays(v_arr + half, v_arr - half), axis=-1)


def diff_drive_step(
    pose: npt.ArrayLike,
    v_left: npt.ArrayLike,
    v_right: npt.ArrayLike,
    dt: npt.ArrayLike,
    params: DiffDriveParams,
) -> FloatArray:
    """Advance ``pose`` by ``dt`` at constant wheel speeds along the exact ICC arc.

    Args:
        pose: (…, 3) ``[N, E, yaw]``: NED position of the CM, m, and yaw, rad clockwise from North.
        v_left: left wheel ground speed, m/s, broadcastable to ``pose[..., 0]``.
        v_right: right wheel ground speed, m/s, broadcastable likewise.
        dt: time step, s (≥ 0), broadcastable likewise.
        params: the drive geometry (only ``effective_track_m`` is used; limits are applied by
            :func:`apply_wheel_limits`, not here).

    Returns:
        A new (…, 3) float64 pose; yaw wrapped into [-π, π). ``V_l = V_r`` drives straight,
        ``V_l = −V_r`` turns on the spot, one wheel at rest pivots about that wheel.

    Raises:
        ModelError: NaN or inf anywhere, a negative ``dt``, or a pose without 3 components.
    """
    if np.ndim(pose) == 1 and np.ndim(v_left) == 0 and np.ndim(v_right) == 0 and np.ndim(dt) == 0:
        return _step_one(pose, float(v_left), float(v_right), float(dt), params)  # type: ignore[arg-type]
    p = _as_float("diff_drive_step pose", pose)
    if p.shape[-1:] != (3,):
        raise ModelError(
            f"diff_drive_step pose must have shape (..., 3) [N, E, yaw], got {p.shape}"
        )
    dt_arr = _as_float("diff_drive_step dt", dt)
    if np.any(dt_arr < 0):
        raise ModelError(f"diff_drive_step dt must be ≥ 0 s, got {dt!r}")
    v, omega = body_twist(
        _as_float("diff_drive_step v_left", v_left),
        _as_float("diff_drive_step v_right", v_right),
        params,
    )
    dpsi = omega * dt_arr
    # Chord of the arc: length v·dt·sin(Δψ/2)/(Δψ/2), direction yaw + Δψ/2 (np.sinc(x) = sin πx/πx).
    chord = v * dt_arr * np.sinc(dpsi / (2.0 * np.pi))
    heading = p[..., 2] + 0.5 * dpsi
    n = p[..., 0] + chord * np.cos(heading)
    e = p[..., 1] + chord * np.sin(heading)
    yaw = wrap_angle(p[..., 2] + dpsi)
    return np.stack(np.broadcast_arrays(n, e, yaw), axis=-1)


def _step_one(
    pose: npt.ArrayLike, v_left: float, v_right: float, dt: float, params: DiffDriveParams
) -> FloatArray:
    """Single-pose fast path of :func:`diff_drive_step` (same formula, Python floats)."""
    values = np.asarray(pose, dtype=np.float64).tolist()
    if len(values) != 3:
        raise ModelError(f"diff_drive_step pose must have 3 components [N, E, yaw], got {pose!r}")
    n0, e0, psi0 = values
    if not all(map(math.isfinite, (n0, e0, psi0, v_left, v_right, dt))):
        raise ModelError(
            f"diff_drive_step inputs contain NaN or inf: pose={pose!r}, v_left={v_left!r}, "
            f"v_right={v_right!r}, dt={dt!r}"
        )
    if dt < 0:
        raise ModelError(f"diff_drive_step dt must be ≥ 0 s, got {dt!r}")
    dpsi = (v_left - v_right) / params.effective_track_m * dt
    half = 0.5 * dpsi
    chord = 0.5 * (v_left + v_right) * dt * (math.sin(half) / half if half != 0.0 else 1.0)
    heading = psi0 + half
    yaw = (psi0 + dpsi + math.pi) % (2.0 * math.pi) - math.pi
    return np.array([n0 + chord * math.cos(heading), e0 + chord * math.sin(heading), yaw])


def apply_wheel_limits(
    v_cmd: npt.ArrayLike, v_prev: npt.ArrayLike, dt: float, params: DiffDriveParams
) -> FloatArray:
    """Clamp commanded wheel speeds to what the Corobot can do within one step.

    The command is first projected onto the feasible set (each wheel within
    ±``max_wheel_speed_mps``, then the wheel difference shrunk about the mean so that
    ``|ω| ≤ max_yaw_rate_rps``; both keep the sign of every term), then each wheel moves from
    ``v_prev`` towards it by at most ``max_wheel_accel_mps2 · dt``. If ``v_prev`` is itself
    feasible the result is feasible (the feasible set is convex and the rate-limited step stays
    between ``v_prev`` and the projected command); otherwise it is projected again, so the hard
    speed and yaw-rate limits always hold.

    Args:
        v_cmd: (…, 2) ``[V_l, V_r]`` commanded wheel speeds, m/s.
        v_prev: (…, 2) wheel speeds at the start of the step, m/s.
        dt: step length, s (> 0).
        params: the limits.

    Returns:
        A new (…, 2) float64 array of wheel speeds, m/s.
    """
    if np.shape(v_cmd) == (2,) and np.shape(v_prev) == (2,):
        return _limits_one(v_cmd, v_prev, dt, params)
    cmd = _as_float("apply_wheel_limits v_cmd", v_cmd)
    prev = _as_float("apply_wheel_limits v_prev", v_prev)
    if cmd.shape[-1:] != (2,) or prev.shape[-1:] != (2,):
        raise ModelError(
            f"apply_wheel_limits wants (..., 2) [V_l, V_r] arrays, got {cmd.shape} and {prev.shape}"
        )
    if not (math.isfinite(dt) and dt > 0):
        raise ModelError(f"apply_wheel_limits dt must be a finite number > 0 s, got {dt!r}")
    target = _project_feasible(cmd, params)
    step = params.max_wheel_accel_mps2 * dt
    out = prev + np.clip(target - prev, -step, step)
    return _project_feasible(out, params)


def _limits_one(
    v_cmd: npt.ArrayLike, v_prev: npt.ArrayLike, dt: float, params: DiffDriveParams
) -> FloatArray:
    """One-robot fast path of :func:`apply_wheel_limits` (same steps, Python floats)."""
    cl, cr = np.asarray(v_cmd, dtype=np.float64).tolist()
    pl, pr = np.asarray(v_prev, dtype=np.float64).tolist()
    if not all(map(math.isfinite, (cl, cr, pl, pr))):
        raise ModelError(
            f"apply_wheel_limits inputs contain NaN or inf: v_cmd={v_cmd!r}, v_prev={v_prev!r}"
        )
    if not (math.isfinite(dt) and dt > 0):
        raise ModelError(f"apply_wheel_limits dt must be a finite number > 0 s, got {dt!r}")
    tl, tr = _project_one(cl, cr, params)
    step = params.max_wheel_accel_mps2 * dt
    ol = pl + min(max(tl - pl, -step), step)
    orr = pr + min(max(tr - pr, -step), step)
    return np.array(_project_one(ol, orr, params))


def _project_one(vl: float, vr: float, params: DiffDriveParams) -> tuple[float, float]:
    vmax = params.max_wheel_speed_mps
    vl, vr = min(max(vl, -vmax), vmax), min(max(vr, -vmax), vmax)
    dmax = params.max_yaw_rate_rps * params.effective_track_m
    mean, half = 0.5 * (vl + vr), 0.5 * min(max(vl - vr, -dmax), dmax)
    return mean + half, mean - half


def _project_feasible(v: FloatArray, params: DiffDriveParams) -> FloatArray:
    vmax = params.max_wheel_speed_mps
    clipped = np.clip(v, -vmax, vmax)
    mean = 0.5 * (clipped[..., 0] + clipped[..., 1])
    diff = clipped[..., 0] - clipped[..., 1]
    dmax = params.max_yaw_rate_rps * params.effective_track_m
    half = 0.5 * np.clip(diff, -dmax, dmax)
    return np.stack([mean + half, mean - half], axis=-1)


def action_to_wheel_speeds(action: npt.ArrayLike, params: DiffDriveParams) -> FloatArray:
    """THE scaling of a normalised action to wheel speeds.

    ``action[..., 0]`` is the left wheel, ``action[..., 1]`` the right wheel, each in [-1, 1] as
    a fraction of ``max_wheel_speed_mps`` (the CoroWare ``MotorCommand`` left/right percent
    divided by 100). Values outside [-1, 1] are clipped (documented, not an error); NaN or inf
    raise :class:`ModelError`. The yaw-rate and acceleration limits are applied afterwards by
    :func:`apply_wheel_limits`.

    Returns:
        A new (…, 2) float64 array ``[V_l, V_r]``, m/s.
    """
    a = np.asarray(action, dtype=np.float64)
    if a.shape[-1:] != (2,):
        raise ModelError(f"action must have shape (..., 2) [left, right], got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"action contains NaN or inf: {action!r}; actions must be finite")
    return np.clip(a, -1.0, 1.0) * params.max_wheel_speed_mps


def wheel_speeds_to_action(v_wheels: npt.ArrayLike, params: DiffDriveParams) -> FloatArray:
    """Inverse of :func:`action_to_wheel_speeds`: (…, 2) m/s → float32 action in [-1, 1]."""
    v = _as_float("wheel_speeds_to_action v_wheels", v_wheels)
    return np.clip(v / params.max_wheel_speed_mps, -1.0, 1.0).astype(np.float32)
