"""BARN (Perille et al. 2020; the ICRA BARN Challenge) worlds without Gazebo.

A BARN world is a Gazebo SDF file of static unit cylinders (radius 0.075 m on a 0.15 m
lattice) walling a 4.5 m wide corridor and cluttering a 30 × 30-cell field, plus a reference
path (``path_N.npy``, grid cells) through it. The challenge's runner (``run.py`` of
``Daffan/the-barn-challenge``) fixes the rest, and this module follows it:

- start ``(x, y, yaw) = (−2.25, 3, 1.57)`` in Gazebo's ENU world frame, goal = start +
  ``(0, 10)``; success within 1 m of the goal before 100 s, without a collision;
- the path's cell ``(i, j)`` is at ``x = 0.15·i − 4.575``, ``y = 0.15·j + 5.075`` m
  (``path_coord_to_gazebo_coord``); the reference length is start → path points → goal, and
  OT = length / 2 m/s.

Our world (:class:`~corobot_env.worlds.world.World`) is local NED with ``N = y``, ``E = x``
(yaw ``ψ = π/2 − yaw_ENU``). **Truth**: every cell whose centre lies inside a cylinder's disc is
occupied (at the default 0.05 m, a cylinder on the BARN lattice is a 3 × 3-cell block whose
inscribed disc is the cylinder). The grid covers the cylinders, the start and the goal with
``margin_m`` around them; Gazebo leaves all of that open. **Observed free space** is what a
LIDAR (360°, :data:`CARVE_RANGE_M`) sees from every :data:`CARVE_STEP_M` along the reference
route (start → path → goal): the corridor, the field's reachable gaps and the open area beyond
it, but not pockets sealed by cylinders nor the strips behind the corridor's walls.

Sources: a shipped world (``barn-0`` … ``barn-249``, from ``data/barn.npz`` in this package;
:func:`shipped_barn_names`) or any ``.world`` / ``.world.gz`` file with its path file (found as
``path_N.npy`` beside it, in ``path_files/`` beside it, or in ``../path_files/``; or given).
Built worlds are cached like every other world (:mod:`.cache`).
"""

from __future__ import annotations

import dataclasses
import gzip
import hashlib
import io
import itertools
import json
import math
import os
import re
import weakref
import xml.etree.ElementTree as ET
import zlib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.core.margins import proof_margin_m
from corobot_env.worlds import cache, truth
from corobot_env.worlds.errors import WorldError
from corobot_env.worlds.grid import OccupancyGrid2D
from corobot_env.worlds.world import World, WorldMeta, distance_field, squared_cells, truth_hash

F64 = npt.NDArray[np.float64]

#: The challenge's start in Gazebo's ENU frame (x m, y m, yaw rad CCW from +x), run.py.
START_ENU = (-2.25, 3.0, 1.57)
#: Goal offset from the start, ENU m (run.py ``GOAL_POSITION``).
GOAL_OFFSET_ENU = (0.0, 10.0)
GOAL_RADIUS_M = 1.0  # success radius, m (run.py)
TIME_LIMIT_S = 100.0  # episode limit, s (run.py)
TOP_SPEED_MPS = 2.0  # OT = reference length / this, m/s (run.py)
#: ``path_coord_to_gazebo_coord`` of run.py: x = i·0.15 + X0, y = j·0.15 + Y0 (m).
PATH_CELL_M = 0.15
PATH_X0_M = -0.075 - 30 * 0.15
PATH_Y0_M = 0.075 + 5.0
CARVE_RANGE_M = 30.0  # the LIDAR range observed free space is carved with, m
CARVE_STEP_M = 0.5  # scan spacing along the reference route, m
CARVE_BEAMS = 720  # beams per carving scan (360°)
PACK = "data/barn.npz"  # the shipped worlds, in this package
NAME_PREFIX = "barn-"
_WORLD_RE = re.compile(r"world_(\d+)\.world(\.gz)?$")
_PATH_RE = re.compile(r"path_(\d+)\.npy$")
_LOADED: weakref.WeakValueDictionary[str, World] = weakref.WeakValueDictionary()


@dataclass(frozen=True)
class BarnSource:
    """One BARN world as read from its files (ENU metres, Gazebo's frame).

    Attributes:
        name: ``barn-N`` (shipped) or the world file's stem (``world_N``).
        index: the BARN index N (None when the file name carries none).
        centres_enu: (K, 2) cylinder centres (x, y), m.
        radii_m: (K,) cylinder radii, m.
        path_cells: (P, 2) the reference path in BARN grid cells (int).
        world_file: where the world came from (a file path, or the shipped pack's name).
        path_file: where the path came from.
        data_hash: SHA-256 of the cylinders and the path (what the world is built from).
    """

    name: str
    index: int | None
    centres_enu: F64
    radii_m: F64
    path_cells: npt.NDArray[np.int64]
    world_file: str
    path_file: str
    data_hash: str

    @property
    def path_enu(self) -> F64:
        """(P, 2) reference path points in ENU m (run.py's ``path_coord_to_gazebo_coord``)."""
        c = self.path_cells.astype(np.float64)
        return np.column_stack(
            [c[:, 0] * PATH_CELL_M + PATH_X0_M, c[:, 1] * PATH_CELL_M + PATH_Y0_M]
        )

    @property
    def route_enu(self) -> F64:
        """(P + 2, 2) start → reference path → goal, ENU m (what run.py measures)."""
        start = np.array(START_ENU[:2])
        goal = start + np.array(GOAL_OFFSET_ENU)
        return np.vstack([start, self.path_enu, goal])

    @property
    def reference_length_m(self) -> float:
        """The challenge's path length (start → path → goal), m; OT = this / 2 m/s."""
        d = np.diff(self.route_enu, axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum())

    @property
    def optimal_time_s(self) -> float:
        """The challenge's OT: reference length / 2 m/s, s."""
        return self.reference_length_m / TOP_SPEED_MPS


# --------------------------------------------------------------------------------- reading
def read_world_file(path: str | os.PathLike[str]) -> tuple[F64, F64]:
    """A BARN ``.world`` (plain or gzipped SDF) → ((K, 2) cylinder centres ENU m, (K,) radii m).

    Every top-level ``<model>`` of the ``<world>`` with a ``<cylinder>`` collision counts; its
    ``<pose>`` gives the centre. Raises :class:`WorldError` naming the file when it is not
    readable, is a truncated gzip, is not SDF or holds no cylinder.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise WorldError(f"BARN world {p}: cannot read ({exc})") from exc
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (EOFError, OSError, zlib.error) as exc:
            raise WorldError(f"BARN world {p}: not a complete gzip file ({exc})") from exc
    return parse_world_text(raw, str(p))


def parse_world_text(raw: bytes, where: str) -> tuple[F64, F64]:
    """The cylinders of an SDF world's bytes; ``where`` names it in errors (see above)."""
    try:
        root = ET.parse(io.BytesIO(raw)).getroot()
    except ET.ParseError as exc:
        raise WorldError(f"BARN world {where}: not an SDF (XML) file ({exc})") from exc
    world = root.find("world") if root.tag == "sdf" else None
    if world is None:
        raise WorldError(f"BARN world {where}: no <sdf><world> element")
    centres, radii = [], []
    for model in world.findall("model"):
        radius = model.find("link/collision/geometry/cylinder/radius")
        if radius is None:
            continue
        pose = model.find("pose")
        try:
            xy = [float(v) for v in (pose.text or "").split()[:2]] if pose is not None else []
            r = float(radius.text or "")
        except ValueError as exc:
            name = model.get("name")
            raise WorldError(f"BARN world {where}: model {name!r}: bad pose/radius") from exc
        if len(xy) != 2 or not (all(map(math.isfinite, xy)) and math.isfinite(r) and r > 0):
            raise WorldError(f"BARN world {where}: model {model.get('name')!r}: bad pose/radius")
        centres.append(xy)
        radii.append(r)
    if not centres:
        raise WorldError(
            f"BARN world {where}: no cylinder models (a BARN world is unit cylinders with poses)"
        )
    return np.asarray(centres, dtype=np.float64), np.asarray(radii, dtype=np.float64)


def read_path_file(path: str | os.PathLike[str]) -> npt.NDArray[np.int64]:
    """A BARN ``path_N.npy`` → (P, 2) int grid cells; raises :class:`WorldError` naming it."""
    p = Path(path)
    try:
        cells = np.load(p, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise WorldError(f"BARN path {p}: not a readable .npy file ({exc})") from exc
    if cells.ndim != 2 or cells.shape[1] != 2 or cells.shape[0] < 1:
        raise WorldError(f"BARN path {p}: expected (P, 2) grid cells, got shape {cells.shape}")
    if not np.issubdtype(cells.dtype, np.integer):
        raise WorldError(f"BARN path {p}: expected integer grid cells, got {cells.dtype}")
    return cells.astype(np.int64)


def world_index(path: str | os.PathLike[str]) -> int | None:
    """N of ``world_N.world[.gz]`` (None for another name)."""
    m = _WORLD_RE.search(Path(path).name)
    return int(m.group(1)) if m else None


def is_barn_world_file(path: str | os.PathLike[str]) -> bool:
    """Whether a path names a BARN world file (``*.world`` or ``*.world.gz``)."""
    name = Path(path).name
    return name.endswith(".world") or name.endswith(".world.gz")


def find_path_file(world_file: str | os.PathLike[str]) -> Path:
    """The path file of ``world_N.world[.gz]``, found by name.

    It is ``path_N.npy`` beside it, in ``path_files/`` beside it or in ``../path_files/``.
    Raises :class:`WorldError` naming where it looked.
    """
    wf = Path(world_file)
    n = world_index(wf)
    if n is None:
        raise WorldError(
            f"BARN world {wf}: the name is not world_N.world[.gz], so its path file cannot be "
            "found; pass path_file="
        )
    name = f"path_{n}.npy"
    places = [
        wf.parent / name,
        wf.parent / "path_files" / name,
        wf.parent.parent / "path_files" / name,
    ]
    for place in places:
        if place.is_file():
            return place
    raise WorldError(
        f"BARN world {wf}: no path file {name} (looked in {', '.join(map(str, places))})"
    )


def check_path_fits(
    centres: F64, radii: F64, path_cells: npt.NDArray[np.int64], world: str, path: str
) -> None:
    """Raise :class:`WorldError` when the reference path runs through this world's cylinders.

    A BARN reference path keeps ≥ 0.3 m from every cylinder centre of its own world (all 250
    shipped pairs); a path point within two radii of a centre means the path file belongs to
    another world. File names ``world_N`` / ``path_M`` with N ≠ M are rejected too.
    """
    n, m = world_index(world), _PATH_RE.search(Path(path).name)
    if n is not None and m is not None and int(m.group(1)) != n:
        raise WorldError(
            f"BARN path {path} is path {m.group(1)}, but the world {world} is world {n}"
        )
    pts = BarnSource("", None, centres, radii, path_cells, world, path, "").path_enu
    d = np.hypot(pts[:, None, 0] - centres[None, :, 0], pts[:, None, 1] - centres[None, :, 1])
    hit = d < 2.0 * radii[None, :]
    if hit.any():
        k, c = np.argwhere(hit)[0]
        raise WorldError(
            f"BARN path {path}: point {k} ({pts[k, 0]:.3f}, {pts[k, 1]:.3f}) m runs through "
            f"cylinder {c} of {world} — is it the path file of another world?"
        )


def read_barn(
    world_file: str | os.PathLike[str], path_file: str | os.PathLike[str] | None = None
) -> BarnSource:
    """Read a BARN world file and its path file (found by name when not given), checked."""
    wf = Path(world_file)
    pf = Path(path_file) if path_file is not None else find_path_file(wf)
    centres, radii = read_world_file(wf)
    cells = read_path_file(pf)
    check_path_fits(centres, radii, cells, str(wf), str(pf))
    stem = wf.name.split(".")[0]
    return BarnSource(
        stem, world_index(wf), centres, radii, cells, str(wf), str(pf), _hash(centres, radii, cells)
    )


def _hash(centres: F64, radii: F64, cells: npt.NDArray[np.int64]) -> str:
    h = hashlib.sha256()
    for a in (np.round(centres * 1e6).astype(np.int64), np.round(radii * 1e6).astype(np.int64)):
        h.update(a.tobytes())
    h.update(cells.astype(np.int64).tobytes())
    return h.hexdigest()


# ---------------------------------------------------------------------------------- writing
#: The corridor's centre line x (ENU m): the start and goal lie on it (run.py).
AXIS_X_M = START_ENU[0]


def world_sdf(centres_enu: npt.ArrayLike, radii_m: npt.ArrayLike) -> bytes:
    """SDF bytes of a BARN world: a ground plane and one static ``unit_cylinder_k`` per disc.

    The layout BARN's own files use for what this reader reads (model name, ``<pose>`` with
    six decimals, a ``<cylinder>`` collision of length 1 m); lights, GUI and state blocks are
    left out.
    """
    c = np.asarray(centres_enu, dtype=np.float64).reshape(-1, 2)
    r = np.asarray(radii_m, dtype=np.float64).reshape(-1)
    models = "".join(
        f"    <model name='unit_cylinder_{k}'>\n      <static>1</static>\n"
        f"      <pose frame=''>{x:.6f} {y:.6f} 0.000000 0.000000 0.000000 0.000000</pose>\n"
        f"      <link name='link'>\n        <collision name='collision'>\n"
        f"          <geometry><cylinder><radius>{rk:.6f}</radius><length>1</length>"
        f"</cylinder></geometry>\n        </collision>\n      </link>\n    </model>\n"
        for k, ((x, y), rk) in enumerate(zip(c, r, strict=True))
    )
    ground = "    <model name='ground_plane'>\n      <static>1</static>\n    </model>\n"
    text = f"<sdf version='1.6'>\n  <world name='default'>\n{ground}{models}  </world>\n</sdf>\n"
    return text.encode()


def mirrored(src: BarnSource) -> tuple[F64, F64, npt.NDArray[np.int64]]:
    """The world reflected in the corridor's centre line: (centres ENU m, radii m, path cells).

    x → 2·x_axis − x for the cylinders and path cell i → 31 − i (BARN's lattice maps onto
    itself, and the start and goal lie on the line), so the mirror image is a new world under
    the same rules with the same reference length and the same bottleneck.
    """
    c = np.array(src.centres_enu, dtype=np.float64)
    c[:, 0] = 2.0 * AXIS_X_M - c[:, 0]
    cells = np.array(src.path_cells, dtype=np.int64)
    cells[:, 0] = round((2.0 * AXIS_X_M - 2.0 * PATH_X0_M) / PATH_CELL_M) - cells[:, 0]
    return c, np.array(src.radii_m, dtype=np.float64), cells


def write_world_files(
    folder: str | os.PathLike[str],
    index: int,
    centres_enu: npt.ArrayLike,
    radii_m: npt.ArrayLike,
    path_cells: npt.ArrayLike,
) -> Path:
    """Write ``worlds/world_N.world.gz`` and ``path_files/path_N.npy`` (the challenge's layout).

    Returns the world file's path; :func:`read_barn` and ``corobot worlds suites --barn`` read
    the folder back.
    """
    root = Path(folder)
    (root / "worlds").mkdir(parents=True, exist_ok=True)
    (root / "path_files").mkdir(parents=True, exist_ok=True)
    cells = np.asarray(path_cells)
    if cells.ndim != 2 or cells.shape[1] != 2 or not np.issubdtype(cells.dtype, np.integer):
        raise WorldError(f"BARN world {index}: path cells must be (P, 2) integers")
    np.save(root / "path_files" / f"path_{index}.npy", cells.astype(np.int64))
    out = root / "worlds" / f"world_{index}.world.gz"
    out.write_bytes(gzip.compress(world_sdf(centres_enu, radii_m), mtime=0))
    return out


# ---------------------------------------------------------------------------- the shipped pack
def write_pack(folder: str | os.PathLike[str], out: str | os.PathLike[str]) -> Path:
    """Pack every ``worlds/world_N.world.gz`` + ``path_files/path_N.npy`` of a BARN folder.

    Cylinders are stored in micrometres (the SDF's 6 decimals, exactly), paths as int16 cells,
    with each world file's SHA-256 (of the uncompressed SDF) for provenance; one deflated npz.
    """
    root = Path(folder)
    files = sorted((root / "worlds").glob("world_*.world*"), key=lambda f: world_index(f) or -1)
    if not files:
        raise WorldError(f"BARN folder {root}: no worlds/world_N.world[.gz] files")
    idx, centres, radii, paths, shas = [], [], [], [], []
    for wf in files:
        src = read_barn(wf, root / "path_files" / f"path_{world_index(wf)}.npy")
        raw = wf.read_bytes()
        raw = gzip.decompress(raw) if raw[:2] == b"\x1f\x8b" else raw
        idx.append(src.index)
        centres.append(np.round(src.centres_enu * 1e6).astype(np.int32))
        radii.append(np.round(src.radii_m * 1e6).astype(np.int32))
        paths.append(src.path_cells.astype(np.int16))
        shas.append(hashlib.sha256(raw).hexdigest())
    out = Path(out)
    np.savez_compressed(
        out,
        index=np.asarray(idx, dtype=np.int32),
        cyl_offsets=np.cumsum([0] + [len(c) for c in centres]).astype(np.int64),
        cyl_xy_um=np.concatenate(centres),
        cyl_r_um=np.concatenate(radii),
        path_offsets=np.cumsum([0] + [len(p) for p in paths]).astype(np.int64),
        path_ij=np.concatenate(paths),
        sdf_sha256=np.asarray(shas),
    )
    return out


@dataclass(frozen=True)
class _Pack:
    index: npt.NDArray[np.int32]
    arrays: dict[str, npt.NDArray[Any]]


_PACK: list[_Pack] = []


def _pack() -> _Pack:
    if not _PACK:
        path = resources.files("corobot_env.worlds") / PACK
        with np.load(str(path), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        _PACK.append(_Pack(arrays["index"], arrays))
    return _PACK[0]


def shipped_barn_names() -> list[str]:
    """``barn-N`` for every shipped BARN world, by N."""
    return [f"{NAME_PREFIX}{int(i)}" for i in sorted(_pack().index)]


def is_shipped_barn(name: str) -> bool:
    """Whether ``name`` is a shipped BARN world (``barn-N``) and not an existing file."""
    if not name.startswith(NAME_PREFIX) or Path(name).exists():
        return False
    tail = name[len(NAME_PREFIX) :]
    return tail.isdigit() and int(tail) in set(_pack().index.tolist())


def shipped_source(name: str) -> BarnSource:
    """The shipped world ``barn-N`` as a :class:`BarnSource`; raises naming the known range."""
    if not is_shipped_barn(name):
        names = shipped_barn_names()
        raise WorldError(f"BARN world {name!r} is not shipped (shipped: {names[0]} … {names[-1]})")
    pack = _pack()
    a = pack.arrays
    k = int(np.flatnonzero(pack.index == int(name[len(NAME_PREFIX) :]))[0])
    c0, c1 = a["cyl_offsets"][k : k + 2]
    p0, p1 = a["path_offsets"][k : k + 2]
    centres = a["cyl_xy_um"][c0:c1].astype(np.float64) * 1e-6
    radii = a["cyl_r_um"][c0:c1].astype(np.float64) * 1e-6
    cells = a["path_ij"][p0:p1].astype(np.int64)
    where = f"{PACK}[{name}]"
    return BarnSource(
        name, int(pack.index[k]), centres, radii, cells, where, where, _hash(centres, radii, cells)
    )


def source_of(name_or_path: str | os.PathLike[str], path_file: str | None = None) -> BarnSource:
    """A shipped name (``barn-N``) or a world file path → its :class:`BarnSource`."""
    text = os.fspath(name_or_path)
    if is_shipped_barn(text):
        return shipped_source(text)
    if not Path(text).is_file():
        raise WorldError(f"BARN world {text!r}: neither a shipped barn-N nor an existing file")
    return read_barn(text, path_file)


def is_barn_source(name_or_path: str | os.PathLike[str]) -> bool:
    """Whether :func:`~corobot_env.worlds.load_world` should read this as a BARN world."""
    text = os.fspath(name_or_path)
    if text.startswith(NAME_PREFIX) and not Path(text).exists():
        return True  # barn-N: shipped, or an error that names the shipped range
    return is_barn_world_file(text) and Path(text).is_file()


# ------------------------------------------------------------------------------- building
def enu_to_ne(xy: npt.ArrayLike) -> F64:
    """(…, 2) ENU (x east, y north) m → (…, 2) NED (N, E) m."""
    a = np.asarray(xy, dtype=np.float64)
    return np.stack([a[..., 1], a[..., 0]], axis=-1)


def start_goal_ned() -> tuple[tuple[float, float, float], tuple[float, float]]:
    """The challenge's start (N, E, ψ clockwise from North) and goal (N, E), NED m/rad."""
    x, y, yaw = START_ENU
    psi = (math.pi / 2 - yaw + math.pi) % (2 * math.pi) - math.pi
    gx, gy = x + GOAL_OFFSET_ENU[0], y + GOAL_OFFSET_ENU[1]
    return (y, x, psi), (gy, gx)


def build_barn_world(
    src: BarnSource, resolution_m: float = 0.05, margin_m: float = 1.0, close_cells: int = 2
) -> World:
    """The :class:`World` of a BARN source (see the module docstring), NED."""
    centres = enu_to_ne(src.centres_enu)
    (sn, se, _), goal = start_goal_ned()
    route = enu_to_ne(src.route_enu)
    pts = np.vstack([centres, route, [[sn, se]], [goal]])
    lo = pts.min(axis=0) - margin_m - 0.5
    hi = pts.max(axis=0) + margin_m + 0.5
    raster = truth.Raster.covering(lo, hi, resolution_m)
    occupied = rasterize_discs(raster, centres, src.radii_m)
    origins = _route_samples(route, CARVE_STEP_M)
    ends = _first_hits(raster, occupied, origins, CARVE_BEAMS, CARVE_RANGE_M)
    o = np.repeat(origins, CARVE_BEAMS, axis=0)
    carved = truth.carve_free(raster, o, ends.reshape(-1, 2), math.inf)
    free = truth.close_gaps(carved, occupied, close_cells)
    origin = np.asarray(raster.origin_ne)
    grid = OccupancyGrid2D(
        origin, resolution_m, occupied, free, distance_field(occupied, resolution_m)
    )
    params = {"resolution_m": resolution_m, "margin_m": margin_m, "close_cells": close_cells}
    meta = WorldMeta(
        name=src.name,
        source=src.world_file,
        kind="barn",
        data_hash=src.data_hash,
        world_hash=truth_hash(origin, resolution_m, occupied, free),
        params=params,
        n_points=len(centres),
        n_scans=len(origins),
        sensor_range_m=CARVE_RANGE_M,
        carve_range_m=CARVE_RANGE_M,
    )
    return World(grid, squared_cells(occupied | ~free), origins, meta)


def rasterize_discs(raster: truth.Raster, centres_ne: F64, radii_m: F64) -> npt.NDArray[np.bool_]:
    """(H, W) cells whose centre lies inside any disc (centres N-E m, radii m)."""
    occ = np.zeros(raster.shape, dtype=bool)
    res = raster.resolution_m
    for r in np.unique(radii_m):
        k = math.ceil(r / res) + 1
        di, dj = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
        sel = centres_ne[radii_m == r]
        base = np.floor(raster.to_cell(sel)).astype(np.int64)  # (M, 2)
        ij = base[:, None, None, :] + np.stack([di, dj], axis=-1)[None]
        centre = np.asarray(raster.origin_ne) + (ij + 0.5) * res
        inside = np.hypot(*(centre - sel[:, None, None, :]).transpose(3, 0, 1, 2)) <= r + 1e-9
        cells = ij[inside]
        cells = cells[raster.contains(cells)]
        occ[cells[:, 0], cells[:, 1]] = True
    return occ


def _route_samples(route_ne: F64, step_m: float) -> F64:
    out = [route_ne[:1]]
    for a, b in itertools.pairwise(route_ne):
        n = max(1, math.ceil(float(np.hypot(*(b - a))) / step_m))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.vstack(out)


def _first_hits(
    raster: truth.Raster, occupied: npt.NDArray[np.bool_], origins: F64, beams: int, range_m: float
) -> F64:
    """(S, beams, 2) where 360° rays from each origin first enter an occupied cell, N-E m.

    Rays stop at ``range_m`` or the grid's edge when they hit nothing.

    Sphere tracing on the occupied cells' distance field: a step of the cell's distance less
    1.5 cells (a point lies within 0.71 cell of its cell's centre, an obstacle square's nearest
    point within 0.71 cell of that square's centre) can never jump over an occupied cell; near
    obstacles the step is half a cell.
    """
    res = raster.resolution_m
    dist = distance_field(occupied, res).astype(np.float64)
    h, w = raster.shape
    reach = min(range_m, math.hypot(h, w) * res)
    ang = np.linspace(0.0, 2 * math.pi, beams, endpoint=False)
    d = np.tile(np.stack([np.cos(ang), np.sin(ang)], axis=-1), (len(origins), 1))
    o = np.repeat(origins, beams, axis=0)
    t = np.zeros(len(o))
    live = np.ones(len(o), dtype=bool)
    while live.any():
        k = np.flatnonzero(live)
        p = o[k] + t[k, None] * d[k]
        ij = np.floor(raster.to_cell(p)).astype(np.int64)
        inside = raster.contains(ij)
        ii, jj = np.clip(ij[:, 0], 0, h - 1), np.clip(ij[:, 1], 0, w - 1)
        stop = ~inside | occupied[ii, jj] | (t[k] >= reach)
        live[k[stop]] = False
        go = k[~stop]
        t[go] += np.maximum(dist[ii[~stop], jj[~stop]] - 1.5 * res, 0.5 * res)
    t = np.minimum(t, reach)
    return (o + t[:, None] * d).reshape(len(origins), beams, 2)


def load_barn_world(
    name_or_path: str | os.PathLike[str], *, path_file: str | None = None, **params: Any
) -> World:
    """Load (from the cache) or build a BARN world from ``barn-N`` or a world file path.

    ``params``: ``resolution_m`` (0.05), ``margin_m`` (1.0), ``close_cells`` (2); other keys
    raise :class:`WorldError`.
    """
    allowed = {"resolution_m", "margin_m", "close_cells"}
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise WorldError(f"BARN world parameters {unknown} unknown; known: {sorted(allowed)}")
    p = {"resolution_m": 0.05, "margin_m": 1.0, "close_cells": 2, **params}
    if not (isinstance(p["resolution_m"], int | float) and 0.005 <= p["resolution_m"] <= 0.2):
        raise WorldError(
            f"BARN world parameter resolution_m {p['resolution_m']!r}: use 0.005–0.2 m"
        )
    src = source_of(name_or_path, path_file)
    key = cache.cache_key(
        src.data_hash, {**p, "carve": [CARVE_RANGE_M, CARVE_STEP_M, CARVE_BEAMS]}, "barn"
    )
    entry = cache.cache_dir() / "worlds" / f"{src.name}-{key}.npz"
    memo = f"{entry}|{src.world_file}"
    world = _LOADED.get(memo)
    if world is None:
        world = cache.cached(entry, lambda: build_barn_world(src, **p), _save, World.load)
        if world.meta.source != src.world_file:
            world = dataclasses.replace(
                world, meta=dataclasses.replace(world.meta, source=src.world_file)
            )
        _LOADED[memo] = world
    return world


def _save(world: World, path: Path) -> None:
    world.save(path)


# -------------------------------------------------------------------------------- suites
def scenario_of(src: BarnSource, world: World, split: str) -> dict[str, Any]:
    """The suite entry of one BARN world: the challenge's start, goal and OT length."""
    start, goal = start_goal_ned()
    straight = math.hypot(goal[0] - start[0], goal[1] - start[1])
    length = src.reference_length_m
    return {
        "id": src.name,
        "split": split,
        "start": [round(v, 6) for v in start],
        "goal": [round(v, 6) for v in goal],
        "shortest_m": round(length, 6),
        "difficulty": round(max(1.0, length / straight), 6),
        "world": world_ref(src),
        "world_hash": world.meta.world_hash,
    }


def world_ref(src: BarnSource) -> str:
    """How a suite names the world: ``barn-N`` when shipped, else the world file's path."""
    return src.name if src.world_file.startswith(PACK) else str(Path(src.world_file).resolve())


def env_rules() -> dict[str, Any]:
    """The ``Corobot-RHC-v0`` settings of the challenge's rules (robot, goal radius, limit)."""
    return {"robot": "jackal", "goal_tolerance_m": GOAL_RADIUS_M, "time_limit_s": TIME_LIMIT_S}


def split_of(index: int | None, position: int) -> str:
    """Train/test split of a BARN world: ``test`` for indices that are multiples of 6.

    Those are the 50 worlds the challenge's ``report_test.py`` scores (0, 6, …, 294; 42 of
    them shipped); the rest are ``train``.
    """
    n = index if index is not None else position
    return "test" if n % 6 == 0 else "train"


def make_suite(sources: list[BarnSource], name: str = "barn", notes: str = "") -> dict[str, Any]:
    """A suite JSON object over BARN sources (each scenario carries its own world).

    The suite-level ``world`` is the first scenario's (what an env given the suite opens); its
    ``inflation_m`` is the Jackal's circumscribed radius + its d_s (the rules' robot), and every
    scenario is checked reachable on its world's truth inflated by it.
    """
    if not sources:
        raise WorldError(f"BARN suite {name!r}: no worlds")
    inflation = proof_margin_m("jackal")
    scenarios, blocked = [], []
    first: World | None = None
    for k, src in enumerate(sources):
        world = load_barn_world(
            src.name if src.world_file.startswith(PACK) else src.world_file,
            path_file=None if src.world_file.startswith(PACK) else src.path_file,
        )
        first = first or world
        sc = scenario_of(src, world, split_of(src.index, k))
        if not _reachable(world, sc["start"], sc["goal"], inflation):
            blocked.append(src.name)
        scenarios.append(sc)
    assert first is not None
    rules = env_rules()
    text = notes or (
        "BARN (Perille et al. 2020) worlds under the BARN Challenge's rules (run.py of "
        "Daffan/the-barn-challenge): start/goal, 1 m goal radius, 100 s, Jackal; shortest_m "
        "is the challenge's reference path length (OT = shortest_m / 2 m/s)."
    )
    if blocked:
        text += f" Not reachable at inflation {inflation} m: {', '.join(blocked)}."
    return {
        "world": scenarios[0]["world"],
        "world_hash": first.meta.world_hash,
        "anchor": {"lat": None, "lon": None, "heading_deg": 0.0},
        "inflation_m": inflation,
        "prior_margin_m": None,
        "map_access": "online",
        "env": rules,
        "proof": "connected",
        "name": name,
        "notes": text,
        "scenarios": scenarios,
    }


def _reachable(world: World, start: list[float], goal: list[float], inflation_m: float) -> bool:
    labels, _ = world.components(inflation_m)
    ij = world.truth.cell_index(np.array([start[:2], goal[:2]]))
    if not bool(np.all(world.truth.in_bounds(ij))):
        return False
    a, b = labels[ij[0, 0], ij[0, 1]], labels[ij[1, 0], ij[1, 1]]
    return bool(a > 0 and a == b)


def folder_sources(folder: str | os.PathLike[str]) -> list[BarnSource]:
    """Every ``world_N.world[.gz]`` in a folder (or its ``worlds/``), with its path file."""
    root = Path(folder)
    if not root.is_dir():
        raise WorldError(f"BARN folder {root}: not a folder")
    files = [f for f in root.iterdir() if f.is_file() and is_barn_world_file(f)]
    if not files and (root / "worlds").is_dir():
        files = [f for f in (root / "worlds").iterdir() if f.is_file() and is_barn_world_file(f)]
    if not files:
        raise WorldError(f"BARN folder {root}: no .world or .world.gz files (nor in worlds/)")
    files.sort(key=lambda f: (world_index(f) is None, world_index(f) or 0, f.name))
    return [read_barn(f) for f in files]


def shipped_suite() -> dict[str, Any]:
    """The shipped ``barn`` suite object (all shipped worlds)."""
    return make_suite([shipped_source(n) for n in shipped_barn_names()], "barn")


def suite_json(suite: dict[str, Any]) -> str:
    """Indented JSON text of a suite object."""
    return json.dumps(suite, indent=1) + "\n"
