"""Parameters of the receding-horizon tree search (thesis ch. 4.2, 6.3), validated.

>>> p = RHCParams()
>>> p.branches, p.n_layers, p.n_paths
(7, 3, 343)
>>> [round(float(np.degrees(a))) for a in p.heading_offsets_rad]
[-45, -30, -15, 0, 15, 30, 45]
>>> RHCParams(cone_deg=90.0, resolution_deg=20.0)
Traceback (most recent call last):
...
corobot_env.baselines.errors.BaselineError: RHCParams: cone_deg=90 is not a multiple of \
resolution_deg=20; use resolution_deg in (1, 2, 3, 5, 6, 9, 10, 15, 18, 30, 45, 90) or \
cone_deg=80 or 100
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.errors import BaselineError
from corobot_env.core.margins import SAFETY_DISTANCE_M
from corobot_env.core.records import check_keys
from corobot_env.envs.kinematics import DiffDriveParams

#: Largest tree the search builds (paths); larger settings are refused with a hint.
MAX_PATHS = 2_000_000


@dataclass(frozen=True)
class RHCParams:
    """Tree-search settings; the defaults are the thesis's closed loop (ch. 6.3).

    The tree: from the current point P0, ``n_p − 1`` layers ``step_m`` apart; from every point
    the heading may change, relative to the segment that reached it (the vehicle heading for
    the first layer), by multiples of ``resolution_deg`` within ± ``cone_deg``/2. With b
    branches there are b^(n_p − 1) paths (7³ = 343 here). A vertical cone adds flight-path
    angle branches the same way (3-D; off for a ground vehicle).

    Feasibility: every point and every densified segment must clear
    ``margin = safety_margin_m + footprint_radius_m + k_sigma·σ`` (σ: 1-σ horizontal position
    uncertainty, m). Cost of a path P1…PL towards goal B::

        J = w_goal·‖PL − B‖² + w_length·(k*·d + ‖Pk* − B‖) + w_heading·Σ|Δψ|
            + w_clearance·Σ max(0, clearance_soft_m − (dist(Pk) − margin))²

    where k* is the path point closest to B (so the length term is the travel to B through
    the path, not the constant L·d).
    """

    n_p: int = 4  # Np: points per plan counting the current point (so n_p − 1 new points)
    n_c: int = 2  # Nc: new points executed before replanning
    step_m: float = 1.0  # d: distance between layers, m
    cone_deg: float = 90.0  # φh: full horizontal cone, deg (±45° at the thesis setting)
    resolution_deg: float = 15.0  # Δφh: horizontal angular resolution, deg
    safety_margin_m: float = SAFETY_DISTANCE_M  # d_s: clearance beyond the footprint, m (0.2)
    footprint_radius_m: float = DiffDriveParams().footprint_radius_m  # chassis disc, m (0.209)
    k_sigma: float = 0.0  # margin grows by k_sigma × 1-σ position uncertainty (m/m)
    vertical_cone_deg: float = 0.0  # ψv: full vertical cone, deg (0: planar, ground vehicle)
    vertical_resolution_deg: float = 15.0  # vertical angular resolution, deg
    w_goal: float = 1.0  # weight of ‖P_last − B‖² (1/m²)
    w_length: float = 0.0  # weight of the travel length to B through the path (1/m)
    w_heading: float = 0.0  # weight of the summed heading changes (1/rad)
    w_clearance: float = 0.0  # weight of the clearance shortfall term (1/m²)
    clearance_soft_m: float = 0.5  # clearance beyond the margin below which it costs, m
    densify_step_m: float = 0.05  # spacing of the intermediate points on each segment, m
    segment_check: str = "densify"  # "densify": planner samples; "map": map.segment_is_free
    batch_size: int = 8  # cheapest paths verified per batch (doubles each batch)
    unknown_blocked: bool = False  # space the map never observed blocks (False: it is free)
    use_occupancy: bool = True  # reject points the map says are inside an obstacle
    goal_tolerance_m: float = 0.15  # stop when the pose estimate is this close to B, m (half
    # the env's 0.3 m success radius on the truth, which a 0.05–0.1 m pose error would miss)
    fallback_turn_deg: float = 45.0  # turn-to-look: headings tried in steps of this, deg
    max_fallback_tries: int = 20  # consecutive failed plans (stay) before status STUCK
    escape: bool = True  # inside the margin: allow a first segment that gets no closer
    # thesis cost only: when B fails the point check on the map (inside the margin, or never
    # observed with unknown_blocked), aim at the nearest point within this distance of B that
    # passes it (0: B as given). An online map carries the start estimate's frame error
    # (0.2–0.35 m at B on thesis-A-B), which can move an obstacle next to B into its margin.
    goal_search_m: float = 0.5

    def __post_init__(self) -> None:
        for check in (_check_counts, _check_lengths, _check_angles, _check_weights):
            problem = check(self)
            if problem:
                raise BaselineError(f"RHCParams: {problem}")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> RHCParams:
        """Build from a mapping; an unknown key raises, naming the valid ones."""
        check_keys(
            cls,
            values,
            BaselineError,
            "RHCParams",
            "{where}: unknown keys {unknown}; valid keys: {known}",
        )
        return cls(**dict(values))

    # ---------------------------------------------------------------- derived
    @property
    def branches(self) -> int:
        """Children of every point: horizontal × vertical branches."""
        return _n_branches(self.cone_deg, self.resolution_deg) * self.vertical_branches

    @property
    def vertical_branches(self) -> int:
        """Vertical branches (1 when planar)."""
        return _n_branches(self.vertical_cone_deg, self.vertical_resolution_deg)

    @property
    def n_layers(self) -> int:
        """New points per plan, Np − 1."""
        return self.n_p - 1

    @property
    def n_paths(self) -> int:
        """Candidate paths, b^(Np − 1)."""
        return int(self.branches**self.n_layers)

    @property
    def heading_offsets_rad(self) -> npt.NDArray[np.float64]:
        """Horizontal heading changes of one branching, rad (clockwise positive)."""
        return _offsets(self.cone_deg, self.resolution_deg)

    @property
    def climb_offsets_rad(self) -> npt.NDArray[np.float64]:
        """Flight-path-angle changes of one branching, rad (up positive); [0] when planar."""
        return _offsets(self.vertical_cone_deg, self.vertical_resolution_deg)

    @property
    def planar(self) -> bool:
        """True when the tree stays in the horizontal plane."""
        return self.vertical_cone_deg == 0.0

    def margin_m(self, position_sigma_m: float = 0.0) -> float:
        """Required clearance of every planned point, m: d_s + footprint + k·σ."""
        return self.safety_margin_m + self.footprint_radius_m + self.k_sigma * position_sigma_m


def _n_branches(cone_deg: float, resolution_deg: float) -> int:
    if cone_deg == 0.0:
        return 1
    return round(cone_deg / resolution_deg) + 1


def _offsets(cone_deg: float, resolution_deg: float) -> npt.NDArray[np.float64]:
    n = _n_branches(cone_deg, resolution_deg)
    half = 0.5 * cone_deg if n > 1 else 0.0
    return np.radians(np.linspace(-half, half, n))


def _check_counts(p: RHCParams) -> str:
    if not isinstance(p.n_p, int) or p.n_p < 2:
        return f"n_p={p.n_p} must be an integer ≥ 2 (it counts the current point; thesis: 4)"
    if not isinstance(p.n_c, int) or not 1 <= p.n_c <= p.n_p - 1:
        return f"n_c={p.n_c} must be an integer in 1…n_p − 1 = {p.n_p - 1} (thesis: 2)"
    if not isinstance(p.batch_size, int) or p.batch_size < 1:
        return f"batch_size={p.batch_size} must be an integer ≥ 1"
    if not isinstance(p.max_fallback_tries, int) or p.max_fallback_tries < 0:
        return f"max_fallback_tries={p.max_fallback_tries} must be an integer ≥ 0"
    if p.segment_check not in ("densify", "map"):
        return f"segment_check={p.segment_check!r} must be 'densify' or 'map'"
    return ""


def _positive(p: RHCParams, name: str, allow_zero: bool = False) -> str:
    value = getattr(p, name)
    ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
    return "" if ok else f"{name}={value} must be finite and {'≥' if allow_zero else '>'} 0"


def _check_lengths(p: RHCParams) -> str:
    for name in ("step_m", "densify_step_m", "goal_tolerance_m"):
        if problem := _positive(p, name):
            return problem
    nonneg = ("safety_margin_m", "footprint_radius_m", "k_sigma", "clearance_soft_m")
    for name in (*nonneg, "goal_search_m"):
        if problem := _positive(p, name, allow_zero=True):
            return problem
    if p.densify_step_m > p.step_m:
        return f"densify_step_m={p.densify_step_m} must not exceed step_m={p.step_m}"
    return ""


def _check_cone(cone_name: str, cone: float, res_name: str, res: float, limit: float) -> str:
    if not (math.isfinite(cone) and 0.0 <= cone < limit):
        return f"{cone_name}={cone:g} must be in [0, {limit:g}) degrees"
    if not (math.isfinite(res) and res > 0.0):
        return f"{res_name}={res:g} must be > 0 degrees"
    ratio = cone / res
    if abs(ratio - round(ratio)) > 1e-9:
        whole = [k for k in range(1, int(cone) + 1) if cone % k == 0] if cone.is_integer() else []
        lo, hi = math.floor(ratio) * res, math.ceil(ratio) * res
        hint = f"use {res_name} in {tuple(whole)} or " if whole else ""
        return (
            f"{cone_name}={cone:g} is not a multiple of {res_name}={res:g}; "
            f"{hint}{cone_name}={lo:g} or {hi:g}"
        )
    return ""


def _check_angles(p: RHCParams) -> str:
    problem = _check_cone("cone_deg", p.cone_deg, "resolution_deg", p.resolution_deg, 360.0)
    problem = problem or _check_cone(
        "vertical_cone_deg",
        p.vertical_cone_deg,
        "vertical_resolution_deg",
        p.vertical_resolution_deg,
        180.0,
    )
    if problem:
        return problem
    if not (math.isfinite(p.fallback_turn_deg) and 0.0 < p.fallback_turn_deg <= 180.0):
        return f"fallback_turn_deg={p.fallback_turn_deg:g} must be in (0, 180] degrees"
    if p.branches ** (p.n_p - 1) > MAX_PATHS:
        return (
            f"{p.branches}^{p.n_p - 1} = {p.branches ** (p.n_p - 1)} paths exceed {MAX_PATHS}; "
            "lower n_p, widen resolution_deg or narrow cone_deg"
        )
    return ""


def _check_weights(p: RHCParams) -> str:
    for name in ("w_goal", "w_length", "w_heading", "w_clearance"):
        if problem := _positive(p, name, allow_zero=True):
            return problem
    return ""
