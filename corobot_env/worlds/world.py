"""A built world: the truth it simulates, its metadata, and the prior map handed to planners.

The **truth** is the occupancy of the raw returns on a fine N-E grid plus the space observed
free by ray carving (:mod:`.truth`); leaving observed free space ends an episode. The **prior
map** is the thesis's implicit terrain built from the same cloud; planners get it, never the
truth. A world is saved as one ``.npz`` (arrays + a JSON metadata string) and is picklable, so
vector-env workers can receive it.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import numpy.typing as npt

from corobot_env.core.edt import squared_edt
from corobot_env.core.files import savez_fast
from corobot_env.worlds import search
from corobot_env.worlds.errors import WorldError
from corobot_env.worlds.grid import OccupancyGrid2D
from corobot_env.worlds.sources import load_prior

if TYPE_CHECKING:
    from corobot_env.terrain.terrain import ImplicitTerrain

_T = TypeVar("_T")

F64 = npt.NDArray[np.float64]
Bool2 = npt.NDArray[np.bool_]
WORLD_FORMAT = 1
#: Clearances are stored as squared cell distances (exact integers), capped at this.
CLEARANCE_CAP_SQ = np.iinfo(np.uint16).max


@dataclass(frozen=True)
class WorldMeta:
    """What a world is and where it came from.

    Attributes:
        name: shipped name, or the source file's stem.
        source: the file the world was built from (a name for shipped data).
        kind: ``"log"``, ``"cloud"``, ``"map"`` or ``"world"`` (what the source was).
        data_hash: SHA-256 of the source bytes (and of the rig file, for logs).
        world_hash: SHA-256 of the truth (occupancy, observed free space, geometry).
        origin_lla: (lat deg, lon deg, alt m) of the NED origin; NaNs if not geo-referenced.
        anchor_heading_deg: heading of the source frame's +x axis in NED, deg (planar logs).
        params: the build parameters (:class:`~corobot_env.worlds.load.WorldParams` as a dict).
        synthetic: what the source had synthesised (from the cloud's ``synthetic``).
        n_points: returns in the cloud; n_scans: scans in the cloud.
        sensor_range_m: the logging LIDAR's no-return range, m (None: the source records none).
        carve_range_m: returned rays were carved free up to this range, m (None: in full).
        beam_spacing_rad: the logging LIDAR's angle between adjacent beams, rad (None: the
            source records none); the gaps it leaves were filled unless ``beam_gap_fill`` is off.
        readings: what became of the source's readings (the cloud's ``readings``: the
            no-return rule and counts by reason; empty for a source that records none).
    """

    name: str
    source: str
    kind: str
    data_hash: str
    world_hash: str
    origin_lla: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    anchor_heading_deg: float = 0.0
    params: dict[str, Any] = field(default_factory=dict)
    synthetic: tuple[str, ...] = ()
    n_points: int = 0
    n_scans: int = 0
    sensor_range_m: float | None = None
    carve_range_m: float | None = None
    beam_spacing_rad: float | None = None
    readings: dict[str, Any] = field(default_factory=dict)

    @property
    def anchor(self) -> dict[str, float | None]:
        """Suite-style anchor ``{"lat", "lon", "heading_deg"}`` (None when not geo-referenced)."""
        lat, lon, _ = self.origin_lla
        ok = math.isfinite(lat) and math.isfinite(lon)
        return {
            "lat": lat if ok else None,
            "lon": lon if ok else None,
            "heading_deg": self.anchor_heading_deg,
        }


@dataclass(frozen=True, eq=False)
class World:
    """The truth a world simulates, on one N-E grid (see :mod:`corobot_env.worlds.truth`).

    Attributes:
        truth: the :class:`~corobot_env.worlds.grid.OccupancyGrid2D` of the raw returns
            (``occupied``), the space observed free by ray carving (``known_free``) and the
            distance field the LIDAR model and the contacts read.
        clearance_sq: (H, W) uint16 squared distance, in cells², from each cell centre to the
            nearest occupied **or unobserved** cell centre (exact integers, capped at 65535).
        scan_origins_ne: (S, 2) where the logging LIDAR was at each scan, m NED.
        meta: what the world is (:class:`WorldMeta`).
    """

    truth: OccupancyGrid2D
    clearance_sq: npt.NDArray[np.uint16]
    scan_origins_ne: F64
    meta: WorldMeta
    _memo: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def resolution_m(self) -> float:
        """Cell size, m."""
        return self.truth.resolution_m

    @property
    def free(self) -> Bool2:
        """(H, W) cells observed free (never occupied)."""
        assert self.truth.known_free is not None
        return self.truth.known_free

    def in_free_space(self, ne: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """(..., 2) N-E (m) → True inside observed free space (False off the grid)."""
        return self.truth.is_known_free(ne)

    def clearance_m(self, ne: npt.ArrayLike) -> F64:
        """(..., 2) N-E (m) → distance (m) from the cell's centre to the nearest blocked cell.

        Blocked = occupied or never observed free; 0 off the grid.
        """
        ij = self.truth.cell_index(ne)
        inside = self.truth.in_bounds(ij)
        h, w = self.truth.shape
        sq = self.clearance_sq[np.clip(ij[..., 0], 0, h - 1), np.clip(ij[..., 1], 0, w - 1)]
        return np.where(inside, np.sqrt(sq.astype(np.float64)), 0.0) * self.resolution_m

    def memoised(self, key: str, build: Callable[[], _T]) -> _T:
        """``build()`` the first time ``key`` is asked for on this world, then the same object.

        Derived tables (traversability, components, the prior map and grids sampled from it)
        live here; they are not pickled, so a world sent to a worker rebuilds them there.
        """
        if key not in self._memo:
            self._memo[key] = build()
        value: _T = self._memo[key]
        return value

    def traversable(self, inflation_m: float) -> Bool2:
        """(H, W) cells at least ``inflation_m`` (m) from every occupied or unobserved cell."""
        need = (inflation_m / self.resolution_m) ** 2
        return self.memoised(
            f"trav:{inflation_m!r}", lambda: (self.clearance_sq >= need) & self.free
        )

    def components(self, inflation_m: float) -> tuple[npt.NDArray[np.integer], int]:
        """8-connected components (labels, count) of :meth:`traversable` (memoised)."""
        return self.memoised(
            f"comp:{inflation_m!r}", lambda: search.components(self.traversable(inflation_m))
        )

    def prior(self) -> ImplicitTerrain:
        """The prior map built from the same source, cached on disk (see :func:`.load_prior`)."""
        return self.memoised("prior", lambda: load_prior(self))

    def __getstate__(self) -> dict[str, Any]:
        # The grid pickles without its derived tables; carry its (capped) distance field so
        # an unpickled world is bit-identical instead of recomputing an uncapped one.
        return {**self.__dict__, "_memo": {}, "_distance": self.truth.distance_m}

    def __setstate__(self, state: dict[str, Any]) -> None:
        distance = state.pop("_distance")
        g = state["truth"]
        state["truth"] = OccupancyGrid2D(
            g.origin_ne, g.resolution_m, g.occupied, g.known_free, distance
        )
        self.__dict__.update(state)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the world as ``.npz`` (to exactly ``path``, no suffix added; fast deflate)."""
        path = Path(path)
        meta = {**asdict(self.meta), "format": WORLD_FORMAT}
        g = self.truth
        with open(path, "wb") as f:
            savez_fast(
                f,
                corobot_world=np.int64(WORLD_FORMAT),
                occupied=g.occupied,
                free=self.free,
                distance_sq=_to_squared_cells(g.distance_m, g.resolution_m),
                clearance_sq=self.clearance_sq,
                scan_origins_ne=self.scan_origins_ne,
                origin_ne=g.origin_ne,
                resolution_m=np.float64(g.resolution_m),
                meta=np.str_(json.dumps(meta)),
            )
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> World:
        """Read a world written by :meth:`save`; raises :class:`WorldError` if it is not one."""
        try:
            with np.load(path, allow_pickle=False) as z:
                if "corobot_world" not in z.files or int(z["corobot_world"]) != WORLD_FORMAT:
                    raise WorldError(f"{path}: not a corobot world file (format {WORLD_FORMAT})")
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError) as exc:
            raise WorldError(f"{path}: not a readable world file ({exc})") from exc
        meta = json.loads(str(data["meta"]))
        meta.pop("format", None)
        meta["origin_lla"] = tuple(meta["origin_lla"])
        meta["synthetic"] = tuple(meta["synthetic"])
        res = float(data["resolution_m"])
        dist = _from_squared_cells(data["distance_sq"], res)
        truth = OccupancyGrid2D(
            data["origin_ne"].astype(np.float64), res, data["occupied"], data["free"], dist
        )
        return cls(
            truth=truth,
            clearance_sq=data["clearance_sq"].astype(np.uint16),
            scan_origins_ne=data["scan_origins_ne"].astype(np.float64),
            meta=WorldMeta(**meta),
        )


def squared_cells(blocked: Bool2) -> npt.NDArray[np.uint16]:
    """Squared distance (cells², exact integers, capped) from each cell to a blocked cell.

    :data:`CLEARANCE_CAP_SQ` everywhere when nothing is blocked.
    """
    sq = squared_edt(blocked)
    np.minimum(sq, CLEARANCE_CAP_SQ, out=sq)
    return sq.astype(np.uint16)


def distance_field(occupied: Bool2, resolution_m: float) -> npt.NDArray[np.float32]:
    """The truth's distance field (m, float32) to occupied cells, capped at 255 cells.

    The LIDAR model and the contacts use it as a lower bound. It is computed exactly as it is
    stored, so a world built here and one loaded from the cache are bit-identical.
    """
    return _from_squared_cells(squared_cells(occupied), resolution_m)


def _from_squared_cells(sq: npt.NDArray[np.uint16], resolution_m: float) -> npt.NDArray[np.float32]:
    """Squared cells → metres, float32: ``float32(√sq · res)``, read from a 65,536-entry table."""
    root = np.sqrt(np.arange(CLEARANCE_CAP_SQ + 1, dtype=np.float64))
    table = (root * resolution_m).astype(np.float32)
    return table[np.asarray(sq, dtype=np.uint16)]


def _to_squared_cells(distance: npt.NDArray[Any], resolution_m: float) -> npt.NDArray[np.uint16]:
    """Distances (m) that are √(integer)·res → the integers, capped at 65535."""
    sq = np.asarray(distance, dtype=np.float64) * (1.0 / resolution_m)
    np.minimum(sq, 1e4, out=sq)
    np.multiply(sq, sq, out=sq)
    np.minimum(sq, CLEARANCE_CAP_SQ, out=sq)
    return np.rint(sq, out=sq).astype(np.uint16)


def truth_hash(origin_ne: F64, resolution_m: float, occupied: Bool2, free: Bool2) -> str:
    """SHA-256 (hex) of the truth: grid geometry, occupancy and observed free space."""
    h = hashlib.sha256()
    geometry = [*(float(v) for v in origin_ne), float(resolution_m), *occupied.shape]
    h.update(json.dumps(geometry).encode())
    h.update(np.packbits(occupied).tobytes())
    h.update(np.packbits(free).tobytes())
    return h.hexdigest()
