"""PNG top views of a terrain map (needs matplotlib, the ``viz`` extra).

North up, East right. Grey: never observed (UNKNOWN); white: observed free; black: cells
holding returns (OCCUPIED); red: inside the isosurface of the in-band obstacles (2-D field
≤ isolevel), i.e. what the planners keep out of.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from corobot_env.core.figures import new_figure
from corobot_env.terrain.carving import FREE, OCCUPIED, occupancy_from_counts
from corobot_env.terrain.errors import TerrainError

if TYPE_CHECKING:
    from corobot_env.terrain.terrain import ImplicitTerrain

#: Longest side of the rendered raster, pixels (larger maps are strided).
MAX_PIXELS = 1600


def top_view_rgb(terrain: ImplicitTerrain, isolevel: float) -> tuple[np.ndarray, tuple]:
    """(rows, cols, 3) float image of the carving grid and its extent (E0, E1, N0, N1), m."""
    if terrain.hits is None or terrain.passes is None:
        raise TerrainError("nothing to draw: the map has no carved cells")
    h = terrain.params.min_cell_m
    state = occupancy_from_counts(
        terrain.hits.data, terrain.passes.data, terrain.params.min_hit_fraction
    )
    stride = max(1, int(np.ceil(max(state.shape) / MAX_PIXELS)))
    state = state[::stride, ::stride]
    n = np.arange(state.shape[0]) * stride + terrain.hits.lo[0]
    e = np.arange(state.shape[1]) * stride + terrain.hits.lo[1]
    centres = np.stack(np.meshgrid((n + 0.5) * h, (e + 0.5) * h, indexing="ij"), -1)
    inside = terrain.field2.interp(centres.reshape(-1, 2)).reshape(state.shape) <= isolevel
    rgb = np.full(state.shape + (3,), 0.8)
    rgb[state == FREE] = 1.0
    rgb[inside] = (0.95, 0.35, 0.3)
    rgb[state == OCCUPIED] = 0.0
    extent = (e[0] * h, (e[-1] + stride) * h, n[0] * h, (n[-1] + stride) * h)
    return rgb, extent


def write_top_view(
    terrain: ImplicitTerrain, path: str | os.PathLike[str], isolevel: float | None = None
) -> Path:
    """Write the top view at ``isolevel`` (m; the map's own by default) to a PNG file."""
    iso = terrain.isolevel if isolevel is None else float(isolevel)
    rgb, extent = top_view_rgb(terrain, iso)
    height = 9 * rgb.shape[0] / max(rgb.shape[1], 1) + 0.6
    fig = new_figure(TerrainError, "PNG views", figsize=(9, height))
    ax = fig.subplots()
    ax.imshow(rgb, origin="lower", extent=extent, interpolation="nearest")
    ax.set_xlabel("East (m)")
    ax.set_ylabel("North (m)")
    ax.set_title(f"terrain, isolevel {iso:g} m (red: inside the isosurface)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=150, bbox_inches="tight")
    return path
