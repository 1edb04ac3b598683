"""The registered point cloud and its file format, ``CLOUD.npz`` schema version 1 (DESIGN.md).

Per point: ``points`` (N, 3) NED m, ``scan_index`` (N,), ``t_ns`` (N,). Per scan: ``scan_t_ns``
(S,), ``scan_origin`` (S, 3) sensor position NED m, ``scan_rpy`` (S, 3) sensor roll/pitch/yaw rad,
``no_return`` (S, B) bool, ``beam_angles`` (B,) ROS convention rad. Trajectory: ``traj_t_ns``,
``traj_ned`` (T, 3), ``traj_rpy`` (T, 3). Metadata: ``schema``, ``origin_lla``, ``source``,
``synthetic``. A log without LIDAR has N = S = 0 and keeps its trajectory.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.core.files import atomic_write, savez_fast
from corobot_env.fusion.errors import LogError
from corobot_env.fusion.types import F64, I64, Bool, Trajectory

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class PointCloud:
    """LIDAR returns registered in local NED, with per-scan sensor poses for ray carving.

    Attributes:
        points: (N, 3) return positions, m, NED.
        scan_index: (N,) index of the scan each point came from.
        t_ns: (N,) time of each point (its scan's time), ns.
        scan_t_ns: (S,) scan times, ns.
        scan_origin: (S, 3) LIDAR position at each scan, m, NED.
        scan_rpy: (S, 3) LIDAR roll, pitch, yaw at each scan, rad (3-2-1, NED).
        no_return: (S, B) True where a beam gave no usable return.
        beam_angles: (B,) beam angles, rad, ROS convention (CCW, left positive).
        trajectory: the fused CM trajectory.
        source: where the data came from.
        synthetic: what was synthesised (empty when nothing was).
        readings: what became of the log's readings: the no-return rule and counts by reason
            (``metadata["readings"]`` of the reader; empty when the reader gave none).
    """

    points: F64
    scan_index: I64
    t_ns: I64
    scan_t_ns: I64
    scan_origin: F64
    scan_rpy: F64
    no_return: Bool
    beam_angles: F64
    trajectory: Trajectory
    source: str = ""
    synthetic: tuple[str, ...] = ()
    readings: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, s = self.points.shape[0], self.scan_t_ns.shape[0]
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            raise LogError(f"PointCloud: points must be (N, 3), got {self.points.shape}")
        if self.scan_index.shape != (n,) or self.t_ns.shape != (n,):
            raise LogError("PointCloud: scan_index and t_ns must be (N,) like points")
        if self.scan_origin.shape != (s, 3) or self.scan_rpy.shape != (s, 3):
            raise LogError("PointCloud: scan_origin and scan_rpy must be (S, 3)")
        if self.no_return.shape != (s, self.beam_angles.shape[0]):
            raise LogError("PointCloud: no_return must be (S, B) with B = len(beam_angles)")

    @property
    def n_points(self) -> int:
        """Number of registered returns N."""
        return int(self.points.shape[0])

    @property
    def n_scans(self) -> int:
        """Number of scans S."""
        return int(self.scan_t_ns.shape[0])

    @property
    def origin_lla(self) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m) of the NED origin; NaNs when not geo-referenced."""
        return self.trajectory.origin_lla

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write ``CLOUD.npz`` (schema v1) atomically; returns the path written."""
        path = Path(path)
        arrays = {
            "schema": np.int64(SCHEMA_VERSION),
            "points": self.points,
            "scan_index": self.scan_index,
            "t_ns": self.t_ns,
            "scan_t_ns": self.scan_t_ns,
            "scan_origin": self.scan_origin,
            "scan_rpy": self.scan_rpy,
            "no_return": self.no_return,
            "beam_angles": self.beam_angles,
            "traj_t_ns": self.trajectory.t_ns,
            "traj_ned": self.trajectory.ned,
            "traj_rpy": self.trajectory.rpy,
            "origin_lla": np.asarray(self.origin_lla, dtype=np.float64),
            "source": np.str_(self.source),
            "synthetic": np.str_(json.dumps(list(self.synthetic))),
            "readings": np.str_(json.dumps(self.readings)),
        }
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(
            path,
            lambda tmp: savez_fast(tmp, **arrays),
            suffix=".tmp.npz",
        )
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> PointCloud:
        """Read a ``CLOUD.npz`` written by :meth:`save`; raises :class:`LogError` if invalid."""
        path = Path(path)
        try:
            return cls._load(path)
        except LogError:
            raise
        except Exception as exc:  # a damaged or foreign file fails in many ways: all are bad input
            raise LogError(
                f"{path}: not a readable CLOUD.npz ({type(exc).__name__}: {exc})"
            ) from exc

    @classmethod
    def _load(cls, path: Path) -> PointCloud:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        try:
            schema = int(data.get("schema", -1))
        except (TypeError, ValueError):
            schema = -1
        if schema != SCHEMA_VERSION:
            raise LogError(
                f"{path}: CLOUD.npz schema {schema}, this version reads {SCHEMA_VERSION}"
            )
        missing = [k for k in _KEYS if k not in data]
        if missing:
            raise LogError(f"{path}: CLOUD.npz lacks {', '.join(missing)}")
        synthetic = tuple(json.loads(str(data["synthetic"])))
        lla = tuple(float(v) for v in data["origin_lla"])
        traj = Trajectory(
            t_ns=data["traj_t_ns"].astype(np.int64),
            ned=data["traj_ned"].astype(np.float64),
            rpy=data["traj_rpy"].astype(np.float64),
            origin_lla=(lla[0], lla[1], lla[2]),
            synthetic=synthetic,
        )
        return cls(
            points=data["points"].astype(np.float64),
            scan_index=data["scan_index"].astype(np.int64),
            t_ns=data["t_ns"].astype(np.int64),
            scan_t_ns=data["scan_t_ns"].astype(np.int64),
            scan_origin=data["scan_origin"].astype(np.float64),
            scan_rpy=data["scan_rpy"].astype(np.float64),
            no_return=data["no_return"].astype(bool),
            beam_angles=data["beam_angles"].astype(np.float64),
            trajectory=traj,
            source=str(data["source"]),
            synthetic=synthetic,
            readings=json.loads(str(data["readings"])) if "readings" in data else {},
        )


_KEYS = (
    "points",
    "scan_index",
    "t_ns",
    "scan_t_ns",
    "scan_origin",
    "scan_rpy",
    "no_return",
    "beam_angles",
    "traj_t_ns",
    "traj_ned",
    "traj_rpy",
    "origin_lla",
    "source",
    "synthetic",
)
