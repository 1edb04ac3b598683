"""What ``corobot demo`` runs: the scenario, the map access, the planner settings and the outputs.

The defaults are the thesis's closed loop (ch. 6.3): the ``thesis`` suite's test scenario
(``thesis-A-B``: start A at the NED origin, B = A + (−10, −10) m) on the shipped Freiburg campus,
the prior map, and the thesis planner settings Np = 4, Nc = 2, d = 1 m, φh = 90°, Δφh = 15°.

>>> cfg = DemoConfig()
>>> p = cfg.rhc_params()
>>> (p.n_p, p.n_c, p.step_m, p.cone_deg, p.resolution_deg, p.n_paths)
(4, 2, 1.0, 90.0, 15.0, 343)
>>> DemoConfig(map_access="offline")
Traceback (most recent call last):
...
corobot_env.demo.errors.DemoError: demo: map_access='offline' must be 'prior' or 'online' \
(or None: the suite's)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from corobot_env.baselines.rhc_params import RHCParams
from corobot_env.baselines.rhc_policy import RHCPolicyParams
from corobot_env.core.margins import SAFETY_DISTANCE_M
from corobot_env.demo.errors import DemoError

#: The thesis closed loop's tree-search settings (ch. 6.3); every other setting is RHCParams'.
THESIS_TREE = {"n_p": 4, "n_c": 2, "step_m": 1.0, "cone_deg": 90.0, "resolution_deg": 15.0}
MAP_ACCESS = ("prior", "online")
PRIOR_MAPS = ("points", "terrain")
LOCALIZE = ("scan", "none")
ONLINE_MAPS = ("points", "terrain")
#: ``--planner``: the thesis's own cost (the reproduction) or the guided tree.
PLANNERS = ("rhc-thesis", "rhc")


@dataclass(frozen=True)
class DemoConfig:
    """One demo run (SI units; positions local NED m, yaw rad clockwise from North).

    Attributes:
        suite: shipped suite name or suite JSON path (ignored when ``world`` is given).
        scenario: scenario id in ``suite``, or ``"SUITE:ID"``; None: the suite's first test
            scenario (``thesis-A-B`` in ``thesis``).
        world: run on this world without a suite (shipped name or path); ``start``/``goal``
            then give the pair, or the env draws a reachable one from ``seed``.
        start: (N, E, yaw) start for ``world`` mode.
        goal: (N, E) goal for ``world`` mode.
        map_access: ``"prior"`` or ``"online"``; None: the suite's (``"prior"`` in world mode).
        prior_map: what the planner gets as the prior map: ``"points"`` (the exact map of the
            log's obstacle returns, :class:`~corobot_env.baselines.maps.PointClearanceMap`) or
            ``"terrain"`` (the world's implicit terrain, ``World.prior()``).
        localize: ``"scan"``: the policy corrects the fused pose by matching scans to its map
            (the prior map, or the online map so far; ``RHCPolicyParams``' default,
            :mod:`~corobot_env.baselines.localize`, an addition to the thesis); ``"none"``:
            the thesis loop on the env's fused pose.
        online_map: the online map (``RHCPolicyParams.online_map``): ``"points"`` (scan
            returns, unknown space counts as free) or ``"terrain"`` (the implicit terrain
            carved scan by scan; the planner keeps to observed free space).
        seed: env and policy seed.
        max_steps: episode limit, control periods (0.1 s each).
        safety_margin_m: the planner's d_s (beyond the footprint radius), m.
        goal_tolerance_m: the policy stops when its fused position is this close to B, m.
        panels: fractions of the run shown in the snapshot figure.
        animation: also write ``closed_loop.gif`` (needs pillow, matplotlib's dependency).
        animation_frames: frames of the animation.
        progress: show a progress bar (tqdm).
        planner: ``"rhc-thesis"`` (the thesis's own cost, the reproduction) or ``"rhc"`` (the
            tree guided by the cost-to-go on the policy's map, :mod:`~corobot_env.baselines.
            rhc_guided`).
    """

    suite: str = "thesis"
    scenario: str | None = None
    world: str | None = None
    start: tuple[float, float, float] | None = None
    goal: tuple[float, float] | None = None
    map_access: str | None = None
    prior_map: str = "points"
    localize: str = "scan"
    online_map: str = "points"
    seed: int = 0
    max_steps: int = 3000
    safety_margin_m: float = SAFETY_DISTANCE_M
    goal_tolerance_m: float = 0.15
    panels: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0)
    animation: bool = True
    animation_frames: int = 60
    progress: bool = True
    planner: str = "rhc-thesis"

    def __post_init__(self) -> None:
        for check in (_check_choices, _check_numbers, _check_pair):
            problem = check(self)
            if problem:
                raise DemoError(f"demo: {problem}")

    def rhc_params(self) -> RHCParams:
        """The planner settings: the thesis tree, this run's d_s and goal tolerance."""
        return RHCParams(
            **THESIS_TREE,  # type: ignore[arg-type]
            safety_margin_m=self.safety_margin_m,
            goal_tolerance_m=self.goal_tolerance_m,
        )

    def policy_settings(self) -> RHCPolicyParams:
        """The closed-loop settings: ``RHCPolicyParams``' defaults with this run's localizer."""
        return RHCPolicyParams(
            localize=self.localize,  # type: ignore[arg-type]
            online_map=self.online_map,  # type: ignore[arg-type]
        )

    def replace(self, **changes: Any) -> DemoConfig:
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)


def _check_choices(c: DemoConfig) -> str:
    if c.map_access is not None and c.map_access not in MAP_ACCESS:
        return f"map_access={c.map_access!r} must be 'prior' or 'online' (or None: the suite's)"
    if c.prior_map not in PRIOR_MAPS:
        return f"prior_map={c.prior_map!r} must be one of {PRIOR_MAPS}"
    if c.localize not in LOCALIZE:
        return f"localize={c.localize!r} must be one of {LOCALIZE}"
    if c.online_map not in ONLINE_MAPS:
        return f"online_map={c.online_map!r} must be one of {ONLINE_MAPS}"
    if c.planner not in PLANNERS:
        return f"planner={c.planner!r} must be one of {PLANNERS}"
    if not isinstance(c.seed, int) or isinstance(c.seed, bool) or c.seed < 0:
        return f"seed={c.seed!r} must be an integer ≥ 0"
    if not isinstance(c.max_steps, int) or not 1 <= c.max_steps <= 1_000_000:
        return f"max_steps={c.max_steps!r} must be an integer in 1…1000000 (0.1 s each)"
    if not isinstance(c.animation_frames, int) or not 2 <= c.animation_frames <= 1000:
        return f"animation_frames={c.animation_frames!r} must be an integer in 2…1000"
    return ""


def _check_numbers(c: DemoConfig) -> str:
    if not (math.isfinite(c.safety_margin_m) and 0.0 <= c.safety_margin_m <= 2.0):
        return f"safety_margin_m={c.safety_margin_m!r} must be in 0…2 m"
    if not (math.isfinite(c.goal_tolerance_m) and 0.01 <= c.goal_tolerance_m <= 5.0):
        return f"goal_tolerance_m={c.goal_tolerance_m!r} must be in 0.01…5 m"
    panels = tuple(c.panels)
    if not panels or len(panels) > 9 or not all(0.0 < f <= 1.0 for f in panels):
        return f"panels={c.panels!r} must be 1–9 fractions of the run in (0, 1]"
    return ""


def _check_pair(c: DemoConfig) -> str:
    if c.world is None and (c.start is not None or c.goal is not None):
        return "start/goal need world=… (a suite's scenarios carry their own)"
    if c.start is not None and (len(c.start) != 3 or not all(map(math.isfinite, c.start))):
        return f"start={c.start!r} must be 3 finite numbers (N m, E m, yaw rad)"
    if c.goal is not None and (len(c.goal) != 2 or not all(map(math.isfinite, c.goal))):
        return f"goal={c.goal!r} must be 2 finite numbers (N m, E m)"
    if (c.start is None) != (c.goal is None):
        return "give both start and goal, or neither (the env then draws a pair from the seed)"
    return ""
