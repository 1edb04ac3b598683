"""Where a robot may start and where its goal may be, in a world (pure; caller's RNG).

:func:`check_position` is the rule for a given start or goal: on the grid, not in an obstacle,
inside observed free space, and at least the footprint radius from occupied or unobserved
cells. :func:`complete_start_goal` draws whatever of the pair is missing so that both are
reachable (:mod:`.sampling`); :func:`as_scenario` turns the forms a scenario may be given in
into a :class:`~corobot_env.worlds.scenarios.Scenario`. All positions are local NED metres.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.worlds.errors import WorldError
from corobot_env.worlds.sampling import draw_partner, draw_start_goal
from corobot_env.worlds.scenarios import (
    Scenario,
    Suite,
    check_world_hash,
    load_suite,
    parse_suite,
    required_margin_m,
)
from corobot_env.worlds.world import World

F64 = npt.NDArray[np.float64]


def check_position(world: World, ne: F64, radius_m: float, what: str) -> None:
    """Raise :class:`WorldError` unless a robot of ``radius_m`` (m) can stand at ``ne`` (N, E m)."""
    where = f"{what} ({ne[0]:.3f}, {ne[1]:.3f}) m NED"
    g = world.truth
    if not bool(g.in_bounds(g.cell_index(ne))):
        (n0, n1), (e0, e1) = g.extent_ne
        raise WorldError(f"{where} is off the map (N {n0:.1f}..{n1:.1f}, E {e0:.1f}..{e1:.1f} m)")
    if bool(g.is_occupied(ne)):
        raise WorldError(f"{where} is inside an obstacle")
    if not bool(world.in_free_space(ne)):
        raise WorldError(f"{where} is outside the observed free space of {world.meta.name}")
    clearance = float(world.clearance_m(ne))
    if clearance < radius_m:
        raise WorldError(
            f"{where} is {clearance:.3f} m from an obstacle or unobserved space; the footprint "
            f"needs {radius_m:.3f} m"
        )


def complete_start_goal(
    world: World,
    rng: np.random.Generator,
    start: F64 | None,
    goal: F64 | None,
    inflation_m: float,
    distance_m: tuple[float, float],
) -> tuple[F64, F64]:
    """Draw whatever of ``start`` ([N, E, yaw]) and ``goal`` ([N, E]) is None, reachably.

    Raises:
        WorldError: no reachable pair or partner found.
    """
    if start is not None and goal is not None:
        return start, goal
    if start is None and goal is None:
        return _draw_on_both_maps(world, rng, inflation_m, distance_m)
    anchor: F64 = start[:2] if start is not None else goal  # type: ignore[assignment]
    other = draw_partner(world, rng, inflation_m, distance_m, anchor)
    if other is None:
        raise WorldError(
            f"no reachable partner for {anchor.tolist()} within {distance_m} m (it must keep "
            f"{inflation_m:.2f} m from obstacles); pass both start and goal"
        )
    if start is None:
        return np.append(other, rng.uniform(-math.pi, math.pi)), anchor
    return start, other


#: Random pairs drawn on the truth before giving up on one also open on the prior map.
PRIOR_TRIES = 50


def _draw_on_both_maps(
    world: World, rng: np.random.Generator, inflation_m: float, distance_m: tuple[float, float]
) -> tuple[F64, F64]:
    """A random pair reachable on the truth and on the prior map the planners get.

    On the prior (:class:`~.prior_reach.PriorGrid`) both ends must be connected at
    ``inflation_m`` + the grid's slack, so a planner keeping footprint + d_s from the map can
    leave the start and reach the goal.
    """
    from corobot_env.worlds.prior_reach import PRIOR_SLACK_M, PriorGrid

    grid = PriorGrid.of(world)
    for _ in range(PRIOR_TRIES):
        start, goal = draw_start_goal(world, rng, inflation_m, distance_m)
        if grid.connected(start[:2], goal, inflation_m + PRIOR_SLACK_M):
            return start, goal
    raise WorldError(
        f"world {world.meta.name}: no random start/goal pair {distance_m[0]}–{distance_m[1]} m "
        f"apart open on both the truth and the prior map (margin {inflation_m:.2f} m) in "
        f"{PRIOR_TRIES} draws"
    )


def as_scenario(scenario: Any, suite: Suite | None, world_hash: str) -> Scenario:
    """A :class:`Scenario` from itself, its JSON dict, ``"suite:id"`` or an id of ``suite``.

    Raises:
        WorldError: a malformed scenario, an unknown suite or id, or a suite proved on
            another world (hash mismatch).
    """
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, dict):
        wrapped = {
            "world": "-",
            "world_hash": "-",
            "anchor": {"lat": None, "lon": None, "heading_deg": 0.0},
            "inflation_m": required_margin_m(),
            "prior_margin_m": None,
            "map_access": "online",
            "scenarios": [scenario],
        }
        return parse_suite(wrapped, where="scenario").scenarios[0]
    if isinstance(scenario, str):
        name, _, sid = scenario.rpartition(":")
        chosen = load_suite(name) if name else suite
        if chosen is None:
            raise WorldError(f"scenario {scenario!r}: give it as 'suite:id' (no suite is set)")
        check_world_hash(chosen, world_hash)
        return chosen.scenario(sid)
    raise WorldError(f"scenario must be a Scenario, a dict or 'suite:id', got {scenario!r}")
