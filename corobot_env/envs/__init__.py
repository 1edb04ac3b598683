"""The simulated Corobot: kinematics, UTM-30LX ray model, fused state, the Gymnasium env.

The pure models (:mod:`.kinematics`, :mod:`.lidar`, :mod:`.sensors`, :mod:`.contacts`, on the
world's :class:`~corobot_env.worlds.grid.OccupancyGrid2D`) are shared with the planners and the
benchmarks; :mod:`.corobot_rhc` holds the env ``Corobot-RHC-v0`` (registered by
``import corobot_env``), :mod:`.rewards` its reward terms and :mod:`.rendering` its top view.
The env class is imported on first use, so importing a model stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from corobot_env.core.lazy import lazy_exports
from corobot_env.envs.errors import EnvError

if TYPE_CHECKING:
    from corobot_env.envs.corobot_rhc import CorobotRHCEnv, EnvConfig

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "CorobotRHCEnv",
    "EnvConfig",
    "EnvError",
]
