"""Implicit terrain (thesis ch. 4.1): adaptive occupancy cells, unsigned distance, isosurface.

Public API: :class:`ImplicitTerrain` (build, insert, clearance queries, mesh, save/load),
:class:`TerrainParams`, :class:`TerrainError`, the occupancy constants :data:`FREE`,
:data:`OCCUPIED`, :data:`UNKNOWN`, the pure ray-carving function :func:`carve_rays` with its
:class:`GridSpec` and :func:`occupancy_from_counts`, :func:`split_scans` (a cloud in pieces,
for incremental inserts), :func:`mesh_stats` and :class:`ScanTerrain` (one planar scan at a
time, for online mapping). Design: ``docs/terrain.md``.
"""

from __future__ import annotations

from corobot_env.terrain.carving import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    GridSpec,
    carve_rays,
    occupancy_from_counts,
)
from corobot_env.terrain.errors import TerrainError
from corobot_env.terrain.inputs import split_scans
from corobot_env.terrain.mesh import mesh_stats
from corobot_env.terrain.online import ScanTerrain
from corobot_env.terrain.params import TerrainParams
from corobot_env.terrain.terrain import ImplicitTerrain

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "GridSpec",
    "ImplicitTerrain",
    "ScanTerrain",
    "TerrainError",
    "TerrainParams",
    "carve_rays",
    "mesh_stats",
    "occupancy_from_counts",
    "split_scans",
]
