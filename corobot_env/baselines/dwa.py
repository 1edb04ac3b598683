"""Dynamic Window Approach (Fox, Burgard & Thrun 1997) with the env's own kinematics and limits.

Each control period: the wheel speeds reachable within one period (``max_wheel_accel_mps2``)
and inside the feasible set (:func:`~corobot_env.envs.kinematics.apply_wheel_limits`'s speed
and turn-rate limits) form the dynamic window; a grid of (v, ω) samples over it is rolled out
at constant wheel speeds along the exact ICC arcs of
:func:`~corobot_env.envs.kinematics.diff_drive_step`, all candidates and all horizon times in
one broadcast call. A rollout is admissible when the footprint disc keeps ``safety_margin_m``
from every obstacle over the horizon (from a start already inside the margin: when it never
gets closer). The admissible rollout of least cost

    J = w_heading·|ψ_goal − ψ_end|/π − w_progress·(d₀ − d_end)/(v_max·T)
        − w_clearance·min(c, c_cap)/c_cap − w_speed·v/v_max

is driven for one period. Obstacles (:class:`ObstacleField`): the prior map when the context
has one, plus the current scan; with ``map_access="online"`` every scan is kept in a map of
the policy's own. With a prior map that knows what was never observed (``occupancy_state``
UNKNOWN) and ``unknown_blocked`` (default), unknown cells are obstacles too
(:class:`UnknownGrid`). No admissible rollout: turn on the spot towards the goal.

>>> from corobot_env.baselines.policy import PolicyContext
>>> policy = DWAPolicy()
>>> policy.reset()
>>> obs = {"scan": np.full(1081, 30.0, np.float32), "scan_valid": np.zeros(1081, np.float32),
...        "pose": np.zeros(3, np.float32), "velocity": np.zeros(2, np.float32),
...        "goal": np.array([5.0, 0.0], np.float32)}
>>> a = policy.act(obs)
>>> a.dtype.name, bool(a[0] > 0 and abs(a[0] - a[1]) < 1e-6)   # open space, goal ahead
('float32', True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.obstacles import (
    FloatArray,
    ObstacleFieldParams,
    ObstacleFieldPolicy,
    _check,
)
from corobot_env.baselines.policy import Observation, Overlay, PolicyContext
from corobot_env.core.rotations import wrap_angle
from corobot_env.envs.kinematics import (
    DiffDriveParams,
    apply_wheel_limits,
    diff_drive_step,
    wheel_speeds_from_twist,
)


@dataclass(frozen=True)
class DWAParams(ObstacleFieldParams):
    """DWA settings (SI units); the defaults are the tuned values of ``docs/benchmarks.md``."""

    horizon_s: float = 2.5  # rollout length T, s
    rollout_dt_s: float = 0.1  # spacing of the rollout samples checked for clearance, s
    n_v: int = 7  # forward-speed samples across the window
    n_omega: int = 21  # turn-rate samples across the window
    window_periods: float = 1.0  # the window spans what the wheels reach in this many periods
    safety_margin_m: float = 0.1  # clearance kept beyond the footprint radius, m
    w_heading: float = 0.6  # weight of the end heading error towards the goal (per π rad)
    w_progress: float = 1.0  # weight of the progress towards the goal (per v_max·T m)
    w_clearance: float = 0.5  # weight of the rollout clearance (per clearance_cap_m)
    w_speed: float = 0.2  # weight of the forward speed (per v_max)
    clearance_cap_m: float = 1.0  # clearance beyond the margin that still earns reward, m
    v_min_mps: float = 0.0  # slowest forward speed sampled, m/s (0: no reversing)
    unknown_margin_m: float = 8.0  # the unknown grid covers start and goal plus this border, m

    def __post_init__(self) -> None:
        positive: tuple[str, ...] = ("horizon_s", "rollout_dt_s", "window_periods")
        positive += ("clearance_cap_m", "unknown_margin_m")
        nonneg: tuple[str, ...] = ("safety_margin_m", "w_heading", "w_progress", "w_clearance")
        nonneg += ("w_speed", "unknown_clearance_m")
        _check("DWAParams", self, positive + ("goal_tolerance_m",), nonneg + ("voxel_m",))
        for name in ("n_v", "n_omega"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 2):
                raise BaselineError(f"DWAParams.{name}={value!r} must be an integer ≥ 2")
        if not math.isfinite(self.v_min_mps):
            raise BaselineError(f"DWAParams.v_min_mps={self.v_min_mps!r} must be finite")
        if self.rollout_dt_s > self.horizon_s:
            raise BaselineError("DWAParams.rollout_dt_s must not exceed horizon_s")

    @property
    def unknown_border_m(self) -> float:
        """Border of the unknown grid around start and goal, m: ``unknown_margin_m``."""
        return self.unknown_margin_m


class DWAPolicy(ObstacleFieldPolicy):
    """The Dynamic Window Approach behind the :class:`Policy` protocol.

    Args:
        params: DWA settings (defaults when None); limits come from the context.
    """

    params: DWAParams

    def __init__(self, params: DWAParams | None = None) -> None:
        self.params = params if params is not None else DWAParams()
        self.reset()

    def reset(self, seed: int | None = None, *, context: PolicyContext | None = None) -> None:
        """Start an episode. DWA is deterministic: ``seed`` is accepted and unused."""
        self._start_episode(context)
        n_t = round(self.params.horizon_s / self.params.rollout_dt_s)
        self._t = np.arange(1, n_t + 1, dtype=np.float64) * self.params.rollout_dt_s
        self._best = np.empty((0, 3))

    def act(self, observation: Observation) -> npt.NDArray[np.float32]:
        """One control period: observation → float32 (2,) wheel speeds / v_max in [−1, 1]."""
        step = self._begin_step(observation)
        if step is None:
            return np.zeros(2, dtype=np.float32)
        pose, goal = step
        wheels = self._choose(pose, goal, _wheels_now(observation, self.vehicle))
        return (np.clip(wheels / self.context.v_max_mps, -1.0, 1.0)).astype(np.float32)

    def overlay(self) -> Overlay:
        """The chosen rollout (planned) and the poses seen (travelled), NED m."""
        return Overlay(self._best.copy(), np.empty((0, 3)), self._travelled_ned(), self.status)

    # ---------------------------------------------------------------- steps
    def window(self, wheels_now: FloatArray) -> FloatArray:
        """(K, 2) sampled wheel speeds [V_l, V_r] m/s of the dynamic window, feasible."""
        p, veh = self.params, self.vehicle
        v0, w0 = 0.5 * (wheels_now[0] + wheels_now[1]), (wheels_now[0] - wheels_now[1])
        w0 /= veh.effective_track_m
        reach = veh.max_wheel_accel_mps2 * self.context.control_period_s * p.window_periods
        v_lo = max(p.v_min_mps, v0 - reach)
        v_hi = max(v_lo, min(self.context.cruise_mps(veh.max_speed_mps), v0 + reach))
        w_reach = 2.0 * reach / veh.effective_track_m
        w_lim = veh.max_yaw_rate_rps
        w_lo, w_hi = max(-w_lim, w0 - w_reach), min(w_lim, w0 + w_reach)
        v, w = np.meshgrid(np.linspace(v_lo, v_hi, p.n_v), np.linspace(w_lo, w_hi, p.n_omega))
        cmd = wheel_speeds_from_twist(v.ravel(), w.ravel(), veh)
        # project onto the feasible set (speed and turn-rate limits), as the env does
        return apply_wheel_limits(cmd, cmd, 1.0, veh)

    def rollouts(self, pose: FloatArray, wheels: FloatArray) -> FloatArray:
        """(K, T, 3) poses along each candidate's arc at the horizon sample times."""
        return diff_drive_step(
            pose[None, None, :], wheels[:, 0:1], wheels[:, 1:2], self._t[None, :], self.vehicle
        )

    def _choose(self, pose: FloatArray, goal: FloatArray, wheels_now: FloatArray) -> FloatArray:
        cand = self.window(wheels_now)
        traj = self.rollouts(pose, cand)
        r, margin = (
            self.context.footprint_radius_m,
            self.context.margin_m(self.params.safety_margin_m),
        )
        # clearance beyond margin + cap changes neither admissibility nor cost: cap the queries
        upper = r + margin + self.params.clearance_cap_m
        c_min = self.obstacles.distance(traj[..., :2], upper).min(axis=1) - r
        c0 = float(self.obstacles.distance(pose[None, :2], upper)[0]) - r
        ok = c_min > margin if c0 > margin else c_min >= c0 - 1e-3
        if not ok.any():
            self.status = "turn"
            self._best = np.empty((0, 3))
            return self._turn_towards(pose, goal)
        cost = self.costs(pose, goal, cand, traj, c_min - margin)
        cost[~ok] = np.inf
        k = int(np.argmin(cost))
        self.status = "ok"
        z = np.full((traj.shape[1], 1), self.context.z_ned_m)
        self._best = np.hstack([traj[k, :, :2], z])
        return np.asarray(cand[k], dtype=np.float64)

    def costs(
        self,
        pose: FloatArray,
        goal: FloatArray,
        wheels: FloatArray,
        traj: FloatArray,
        clearance: FloatArray,
    ) -> FloatArray:
        """(K,) cost J of each rollout (see the module docstring); lower is better."""
        p, vmax = self.params, self.vehicle.max_speed_mps
        end = traj[:, -1, :]
        to_goal = goal[None, :] - end[:, :2]
        heading_err = np.abs(wrap_angle(np.arctan2(to_goal[:, 1], to_goal[:, 0]) - end[:, 2]))
        d0 = float(np.hypot(*(goal - pose[:2])))
        progress = (d0 - np.hypot(to_goal[:, 0], to_goal[:, 1])) / (vmax * p.horizon_s)
        c = np.minimum(np.maximum(clearance, 0.0), p.clearance_cap_m) / p.clearance_cap_m
        v = 0.5 * (wheels[:, 0] + wheels[:, 1]) / vmax
        return np.asarray(
            p.w_heading * heading_err / np.pi
            - p.w_progress * progress
            - p.w_clearance * c
            - p.w_speed * v
        )

    def _turn_towards(self, pose: FloatArray, goal: FloatArray) -> FloatArray:
        """Turn on the spot (half the turn-rate limit) towards the goal's bearing."""
        bearing = math.atan2(goal[1] - pose[1], goal[0] - pose[0])
        sign = 1.0 if float(wrap_angle(bearing - pose[2])) >= 0.0 else -1.0
        return wheel_speeds_from_twist(
            0.0, sign * 0.5 * self.vehicle.max_yaw_rate_rps, self.vehicle
        )


def _wheels_now(observation: Observation, vehicle: DiffDriveParams) -> FloatArray:
    """(2,) current wheel speeds m/s from the fused (v, ω), projected into the limits."""
    vel = np.asarray(observation.get("velocity", (0.0, 0.0)), dtype=np.float64).reshape(-1)
    if vel.shape != (2,) or not np.all(np.isfinite(vel)):
        vel = np.zeros(2)
    wheels = wheel_speeds_from_twist(vel[0], vel[1], vehicle)
    return apply_wheel_limits(wheels, wheels, 1.0, vehicle)
