"""Save and load a whole terrain map as one versioned ``.npz`` (``TERRAIN_SCHEMA``).

Arrays: ``schema``; ``params`` (JSON of :class:`TerrainParams`), ``planar``, ``z_ref``,
``origin_z_range``, ``counts`` (JSON); per field ``f2_lo``/``f2_data`` (and ``f3_…`` for 3-D
maps) with the raw points ``p2``/``p3`` that exact queries use; the carving counts on the grid
``counts_lo``/``counts_shape`` as nonzero cells (``hits_at``/``hits_n``, ``passes_at``/
``passes_n``); per tree level ``tree_keys_ℓ``, ``tree_counts_ℓ``, ``tree_split_ℓ`` (deflated).
Floats are stored as they are (they barely compress, and deflating them would double the
save time). Writing is atomic (temporary file, then rename).
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from corobot_env.core.files import atomic_write, read_npz
from corobot_env.terrain.errors import TerrainError
from corobot_env.terrain.field import DistanceField
from corobot_env.terrain.lattice import DenseGrid
from corobot_env.terrain.params import TerrainParams

if TYPE_CHECKING:
    from corobot_env.terrain.terrain import ImplicitTerrain

TERRAIN_SCHEMA = 1


def save_terrain(terrain: ImplicitTerrain, path: str | os.PathLike[str]) -> Path:
    """Write ``terrain`` to ``path`` (``.npz``) atomically; returns the path."""
    path = Path(path)
    arrays: dict[str, Any] = {
        "schema": np.int64(TERRAIN_SCHEMA),
        "params": np.str_(json.dumps(dataclasses.asdict(terrain.params))),
        "planar": np.bool_(terrain.planar),
        "z_ref": np.float64(terrain.z_ref),
        "origin_z_range": np.asarray(terrain.origin_z_range, np.float64),
        "counts": np.str_(json.dumps(terrain.counts)),
        "p2": terrain.index2.points,
    }
    _put_field(arrays, "f2", terrain.field2)
    if terrain.field3 is not None and terrain.index3 is not None:
        _put_field(arrays, "f3", terrain.field3)
        arrays["p3"] = terrain.index3.points
    if terrain.hits is not None and terrain.passes is not None:
        arrays["counts_lo"] = terrain.hits.lo
        arrays["counts_shape"] = np.asarray(terrain.hits.data.shape, np.int64)
        for name, grid in (("hits", terrain.hits), ("passes", terrain.passes)):
            flat = np.flatnonzero(grid.data)
            arrays[f"{name}_at"], arrays[f"{name}_n"] = flat, grid.data.reshape(-1)[flat]
    for level in range(terrain.tree.depth + 1):
        arrays[f"tree_keys_{level}"], arrays[f"tree_counts_{level}"] = terrain.tree.count_arrays(
            level
        )
        if level < terrain.tree.depth:
            arrays[f"tree_split_{level}"] = terrain.tree.split_array(level)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda tmp: _write_npz(tmp, arrays), suffix=".tmp.npz")
    return path


def _write_npz(path: Path, arrays: dict[str, Any]) -> None:
    """An ``.npz`` NumPy reads: tree tables deflated (fast level 1), the rest stored."""
    with zipfile.ZipFile(path, "w", allowZip64=True) as zf:
        for name, value in arrays.items():
            arr = np.asanyarray(value)
            buf = io.BytesIO()
            np.lib.format.write_array(buf, arr, allow_pickle=False)
            packed = arr.dtype.kind in "iub" and arr.size > 1024 and name.startswith("tree")
            zf.writestr(
                f"{name}.npy",
                buf.getbuffer(),
                compress_type=zipfile.ZIP_DEFLATED if packed else zipfile.ZIP_STORED,
                compresslevel=1 if packed else None,
            )


def load_terrain(path: str | os.PathLike[str], cls: type[ImplicitTerrain]) -> ImplicitTerrain:
    """Read a map written by :func:`save_terrain` into a new ``cls``; :class:`TerrainError` if not.

    ``cls`` is :class:`~corobot_env.terrain.terrain.ImplicitTerrain` (or a subclass): it is
    passed in because this module is the file format, below the class that uses it.
    """
    path = Path(path)
    data = read_npz(path, TerrainError, "terrain map")
    schema = int(data.get("schema", -1))
    if schema != TERRAIN_SCHEMA:
        raise TerrainError(f"{path}: terrain schema {schema}, this version reads {TERRAIN_SCHEMA}")
    try:
        return _restore(data, cls)
    except (KeyError, TypeError, ValueError) as exc:
        raise TerrainError(f"{path}: incomplete or corrupt terrain map ({exc})") from exc


def _restore(data: dict[str, Any], cls: type[ImplicitTerrain]) -> ImplicitTerrain:
    raw = json.loads(str(data["params"]))
    raw["height_band"] = tuple(raw["height_band"])
    terrain = cls(TerrainParams(**raw), bool(data["planar"]), float(data["z_ref"]))
    lo, hi = (float(v) for v in data["origin_z_range"])
    terrain.origin_z_range = (lo, hi)
    terrain.counts = {k: int(v) for k, v in json.loads(str(data["counts"])).items()}
    _get_field(data, "f2", terrain.field2)
    terrain.index2.add(data["p2"])
    if terrain.field3 is not None and terrain.index3 is not None:
        _get_field(data, "f3", terrain.field3)
        terrain.index3.add(data["p3"])
    if "counts_lo" in data:
        shape = tuple(int(v) for v in data["counts_shape"])
        terrain.hits = DenseGrid(data["counts_lo"], shape, np.int32, 0)
        terrain.passes = DenseGrid(data["counts_lo"], shape, np.int32, 0)
        for name, grid in (("hits", terrain.hits), ("passes", terrain.passes)):
            grid.data.reshape(-1)[data[f"{name}_at"]] = data[f"{name}_n"]
    tree = terrain.tree
    for level in range(tree.depth + 1):
        split = data[f"tree_split_{level}"] if level < tree.depth else None
        tree.restore(level, data[f"tree_keys_{level}"], data[f"tree_counts_{level}"], split)
    return terrain


def _put_field(arrays: dict[str, Any], name: str, field: DistanceField) -> None:
    if field.grid is not None:
        arrays[f"{name}_lo"] = field.grid.lo
        arrays[f"{name}_data"] = field.grid.data


def _get_field(data: dict[str, Any], name: str, field: DistanceField) -> None:
    if f"{name}_data" in data:
        values = data[f"{name}_data"].astype(np.float32)
        field.grid = DenseGrid(data[f"{name}_lo"], values.shape, np.float32, field.far32)
        field.grid.data = values
