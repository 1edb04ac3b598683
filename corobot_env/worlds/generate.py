"""Seeded generation and re-proof of the shipped scenario suites.

``corobot worlds suites --world freiburg-campus --seed 0 --out corobot_env/worlds/suites/``
writes ``campus-easy.json``, ``campus-hard.json`` and ``thesis.json``. The margins are the
shared ones (:mod:`corobot_env.core.margins`), recorded in each suite:

- ``inflation_m`` = footprint circumscribed radius + ``SAFETY_DISTANCE_M`` (d_s). Every
  scenario is proved on the world's truth inflated by it inside observed free space: start and
  goal are traversable and ``shortest_m`` is the 8-connected grid shortest path
  (:func:`.search.windowed_shortest_path`, exact for the whole grid).
- ``prior_margin_m`` = the same margin, read on the prior map under the one traversability
  rule every map-based policy plans with (:mod:`corobot_env.terrain.traversable`: centres
  ``inflation_m`` from the prior's surface and :data:`UNKNOWN_CLEARANCE_M` from its
  never-observed space, ray gaps closed as the truth closes them).
- Every scenario carries a **witness**: a polyline start → goal through cells traversable on
  the truth at ``inflation_m`` and (``map_access="prior"``) on the prior map under that rule
  (:func:`find_witness`); :func:`verify_suite` (``corobot worlds check``) re-proves it.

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

import dataclasses
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.core import robot
from corobot_env.core.margins import SAFETY_DISTANCE_M
from corobot_env.terrain.traversable import (
    Traversability,
    TraversableGrid,
    simplify_polyline,
    witness_violations,
)
from corobot_env.worlds import search
from corobot_env.worlds.errors import WorldError
from corobot_env.worlds.passages import NARROW_GAP_M, narrowest_gap_m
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
    """A proved pair: grid shortest path (m), its cells (K, 2), least clearance (m), witness.

    ``witness`` is the polyline (K, 2) N-E m of :func:`find_witness` (None until given).
    """

    shortest_m: float
    cells: np.ndarray
    min_clearance_m: float
    witness: np.ndarray | None = None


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
    """The policies' margin from the prior map's surface, m: :func:`inflation_m` (0.4086)."""
    return inflation_m()


#: A traversable centre keeps this from never-observed space, m (the map-based policies' rule).
UNKNOWN_CLEARANCE_M = 0.1


def policy_rule(margin_m: float | None = None) -> Traversability:
    """The rule the map-based policies plan with (see :mod:`corobot_env.terrain.traversable`).

    Centres ``margin_m`` (default :func:`prior_margin_m`) from the surface and
    :data:`UNKNOWN_CLEARANCE_M` from never-observed space.
    """
    margin = prior_margin_m() if margin_m is None else margin_m
    return Traversability(margin_m=margin, unknown_clearance_m=UNKNOWN_CLEARANCE_M)


def truth_grid(world: World, inflation: float | None = None) -> TraversableGrid:
    """The world's truth under the rule at ``inflation`` (default :func:`inflation_m`), memoised.

    On the truth's own lattice: a cell is traversable when its centre is ``inflation`` from
    every occupied or unobserved cell centre (:meth:`World.traversable`).
    """
    infl = inflation_m() if inflation is None else inflation
    key = f"truth_grid:{infl!r}"
    if key not in world._memo:
        clear = np.sqrt(world.clearance_sq.astype(np.float32)) * np.float32(world.resolution_m)
        rule = Traversability(infl, 0.0, 0.0, unknown_blocked=False)
        grid = TraversableGrid.from_arrays(
            world.truth.origin_ne, world.resolution_m, clear, world.free, rule
        )
        grid._memo["trav"] = world.traversable(infl)  # the same cells, exact in cells²
        world._memo[key] = grid
    out: TraversableGrid = world._memo[key]
    return out


def prior_grid(world: World, rule: Traversability | None = None) -> TraversableGrid:
    """The prior map over the whole world under ``rule`` (default :func:`policy_rule`), memoised."""
    rule = rule or policy_rule()
    key = f"prior_tgrid:{rule!r}"
    if key not in world._memo:
        (n0, n1), (e0, e1) = world.truth.extent_ne
        world._memo[key] = TraversableGrid.of_map(world.prior(), (n0, e0), (n1, e1), rule)
    out: TraversableGrid = world._memo[key]
    return out


def joint_grid(world: World) -> TraversableGrid:
    """Prior lattice cells traversable on the prior (policy rule) *and* on the truth, memoised.

    A prior cell counts when its prior centre passes and the truth passes at the centres of its
    four quarters (the truth cells it holds when the truth's cells are half as large).
    """
    key = "joint_grid"
    if key not in world._memo:
        prior, truth = prior_grid(world), truth_grid(world)
        q = 0.25 * prior.resolution_m
        centres = prior.centre(np.moveaxis(np.indices(prior.shape), 0, -1))
        ok = prior.traversable.copy()
        for dn in (-q, q):
            for de in (-q, q):
                ok &= truth.is_traversable(centres + np.array([dn, de]))
        joint = TraversableGrid.from_arrays(
            prior.origin_ne, prior.resolution_m, prior.clearance_m, prior.known, prior.rule
        )
        joint._memo["trav"] = ok
        world._memo[key] = joint
    out: TraversableGrid = world._memo[key]
    return out


def witness_grids(world: World, map_access: str) -> list[TraversableGrid]:
    """The grids a witness must hold on: the truth, and the prior for ``map_access="prior"``."""
    return [truth_grid(world), prior_grid(world)] if map_access == "prior" else [truth_grid(world)]


def find_witness(
    world: World, start_ne: Any, goal_ne: Any, map_access: str = "prior"
) -> tuple[np.ndarray, float] | None:
    """A witness polyline (K, 2) N-E m start → goal and its grid length (m), or None.

    The shortest 8-connected path on :func:`joint_grid` (prior suites) or the truth (online
    suites), shortened by line of sight, and proved on every grid of :func:`witness_grids`.
    """
    grid = joint_grid(world) if map_access == "prior" else truth_grid(world)
    a, b = np.asarray(start_ne, np.float64)[:2], np.asarray(goal_ne, np.float64)[:2]
    s, g = grid.cell(a), grid.cell(b)
    trav = grid.traversable
    if not (grid.inside(s) and grid.inside(g) and trav[tuple(s)] and trav[tuple(g)]):
        return None
    length, cells = search.windowed_shortest_path(
        trav, (int(s[0]), int(s[1])), (int(g[0]), int(g[1])), grid.resolution_m
    )
    if not math.isfinite(length):
        return None
    pts = np.vstack([a, grid.centre(cells[1:-1]), b]) if len(cells) > 2 else np.vstack([a, b])
    poly = simplify_polyline(grid, np.round(pts, 4))  # the file's 4 decimals, checked as stored
    if any(witness_violations(gr, poly).shape[0] for gr in witness_grids(world, map_access)):
        return None
    return poly, float(length)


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
        witness=()
        if proof.witness is None
        else tuple((float(p[0]), float(p[1])) for p in proof.witness),
    )


def _classify(
    world: World,
    kind: str,
    start: np.ndarray,
    goal: np.ndarray,
    map_access: str,
    *,
    detour: bool = True,
) -> tuple[Proof, bool] | None:
    """The pair's proof (with its witness) and whether it passes a narrow passage, or None.

    ``detour``: a hard pair must also be a detour (shortest/straight > ``EASY_MAX_RATIO``),
    the campus-hard rule; the corpus's hard suites (:mod:`.world_suites`) ask only for the
    narrow passage, since a door or a corridor on the way is hard indoors however straight.
    """
    found = find_witness(world, start, goal, map_access)
    if found is None:
        return None
    proof = prove(world, inflation_m(), start, goal)
    if proof is None:
        return None
    proof = Proof(proof.shortest_m, proof.cells, proof.min_clearance_m, found[0])
    straight = float(np.hypot(*(goal - start)))
    direct = proof.shortest_m / straight <= EASY_MAX_RATIO
    if (kind == "easy" and not direct) or (kind == "hard" and detour and direct):
        return None
    if kind == "hard":
        if proof.shortest_m > hard_max_shortest_m():
            return None
        return proof, narrowest_gap_m(world, proof.cells, start, goal) < NARROW_GAP_M
    if found[1] / straight > EASY_MAX_RATIO:  # easy on the map the planners get, too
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
    keep: Sequence[Scenario] = (),
) -> list[Scenario]:
    """``easy`` or ``hard`` scenarios (see the module docstring), drawn from ``rng``.

    With ``map_access="prior"`` every pair is also reachable on the prior map (and an easy one
    is easy there too). The ids of hard scenarios that pass a narrow passage are appended to
    ``narrow_ids`` when given; at least half of them do. ``keep``: scenarios of an earlier
    suite (ids ``KIND-SPLIT-NNN``) kept in their slot, with a new witness, when they still
    pass every rule; the other slots get new draws.
    """
    distance = (5.0, 15.0) if kind == "easy" else (5.0, 25.0)
    n = n_train + n_test
    slots: list[Scenario | None] = [None] * n
    is_narrow = [False] * n
    for old in keep:
        k = _slot(old.id, kind, n_train, n)
        start, goal = np.asarray(old.start[:2]), np.asarray(old.goal)
        got = None if k is None else _classify(world, kind, start, goal, map_access)
        if k is not None and got is not None:
            slots[k] = _scenario(old.id, old.split, start, old.start[2], goal, got[0])
            is_narrow[k] = got[1]
    max_wide = n - (n + 1) // 2 if kind == "hard" else n
    pairs = _draw_pairs(world, inflation_m(), rng, distance)
    while None in slots:
        pair = next(pairs, None)
        if pair is None:
            found = n - slots.count(None)
            raise WorldError(f"world {world.meta.name}: found only {found} {kind} scenarios")
        start, goal = pair
        got = _classify(world, kind, start, goal, map_access)
        if got is None or (not got[1] and sum(1 for x in slots if x) - sum(is_narrow) >= max_wide):
            continue
        k = slots.index(None)
        split = "train" if k < n_train else "test"
        yaw = float(rng.uniform(-math.pi, math.pi))
        slots[k] = _scenario(f"{kind}-{split}-{k:03d}", split, start, yaw, goal, got[0])
        is_narrow[k] = got[1]
    out = [x for x in slots if x is not None]
    if narrow_ids is not None:
        narrow_ids.extend(x.id for x, nar in zip(out, is_narrow, strict=True) if nar)
    return out


def _slot(sid: str, kind: str, n_train: int, n: int) -> int | None:
    """The slot of an id ``KIND-SPLIT-NNN`` (None when it is not one of this suite's)."""
    parts = sid.split("-")
    if len(parts) != 3 or parts[0] != kind or not parts[2].isdigit():
        return None
    k = int(parts[2])
    split = "train" if k < n_train else "test"
    return k if k < n and parts[1] == split else None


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
        if search.segment_is_clear(trav, ia + 0.5, ib + 0.5):
            continue
        found = find_witness(world, a, b)
        proof = prove(world, inflation, a, b) if found is not None else None
        if found is None or proof is None:
            continue
        if proof.shortest_m < THESIS_MIN_RATIO * float(np.hypot(*offset)):
            continue
        proof = Proof(proof.shortest_m, proof.cells, proof.min_clearance_m, found[0])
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
    world_name: str,
    seed: int,
    out_dir: str | Path,
    only: list[str] | None = None,
    *,
    keep: bool = False,
) -> list[tuple[Path, Suite]]:
    """Generate, save and return the three suites of ``world_name`` from ``seed``.

    With ``keep``, a suite file already in ``out_dir`` keeps every scenario (id, start, yaw,
    goal) that still passes the rules, with a new witness; only the others are drawn again
    (the thesis suite is regenerated in full: its candidates are deterministic).
    """
    from corobot_env.worlds.load import load_world
    from corobot_env.worlds.scenarios import load_suite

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
            "unknown_clearance_m": UNKNOWN_CLEARANCE_M,
        }
        if name == "thesis":
            scen = thesis_scenarios(world, n_train=8)
            extra = {"generator": gen, "notes": THESIS_NOTES}
        elif name in ("campus-easy", "campus-hard"):
            narrow: list[str] = []
            old = Path(out_dir) / f"{name}.json"
            kept = load_suite(old).scenarios if keep and old.is_file() else ()
            kind = name.split("-")[1]
            scen = campus_scenarios(world, rng, kind, 30, 10, narrow_ids=narrow, keep=kept)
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
    "crosses the inflated truth with a detour of at least 3 %, and that has a witness on the prior "
    "map at prior_margin_m (the policies' rule). Train scenarios: further such A, "
    "at least 5 m apart."
)


def rewitness_suite(suite: Suite, world: World | None = None) -> tuple[Suite, list[str]]:
    """The suite with a fresh witness on every scenario that still has one, and the ids dropped.

    For suites not drawn by :func:`generate_suites` (``worlds suites --world SRC``): each
    scenario keeps its id, start, goal and ``shortest_m``; one with no witness under the current
    rule is dropped and named (recorded in ``generator.rewitness``).
    """
    from corobot_env.worlds.load import load_world

    world = world or load_world(suite.world)
    kept, dropped = [], []
    for s in suite.scenarios:
        found = find_witness(world, s.start[:2], s.goal, suite.map_access)
        if found is None:
            dropped.append(s.id)
            continue
        w = tuple((float(p[0]), float(p[1])) for p in found[0])
        kept.append(dataclasses.replace(s, witness=w))
    if not kept:
        raise WorldError(f"suite {suite.name!r}: no scenario has a witness under the rule")
    extra = dict(suite.extra)
    gen = dict(extra.get("generator", {}))
    gen.pop("prior_slack_m", None)
    gen["unknown_clearance_m"] = UNKNOWN_CLEARANCE_M
    gen["rewitness"] = {"kept": len(kept), "dropped": dropped}
    extra["generator"] = gen
    margin = prior_margin_m() if suite.map_access == "prior" else None
    out = dataclasses.replace(suite, scenarios=tuple(kept), extra=extra, prior_margin_m=margin)
    return out, dropped


def verify_suite(suite: Suite, world: World | None = None) -> dict[str, Any]:
    """Re-prove every scenario on its own world: its witness, ``shortest_m`` (±1 mm), the rules.

    A scenario holds when it has a witness from its start to its goal that runs through
    traversable cells on every grid of :func:`witness_grids` (the truth at the suite's
    ``inflation_m``; the prior map under :func:`policy_rule` at its ``prior_margin_m`` for
    ``map_access="prior"``) and its truth shortest path is still ``shortest_m``. A suite whose
    ``proof`` is ``"connected"`` (BARN: its ``shortest_m`` is the source's reference path, and it
    carries no witness) holds a scenario when its start and goal are connected on the truth at
    ``inflation_m``. Scenarios that name their own world (multi-world suites) are checked on it;
    ``world`` (optional) stands for the suite's own. The report names every scenario that does
    not hold, with the reason (``failed``).
    """
    from corobot_env.worlds.load import load_world

    connected_only = suite.extra.get("proof") == "connected"
    worlds: dict[str, World] = {}
    if world is not None:
        worlds[suite.world] = world
    rows = []
    for s in suite.scenarios:
        ref = s.world or suite.world
        if ref not in worlds:
            worlds[ref] = load_world(ref)
        w = worlds[ref]
        row: dict[str, Any] = {"id": s.id, "proved": True, "shortest_m": s.shortest_m}
        if s.world:
            row["world"] = s.world
        reasons = [] if connected_only else _witness_problems(s, _suite_grids(suite, w))
        want = s.world_hash or suite.world_hash
        if w.meta.world_hash != want:
            reasons.append(f"world {ref!r} has hash {w.meta.world_hash}, the suite says {want}")
        proof = prove(w, suite.inflation_m, s.start[:2], s.goal)
        if proof is None:
            reasons.append("start and goal not connected on the truth")
        elif not connected_only and abs(proof.shortest_m - s.shortest_m) > 1e-3:
            reasons.append(f"truth shortest path is {proof.shortest_m:.4f} m, not {s.shortest_m}")
        if reasons:
            row.update(proved=False, reason="; ".join(reasons))
        rows.append(row)
    failed = [r["id"] for r in rows if not r["proved"]]
    return {"suite": suite.name, "all_proved": not failed, "failed": failed, "scenarios": rows}


def _suite_grids(suite: Suite, world: World) -> list[TraversableGrid]:
    """The grids a witness of ``suite`` must stay on, over one of its worlds."""
    grids = [truth_grid(world, suite.inflation_m)]
    if suite.map_access == "prior":
        grids.append(prior_grid(world, policy_rule(suite.prior_margin_m)))
    return grids


def _witness_problems(s: Scenario, grids: list[TraversableGrid]) -> list[str]:
    """Why a scenario's witness does not prove it (empty when it does)."""
    if not s.witness:
        return ["no witness"]
    w = np.asarray(s.witness, dtype=np.float64)
    out = []
    if np.hypot(*(w[0] - s.start[:2])) > 1e-3 or np.hypot(*(w[-1] - np.asarray(s.goal))) > 1e-3:
        out.append("witness does not run from the start to the goal")
    names = ["truth", "prior map"]
    for name, grid in zip(names, grids, strict=False):
        bad = witness_violations(grid, w)
        if bad.shape[0]:
            n, e = bad[0]
            out.append(f"witness leaves the {name}'s traversable cells at N {n:.2f} E {e:.2f} m")
    return out
