"""Worlds built from real logged clouds, and scenario suites (start/goal pairs) over them.

A :class:`World` is the **truth** an env simulates (the occupancy of the raw returns on a fine
N-E grid, with the space observed free by ray carving), its metadata, and the **prior map**
planners get (the thesis's implicit terrain from the same cloud, :meth:`World.prior`).
:func:`load_world` builds one from a shipped name (``freiburg-campus``, ``small-test``) or a
path to a ``CLOUD.npz``, a saved world or a sensor log, and caches it under the user cache
directory (``$COROBOT_CACHE_DIR`` overrides). The truth is an :class:`OccupancyGrid2D`, the grid
the env's LIDAR model and contact checker read. :func:`load_suite` reads and validates a
scenario suite (shipped: ``campus-easy``, ``campus-hard``, ``thesis``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from corobot_env.core.lazy import lazy_exports
from corobot_env.worlds.errors import WorldError

if TYPE_CHECKING:
    from corobot_env.worlds.grid import OccupancyGrid2D
    from corobot_env.worlds.load import build_world, load_world
    from corobot_env.worlds.sampling import draw_start_goal
    from corobot_env.worlds.scenarios import Scenario, Suite, load_suite, shipped_suites
    from corobot_env.worlds.sources import SHIPPED_WORLDS, WorldParams, load_cloud
    from corobot_env.worlds.world import World, WorldMeta

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "SHIPPED_WORLDS",
    "OccupancyGrid2D",
    "Scenario",
    "Suite",
    "World",
    "WorldError",
    "WorldMeta",
    "WorldParams",
    "build_world",
    "draw_start_goal",
    "load_cloud",
    "load_suite",
    "load_world",
    "shipped_suites",
]
