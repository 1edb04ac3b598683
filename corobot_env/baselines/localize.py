"""LIDAR-to-map pose correction for the RHC policy (an addition to the thesis loop).

The env's fused pose (EKF of encoders, INS yaw and a 1 Hz consumer GPS) drifts by 0.1–0.6 m
over the thesis route, mostly dead reckoning (INS yaw bias, wheel slip); GPS at σ ≈ 2 m cannot
pull it back. That is as large as the goal radius (0.3 m) and the route's spare clearance, so
the policy corrects the pose (:class:`Localizer`): every ``every``-th scan is matched to the
policy's own map (the prior map, or the online map built so far) by damped Gauss–Newton on the
map's distance field (chamfer matching: the scan's points should lie on the map's surface,
distance 0), started from the last correction applied to the new fused pose. The correction is
an SE(2) transform from the fused to the corrected pose, held between matches; a match is
accepted only with enough points, a small residual and a bounded step, and the correction
itself stays within ``max_offset_m`` / ``max_offset_rad`` of the EKF (which has GPS).

>>> from corobot_env.baselines.maps import PointClearanceMap
>>> side = [[n, e, 0.0] for n in np.arange(-5, 5, 0.05) for e in (-2.0, 2.0)]
>>> end = [[5.0, e, 0.0] for e in np.arange(-2, 2, 0.05)]
>>> corridor = PointClearanceMap(side + end, planar=True)
>>> body = np.array([[4.9, e - 0.2] for e in np.arange(-1.5, 1.5, 0.1)]
...                 + [[n, -2.2] for n in np.arange(-3, 3, 0.1)])
>>> found = ScanMatcher().match(corridor, body, np.zeros(3))
>>> found.ok, (np.round(found.pose, 2) + 0.0).tolist()
(True, [0.1, 0.2, 0.0])
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.maps import planar_view
from corobot_env.baselines.policy import Observation, PolicyContext
from corobot_env.core.rotations import wrap_angle

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ScanMatchParams:
    """Chamfer matching settings (SI units, radians)."""

    beam_stride: int = 4  # use every k-th valid beam
    gate_m: float = 0.5  # scan points farther than this from the map are ignored, m
    iterations: int = 6  # most Gauss–Newton steps per match
    converged_m: float = 0.002  # stop early once a step moves less than this, m …
    converged_rad: float = math.radians(0.05)  # … and turns less than this, rad
    min_points: int = 40  # fewest scan points near the map for a match
    max_rms_m: float = 0.08  # accept a match only when the residual RMS is below this, m
    max_step_m: float = 0.6  # largest position correction of one match, m
    max_step_rad: float = math.radians(8.0)  # largest heading correction of one match, rad
    grad_step_m: float = 0.01  # finite-difference step of the distance gradient, m
    damping: float = 1.0  # Levenberg damping of each step (1/m², relative to the points' sum)
    anchor_m: float = 5.0  # pull toward the anchor (EKF) pose, as this many points' weight
    anchor_rad: float = 5.0  # the same for heading (the EKF's INS yaw), points·m²/rad²

    def __post_init__(self) -> None:
        if not (isinstance(self.beam_stride, int) and self.beam_stride >= 1):
            raise BaselineError(f"ScanMatchParams.beam_stride={self.beam_stride}: integer ≥ 1")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise BaselineError(f"ScanMatchParams.iterations={self.iterations}: integer ≥ 1")
        if not (isinstance(self.min_points, int) and self.min_points >= 3):
            raise BaselineError(f"ScanMatchParams.min_points={self.min_points}: integer ≥ 3")
        for name in ("gate_m", "max_rms_m", "max_step_m", "max_step_rad", "grad_step_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise BaselineError(f"ScanMatchParams.{name}={value} must be finite and > 0")
        for name in ("converged_m", "converged_rad", "damping", "anchor_m", "anchor_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise BaselineError(f"ScanMatchParams.{name}={value} must be finite and ≥ 0")


@dataclass(frozen=True)
class Match:
    """One match: the pose found, whether it is accepted, its residual and iterations."""

    pose: F64
    ok: bool
    rms_m: float
    points: int
    iterations: int = 0


class ScanMatcher:
    """Gauss–Newton pose fit of body-frame scan points to a map's distance field."""

    def __init__(self, params: ScanMatchParams | None = None) -> None:
        self.params = params if params is not None else ScanMatchParams()

    def match(self, cmap: Any, body_ne: F64, guess: F64, anchor: F64 | None = None) -> Match:
        """Fit the pose (N m, E m, yaw rad) that puts ``body_ne`` (k, 2) on the map's surface.

        Minimises Σ d(pᵢ)² + (x − a)ᵀ W (x − a) (d: distance to the map's data, m; W: the
        ``anchor_*`` weights) by damped Gauss–Newton: the anchor holds the directions the
        scan does not constrain (a corridor's axis) at the EKF pose and barely moves the rest.

        Args:
            cmap: a clearance map (``distance`` of (..., 3) NED points, m).
            body_ne: scan points in the body frame, x forward and y right, m.
            guess: (3,) starting pose.
            anchor: (3,) pose the fit is pulled toward (the EKF's), or None (no pull).
        """
        p = self.params
        view = _RawDistance(cmap, p.gate_m + 2.0 * p.grad_step_m)
        guess = np.asarray(guess, dtype=np.float64)
        pose, it = guess.copy(), 0
        while it < p.iterations:
            step = self._step(view, body_ne, pose, anchor)
            it += 1
            if step is None:
                return Match(pose, False, math.inf, 0, it)
            pose = pose + step
            if math.hypot(step[0], step[1]) < p.converged_m and abs(step[2]) < p.converged_rad:
                break
        d = view.distance(_to_world(pose, body_ne))
        near = d < p.gate_m
        rms = float(np.sqrt(np.mean(d[near] ** 2))) if near.any() else math.inf
        moved = float(np.hypot(*(pose[:2] - guess[:2])))
        turned = abs(float(wrap_angle(pose[2] - guess[2])))
        ok = int(near.sum()) >= p.min_points and rms <= p.max_rms_m
        ok = ok and moved <= p.max_step_m and turned <= p.max_step_rad
        pose[2] = float(wrap_angle(pose[2]))
        return Match(pose, bool(ok), rms, int(near.sum()), it)

    def _step(self, view: Any, body_ne: F64, pose: F64, anchor: F64 | None) -> F64 | None:
        """One damped Gauss–Newton step (dN, dE, dψ), or None with too few points near."""
        p = self.params
        world = _to_world(pose, body_ne)
        d, grad = self._distance_and_gradient(view, world)
        near = d < p.gate_m
        if int(near.sum()) < p.min_points:
            return None
        rel, g = world[near] - pose[:2], grad[near]
        # ∂(N, E)/∂ψ = (−ΔE, ΔN) for yaw clockwise from North.
        jac = np.column_stack([g, -g[:, 0] * rel[:, 1] + g[:, 1] * rel[:, 0]])
        lhs, rhs = jac.T @ jac + p.damping * np.eye(3), jac.T @ d[near]
        if anchor is not None:
            w = np.array([p.anchor_m, p.anchor_m, p.anchor_rad])
            off = pose - anchor
            off[2] = float(wrap_angle(off[2]))
            lhs, rhs = lhs + np.diag(w), rhs + w * off
        return np.asarray(-np.linalg.solve(lhs, rhs), dtype=np.float64)

    def _distance_and_gradient(self, view: Any, world: F64) -> tuple[F64, F64]:
        h = self.params.grad_step_m
        k = world.shape[0]
        q = np.concatenate([world, world + [h, 0.0], world + [0.0, h]])
        d = view.distance(q)
        d0 = d[:k]
        with np.errstate(invalid="ignore"):  # inf − inf beyond the bound: gated out later
            grad = np.column_stack([(d[k : 2 * k] - d0) / h, (d[2 * k :] - d0) / h])
        return d0, grad


class _RawDistance:
    """Distance (m) from N-E points to the map's data: its surface distance + its isolevel.

    A scan's returns lie on the obstacles, i.e. ``isolevel`` inside a map's surface (0 for the
    exact point map, 0.3 m for the default implicit terrain); the fit wants them at 0. A map
    with ``raw_distance_within`` (the point map) is asked only up to ``upper`` m (faster on
    a large tree; farther points come back as inf and are gated out anyway).
    """

    def __init__(self, cmap: Any, upper: float) -> None:
        self.bounded = getattr(cmap, "raw_distance_within", None)
        self.view = planar_view(cmap)
        self.isolevel = float(getattr(cmap, "isolevel", 0.0))
        self.upper = upper

    def distance(self, ne: F64) -> F64:
        q = np.column_stack([ne, np.zeros(ne.shape[0])])
        if self.bounded is not None:
            return np.asarray(self.bounded(q, self.upper), dtype=np.float64)
        return np.asarray(self.view.distance(q), dtype=np.float64) + self.isolevel


def _to_world(pose: F64, body: F64) -> F64:
    """Body (x forward, y right) → N-E, m."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.column_stack(
        [pose[0] + c * body[:, 0] - s * body[:, 1], pose[1] + s * body[:, 0] + c * body[:, 1]]
    )


def compose(a: F64, b: F64) -> F64:
    """SE(2) composition a ∘ b of planar poses (N m, E m, yaw rad clockwise from North)."""
    return np.concatenate([_to_world(a, b[None, :2])[0], [float(wrap_angle(a[2] + b[2]))]])


def inverse(a: F64) -> F64:
    """SE(2) inverse of a planar pose (N m, E m, yaw rad)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    n, e = a[0], a[1]
    return np.array([-(c * n + s * e), -(-s * n + c * e), float(wrap_angle(-a[2]))])


def scan_body_points(observation: Observation, ctx: PolicyContext, stride: int) -> F64:
    """Valid returns of the observation's scan in the body frame (x forward, y right), m.

    Points are placed from the LIDAR mount (``ctx.lidar_mount``), every ``stride``-th valid beam.
    """
    scan = np.asarray(observation["scan"], dtype=np.float64)
    valid = np.asarray(observation["scan_valid"]) > 0.5
    ok = valid & np.isfinite(scan) & (scan > ctx.range_min_m) & (scan < ctx.range_max_m)
    idx = np.flatnonzero(ok)[::stride]
    mx, my, myaw = ctx.lidar_mount
    ang = myaw - ctx.beam_angles_rad[idx]  # ROS angle is CCW; body y is right
    r = scan[idx]
    return np.column_stack([mx + r * np.cos(ang), my + r * np.sin(ang)])


@dataclass(frozen=True)
class LocalizeParams:
    """When the policy matches, and how far the correction may stray from the EKF."""

    every: int = 5  # match every k-th control period (the correction is held in between)
    min_map_points: int = 500  # skip matching while the map has fewer points (online start)
    max_offset_m: float = 1.0  # reject a match whose correction leaves the EKF by more, m
    max_offset_rad: float = math.radians(10.0)  # … or turns it by more, rad
    anchored: bool = True  # pull each fit toward the EKF pose (``ScanMatchParams.anchor_*``)
    match: ScanMatchParams = field(default_factory=ScanMatchParams)

    def __post_init__(self) -> None:
        if not (isinstance(self.every, int) and self.every >= 1):
            raise BaselineError(f"LocalizeParams.every={self.every} must be an integer ≥ 1")
        if not (isinstance(self.min_map_points, int) and self.min_map_points >= 0):
            raise BaselineError(f"LocalizeParams.min_map_points={self.min_map_points}: ≥ 0")
        for name in ("max_offset_m", "max_offset_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise BaselineError(f"LocalizeParams.{name}={value} must be finite and > 0")


class Localizer:
    """The fused → corrected SE(2) correction of one episode, updated by scan matches.

    Attributes:
        correction: (3,) SE(2) transform applied to the fused pose (N m, E m, yaw rad).
        matches, accepted: matches tried and accepted this episode.
        match_ms: wall time of every match, ms.
        last_ok: whether this period matched and the match was accepted.
        last_due: whether this period was a matching period (``every``-th, map not sparse).
        failed_run: matches failed in a row (0 after an accepted one).
    """

    def __init__(self, params: LocalizeParams | None = None) -> None:
        self.params = params if params is not None else LocalizeParams()
        self.matcher = ScanMatcher(self.params.match)
        self.reset()

    def reset(self) -> None:
        """Forget the correction (the EKF starts close to the truth)."""
        self.correction = np.zeros(3)
        self.matches = self.accepted = 0
        self.match_ms: list[float] = []
        self._step = 0
        self.last_ok = self.last_due = False
        self.failed_run = 0

    def correct(self, observation: Observation, ctx: PolicyContext, cmap: Any) -> F64:
        """The corrected (N m, E m, yaw rad) for this period's observation (NED, fused frame)."""
        fused = np.asarray(observation["pose"], dtype=np.float64).reshape(3)
        pose = compose(self.correction, fused)
        due, self._step = self._step % self.params.every == 0, self._step + 1
        self.last_ok = False
        self.last_due = due and cmap is not None and _size(cmap) >= self.params.min_map_points
        if not self.last_due:
            return pose
        body = scan_body_points(observation, ctx, self.params.match.beam_stride)
        t0 = time.perf_counter()
        ok, found = self._fit(cmap, body, pose, fused)
        self.match_ms.append(1e3 * (time.perf_counter() - t0))
        self.matches += 1
        if not ok:
            self.failed_run += 1
            return pose
        self.correction = compose(found, inverse(fused))
        self.last_ok, self.failed_run = True, 0
        self.accepted += 1
        return found

    def _fit(self, cmap: Any, body: F64, pose: F64, fused: F64) -> tuple[bool, F64]:
        """One match from ``pose``, gated by the correction's offset from the EKF."""
        if body.shape[0] < self.params.match.min_points:
            return False, pose
        found = self.matcher.match(cmap, body, pose, fused if self.params.anchored else None)
        if not found.ok:
            return False, pose
        correction = compose(found.pose, inverse(fused))
        offset = float(np.hypot(*(found.pose[:2] - fused[:2])))
        if offset > self.params.max_offset_m or abs(correction[2]) > self.params.max_offset_rad:
            return False, pose
        return True, np.asarray(found.pose, dtype=np.float64)


def _size(cmap: Any) -> int:
    try:
        return len(cmap)
    except TypeError:
        return 1 << 30  # a map without a length (terrain): assume it is not sparse
