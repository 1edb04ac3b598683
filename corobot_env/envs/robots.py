"""Robot profiles: which robot ``Corobot-RHC-v0`` simulates (``gym.make(..., robot="jackal")``).

A profile is the drive (:class:`~corobot_env.envs.kinematics.DiffDriveParams`), the LIDAR
(:class:`~corobot_env.envs.lidar.LidarParams`), whether GPS is fitted, the clearance d_s that
planners keep beyond the footprint, and a cruise speed; the env's ``drive``/``lidar``/``gps``
arguments still override single models. Policies read all of it through
:class:`~corobot_env.baselines.policy.PolicyContext`, never from module constants.

- ``corobot`` (default): the thesis's CoroWare Corobot (``DiffDriveParams()``,
  ``LidarParams()``, GPS on, d_s = :data:`corobot_env.core.margins.SAFETY_DISTANCE_M`).
- ``jackal``: the Clearpath Jackal of the BARN Challenge. Footprint 0.508 m × 0.430 m
  (Clearpath's published outer dimensions). Track 0.37559 m with the controller's
  ``wheel_separation_multiplier`` 1.5 (skid steer), wheel radius 0.098 m
  (``jackal_description/urdf/jackal.urdf.xacro``). Limits from ``jackal_control/config/
  control.yaml`` (``jackal/jackal``): 2.0 m/s, 4.0 rad/s, 20 m/s² linear and 25 rad/s²
  angular acceleration. The model has one wheel-acceleration limit: 25 rad/s² × 0.563 m / 2 =
  7.0 m/s² per wheel (the binding one for turning, and above the μg ≈ 4.9 m/s² traction of
  Gazebo's wheels, μ = 0.5, anyway). LIDAR: the challenge mounts a Hokuyo UST-10LX
  (``JACKAL_LASER_MODEL=ust10`` in run.py) 0.065 m behind the front mount, which is 0.12 m
  ahead of the centre: 0.055 m ahead. Its Gazebo model (``jackal_description/urdf/accessories/
  hokuyo_ust10.urdf.xacro``) is 720 beams from −2.35619 to +2.35619 rad (270°), 0.1–30 m,
  50 Hz, Gaussian σ 1 mm; the profile uses exactly that geometry and rate with the UTM-30LX's
  ray model. Against the UTM-30LX (1081 beams, 40 Hz, σ 10 mm) it has the same field of view
  and range and a coarser beam spacing (0.375° vs 0.25°: 1.6 cm between beams at 2.5 m, well
  under a 15 cm cylinder), so the difference does not matter for BARN; matching it keeps the
  scans policies see the challenge's and costs a third fewer rays (docs/barn.md). No GPS
  (BARN's Jackal localises by wheel odometry and IMU). d_s 0.03 m: BARN's narrowest passages
  leave 0.375 m from their centre line to a cylinder, so a circumscribed disc (0.333 m) plus
  d_s must stay below that.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from corobot_env.core.margins import ROBOT_SAFETY_DISTANCE_M, SAFETY_DISTANCE_M
from corobot_env.core.robot import ROBOT_FOOTPRINTS
from corobot_env.envs.errors import EnvError
from corobot_env.envs.kinematics import DiffDriveParams
from corobot_env.envs.lidar import LidarParams

__all__ = ["ROBOTS", "RobotProfile", "robot_profile"]


@dataclass(frozen=True)
class RobotProfile:
    """One robot the env can simulate (SI units).

    Attributes:
        name: the ``robot=`` name.
        drive: drive geometry and limits.
        lidar: scan geometry, noise and mount.
        gps_enabled: whether the robot has a GPS receiver (False: INS + encoders only).
        safety_margin_m: clearance planners keep beyond the footprint's circumscribed disc, m.
        cruise_speed_mps: the speed planners aim for on open ground, m/s (≤ the drive's).
        planning_radius_m: the disc planners model the robot as, m (None: the footprint's
            circumscribed radius). Contacts are always the footprint rectangle's.
        tuning: per-policy parameter overrides for this robot, keyed by the policy's registry
            name (``"mppi"``: field → value of its params dataclass). Policies apply them
            through :meth:`~corobot_env.baselines.policy.PolicyContext.tuned` (only to fields
            the caller left at their defaults), so no planner keeps a table of robots.
        description: one line for humans.
    """

    name: str
    drive: DiffDriveParams = field(default_factory=DiffDriveParams)
    lidar: LidarParams = field(default_factory=LidarParams)
    gps_enabled: bool = True
    safety_margin_m: float = SAFETY_DISTANCE_M
    cruise_speed_mps: float = 0.33
    planning_radius_m: float | None = None
    tuning: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    description: str = ""

    @property
    def planner_radius_m(self) -> float:
        """The disc planners use, m: ``planning_radius_m`` or the circumscribed radius."""
        r = self.planning_radius_m
        return self.drive.footprint_radius_m if r is None else r

    def __post_init__(self) -> None:
        if not (math.isfinite(self.safety_margin_m) and 0.0 <= self.safety_margin_m <= 2.0):
            raise EnvError(f"robot {self.name!r}: safety_margin_m must be in 0–2 m")
        if not (0.0 < self.cruise_speed_mps <= self.drive.max_speed_mps):
            raise EnvError(f"robot {self.name!r}: cruise_speed_mps must be in (0, max speed]")
        frozen = {str(k): MappingProxyType(dict(v)) for k, v in self.tuning.items()}
        object.__setattr__(self, "tuning", MappingProxyType(frozen))


JACKAL_DRIVE = DiffDriveParams(
    track_m=0.37559,
    wheel_radius_m=0.098,
    max_wheel_speed_mps=2.0,
    max_yaw_rate_rps=4.0,
    max_wheel_accel_mps2=round(25.0 * 0.37559 * 1.5 / 2.0, 3),
    skid_factor=1.5,
    length_m=ROBOT_FOOTPRINTS["jackal"][0],
    width_m=ROBOT_FOOTPRINTS["jackal"][1],
)

#: The UST-10LX as the Jackal's Gazebo model has it, at the BARN Challenge's mount.
UST10_LIDAR = LidarParams(
    n_beams=720,
    angle_min_rad=-2.35619,
    angle_increment_rad=2 * 2.35619 / 719,
    rate_hz=50.0,
    range_min_m=0.1,
    range_max_m=30.0,
    sigma_near_m=0.001,
    sigma_far_m=0.001,
    mount_x_m=0.055,
)

#: MPPI on the Jackal (BARN, 2.0 m/s): aim for 1.5 m/s, roll out with its 7 m/s² wheel
#: limit, noise scaled with the speed (0.15 m/s at 0.33 m/s → 0.6 m/s at 1.5), a 2.0 s
#: horizon (up to 4 m ahead), fields over start and goal plus 4 m (BARN's field and the open
#: ground round it; the box grows when they are cut off there), and the footprint rectangle
#: as 3 discs (``mppi.body_discs``) instead of the circumscribed disc, so the 0.8 m gaps of
#: BARN's narrowest worlds are open to it. Safety at 2 m/s (the fused pose is 4–9 cm off the
#: true one at speed): the hard check allows 4 cm of pose error, the averaged sequence is
#: rolled out once more before it is commanded (a hit: the best sample, else a stop), and
#: the speed is capped from 0.5 m/s at the hard check up to 2 m/s 0.15 m beyond it. Chosen
#: on BARN's train split (docs/barn.md), measured on its test split.
JACKAL_MPPI: dict[str, Any] = {
    "v_ref_mps": 1.5,
    "max_wheel_accel_mps2": 7.0,
    "sigma_wheel_mps": 0.6,
    "horizon": 40,
    "footprint_discs": 3,
    "field_box_m": 4.0,
    "pose_margin_m": 0.04,
    "check_plan": True,
    "slow_band_m": 0.15,
    "v_slow_mps": 0.5,
}

ROBOTS: dict[str, RobotProfile] = {
    "corobot": RobotProfile("corobot", description="CoroWare Corobot, UTM-30LX, INS, GPS"),
    "jackal": RobotProfile(
        "jackal",
        drive=JACKAL_DRIVE,
        lidar=UST10_LIDAR,
        gps_enabled=False,
        safety_margin_m=ROBOT_SAFETY_DISTANCE_M["jackal"],
        cruise_speed_mps=1.5,
        tuning={"mppi": JACKAL_MPPI},
        description="Clearpath Jackal (BARN Challenge), 270° LIDAR, wheel odometry + IMU",
    ),
}


def robot_profile(name: str) -> RobotProfile:
    """The profile called ``name``; raises :class:`EnvError` naming the known robots."""
    try:
        return ROBOTS[name]
    except (KeyError, TypeError):
        raise EnvError(
            f"Corobot-RHC-v0: unknown robot {name!r}; known robots: {', '.join(ROBOTS)}"
        ) from None
