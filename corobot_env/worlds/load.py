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
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.envs.grid import OccupancyGrid2D
from corobot_env.fusion.cloud import PointCloud
from corobot_env.worlds import cache, truth
from corobot_env.worlds.errors import WorldError
from corobot_env.worlds.world import World, WorldMeta, distance_field, squared_cells, truth_hash

#: Worlds already loaded in this process, by cache entry (envs of one process share them; the
#: arrays are read-only).
_LOADED: weakref.WeakValueDictionary[str, World] = weakref.WeakValueDictionary()
#: The box the shipped small-test cloud was cropped to (``corobot worlds crop``), m NED.
SMALL_TEST_BOX = (-12.0, 18.0, -12.0, 18.0)
#: Shipped worlds: name → (kind, source, default parameters). ``log`` sources are shipped log
#: names; ``cloud`` sources are files in this package.
SHIPPED_WORLDS: dict[str, tuple[str, str, dict[str, Any]]] = {
    "freiburg-campus": ("log", "freiburg-campus", {}),
    "small-test": ("cloud", "data/small-test.cloud.npz", {"crop_ne": SMALL_TEST_BOX}),
}


@dataclass(frozen=True)
class WorldParams:
    """How a world is built from a cloud (units in the names).

    Attributes:
        resolution_m: truth grid cell, m (fine: the truth is not inflated).
        band_m: (lo, hi) heights above the LIDAR, m, of returns that are obstacles (excludes
            ground hits of a pitched scanner; a planar log's returns are all at 0).
        max_carve_m: override of the carving range, m: returned rays are carved free up to
            this range (longer returns still count as obstacles). None (default): the
            logging sensor's range, so every returned ray is carved up to its return (a log's
            no-return threshold ``LaserScans.range_max``, e.g. 81.9 m for the Freiburg SICK
            LMS; a ``CLOUD.npz`` records no sensor range, so its returns are carved in full).
            No-return beams are never carved (see :mod:`.truth`).
        close_cells: gaps between diverging rays up to ``2·close_cells`` cells are filled.
        margin_m: border around the returns' bounding box, m.
        crop_ne: optional ``(N min, N max, E min, E max)`` box, m NED: keep only returns and
            scans inside it.
        rig: rig TOML path or shipped log name, for log sources (None: the shipped rig of a
            shipped log, else the thesis rig).
        anchor: ``(lat deg, lon deg, heading deg)`` placing a planar log in NED (None: the
            shipped anchor of a shipped log, else not geo-referenced).
        prior_isolevel: isolevel of the prior map, m (None: the terrain's default).
        prior_min_cell_m: smallest prior-map cell, m (None: the terrain's default).
    """

    resolution_m: float = 0.05
    band_m: tuple[float, float] = (-0.2, 1.0)
    max_carve_m: float | None = None
    close_cells: int = 2
    margin_m: float = 1.0
    crop_ne: tuple[float, float, float, float] | None = None
    rig: str | None = None
    anchor: tuple[float, float, float] | None = None
    prior_isolevel: float | None = None
    prior_min_cell_m: float | None = None

    def __post_init__(self) -> None:
        for name in ("resolution_m", "max_carve_m"):
            value = getattr(self, name)
            if value is None and name == "max_carve_m":
                continue
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise WorldError(f"world parameter {name} must be a number > 0, got {value!r}")
        if not 0.005 <= self.resolution_m <= 1.0:
            raise WorldError(f"world parameter resolution_m {self.resolution_m} m: use 0.005–1 m")
        if not (isinstance(self.close_cells, int) and 0 <= self.close_cells <= 20):
            raise WorldError(
                f"world parameter close_cells must be an int in 0–20, got {self.close_cells!r}"
            )
        if not (math.isfinite(self.margin_m) and self.margin_m >= 0):
            raise WorldError(f"world parameter margin_m must be ≥ 0 m, got {self.margin_m!r}")
        truth.check_band(tuple(self.band_m))  # type: ignore[arg-type]
        if self.crop_ne is not None:
            n0, n1, e0, e1 = self.crop_ne
            if not (n0 < n1 and e0 < e1):
                raise WorldError(f"world parameter crop_ne {self.crop_ne}: want N0 < N1, E0 < E1")

    @classmethod
    def from_kwargs(cls, params: dict[str, Any]) -> WorldParams:
        """Build from keyword arguments; unknown keys raise :class:`WorldError` naming them."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(params) - names)
        if unknown:
            raise WorldError(f"unknown world parameters {unknown}; known: {sorted(names)}")
        fixed: dict[str, Any] = {
            k: tuple(v) if isinstance(v, list) else v for k, v in params.items()
        }
        return cls(**fixed)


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
    kind, path, name = _resolve(name_or_path)
    p = WorldParams.from_kwargs({**_defaults(name_or_path), **params})
    if kind == "world":
        return World.load(path)
    data_hash = cache.file_sha256(path, *_rig_files(kind, name, p))
    key = cache.cache_key(data_hash, dataclasses.asdict(p), kind)
    entry = cache.cache_dir() / "worlds" / f"{name}-{key}.npz"
    source = name if _is_shipped(name_or_path) else str(path)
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


def load_cloud(name_or_path: str | os.PathLike[str], **params: Any) -> PointCloud:
    """The registered cloud (NED m) a world would be built from (a log is fused first).

    Takes what :func:`load_world` takes, except saved worlds (they hold no cloud).
    """
    kind, path, name = _resolve(name_or_path)
    p = WorldParams.from_kwargs({**_defaults(name_or_path), **params})
    if kind == "world":
        raise WorldError(f"world {path}: a saved world holds no cloud; pass its source instead")
    return _cloud_and_range(kind, path, name, p)[0]


def _save(world: World, path: Path) -> None:
    world.save(path)


def _is_shipped(name_or_path: str | os.PathLike[str]) -> bool:
    text = os.fspath(name_or_path)
    return text in SHIPPED_WORLDS and not Path(text).exists()


def _defaults(name_or_path: str | os.PathLike[str]) -> dict[str, Any]:
    return dict(SHIPPED_WORLDS[os.fspath(name_or_path)][2]) if _is_shipped(name_or_path) else {}


def _resolve(name_or_path: str | os.PathLike[str]) -> tuple[str, Path, str]:
    """(kind, path, name) of a world source."""
    text = os.fspath(name_or_path)
    if _is_shipped(text):
        kind, src, _ = SHIPPED_WORLDS[text]
        if kind == "log":
            from corobot_env.data import shipped_log_path

            return kind, shipped_log_path(src), text
        return kind, Path(str(resources.files("corobot_env.worlds") / src)), text
    path = Path(text)
    if not path.is_file():
        raise WorldError(
            f"world {text!r}: neither a shipped world ({', '.join(sorted(SHIPPED_WORLDS))}, "
            "barn-0 … barn-249) nor an existing file (a CLOUD.npz, a saved world .npz, a sensor "
            "log or a BARN .world[.gz])"
        )
    name = path.name.split(".")[0]
    if path.suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                files = set(z.files)
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise WorldError(f"world {path}: not a readable .npz ({exc})") from exc
        if "corobot_world" in files:
            return "world", path, name
        if "points" in files and "schema" in files:
            return "cloud", path, name
        raise WorldError(f"world {path}: an .npz that is neither a CLOUD.npz nor a saved world")
    return "log", path, name


def _rig_files(kind: str, name: str, p: WorldParams) -> list[Path]:
    if kind != "log":
        return []
    from corobot_env.data import SHIPPED_LOGS, shipped_rig_path

    if p.rig is not None:
        return [shipped_rig_path(p.rig) if p.rig in SHIPPED_LOGS else Path(p.rig)]
    return [shipped_rig_path(name)] if name in SHIPPED_LOGS else []


def _cloud_and_range(
    kind: str, path: Path, name: str, p: WorldParams
) -> tuple[PointCloud, float | None]:
    """The registered cloud and its logging LIDAR's no-return range, m (None: not recorded)."""
    if kind == "cloud":
        try:
            return PointCloud.load(path), None
        except Exception as exc:  # LogError and friends, with the file named
            raise WorldError(f"world {path}: {exc}") from exc
    from corobot_env.fusion import SensorRig, fuse, read_log, register
    from corobot_env.fusion.anchor import SHIPPED_ANCHORS, Anchor

    rigs = _rig_files(kind, name, p)
    rig = SensorRig.from_toml(rigs[0]) if rigs else SensorRig()
    anchor = Anchor(*p.anchor) if p.anchor is not None else SHIPPED_ANCHORS.get(name)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # synthetic-stamp notes of planar logs
            log = read_log(path)
            trajectory = fuse(log, rig, anchor=anchor)
            sensor_range = None if log.scans is None else float(log.scans.range_max)
            return register(log, trajectory, rig), sensor_range
    except WorldError:
        raise
    except Exception as exc:
        raise WorldError(f"world {path}: cannot build from this log ({exc})") from exc


def _build(kind: str, path: Path, name: str, p: WorldParams, source: str, data_hash: str) -> World:
    cloud, sensor_range = _cloud_and_range(kind, path, name, p)
    return build_world(cloud, p, name, source, kind, data_hash, sensor_range_m=sensor_range)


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
) -> World:
    """Build a world's truth from a registered cloud (NED m); see :mod:`.truth`.

    ``sensor_range_m`` is the logging LIDAR's no-return range, m (None: unknown); returned rays
    are carved up to :func:`carve_range_m` of it.

    Raises:
        WorldError: the cloud has no return inside the height band and crop box.
    """
    p = params or WorldParams()
    origins = cloud.scan_origin[cloud.scan_index]
    keep = np.all(np.isfinite(cloud.points), axis=1) & np.all(np.isfinite(origins), axis=1)
    if p.crop_ne is not None:
        n0, n1, e0, e1 = p.crop_ne
        pts = cloud.points
        keep &= (pts[:, 0] >= n0) & (pts[:, 0] <= n1) & (pts[:, 1] >= e0) & (pts[:, 1] <= e1)
    obstacle = keep & truth.obstacle_mask(cloud.points, origins, p.band_m)
    if not obstacle.any():
        raise WorldError(f"world {name}: no return inside the height band {p.band_m} m and crop")
    ne = cloud.points[:, :2]
    if p.crop_ne is None:
        lo = np.minimum(ne[obstacle].min(axis=0), origins[keep, :2].min(axis=0)) - p.margin_m
        hi = np.maximum(ne[obstacle].max(axis=0), origins[keep, :2].max(axis=0)) + p.margin_m
    else:  # the grid is the box: nothing outside it is simulated
        lo = np.array([p.crop_ne[0], p.crop_ne[2]])
        hi = np.array([p.crop_ne[1], p.crop_ne[3]]) - 0.5 * p.resolution_m
    raster = truth.Raster.covering(lo, hi, p.resolution_m)
    occupied = truth.rasterize(raster, ne[obstacle])
    carve = carve_range_m(p, sensor_range_m)
    carved = truth.carve_free(raster, origins[keep, :2], ne[keep], carve)
    free = truth.close_gaps(carved, occupied, p.close_cells)
    origin = np.asarray(raster.origin_ne)
    grid = OccupancyGrid2D(
        origin, p.resolution_m, occupied, free, distance_field(occupied, p.resolution_m)
    )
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
    )
    return World(grid, squared_cells(occupied | ~free), cloud.scan_origin[used, :2].copy(), meta)


def _shipped_heading(name: str) -> float:
    from corobot_env.fusion.anchor import SHIPPED_ANCHORS

    anchor = SHIPPED_ANCHORS.get(name)
    return float(anchor.heading_deg) if anchor is not None else 0.0


def load_prior(world: World) -> Any:
    """The prior map of ``world``: ``ImplicitTerrain.build`` on the same cloud, cached on disk.

    The cloud is rebuilt from the world's source (a shipped name or the file it came from, also
    for a world read from a saved file), cropped like the world; ``prior_isolevel`` /
    ``prior_min_cell_m`` of its parameters are passed to the terrain (None: its defaults).

    Raises:
        WorldError: the world's source is gone (a saved world holds no cloud of its own).
    """
    from corobot_env.terrain.terrain import ImplicitTerrain

    m = world.meta
    p = WorldParams.from_kwargs(m.params)
    chosen = {"isolevel": p.prior_isolevel, "min_cell_m": p.prior_min_cell_m}
    options: dict[str, Any] = {k: v for k, v in chosen.items() if v is not None}

    def build() -> Any:
        cloud = load_cloud(m.source, **m.params)
        if p.crop_ne is not None:
            from corobot_env.worlds.crop import crop_cloud

            cloud = crop_cloud(cloud, p.crop_ne, origin_margin_m=math.inf)
        return ImplicitTerrain.build(cloud, **options)

    key = cache.cache_key(m.world_hash, options, "prior")
    entry = cache.cache_dir() / "priors" / f"{m.name}-{key}.npz"
    try:
        return cache.cached(entry, build, _save_prior, ImplicitTerrain.load)
    except ModuleNotFoundError:  # terrain save/load not available: build in memory
        return build()


def _save_prior(terrain: Any, path: Path) -> None:
    terrain.save(path)
