"""The project's error hierarchy: one base, one error type per package.

Each stage raises its own subclass (``LogError`` in fusion, ``TerrainError`` in terrain, …), always
``from`` the underlying cause, with a message that names the input and what is wrong with it.
"""

from __future__ import annotations


class CorobotError(Exception):
    """Base class of every error corobot-env raises on purpose."""


class GridError(CorobotError, ValueError):
    """A grid algorithm (:mod:`.edt`, :mod:`.grid_dijkstra`) got an input it cannot take."""
