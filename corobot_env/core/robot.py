"""The Corobot's default geometry, speed limit and control timing, shared by every stage.

The worlds prove their scenarios with the footprint and speed the env simulates, and the env,
the planners and the hardware adapter default to the same figures, so they are defined here,
below all of them. :class:`corobot_env.envs.kinematics.DiffDriveParams` takes its defaults
from these (its docstring gives the sources); the registered ``Corobot-RHC-v0`` truncates after
:data:`MAX_EPISODE_STEPS` steps of :data:`CONTROL_PERIOD_S`.

>>> round(footprint_radius_m(), 4), MAX_EPISODE_STEPS * CONTROL_PERIOD_S
(0.2086, 150.0)
"""

from __future__ import annotations

import math

#: Chassis length along body x (forward), m.
LENGTH_M = 0.30
#: Chassis width along body y (right), m: the 0.238 m track plus about 0.05 m of wheel.
WIDTH_M = 0.29
#: Largest wheel ground speed, m/s (also the largest forward speed of the CM).
MAX_WHEEL_SPEED_MPS = 0.33
#: Time per env step and per control cycle, s.
CONTROL_PERIOD_S = 0.1
#: Steps per episode before ``TimeLimit`` truncates: 1500 × 0.1 s = 150 s of simulated time
#: (the thesis's closed loop reaches its goal in about 110 s).
MAX_EPISODE_STEPS = 1500


#: Footprint (length m, width m) per robot profile (``corobot_env.envs.robots``): the Jackal's is
#: Clearpath's published outer size, 0.508 m × 0.430 m.
ROBOT_FOOTPRINTS = {"corobot": (LENGTH_M, WIDTH_M), "jackal": (0.508, 0.430)}


def footprint_radius_m(length_m: float = LENGTH_M, width_m: float = WIDTH_M) -> float:
    """Radius of the circle about the CM that contains the footprint rectangle, m."""
    return 0.5 * math.hypot(length_m, width_m)
