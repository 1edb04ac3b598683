"""Seeded generation and re-proof of the shipped scenario suites.

``corobot worlds suites --world freiburg-campus --seed 0 --out corobot_env/worlds/suites/``
writes ``campus-easy.json``, ``campus-hard.json`` and ``thesis.json``. The margins are the
shared ones (:mod:`corobot_env.core.margins`), recorded in each suite:

- ``inflation_m`` = footprint circumscribed radius + ``SAFETY_DISTANCE_M`` (d_s). Every
  scenario is proved on the world's truth inflated by it inside observed free space: start and
  goal are traversable and ``shortest_m`` is the 8-connected grid shortest path
  (:func:`.search.windowed_shortest_path`, exact for the whole grid).
- ``prior_margin_m`` = the same + :data:`.prior_reach.PRIOR_SLACK_M` (grid discretisation).
  For suites with ``map_access="prior"`` every scenario is also reachable on the prior map
  (:class:`.prior_reach.PriorGrid`) with every centre at least that far from the prior's
  surface, so a planner that keeps d_s + footprint from the prior map can reach it.

- ``campus-easy``: straight distance 5–15 m, shortest/straight ≤ 1.3 on the truth and (prior
  suites) on the prior map at ``prior_margin_m``.
- ``campus-hard``: straight distance 5–25 m, shortest/straight > 1.3 (detours), and a shortest
  path drivable within the episode's time limit (:func:`hard_max_shortest_m`: at top speed in
  :data:`HARD_TIME_SHARE` of it, the rest left for turns and slowing); at least half
  of them pass a narrow passage (:func:`.passages.narrowest_gap_m`: away from start and goal,
  the path runs between obstacles on both sides less than ``NARROW_GAP_M`` = 1.2 m apart).
- ``thesis``: B = A + (−10, −10) m NED (the thesis's closed loop), with B reachable and the
  straight segment A→B blocked (detour ≥ 3 %). The test scenario is the candidate A nearest
  the log's first pose (the NED origin, where the thesis starts); the train scenarios are
  other such A.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.core import robot
from corobot_env.core.margins import SAFETY_DISTANCE_M
from corobot_env.worlds import search
from corobot_env.worlds.errors import WorldError
from corobot_env.worlds.passages import NARROW_GAP_M, narrowest_gap_m
from corobot_env.worlds.prior_reach import PRIOR_SLACK_M, PriorGrid
from corobot_env.worlds.sampling import cell_centre, random_traversable_cell
from corobot_env.worlds.scenarios import Scenario, Suite, required_margin_m
from corobot_env.worlds.world import World

THESIS_OFFSET_NE = (-10.0, -10.0)
#: Largest shortest/straight ratio of an easy scenario (on the truth and, for prior suites, on
#: the prior map); hard scenarios exceed it on the truth.
EASY_MAX_RATIO = 1.3
#: A thesis scenario's detour must be at least this (shortest / straight): the obstacle really
#: blocks the line instead of grazing its inflation.
THESIS_MIN_RATIO = 1.03
MAX_DRAWS = 20_000


@dataclass(frozen=True)
class Proof:
    """A proved pair: grid shortest path (m), its cells (K, 2) and its smallest clearance (m)."""

    shortest_m: float
    cells: np.ndarray
    min_clearance_m: float


#: A hard scenario's shortest path must take at most this share of the episode time limit at
#: top speed (the rest is for turning on the spot and slowing near obstacles and the goal).
HARD_TIME_SHARE = 0.5
#: The shipped suites in generation order (each one's random stream is keyed by its index).
SUITE_ORDER = ("campus-easy", "campus-hard", "thesis")


def hard_max_shortest_m() -> float:
    """Longest shortest path of a hard scenario, m: v_max × time limit × share (24.75 m).

    The registered ``Corobot-RHC-v0`` ends an episode after ``MAX_EPISODE_STEPS`` control
    periods; a scenario an ideal robot cannot finish in time measures nothing.
    """
    limit_s = robot.MAX_EPISODE_STEPS * robot.CONTROL_PERIOD_S
    return round(HARD_TIME_SHARE * robot.MAX_WHEEL_SPEED_MPS * limit_s, 4)


def inflation_m() -> float:
    """The Corobot's footprint circumscribed radius + ``SAFETY_DISTANCE_M`` (d_s), m (0.4086)."""
    return required_margin_m()


def prior_margin_m() -> float:
    """:func:`inflation_m` + the prior grid's discretisation slack, m, from the prior surface."""
    return round(inflation_m() + PRIOR_SLACK_M, 4)


def prove(world: World, inflation: float, start_ne: Any, goal_ne: Any) -> Proof | None:
    """Shortest 8-connected path (m) between two N-E points on the inflated truth, or None."""
    trav = world.traversable(inflation)
    s = tuple(int(v) for v in world.truth.cell_index(np.asarray(start_ne, dtype=np.float64)))
    g = tuple(int(v) for v in world.truth.cell_index(np.asarray(goal_ne, dtype=np.float64)))
    h, w = trav.shape
    if not all(0 <= c[0] < h and 0 <= c[1] < w and trav[c] for c in (s, g)):
        return None
    res = world.resolution_m
    length, cells = search.windowed_shortest_path(trav, (s[0], s[1]), (g[0], g[1]), res)
    if not math.isfinite(length):
        return None
    clear = np.sqrt(world.clearance_sq[cells[:, 0], cells[:, 1]].min()) * res
    return Proof(length, cells, float(clear))


def _draw_pairs(
    world: World, inflation: float, rng: np.random.Generator, distance_m: tuple[float, float]
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Random (start N-E, goal N-E) cell centres in one component, straight distance in range."""
    labels, _ = world.components(inflation)
    for _ in range(MAX_DRAWS):
        s = random_traversable_cell(world, inflation, rng)
        r = rng.uniform(*distance_m) / world.resolution_m
        a = rng.uniform(-math.pi, math.pi)
        g = (math.floor(s[0] + 0.5 + r * math.cos(a)), math.floor(s[1] + 0.5 + r * math.sin(a)))
        h, w = labels.shape
        if 0 <= g[0] < h and 0 <= g[1] < w and labels[g] == labels[s]:
            start, goal = cell_centre(world, s), cell_centre(world, g)
            if distance_m[0] <= math.hypot(*(goal - start)) <= distance_m[1]:  # after rounding
                yield start, goal


def _scenario(
    sid: str, split: str, start: np.ndarray, yaw: float, goal: np.ndarray, proof: Proof
) -> Scenario:
    straight = float(np.hypot(*(goal - start)))
    return Scenario(
        id=sid,
        split=split,
        start=(round(float(start[0]), 4), round(float(start[1]), 4), round(yaw, 6)),
        goal=(round(float(goal[0]), 4), round(float(goal[1]), 4)),
        shortest_m=round(proof.shortest_m, 4),
        difficulty=round(max(proof.shortest_m / straight, 1.0), 4),
    )


def prior_reachable(world: World, start_ne: Any, goal_ne: Any) -> bool:
    """True when the pair is connected on the prior map at :func:`prior_margin_m`."""
    return PriorGrid.of(world).connected(start_ne, goal_ne, prior_margin_m())


def _classify(
    world: World, kind: str, start: np.ndarray, goal: np.ndarray, map_access: str
) -> tuple[Proof, bool] | None:
    """The pair's proof and whether it passes a narrow passage; None if it breaks the rules."""
    if map_access == "prior" and not prior_reachable(world, start, goal):
        return None
    proof = prove(world, inflation_m(), start, goal)
    if proof is None:
        return None
    straight = float(np.hypot(*(goal - start)))
    if (kind == "easy") != (proof.shortest_m / straight <= EASY_MAX_RATIO):
        return None
    if kind == "hard":
        if proof.shortest_m > hard_max_shortest_m():
            return None
        return proof, narrowest_gap_m(world, proof.cells, start, goal) < NARROW_GAP_M
    if map_access == "prior":  # easy on the map the planners get, too
        prior = PriorGrid.of(world).shortest_m(start, goal, prior_margin_m())
        if prior / straight > EASY_MAX_RATIO:
            return None
    return proof, False


def campus_scenarios(
    world: World,
    rng: np.random.Generator,
    kind: str,
    n_train: int,
    n_test: int,
    *,
    map_access: str = "prior",
    narrow_ids: list[str] | None = None,
) -> list[Scenario]:
    """``easy`` or ``hard`` scenarios (see the module docstring), drawn from ``rng``.

    With ``map_access="prior"`` every pair is also reachable on the prior map (and an easy one
    is easy there too). The ids of hard scenarios that pass a narrow passage are appended to
    ``narrow_ids`` when given; at least half of them do.
    """
    distance = (5.0, 15.0) if kind == "easy" else (5.0, 25.0)
    out: list[Scenario] = []
    narrow: list[str] = []
    n = n_train + n_test
    max_wide = n - (n + 1) // 2 if kind == "hard" else n
    for start, goal in _draw_pairs(world, inflation_m(), rng, distance):
        got = _classify(world, kind, start, goal, map_access)
        if got is None or (not got[1] and len(out) - len(narrow) >= max_wide):
            continue
        k = len(out)
        split = "train" if k < n_train else "test"
        yaw = float(rng.uniform(-math.pi, math.pi))
        out.append(_scenario(f"{kind}-{split}-{k:03d}", split, start, yaw, goal, got[0]))
        narrow += [out[-1].id] if got[1] else []
        if len(out) == n:
            if narrow_ids is not None:
                narrow_ids.extend(narrow)
            return out
    raise WorldError(f"world {world.meta.name}: found only {len(out)} {kind} scenarios")


def thesis_scenarios(world: World, n_train: int, spacing_m: float = 5.0) -> list[Scenario]:
    """B = A + (−10, −10) m with the straight line blocked; the nearest A to the origin is test.

    Candidates A lie on a 0.5 m lattice, nearest the NED origin first; train scenarios keep
    ``spacing_m`` from each other and from the test scenario.
    """
    inflation = inflation_m()
    trav = world.traversable(inflation)
    labels, _ = world.components(inflation)
    (n0, n1), (e0, e1) = world.truth.extent_ne
    grid_n, grid_e = np.meshgrid(np.arange(n0, n1, 0.5), np.arange(e0, e1, 0.5), indexing="ij")
    cand = np.stack([grid_n.ravel(), grid_e.ravel()], -1)
    cand = cand[np.argsort(np.hypot(cand[:, 0], cand[:, 1]), kind="stable")]
    offset = np.asarray(THESIS_OFFSET_NE)
    out: list[Scenario] = []
    for a in cand:
        ca = world.truth.cell_index(a)
        a = cell_centre(world, (int(ca[0]), int(ca[1])))
        b = a + offset
        ia, ib = world.truth.cell_index(a), world.truth.cell_index(b)
        if not (world.truth.in_bounds(ib) and trav[tuple(ia)] and trav[tuple(ib)]):
            continue
        if labels[tuple(ia)] != labels[tuple(ib)] or any(
            np.hypot(*(a - s.start[:2])) < spacing_m for s in out
        ):
            continue
        if search.segment_is_clear(trav, ia + 0.5, ib + 0.5) or not prior_reachable(world, a, b):
            continue
        proof = prove(world, inflation, a, b)
        if proof is None or proof.shortest_m < THESIS_MIN_RATIO * float(np.hypot(*offset)):
            continue
        yaw = math.atan2(offset[1], offset[0])  # facing B, as the thesis's vehicle does
        split = "test" if not out else "train"
        sid = "thesis-A-B" if not out else f"thesis-train-{len(out):03d}"
        out.append(_scenario(sid, split, a, yaw, b, proof))
        if len(out) == n_train + 1:
            return out
    if not out:
        raise WorldError(f"world {world.meta.name}: no A with B = A + (−10, −10) m reachable")
    return out


def make_suite(
    world: World,
    name: str,
    scenarios: list[Scenario],
    extra: dict[str, Any],
    map_access: str = "prior",
) -> Suite:
    """Wrap proved scenarios into a suite of ``world`` (prior margin recorded for ``prior``)."""
    return Suite(
        world=world.meta.name,
        world_hash=world.meta.world_hash,
        anchor=world.meta.anchor,
        inflation_m=inflation_m(),
        map_access=map_access,
        scenarios=tuple(scenarios),
        name=name,
        extra=extra,
        prior_margin_m=prior_margin_m() if map_access == "prior" else None,
    )


def generate_suites(
    world_name: str, seed: int, out_dir: str | Path, only: list[str] | None = None
) -> list[tuple[Path, Suite]]:
    """Generate, save and return the three suites of ``world_name`` from ``seed``."""
    from corobot_env.worlds.load import load_world

    world = load_world(world_name)
    cmd = f"corobot worlds suites --world {world_name} --seed {seed} --out {out_dir}"
    wanted = only or list(SUITE_ORDER)
    written = []
    for name in wanted:
        # each suite's stream is keyed by its place in the full list, so --only gives the same
        # suite as a full run
        k = SUITE_ORDER.index(name) if name in SUITE_ORDER else len(SUITE_ORDER)
        rng = np.random.default_rng([seed, k])
        gen: dict[str, Any] = {
            "command": cmd,
            "seed": seed,
            "safety_distance_m": SAFETY_DISTANCE_M,
            "prior_slack_m": PRIOR_SLACK_M,
        }
        if name == "thesis":
            scen = thesis_scenarios(world, n_train=8)
            extra = {"generator": gen, "notes": THESIS_NOTES}
        elif name in ("campus-easy", "campus-hard"):
            narrow: list[str] = []
            scen = campus_scenarios(world, rng, name.split("-")[1], 30, 10, narrow_ids=narrow)
            if name == "campus-hard":
                gen["narrow_passage"] = {"gap_below_m": NARROW_GAP_M, "ids": narrow}
                gen["max_shortest_m"] = hard_max_shortest_m()
            extra = {"generator": gen}
        else:
            raise WorldError(f"unknown suite {name!r}; generated: campus-easy, campus-hard, thesis")
        suite = make_suite(world, name, scen, extra)
        written.append((suite.save(Path(out_dir) / f"{name}.json"), suite))
    return written


THESIS_NOTES = (
    "Thesis closed loop (ch. 6.3): goal B = A + (-10, -10, 0) m NED. The thesis starts at the "
    "origin of its own log; on this campus B = origin + (-10, -10) lies on the fence line west "
    "of the start, so A is the lattice point (0.5 m) nearest the NED origin (the first pose of "
    "the Freiburg log) whose B is traversable, reachable, and whose straight segment A-B "
    "crosses the inflated truth with a detour of at least 3 %, and that is reachable on the prior "
    "map at prior_margin_m. Train scenarios: further such A, "
    "at least 5 m apart."
)


def verify_suite(suite: Suite, world: World | None = None) -> dict[str, Any]:
    """Re-prove every scenario: reachability, ``shortest_m`` (±1 mm) and the suite's rules."""
    from corobot_env.worlds.load import load_world

    world = world or load_world(suite.world)
    margin = suite.prior_margin_m
    rows = []
    for s in suite.scenarios:
        proof = prove(world, suite.inflation_m, s.start[:2], s.goal)
        ok = proof is not None and abs(proof.shortest_m - s.shortest_m) <= 1e-3
        row: dict[str, Any] = {"id": s.id, "proved": bool(ok), "shortest_m": s.shortest_m}
        if margin is not None:
            prior_ok = PriorGrid.of(world).connected(s.start[:2], s.goal, margin)
            row["prior_reachable"] = prior_ok
            row["proved"] = row["proved"] and prior_ok
        rows.append(row)
    return {"suite": suite.name, "all_proved": all(r["proved"] for r in rows), "scenarios": rows}
