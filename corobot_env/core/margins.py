"""Clearance margins shared by the worlds, the planners and the benchmark, defined once.

The thesis planner keeps every planned point ``d_s`` beyond the robot's footprint from the
terrain surface (Singh 2015, ch. 4.2). The suites prove their
scenarios at the same margin, the RHC planner defaults to it and the benchmark's
``unsafe_time_frac`` counts time spent closer than it, so a scenario that a suite calls
reachable is reachable for a planner that keeps the thesis margin.

>>> SAFETY_DISTANCE_M
0.2
"""

from __future__ import annotations

#: d_s: clearance kept beyond the footprint's circumscribed radius, m (the thesis's value).
SAFETY_DISTANCE_M = 0.2
#: d_s per robot profile (``corobot_env.envs.robots``), m. The Jackal's is small because BARN's
#: narrowest passages leave 0.375 m from their centre line to a cylinder (docs/barn.md).
ROBOT_SAFETY_DISTANCE_M = {"corobot": SAFETY_DISTANCE_M, "jackal": 0.03}


def proof_margin_m(robot: str = "corobot") -> float:
    """A robot profile's footprint circumscribed radius + its d_s, m (4 decimals).

    The least ``inflation_m`` a suite for that robot may be proved at. Raises ``KeyError`` for
    a robot not in :data:`ROBOT_SAFETY_DISTANCE_M`.
    """
    from corobot_env.core.robot import ROBOT_FOOTPRINTS, footprint_radius_m

    return round(footprint_radius_m(*ROBOT_FOOTPRINTS[robot]) + ROBOT_SAFETY_DISTANCE_M[robot], 4)
