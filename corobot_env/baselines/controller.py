"""The thesis's PI waypoint controller (ch. 5.2): waypoints and fused pose in, wheel speeds out.

Heading error e = wrap(bearing to the waypoint − heading), both clockwise from North, so a
positive error means the waypoint is to the right. The PI law gives the turn rate
ω = kp·e + ki·∫e (clockwise positive, the thesis's ω = (V_l − V_r)/l), hence V_l > V_r for a
right turn. Forward speed falls linearly with |e| (zero beyond ``stop_error_deg``: the robot
turns on the spot) and near the final waypoint. The integral is clamped and frozen while the
turn rate saturates (anti-windup). Output is the Corobot's command: left speed, right speed
(m/s) and a duration (s).

>>> ctl = WaypointController()
>>> ctl.set_waypoints([[0.0, 2.0, 0.0]])            # 2 m East; the robot faces North
>>> cmd = ctl.step([0.0, 0.0], 0.0)
>>> bool(cmd.left_mps > cmd.right_mps)             # target on the right → turn right
True
>>> command_to_action(cmd, 0.33).dtype.name
'float32'
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.errors import BaselineError
from corobot_env.core.records import require_numbers
from corobot_env.core.rotations import wrap_angle
from corobot_env.envs.kinematics import DiffDriveParams

_DRIVE = DiffDriveParams()
#: Corobot-RHC-v0 vehicle limits: the env's ``DiffDriveParams`` defaults.
V_MAX_MPS = _DRIVE.max_wheel_speed_mps  # wheel speed limit, m/s (0.33)
TRACK_M = _DRIVE.effective_track_m  # effective track width, m (0.238)
OMEGA_MAX_RPS = _DRIVE.max_yaw_rate_rps  # turn-rate limit, rad/s (π/2)
CONTROL_PERIOD_S = 0.1  # env control period, s


@dataclass(frozen=True)
class WheelCommand:
    """One motor command: wheel surface speeds (m/s, forward positive) held for ``duration_s``."""

    left_mps: float
    right_mps: float
    duration_s: float

    @property
    def v_mps(self) -> float:
        """Forward speed of the body centre, m/s."""
        return 0.5 * (self.left_mps + self.right_mps)


@dataclass(frozen=True)
class PIParams:
    """PI heading-control and speed-law settings (SI units, radians inside)."""

    kp: float = 2.0  # proportional gain on heading error, (rad/s)/rad
    ki: float = 0.2  # integral gain, (rad/s)/(rad·s)
    integral_limit: float = 0.5  # |∫e dt| bound, rad·s (anti-windup clamp)
    v_cruise_mps: float = 0.33  # forward speed on a straight, m/s
    stop_error_deg: float = 60.0  # heading error at which forward speed reaches 0, deg
    accept_radius_m: float = 0.25  # a waypoint is reached within this distance, m
    final_radius_m: float = 0.15  # the last waypoint of a final list needs this, m
    slow_radius_m: float = 0.8  # forward speed ramps down inside this distance of the end, m
    v_min_mps: float = 0.05  # slowest approach speed while slowing near the end, m/s
    v_max_mps: float = V_MAX_MPS  # wheel speed limit, m/s
    track_m: float = TRACK_M  # effective track width l, m
    omega_max_rps: float = OMEGA_MAX_RPS  # turn-rate limit, rad/s
    period_s: float = CONTROL_PERIOD_S  # control period and command duration, s

    def __post_init__(self) -> None:
        positive = (
            *("v_cruise_mps", "stop_error_deg", "accept_radius_m", "final_radius_m"),
            *("slow_radius_m", "v_max_mps", "track_m", "omega_max_rps", "period_s"),
        )
        non_negative = ("kp", "ki", "integral_limit", "v_min_mps")
        require_numbers(self, BaselineError, positive=positive, non_negative=non_negative)
        if self.stop_error_deg > 180.0:
            raise BaselineError(f"PIParams.stop_error_deg={self.stop_error_deg} must be ≤ 180")


class WaypointController:
    """Drives through a list of waypoints in turn; state: the integral and the waypoint index.

    Args:
        params: gains and limits (defaults when None).
    """

    def __init__(self, params: PIParams | None = None) -> None:
        self.params = params if params is not None else PIParams()
        self._waypoints = np.empty((0, 2))
        self._final = False
        self._origin: npt.NDArray[np.float64] | None = None
        self.index = 0
        self.integral = 0.0

    def reset(self) -> None:
        """Clear waypoints and integral (a new episode)."""
        self._waypoints = np.empty((0, 2))
        self.index, self.integral, self._final = 0, 0.0, False
        self._origin = None

    def set_waypoints(self, waypoints: npt.ArrayLike, *, final: bool = True) -> None:
        """New waypoints (k, 2) or (k, 3) NED m; ``final`` slows and stops at the last one."""
        w = np.asarray(waypoints, dtype=np.float64)
        if w.ndim != 2 or w.shape[1] not in (2, 3) or not np.all(np.isfinite(w)):
            raise BaselineError(f"waypoints must be finite (k, 2) or (k, 3) NED, got {w.shape}")
        self._waypoints, self._final, self.index = w[:, :2].copy(), bool(final), 0
        self._origin = None  # the position at the first step: start of the inbound leg

    @property
    def waypoints(self) -> npt.NDArray[np.float64]:
        """(k, 2) the current waypoints, North/East m."""
        return self._waypoints

    @property
    def done(self) -> bool:
        """True once every waypoint has been reached."""
        return self.index >= self._waypoints.shape[0]

    def step(self, position: npt.ArrayLike, heading_rad: float) -> WheelCommand:
        """One control period from the fused position (N, E m) and heading (rad from North)."""
        p = self.params
        pos = np.asarray(position, dtype=np.float64)[:2]
        if self._origin is None:
            self._origin = pos.copy()
        self._advance(pos)
        if self.done:
            return WheelCommand(0.0, 0.0, p.period_s)
        target = self._waypoints[self.index]
        delta = target - pos
        err = float(wrap_angle(math.atan2(delta[1], delta[0]) - heading_rad))
        omega = self._pi(err)
        v = self._speed(err, self._distance_to_end(pos))
        return self._wheels(v, omega)

    def advance(self, position: npt.ArrayLike) -> bool:
        """Mark waypoints reached at ``position`` (N, E m) without commanding; True if done."""
        pos = np.asarray(position, dtype=np.float64)[:2]
        if self._origin is None:
            self._origin = pos.copy()
        self._advance(pos)
        return self.done

    def _advance(self, pos: npt.NDArray[np.float64]) -> None:
        """Skip waypoints reached (within the radius) or passed (beyond the next's normal)."""
        p = self.params
        while not self.done:
            last = self.index == self._waypoints.shape[0] - 1
            radius = p.final_radius_m if (last and self._final) else p.accept_radius_m
            target = self._waypoints[self.index]
            if float(np.hypot(*(target - pos))) <= radius:
                self.index += 1
                continue
            if not last and self._passed(pos):
                self.index += 1
                continue
            return

    def _passed(self, pos: npt.NDArray[np.float64]) -> bool:
        """True when pos is near and beyond the current waypoint along the inbound leg."""
        a = self._waypoints[self.index]
        prev = self._waypoints[self.index - 1] if self.index else self._origin
        inbound = a - prev if prev is not None else np.zeros(2)
        near = float(np.hypot(*(a - pos))) <= 2.0 * self.params.accept_radius_m
        return near and float(np.dot(pos - a, inbound)) > 0.0

    def _pi(self, err: float) -> float:
        """PI turn rate with a clamped integral frozen while saturated, rad/s."""
        p = self.params
        trial = self.integral + err * p.period_s
        trial = min(max(trial, -p.integral_limit), p.integral_limit)
        omega = p.kp * err + p.ki * trial
        if abs(omega) > p.omega_max_rps and omega * err > 0.0:
            trial = self.integral  # anti-windup: do not integrate into saturation
            omega = p.kp * err + p.ki * trial
        self.integral = trial
        return float(np.clip(omega, -p.omega_max_rps, p.omega_max_rps))

    def _distance_to_end(self, pos: npt.NDArray[np.float64]) -> float:
        """Path length left through the remaining waypoints, m (inf if not final)."""
        if not self._final:
            return math.inf
        rest = np.vstack([pos[None, :], self._waypoints[self.index :]])
        return float(np.hypot(*np.diff(rest, axis=0).T).sum())

    def _speed(self, err: float, to_end: float) -> float:
        """Forward speed: linear in |e| down to 0 at stop_error; slowing near the end, m/s."""
        p = self.params
        v = p.v_cruise_mps * max(0.0, 1.0 - abs(err) / math.radians(p.stop_error_deg))
        if to_end < p.slow_radius_m:
            v = min(v, max(p.v_min_mps, p.v_cruise_mps * to_end / p.slow_radius_m))
        return v

    def _wheels(self, v: float, omega: float) -> WheelCommand:
        """Wheel speeds V_l = v + ωl/2, V_r = v − ωl/2 within ±v_max, turning first."""
        p = self.params
        half_turn = min(abs(omega) * 0.5 * p.track_m, p.v_max_mps) * math.copysign(1.0, omega)
        v = min(max(v, -(p.v_max_mps - abs(half_turn))), p.v_max_mps - abs(half_turn))
        return WheelCommand(v + half_turn, v - half_turn, p.period_s)


def command_to_action(command: WheelCommand, v_max_mps: float = V_MAX_MPS) -> npt.NDArray:
    """The env action for a command: float32 (2,) = clip((V_l, V_r) / v_max, −1, 1)."""
    if not (math.isfinite(v_max_mps) and v_max_mps > 0.0):
        raise BaselineError(f"v_max_mps={v_max_mps} must be finite and > 0")
    wheels = np.array([command.left_mps, command.right_mps], dtype=np.float64) / v_max_mps
    return np.clip(wheels, -1.0, 1.0).astype(np.float32)
