"""Artificial potential field (Khatib 1986) with a vortex escape, behind the ``Policy`` protocol.

The robot descends ``U = U_att + U_rep`` in the N-E plane:

- attraction towards the goal, conic far away and quadratic within ``d_star_m``:
  ``F_att = k_att · (g − p) / max(|g − p|, d_star)``, so |F_att| ≤ k_att;
- repulsion from the nearest obstacle (Khatib's FIRAS form on the footprint clearance
  ``ρ = distance − footprint radius``):
  ``F_rep = k_rep · (1/ρ − 1/ρ₀) / ρ² · ∇d`` for ρ < ρ₀, with ∇d the unit gradient of the
  obstacle distance (central differences of the
  :class:`~corobot_env.baselines.obstacles.ObstacleField`, the same obstacles as every baseline;
  with a prior map's never-observed cells among them when ``unknown_blocked``);
- a vortex term (Masoud & Masoud's rotational field): where the repulsion opposes the goal
  direction, the repulsive force turned by 90° is added, towards the side of the goal, so the
  robot slides along walls instead of stopping in front of them; after ``stall_s`` with no
  progress the turning side flips, and the allowance doubles at each flip (a widening
  search along the obstacle, as wall-following planners do).

The force's direction is the commanded heading: ``ω = k_heading · e`` (clipped), forward speed
``v = v_max · cos(e)⁺ · min(1, ρ/slow_m)``; a heading error beyond ``rotate_deg`` turns on the
spot.

>>> policy = ApfPolicy()
>>> policy.reset()
>>> obs = {"scan": np.full(1081, 30.0, np.float32), "scan_valid": np.zeros(1081, np.float32),
...        "pose": np.zeros(3, np.float32), "velocity": np.zeros(2, np.float32),
...        "goal": np.array([5.0, 0.5], np.float32)}              # goal ahead and right
>>> a = policy.act(obs)
>>> bool(a[0] > a[1] > 0)                                         # forward, turning right
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.obstacles import ObstacleFieldParams, ObstacleFieldPolicy, _check
from corobot_env.baselines.policy import Observation, Overlay, PolicyContext
from corobot_env.core.rotations import wrap_angle
from corobot_env.envs.kinematics import apply_wheel_limits, wheel_speeds_from_twist

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ApfParams(ObstacleFieldParams):
    """Potential-field settings (SI units; tuned, see docs/benchmarks.md)."""

    k_att: float = 1.0  # attractive force scale (dimensionless, |F_att| ≤ k_att)
    d_star_m: float = 1.0  # attraction is quadratic within this distance of the goal, m
    k_rep: float = 0.08  # repulsive gain, m²
    rho0_m: float = 0.8  # influence distance of obstacles (footprint clearance), m
    vortex: bool = True  # add the rotational (vortex) field near obstacles
    gradient_step_m: float = 0.05  # central-difference step for ∇d, m
    k_heading: float = 2.0  # turn rate per heading error, (rad/s)/rad
    rotate_deg: float = 70.0  # turn on the spot when the force is this far off the heading, deg
    slow_m: float = 0.35  # forward speed scales down with footprint clearance below this, m
    stall_s: float = 6.0  # no 0.3 m progress for this long flips the vortex side (×2 per flip), s
    unknown_margin_m: float = 8.0  # the unknown grid covers start and goal plus this border, m

    def __post_init__(self) -> None:
        positive: tuple[str, ...] = (
            *("d_star_m", "rho0_m", "gradient_step_m", "k_heading", "rotate_deg"),
            *("slow_m", "stall_s", "goal_tolerance_m"),
        )
        positive += ("unknown_margin_m",)
        nonneg = ("k_att", "k_rep", "voxel_m", "unknown_clearance_m")
        _check("ApfParams", self, positive, nonneg)

    @property
    def unknown_border_m(self) -> float:
        """Border of the unknown grid around start and goal, m: ``unknown_margin_m``."""
        return self.unknown_margin_m


class ApfPolicy(ObstacleFieldPolicy):
    """Artificial potential field with vortex escape (see the module docstring).

    Args:
        params: settings (defaults when None); limits come from the context.
    """

    params: ApfParams

    def __init__(self, params: ApfParams | None = None) -> None:
        self.params = params if params is not None else ApfParams()
        self.reset()

    def reset(self, seed: int | None = None, *, context: PolicyContext | None = None) -> None:
        """Start an episode. Deterministic: ``seed`` is accepted and unused."""
        self._start_episode(context)
        self._side = 0.0
        self._best_d, self._stall_t = math.inf, 0.0
        self._stall_limit = self.params.stall_s
        self.force = np.zeros(2)

    def act(self, observation: Observation) -> npt.NDArray[np.float32]:
        """One control period: observation → float32 (2,) wheel speeds / v_max in [−1, 1]."""
        step = self._begin_step(observation)
        if step is None:
            return np.zeros(2, dtype=np.float32)
        pose, goal = step
        self._watch_progress(float(np.hypot(*(goal - pose[:2]))))
        force, rho = self.total_force(pose[:2], goal)
        self.force = force
        v, omega = self._command(pose, force, rho)
        wheels = wheel_speeds_from_twist(v, omega, self.vehicle)
        wheels = apply_wheel_limits(wheels, wheels, 1.0, self.vehicle)
        return np.clip(wheels / self.context.v_max_mps, -1.0, 1.0).astype(np.float32)

    def overlay(self) -> Overlay:
        """One metre along the force (planned) and the poses seen (travelled), NED m."""
        z = self.context.z_ned_m
        travelled = self._travelled_ned()
        planned = np.empty((0, 3))
        if self._travelled and np.any(self.force):
            p = self._travelled[-1][:2] + self.force / np.linalg.norm(self.force)
            planned = np.array([[p[0], p[1], z]])
        return Overlay(planned, np.empty((0, 3)), travelled, self.status)

    # ---------------------------------------------------------------- field
    def total_force(self, p: FloatArray, goal: FloatArray) -> tuple[FloatArray, float]:
        """(2,) total force at N-E point p (m) and the footprint clearance ρ there, m."""
        prm = self.params
        to_goal = goal - p
        f_att = prm.k_att * to_goal / max(float(np.hypot(*to_goal)), prm.d_star_m)
        h = prm.gradient_step_m
        probes = p[None, :] + np.array([[0.0, 0.0], [h, 0.0], [-h, 0.0], [0.0, h], [0.0, -h]])
        d = self.obstacles.distance(probes)
        rho = float(d[0]) - self.context.footprint_radius_m
        if not np.isfinite(d).all() or rho >= prm.rho0_m:
            self.status = "free"
            return f_att, rho
        grad = np.array([d[1] - d[2], d[3] - d[4]]) / (2.0 * h)
        norm = float(np.hypot(*grad))
        grad = grad / norm if norm > 1e-9 else -to_goal / max(float(np.hypot(*to_goal)), 1e-9)
        r = max(rho, 0.02)
        f_rep = prm.k_rep * (1.0 / r - 1.0 / prm.rho0_m) / (r * r) * grad
        force = f_att + f_rep
        if prm.vortex and float(np.dot(f_rep, f_att)) < 0.0:
            force = force + self._vortex(f_rep, f_att)
        self.status = "repelled"
        return force, rho

    def _vortex(self, f_rep: FloatArray, f_att: FloatArray) -> FloatArray:
        """f_rep turned by ±90° (the side of the goal, or the flipped side after a stall)."""
        left = np.array([f_rep[1], -f_rep[0]])  # f_rep rotated by −90° (counter-clockwise)
        if self._side == 0.0:
            self._side = 1.0 if float(np.dot(left, f_att)) >= 0.0 else -1.0
        return self._side * left

    def _watch_progress(self, d_goal: float) -> None:
        """Flip the vortex side when the goal distance has not dropped by 0.3 m in time."""
        if d_goal < self._best_d - 0.3:
            self._best_d, self._stall_t = d_goal, 0.0
            self._stall_limit = self.params.stall_s
            return
        self._stall_t += self.context.control_period_s
        if self._stall_t >= self._stall_limit:
            self._side = -self._side if self._side else 1.0
            self._stall_t, self._stall_limit = 0.0, 2.0 * self._stall_limit

    def _command(self, pose: FloatArray, force: FloatArray, rho: float) -> tuple[float, float]:
        """(v m/s, ω rad/s clockwise) steering the heading onto the force direction."""
        prm, veh = self.params, self.vehicle
        err = float(wrap_angle(math.atan2(force[1], force[0]) - pose[2]))
        omega = float(np.clip(prm.k_heading * err, -veh.max_yaw_rate_rps, veh.max_yaw_rate_rps))
        if abs(err) > math.radians(prm.rotate_deg):
            return 0.0, omega
        v_top = self.context.cruise_mps(veh.max_speed_mps)
        v = v_top * max(math.cos(err), 0.0) * min(1.0, max(rho, 0.0) / prm.slow_m)
        return v, omega
