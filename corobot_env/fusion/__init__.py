"""Fusion (thesis ch. 3, 6.1): sensor logs → local NED trajectory → registered point cloud.

Public API (DESIGN.md): :func:`read_log`, :func:`fuse`, :func:`register`, :class:`SensorRig`,
:class:`PointCloud`, :class:`SensorLog`, :class:`LogError`. The heavier entry points are
imported on first use, so ``import corobot_env.fusion`` stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from corobot_env.core.lazy import lazy_exports
from corobot_env.fusion.cloud import PointCloud
from corobot_env.fusion.errors import LogError
from corobot_env.fusion.types import (
    Attitude,
    GpsFixes,
    LaserScans,
    LogIssue,
    Odometry,
    PlanarPoses,
    SensorLog,
    Trajectory,
)

if TYPE_CHECKING:
    from corobot_env.fusion.pipeline import fuse, register
    from corobot_env.fusion.read import read_log
    from corobot_env.fusion.rig import SensorRig

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "Attitude",
    "GpsFixes",
    "LaserScans",
    "LogError",
    "LogIssue",
    "Odometry",
    "PlanarPoses",
    "PointCloud",
    "SensorLog",
    "SensorRig",
    "Trajectory",
    "fuse",
    "read_log",
    "register",
]
