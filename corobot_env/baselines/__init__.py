"""Policies behind one protocol: the thesis RHC planner + PI controller, RL and other planners.

- :mod:`~corobot_env.baselines.policy`: the ``Policy`` protocol, ``PolicyContext``, ``Overlay``
  and the stable-baselines3 adapter ``SB3Policy`` (stable-baselines3 imported lazily).
- :mod:`~corobot_env.baselines.maps`: the ``ClearanceMap`` query protocol and the exact
  ``PointClearanceMap`` over raw points.
- :mod:`~corobot_env.baselines.rhc_params`, :mod:`~corobot_env.baselines.rhc_tree`,
  :mod:`~corobot_env.baselines.rhc`: the receding-horizon tree search (thesis ch. 4.2).
- :mod:`~corobot_env.baselines.controller`: the PI waypoint controller (thesis ch. 5.2).
- :mod:`~corobot_env.baselines.rhc_policy`: ``RHCPolicy``, the thesis closed loop (ch. 6.3).
- :mod:`~corobot_env.baselines.localize`: scan-to-map pose correction (``Localizer``,
  ``ScanMatcher``), used by RHC and the map-based baselines (an addition to the thesis).
- :mod:`~corobot_env.baselines.dwa`, :mod:`~corobot_env.baselines.astar_pp`,
  :mod:`~corobot_env.baselines.apf`: the planners RHC is compared with; every policy by name
  through :func:`~corobot_env.baselines.registry.make_policy`.
"""

from corobot_env.baselines.controller import (
    PIParams,
    WaypointController,
    WheelCommand,
    command_to_action,
)
from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.localize import LocalizeParams, Localizer, ScanMatcher, ScanMatchParams
from corobot_env.baselines.maps import ClearanceMap, Occupancy, PointClearanceMap
from corobot_env.baselines.policy import Overlay, Policy, PolicyContext
from corobot_env.baselines.rhc import Plan, PlanStatus, RHCPlanner
from corobot_env.baselines.rhc_params import RHCParams
from corobot_env.baselines.rhc_policy import RHCPolicy, RHCPolicyParams
from corobot_env.baselines.rl.sb3_policy import SB3Policy

__all__ = [
    "BaselineError",
    "ClearanceMap",
    "LocalizeParams",
    "Localizer",
    "Occupancy",
    "Overlay",
    "PIParams",
    "Plan",
    "PlanStatus",
    "PointClearanceMap",
    "Policy",
    "PolicyContext",
    "RHCParams",
    "RHCPlanner",
    "RHCPolicy",
    "RHCPolicyParams",
    "SB3Policy",
    "ScanMatchParams",
    "ScanMatcher",
    "WaypointController",
    "WheelCommand",
    "command_to_action",
]
