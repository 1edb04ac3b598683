"""The one protocol every acting thing implements, its context, and the SB3 adapter.

A policy maps the env's observation dict (float32 arrays ``scan`` (B,) m, ``scan_valid`` (B,)
0/1, ``pose`` (N m, E m, yaw rad), ``velocity`` (v m/s, ω rad/s clockwise), ``goal`` (range m,
bearing rad, body frame, positive to the right)) to a float32 (2,) action in [−1, 1]: left and
right wheel speed over v_max. The hardware adapter produces the same observation, so
``act`` cannot tell the robot from the simulator.

>>> ctx = PolicyContext()
>>> ctx.beam_angles_rad.shape, round(float(np.degrees(ctx.beam_angles_rad[540])), 6)
((1081,), 0.0)
>>> goal_ned({"pose": [0, 0, 0], "goal": [2, np.pi / 2]}).round(6).tolist()   # 2 m to the right
[0.0, 2.0]
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.controller import CONTROL_PERIOD_S, OMEGA_MAX_RPS, TRACK_M, V_MAX_MPS
from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.maps import ClearanceMap
from corobot_env.core.records import require_numbers
from corobot_env.envs.kinematics import DiffDriveParams

Observation = Mapping[str, Any]

#: Corobot-RHC-v0 defaults the context falls back to (the env's models' defaults).
FOOTPRINT_RADIUS_M = DiffDriveParams().footprint_radius_m  # disc covering the chassis, m
THESIS_GOAL_NED = (-10.0, -10.0, 0.0)  # goal B of the thesis closed loop (ch. 6.3), NED m


def _lidar() -> Any:
    """The env's default ``LidarParams`` (imported on first use: the ray model pulls numba)."""
    from corobot_env.envs.lidar import LidarParams

    return LidarParams()


def default_beam_angles() -> npt.NDArray[np.float64]:
    """The UTM-30LX's 1081 ROS beam angles, −135°…+135° in 0.25° steps, rad (CCW positive)."""
    from corobot_env.envs.lidar import beam_angles

    return beam_angles(_lidar())


def _default_mount() -> tuple[float, float, float]:
    p = _lidar()
    return (p.mount_x_m, p.mount_y_m, p.mount_yaw_rad)


@dataclass(frozen=True, eq=False)
class PolicyContext:
    """What a policy may know besides the observation (SI units, NED, radians).

    Attributes:
        beam_angles_rad: (B,) ROS angle of each scan beam (counter-clockwise, left positive).
        v_max_mps: wheel speed that action 1 means, m/s.
        track_m: effective track width, m.
        omega_max_rps: turn-rate limit, rad/s.
        footprint_radius_m: radius of the disc covering the chassis, m.
        control_period_s: time between ``act`` calls, s.
        goal_ned: (3,) goal B, NED m (the observation's goal is used when it has one).
        prior_map: a :class:`ClearanceMap` of an earlier drive, or None.
        map_access: "prior" (plan on ``prior_map``) or "online" (map from the policy's scans).
        range_min_m: shortest usable range, m.
        range_max_m: no-return range, m.
        lidar_mount: sensor position ahead of / right of the CM (m, m) and boresight yaw
            relative to body x (rad, clockwise), as the env's ``LidarParams``.
        z_ned_m: Down coordinate of the planning plane (the CM height in the map), m.
        position_sigma_m: 1-σ horizontal uncertainty of the fused position, m.
        robot: the robot profile's name (``corobot_env.envs.robots``).
        safety_margin_m: the profile's clearance d_s beyond the footprint disc, m (None: each
            policy's own default).
        cruise_speed_mps: the profile's cruise speed, m/s (None: each policy's own default).
        max_wheel_accel_mps2: wheel acceleration limit, m/s² (None: the Corobot's).
    """

    beam_angles_rad: npt.NDArray[np.float64] = field(default_factory=default_beam_angles)
    v_max_mps: float = V_MAX_MPS
    track_m: float = TRACK_M
    omega_max_rps: float = OMEGA_MAX_RPS
    footprint_radius_m: float = FOOTPRINT_RADIUS_M
    control_period_s: float = CONTROL_PERIOD_S
    goal_ned: tuple[float, float, float] = THESIS_GOAL_NED
    prior_map: ClearanceMap | None = None
    map_access: Literal["prior", "online"] = "online"
    range_min_m: float = field(default_factory=lambda: float(_lidar().range_min_m))
    range_max_m: float = field(default_factory=lambda: float(_lidar().range_max_m))
    lidar_mount: tuple[float, float, float] = field(default_factory=_default_mount)
    z_ned_m: float = 0.0
    position_sigma_m: float = 0.0
    robot: str = "corobot"
    safety_margin_m: float | None = None
    cruise_speed_mps: float | None = None
    max_wheel_accel_mps2: float | None = None

    def __post_init__(self) -> None:
        beams = np.array(self.beam_angles_rad, dtype=np.float64).reshape(-1)
        if beams.size == 0 or not np.all(np.isfinite(beams)):
            raise BaselineError("PolicyContext.beam_angles_rad must be a non-empty finite array")
        beams.setflags(write=False)
        object.__setattr__(self, "beam_angles_rad", beams)
        goal = tuple(float(x) for x in np.asarray(self.goal_ned, dtype=np.float64).reshape(-1))
        if len(goal) == 2:
            goal = (*goal, self.z_ned_m)
        if len(goal) != 3 or not all(math.isfinite(g) for g in goal):
            raise BaselineError(f"PolicyContext.goal_ned={self.goal_ned} must be finite (3,) NED")
        object.__setattr__(self, "goal_ned", goal)
        require_numbers(
            self,
            BaselineError,
            positive=("v_max_mps", "track_m", "omega_max_rps", "control_period_s", "range_max_m"),
            non_negative=("footprint_radius_m", "range_min_m", "position_sigma_m"),
        )
        self._check_profile()
        mount = tuple(float(x) for x in np.asarray(self.lidar_mount, dtype=np.float64).ravel())
        if len(mount) != 3 or not all(math.isfinite(m) for m in mount):
            raise BaselineError(f"PolicyContext.lidar_mount={self.lidar_mount}: finite (x, y, yaw)")
        object.__setattr__(self, "lidar_mount", mount)
        if self.map_access not in ("prior", "online"):
            raise BaselineError(f"PolicyContext.map_access={self.map_access!r}: 'prior'|'online'")
        if self.map_access == "prior" and self.prior_map is None:
            raise BaselineError("PolicyContext.map_access='prior' needs a prior_map")

    def _check_profile(self) -> None:
        for name in ("safety_margin_m", "cruise_speed_mps", "max_wheel_accel_mps2"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0.0):
                raise BaselineError(f"PolicyContext.{name}={value} must be None or finite ≥ 0")

    def margin_m(self, default_m: float) -> float:
        """Clearance beyond the footprint disc, m: the profile's, else ``default_m``."""
        return default_m if self.safety_margin_m is None else self.safety_margin_m

    def cruise_mps(self, default_mps: float) -> float:
        """Cruise speed, m/s: the profile's, else ``default_mps``; never above v_max."""
        v = default_mps if self.cruise_speed_mps is None else self.cruise_speed_mps
        return min(v, self.v_max_mps)

    def tuned(self, params: Any, policy: str) -> Any:
        """``params`` with the robot profile's tuning for ``policy`` applied.

        The profile's ``tuning[policy]`` (``corobot_env.envs.robots``) replaces the fields of
        the params dataclass that are still at their class defaults (a caller's explicit
        setting wins). The Corobot, or a robot without tuning for ``policy``: ``params``.
        """
        from corobot_env.envs.robots import ROBOTS

        profile = ROBOTS.get(self.robot)
        block = profile.tuning.get(policy, {}) if profile is not None else {}
        if not block:
            return params
        defaults = {f.name: f.default for f in dataclasses.fields(params)}
        unknown = sorted(set(block) - set(defaults))
        if unknown:
            raise BaselineError(
                f"robot {self.robot!r}: tuning for {policy!r} names unknown fields {unknown}"
            )
        keep = {k: v for k, v in block.items() if getattr(params, k) == defaults[k]}
        return dataclasses.replace(params, **keep)

    def replace(self, **changes: Any) -> PolicyContext:
        """A copy with some fields changed (``dataclasses.replace``)."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True, eq=False)
class Overlay:
    """What a renderer may draw for a policy (NED m): cf. thesis Figs. 6.3.2–6.3.3.

    Attributes:
        planned: (n, 3) the current plan's points (yellow in the thesis).
        executed: (m, 3) every point handed to the controller so far (green).
        travelled: (k, 3) the fused positions the policy has seen (red).
        status: the last plan's status, e.g. "ok", "wait".
    """

    planned: npt.NDArray[np.float64]
    executed: npt.NDArray[np.float64]
    travelled: npt.NDArray[np.float64]
    status: str = ""


@runtime_checkable
class Policy(Protocol):
    """Everything that drives the Corobot: RHC, RL agents, other planners."""

    def reset(self, seed: int | None = None, *, context: PolicyContext | None = None) -> None:
        """Start an episode; ``context=None`` means the Corobot-RHC-v0 defaults."""
        ...

    def act(self, observation: Observation) -> npt.NDArray[np.float32]:
        """One control period: observation dict → float32 (2,) action in [−1, 1]."""
        ...


def goal_ned(observation: Observation) -> npt.NDArray[np.float64]:
    """The observation's goal (range, bearing right-positive) as (2,) North/East m."""
    n, e, psi = (float(x) for x in np.asarray(observation["pose"], dtype=np.float64)[:3])
    rng, bearing = (float(x) for x in np.asarray(observation["goal"], dtype=np.float64)[:2])
    return np.array([n + rng * math.cos(psi + bearing), e + rng * math.sin(psi + bearing)])
