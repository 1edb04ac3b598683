"""Building worlds from data and loading them through the cache.

:func:`load_world` takes a shipped world's name or a path to a ``CLOUD.npz``, a saved world
(``.npz`` written by :meth:`World.save`) or any sensor log :func:`corobot_env.fusion.read_log`
reads (with a rig, and an anchor for planar logs), and builds the world the same way for all:
log → :func:`~corobot_env.fusion.fuse` → :func:`~corobot_env.fusion.register` → cloud → truth
(:mod:`.truth`) → :class:`World`. Built worlds are cached (:mod:`.cache`) by source hash,
parameters and code version.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import warnings
import weakref
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.fusion.cloud import PointCloud
from corobot_env.worlds import cache, truth
from corobot_env.worlds.errors import WorldError
from corobot_env.worlds.grid import OccupancyGrid2D
from corobot_env.worlds.sources import (
    CORPUS_WORLDS,
    SHIPPED_WORLDS,
    SMALL_TEST_BOX,
    WorldParams,
    cloud_range_spacing,
    is_shipped,
    load_cloud,
    load_prior,
    resolve_source,
    rig_files,
    source_defaults,
)
from corobot_env.worlds.world import World, WorldMeta, distance_field, squared_cells, truth_hash

#: What this module defines, and the names of :mod:`.sources` it re-exports (older imports).
__all__ = [
    "CORPUS_WORLDS",
    "SHIPPED_WORLDS",
    "SMALL_TEST_BOX",
    "WorldParams",
    "build_world",
    "cache_entry",
    "carve_range_m",
    "load_cloud",
    "load_prior",
    "load_world",
]

#: Worlds already loaded in this process, by cache entry (envs of one process share them; the
#: arrays are read-only).
_LOADED: weakref.WeakValueDictionary[str, World] = weakref.WeakValueDictionary()
#: Largest truth grid built, cells (about 16 bytes each across the truth's arrays: 1.9 GiB).


def load_world(name_or_path: str | os.PathLike[str], **params: Any) -> World:
    """Load (from the cache) or build a world.

    Args:
        name_or_path: ``"freiburg-campus"``, ``"small-test"``, a shipped BARN world
            (``"barn-N"``, :mod:`.barn`), or a path to a ``CLOUD.npz``, a saved world ``.npz``,
            a sensor log or a BARN ``.world[.gz]`` file (its ``path_N.npy`` found by name).
        **params: :class:`WorldParams` fields (unknown keys raise).

    Returns:
        The world; its truth grid is in local NED metres.

    Raises:
        WorldError: unknown name, unreadable file, bad parameters, or data without returns.
    """
    from corobot_env.worlds import barn

    if barn.is_barn_source(name_or_path):  # barn-N or a BARN .world[.gz] file
        return barn.load_barn_world(name_or_path, **params)
    kind, path, name = resolve_source(name_or_path)
    p = WorldParams.from_kwargs({**source_defaults(name_or_path), **params})
    if kind == "world":
        return World.load(path)
    data_hash, entry = _entry(kind, path, name, p)
    source = name if is_shipped(name_or_path) else str(path)
    memo = f"{entry}|{source}"
    world = _LOADED.get(memo)
    if world is None:  # entries are content-addressed: one World per key and process suffices
        world = cache.cached(
            entry,
            lambda: _build(kind, path, name, p, source, data_hash),
            _save,
            World.load,
        )
        if world.meta.source != source:  # the same bytes, cached from another path
            world = dataclasses.replace(world, meta=dataclasses.replace(world.meta, source=source))
        _LOADED[memo] = world
    return world


def cache_entry(name_or_path: str | os.PathLike[str], **params: Any) -> Path:
    """The cache file :func:`load_world` reads or writes for this source and parameters.

    Its name is the world's name and a key over the source's bytes, the parameters and
    :data:`.cache.CODE_VERSION`, so entries of other parameters or of an older code version
    may lie beside it in the same folder; this is the one the current code loads.

    Raises:
        WorldError: as :func:`load_world` (a saved world or a BARN source has no entry).
    """
    from corobot_env.worlds import barn

    if barn.is_barn_source(name_or_path):
        raise WorldError(f"world {name_or_path}: a BARN world is cached by worlds.barn")
    kind, path, name = resolve_source(name_or_path)
    if kind == "world":
        raise WorldError(f"world {path}: a saved world is read as it is, not from the cache")
    p = WorldParams.from_kwargs({**source_defaults(name_or_path), **params})
    return _entry(kind, path, name, p)[1]


def _entry(kind: str, path: Path, name: str, p: WorldParams) -> tuple[str, Path]:
    """(the source's data hash, its cache file) for parameters ``p``."""
    data_hash = cache.file_sha256(path, *rig_files(kind, name, p))
    key = cache.cache_key(data_hash, dataclasses.asdict(p), kind)
    return data_hash, cache.cache_dir() / "worlds" / f"{name}-{key}.npz"


def _save(world: World, path: Path) -> None:
    world.save(path)


def _build(kind: str, path: Path, name: str, p: WorldParams, source: str, data_hash: str) -> World:
    cloud, sensor_range, spacing = cloud_range_spacing(kind, path, name, p)
    return build_world(
        cloud,
        p,
        name,
        source,
        kind,
        data_hash,
        sensor_range_m=sensor_range,
        beam_spacing_rad=spacing,
    )


def carve_range_m(p: WorldParams, sensor_range_m: float | None) -> float:
    """The range (m) returned rays are carved to: the override, else the sensor's, else inf."""
    if p.max_carve_m is not None:
        return float(p.max_carve_m)
    return math.inf if sensor_range_m is None else float(sensor_range_m)


def build_world(
    cloud: PointCloud,
    params: WorldParams | None = None,
    name: str = "world",
    source: str = "",
    kind: str = "cloud",
    data_hash: str = "",
    *,
    sensor_range_m: float | None = None,
    beam_spacing_rad: float | None = None,
    max_bytes: int | None = None,
) -> World:
    """Build a world's truth from a registered cloud (NED m); see :mod:`.truth`.

    ``sensor_range_m`` is the logging LIDAR's no-return range, m (None: unknown); returned rays
    are carved up to :func:`carve_range_m` of it. A return farther from its scan's origin than
    the sensor could see (``sensor_range_m``, else :data:`MAX_RETURN_RANGE_M`) is a stray
    point (a bad pose, a corrupt record) and is left out, with a warning, rather than
    stretching the grid to it. ``beam_spacing_rad`` is the LIDAR's angle between adjacent
    beams (None: unknown); with it the unknown slivers diverging beams leave in free space are
    filled (:func:`.truth.fill_beam_gaps`). The grid must fit ``max_bytes`` (default
    :func:`world_budget`).

    Raises:
        WorldError: the cloud has no return inside the height band and crop box, or the grid
            would need more memory than ``max_bytes`` (the message gives the estimate).
    """
    p = params or WorldParams()
    origins = cloud.scan_origin[cloud.scan_index]
    keep = np.all(np.isfinite(cloud.points), axis=1) & np.all(np.isfinite(origins), axis=1)
    keep &= _within_reach(cloud.points, origins, sensor_range_m, name)
    if p.crop_ne is not None:
        n0, n1, e0, e1 = p.crop_ne
        pts = cloud.points
        keep &= (pts[:, 0] >= n0) & (pts[:, 0] <= n1) & (pts[:, 1] >= e0) & (pts[:, 1] <= e1)
    obstacle = keep & truth.obstacle_mask(cloud.points, origins, p.band_m)
    if not obstacle.any():
        why = "; ".join(cloud.readings.get("lines", ())) or f"{cloud.n_points} returns in all"
        raise WorldError(
            f"world {name}: no return inside the height band {p.band_m} m and crop ({why})"
        )
    ne = cloud.points[:, :2]
    if p.crop_ne is None:
        lo = np.minimum(ne[obstacle].min(axis=0), origins[keep, :2].min(axis=0)) - p.margin_m
        hi = np.maximum(ne[obstacle].max(axis=0), origins[keep, :2].max(axis=0)) + p.margin_m
    else:  # the grid is the box: nothing outside it is simulated
        lo = np.array([p.crop_ne[0], p.crop_ne[2]])
        hi = np.array([p.crop_ne[1], p.crop_ne[3]]) - 0.5 * p.resolution_m
    raster = truth.Raster.covering(lo, hi, p.resolution_m)
    _check_budget(raster, name, max_bytes)
    occupied = truth.rasterize(raster, ne[obstacle])
    carve = carve_range_m(p, sensor_range_m)
    carved = truth.carve_free(raster, origins[keep, :2], ne[keep], carve)
    free = truth.close_gaps(carved, occupied, p.close_cells)
    field = distance_field(occupied, p.resolution_m)
    if beam_spacing_rad and p.beam_gap_fill:
        origins_ne = cloud.scan_origin[np.unique(cloud.scan_index[keep]), :2]
        free = truth.fill_beam_gaps(free, occupied, origins_ne, raster, beam_spacing_rad, field)
    origin = np.asarray(raster.origin_ne)
    grid = OccupancyGrid2D(origin, p.resolution_m, occupied, free, field)
    used = np.unique(cloud.scan_index[keep])
    anchor_heading = p.anchor[2] if p.anchor is not None else _shipped_heading(name)
    meta = WorldMeta(
        name=name,
        source=source or cloud.source,
        kind=kind,
        data_hash=data_hash,
        world_hash=truth_hash(origin, p.resolution_m, occupied, free),
        origin_lla=cloud.origin_lla,
        anchor_heading_deg=anchor_heading,
        params=json.loads(json.dumps(dataclasses.asdict(p))),  # as a saved world reads back
        synthetic=tuple(cloud.synthetic),
        n_points=int(keep.sum()),
        n_scans=int(used.size),
        sensor_range_m=sensor_range_m,
        carve_range_m=None if math.isinf(carve) else carve,
        beam_spacing_rad=beam_spacing_rad,
        readings=json.loads(json.dumps(cloud.readings)),
    )
    return World(grid, squared_cells(occupied | ~free), cloud.scan_origin[used, :2].copy(), meta)


#: Bytes a world needs per truth cell (occupied, carved, free, the float32 distance field,
#: the squared-cell table and the build's temporaries), for the memory estimate.
BYTES_PER_CELL = 32
#: Default memory budget of one world build, bytes (``COROBOT_WORLD_MAX_BYTES`` overrides).
DEFAULT_WORLD_MAX_BYTES = 4 * 1024**3
#: A return farther than this from its scan origin is stray when the sensor range is unknown, m.
MAX_RETURN_RANGE_M = 200.0


def world_budget() -> int:
    """The memory budget of a world build, bytes: ``$COROBOT_WORLD_MAX_BYTES`` or 4 GiB."""
    text = os.environ.get("COROBOT_WORLD_MAX_BYTES", "")
    try:
        return int(float(text)) if text else DEFAULT_WORLD_MAX_BYTES
    except ValueError as exc:
        raise WorldError(f"COROBOT_WORLD_MAX_BYTES={text!r}: not a number of bytes") from exc


def _check_budget(raster: Any, name: str, max_bytes: int | None) -> None:
    limit = world_budget() if max_bytes is None else max_bytes
    cells = float(raster.shape[0]) * float(raster.shape[1])
    need = cells * BYTES_PER_CELL
    if need > limit:
        n_m, e_m = (k * raster.resolution_m for k in raster.shape)
        raise WorldError(
            f"world {name}: a {n_m:.0f} m × {e_m:.0f} m grid at {raster.resolution_m} m would "
            f"need about {need / 1024**3:.2f} GiB, more than the budget of "
            f"{limit / 1024**3:.2f} GiB; crop it (crop_ne=…), use a coarser resolution_m, or "
            "raise COROBOT_WORLD_MAX_BYTES"
        )


def _within_reach(points: Any, origins: Any, sensor_range_m: float | None, name: str) -> Any:
    """Mask of returns within the sensor's reach of their scan origin (warns about the rest)."""
    reach = (sensor_range_m if sensor_range_m else MAX_RETURN_RANGE_M) * 1.01 + 0.5
    with np.errstate(invalid="ignore"):
        ok = np.linalg.norm(points[:, :2] - origins[:, :2], axis=1) <= reach
    stray = int((~ok & np.all(np.isfinite(points), axis=1)).sum())
    if stray:
        warnings.warn(
            f"world {name}: {stray} returns farther than {reach:.1f} m from their scan origin "
            "left out (stray points)",
            stacklevel=3,
        )
    return ok


def _shipped_heading(name: str) -> float:
    from corobot_env.fusion.anchor import SHIPPED_ANCHORS

    anchor = SHIPPED_ANCHORS.get(name)
    return float(anchor.heading_deg) if anchor is not None else 0.0
