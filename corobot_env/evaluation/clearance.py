"""Clearance of the robot's true footprint from the truth occupancy (never from a planner map).

The truth is an :class:`~corobot_env.worlds.grid.OccupancyGrid2D` (occupied cells are squares of
edge ``r``). The clearance of a pose is the exact Euclidean distance from the footprint
rectangle (``length × width``, centred on the CM, body x forward, y right) to the nearest
occupied cell **centre**, less ``r/2``: within ``(√2 − 1)·r/2`` of the distance to the cell
square itself (1 cm at the campus's 5 cm cells), and ≤ 0 once the footprint covers a cell's
inscribed disc. It is floored at 0.

Exactness: if ``d_c`` is the centre's distance to the nearest occupied centre, every cell that
can be nearest to the rectangle lies within ``d_c + R`` of the centre (``R`` the rectangle's
circumradius), so one ball query per pose finds them all.

>>> import numpy as np
>>> from corobot_env.worlds.grid import OccupancyGrid2D
>>> g = OccupancyGrid2D.from_points(np.array([[2.025, 0.025]]), resolution_m=0.05, margin_m=0.5)
>>> tc = TruthClearance(g, length_m=0.30, width_m=0.29)
>>> tc.footprint_clearance([[0.0, 0.0, 0.0]]).round(4).tolist()   # 2.025 − 0.15 − 0.025
[1.85]
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from corobot_env.evaluation.errors import EvaluationError
from corobot_env.worlds.grid import OccupancyGrid2D

FloatArray = npt.NDArray[np.float64]
_CHUNK = 256  # poses per ball query (bounds the temporaries)


class TruthClearance:
    """Footprint-to-truth clearance queries.

    Args:
        grid: the truth occupancy (the world's ``truth``).
        length_m: footprint length along body x, m.
        width_m: footprint width along body y, m.
    """

    def __init__(self, grid: OccupancyGrid2D, length_m: float, width_m: float) -> None:
        if not (length_m > 0 and width_m > 0 and math.isfinite(length_m + width_m)):
            raise EvaluationError(f"footprint {length_m} × {width_m} m must be finite and > 0")
        self.half = np.array([0.5 * length_m, 0.5 * width_m])
        self.radius = float(np.hypot(*self.half))
        self.cell_m = float(grid.resolution_m)
        ij = np.argwhere(grid.occupied)
        self.centres = np.asarray(grid.origin_ne) + (ij + 0.5) * self.cell_m
        self.tree = cKDTree(self.centres) if len(self.centres) else None

    def centre_clearance(self, ne: npt.ArrayLike) -> FloatArray:
        """(..., 2) N-E points, m → (...,) distance to the nearest occupied cell centre, m."""
        q = np.asarray(ne, dtype=np.float64)
        if self.tree is None:
            return np.full(q.shape[:-1], np.inf)
        return np.asarray(self.tree.query(q.reshape(-1, 2))[0]).reshape(q.shape[:-1])

    def footprint_clearance(self, poses: npt.ArrayLike) -> FloatArray:
        """(T, 3) true poses [N, E, yaw] → (T,) footprint clearance, m (see the module doc)."""
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        if not np.all(np.isfinite(p)):
            raise EvaluationError("footprint_clearance: poses contain NaN or inf")
        if self.tree is None:
            return np.full(p.shape[0], np.inf)
        out = np.empty(p.shape[0])
        for k in range(0, p.shape[0], _CHUNK):
            out[k : k + _CHUNK] = self._chunk(p[k : k + _CHUNK])
        return np.maximum(out - 0.5 * self.cell_m, 0.0)

    def _chunk(self, p: FloatArray) -> FloatArray:
        """Exact rectangle-to-centre distances for a few poses."""
        assert self.tree is not None
        d_c = self.tree.query(p[:, :2])[0]
        hits = self.tree.query_ball_point(p[:, :2], d_c + self.radius + 1e-9)
        counts = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
        owner = np.repeat(np.arange(p.shape[0]), counts)
        idx = np.concatenate([np.asarray(h, dtype=np.int64) for h in hits])
        rel = self.centres[idx] - p[owner, :2]
        c, s = np.cos(p[owner, 2]), np.sin(p[owner, 2])
        x = c * rel[:, 0] + s * rel[:, 1]  # body forward
        y = -s * rel[:, 0] + c * rel[:, 1]  # body right
        dx = np.maximum(np.abs(x) - self.half[0], 0.0)
        dy = np.maximum(np.abs(y) - self.half[1], 0.0)
        dist = np.hypot(dx, dy)
        out = np.full(p.shape[0], np.inf)
        np.minimum.at(out, owner, dist)
        return out
