"""Scenario suites: DESIGN.md's JSON, loaded and validated (unknown keys and hash mismatches raise).

A suite file::

    {"world": "freiburg-campus", "world_hash": "…", "anchor": {"lat": …, "lon": …,
     "heading_deg": …}, "inflation_m": 0.4086, "prior_margin_m": 0.4086 | null,
     "map_access": "prior" | "online",
     "scenarios": [{"id": "…", "split": "train" | "test", "start": [N, E, yaw],
                    "goal": [N, E], "shortest_m": …, "difficulty": …,
                    "witness": [[N, E], …]}]}

Positions are local NED metres of the world, ``yaw`` radians clockwise from North. ``shortest_m``
is the 8-connected grid shortest path (m) on the truth inflated by ``inflation_m`` (footprint
circumscribed radius + d_s, :mod:`corobot_env.core.margins`) inside observed free space;
``difficulty`` is ``shortest_m / straight distance``. ``witness`` (optional when loading, written
by the generator for every scenario) is a polyline from start to goal (N-E m) that runs through
cells traversable for the Corobot (:mod:`corobot_env.terrain.traversable`) on the truth at
``inflation_m`` and, for ``map_access="prior"``, on the prior map at the policies' margin;
``corobot worlds check`` re-proves it (:func:`~corobot_env.worlds.generate.verify_suite`).
``prior_margin_m`` (m from the prior map's surface) is the policies' margin at which every
scenario's witness holds on the prior map; it is required for ``map_access="prior"`` and may
be null for ``"online"``. Loading checks both against the shared margin: a suite proved closer than
footprint + d_s is rejected. Extra keys (``generator``, ``notes``, ``name``) are allowed only at
the top level, where the generator records its seed and parameters.

Two optional parts serve suites over many worlds (BARN, :mod:`.barn`): a scenario may carry
its own ``"world"`` (name or path) and ``"world_hash"``, which episodes then run on instead of
the suite's ``world`` (the first scenario's); and a top-level ``"env"`` object
(``robot``, ``goal_tolerance_m``, ``time_limit_s``) fixes the env settings the suite's rules
need (:attr:`Suite.env_kwargs`); its robot's footprint + d_s is the least ``inflation_m``.
A top-level ``"proof": "connected"`` marks scenarios that carry no witness because their
``shortest_m`` comes from the source (BARN's reference path, :data:`PROOFS`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from corobot_env.core.margins import SAFETY_DISTANCE_M, proof_margin_m
from corobot_env.core.robot import ROBOT_FOOTPRINTS, footprint_radius_m
from corobot_env.worlds.errors import WorldError

SUITE_KEYS = frozenset(
    {"world", "world_hash", "anchor", "inflation_m", "prior_margin_m", "map_access", "scenarios"}
)
OPTIONAL_KEYS = frozenset({"generator", "notes", "name", "env", "proof"})
SCENARIO_KEYS = frozenset({"id", "split", "start", "goal", "shortest_m", "difficulty"})
#: A scenario may name its own world (and that world's hash); the suite's world otherwise.
SCENARIO_OPTIONAL = frozenset({"world", "world_hash"})
#: ``env`` (top level): Corobot-RHC-v0 settings the suite's rules fix.
ENV_KEYS = frozenset({"robot", "goal_tolerance_m", "time_limit_s"})
#: Optional scenario keys that are not strings: the witness polyline.
SCENARIO_OPTIONAL_KEYS = frozenset({"witness"})
ANCHOR_KEYS = frozenset({"lat", "lon", "heading_deg"})
#: ``proof`` (top level): how ``corobot worlds check`` proves the scenarios. ``"connected"``:
#: start and goal connected on the truth at ``inflation_m``, no witness, ``shortest_m`` taken
#: from the source (BARN's reference path); absent: the witness and the exact shortest path.
PROOFS = ("connected",)
SPLITS = ("train", "test")
MAP_ACCESS = ("prior", "online")


@dataclass(frozen=True)
class Scenario:
    """One start/goal pair.

    Attributes:
        id: unique within its suite.
        split: ``"train"`` or ``"test"``.
        start: (N m, E m, yaw rad) of the robot's centre, local NED, yaw clockwise from North.
        goal: (N m, E m) goal position, local NED.
        shortest_m: proved grid shortest path length, m (inflated truth, observed free space).
        difficulty: ``shortest_m`` / straight-line distance (≥ 1).
        witness: ((N, E), …) polyline start → goal proved traversable (see the module
            docstring), m; empty when the file has none.
        world: the scenario's own world (name or path; "" = the suite's world).
        world_hash: that world's hash ("" when the scenario uses the suite's world).
    """

    id: str
    split: str
    start: tuple[float, float, float]
    goal: tuple[float, float]
    shortest_m: float
    difficulty: float
    world: str = ""
    world_hash: str = ""
    witness: tuple[tuple[float, float], ...] = ()

    @property
    def straight_m(self) -> float:
        """Straight-line start → goal distance, m."""
        return math.hypot(self.goal[0] - self.start[0], self.goal[1] - self.start[1])


@dataclass(frozen=True)
class Suite:
    """A validated suite (see the module docstring for the file format).

    Attributes:
        world: the world's name or path, as :func:`~corobot_env.worlds.load_world` takes it.
        world_hash: the hash of the world the scenarios were proved on.
        anchor: ``{"lat", "lon", "heading_deg"}`` of the world's NED origin (lat/lon None
            when the world is not geo-referenced).
        inflation_m: footprint circumscribed radius + d_s used for the truth proofs, m.
        map_access: ``"prior"`` (planners get the prior map) or ``"online"`` (they map).
        scenarios: the scenarios, in file order.
        name: the suite's name (file stem).
        extra: the optional top-level keys (``generator``, ``notes``).
        prior_margin_m: clearance from the prior map's surface (m) at which every scenario was
            proved reachable on the prior map; None when not proved there.
    """

    world: str
    world_hash: str
    anchor: dict[str, float | None]
    inflation_m: float
    map_access: str
    scenarios: tuple[Scenario, ...]
    name: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    prior_margin_m: float | None = None

    def split(self, split: str) -> tuple[Scenario, ...]:
        """The scenarios of one split (``"train"`` or ``"test"``)."""
        if split not in SPLITS:
            raise WorldError(f"suite {self.name!r}: unknown split {split!r}; use one of {SPLITS}")
        return tuple(s for s in self.scenarios if s.split == split)

    def scenario(self, scenario_id: str) -> Scenario:
        """The scenario with this id; raises :class:`WorldError` naming the suite."""
        for s in self.scenarios:
            if s.id == scenario_id:
                return s
        raise WorldError(f"suite {self.name!r} has no scenario {scenario_id!r}")

    def to_json(self) -> dict[str, Any]:
        """The JSON object this suite is stored as."""
        out: dict[str, Any] = {
            "world": self.world,
            "world_hash": self.world_hash,
            "anchor": dict(self.anchor),
            "inflation_m": self.inflation_m,
            "prior_margin_m": self.prior_margin_m,
            "map_access": self.map_access,
            "scenarios": [_scenario_json(s) for s in self.scenarios],
        }
        out.update(self.extra)
        return out

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """``Corobot-RHC-v0`` keyword arguments the suite's rules fix (its ``env`` key).

        ``time_limit_s`` becomes ``max_episode_steps`` at the env's default 0.1 s period.
        """
        env = dict(self.extra.get("env") or {})
        limit = env.pop("time_limit_s", None)
        if limit is not None:
            env["max_episode_steps"] = round(float(limit) / 0.1)
        return env

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the suite as indented JSON; returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_json(), indent=1) + "\n")
        return path


def shipped_suites() -> list[str]:
    """Names of the suites shipped in the package."""
    folder = resources.files("corobot_env.worlds") / "suites"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".json"))


def suite_path(name_or_path: str | os.PathLike[str]) -> Path:
    """Path of a shipped suite by name, or the given path; raises naming the shipped suites."""
    text = os.fspath(name_or_path)
    if text in shipped_suites():
        return Path(str(resources.files("corobot_env.worlds") / "suites" / f"{text}.json"))
    path = Path(text)
    if not path.is_file():
        raise WorldError(
            f"suite {text!r}: neither a shipped suite ({', '.join(shipped_suites())}) nor a file"
        )
    return path


def load_suite(name_or_path: str | os.PathLike[str], *, check_world: bool = False) -> Suite:
    """Load and validate a suite by shipped name or path.

    Args:
        name_or_path: a shipped suite's name (``campus-easy``, ``campus-hard``, ``thesis``) or
            a path to a suite JSON file.
        check_world: also load (build or fetch from the cache) the suite's world and raise
            :class:`WorldError` if its hash differs from ``world_hash``.

    Raises:
        WorldError: unreadable JSON, unknown or missing keys, bad values, duplicate ids, or
            (with ``check_world``) a world hash mismatch.
    """
    path = suite_path(name_or_path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise WorldError(f"suite {path}: not readable JSON ({exc})") from exc
    suite = parse_suite(data, name=path.stem, where=str(path))
    suite = _resolve_world(suite, path)
    if check_world:
        check_world_hash(suite)
    return suite


def _resolve_world(suite: Suite, path: Path) -> Suite:
    """A world named by a path relative to the suite file is read from there (any cwd)."""
    from corobot_env.worlds.load import SHIPPED_WORLDS

    if suite.world in SHIPPED_WORLDS or Path(suite.world).is_absolute():
        return suite
    beside = path.parent / suite.world
    if beside.exists():
        return dataclasses.replace(suite, world=str(beside.resolve()))
    return suite


def check_world_hash(suite: Suite, world_hash: str | None = None) -> None:
    """Raise :class:`WorldError` unless the world (or ``world_hash``) is the one proved on."""
    if world_hash is None:
        from corobot_env.worlds.load import load_world

        world_hash = load_world(suite.world).meta.world_hash
    if world_hash != suite.world_hash:
        raise WorldError(
            f"suite {suite.name!r}: world {suite.world!r} has hash {world_hash}, but the suite "
            f"was proved on {suite.world_hash}; regenerate it with `corobot worlds suites`"
        )


def parse_suite(data: Any, *, name: str = "", where: str = "suite") -> Suite:
    """Validate a suite's JSON object; raises :class:`WorldError` naming ``where`` and the key."""
    if not isinstance(data, dict):
        raise WorldError(f"{where}: a suite is a JSON object, got {type(data).__name__}")
    _check_keys(data, SUITE_KEYS, OPTIONAL_KEYS, where)
    anchor = data["anchor"]
    if not isinstance(anchor, dict):
        raise WorldError(f"{where}: 'anchor' must be an object with {sorted(ANCHOR_KEYS)}")
    _check_keys(anchor, ANCHOR_KEYS, frozenset(), f"{where}: anchor")
    for key in ("world", "world_hash"):
        if not isinstance(data[key], str) or not data[key]:
            raise WorldError(f"{where}: {key!r} must be a non-empty string")
    if data["map_access"] not in MAP_ACCESS:
        raise WorldError(f"{where}: map_access {data['map_access']!r} is not one of {MAP_ACCESS}")
    inflation, prior_margin = _margins(data, where)
    if not isinstance(data["scenarios"], list) or not data["scenarios"]:
        raise WorldError(f"{where}: 'scenarios' must be a non-empty list")
    scenarios = tuple(
        _parse_scenario(s, f"{where}: scenario {k}") for k, s in enumerate(data["scenarios"])
    )
    ids = [s.id for s in scenarios]
    dupes = sorted({i for i in ids if ids.count(i) > 1})
    if dupes:
        raise WorldError(f"{where}: duplicate scenario ids {dupes}")
    if "proof" in data and data["proof"] not in PROOFS:
        raise WorldError(f"{where}: 'proof' is {data['proof']!r}; known: {', '.join(PROOFS)}")
    return Suite(
        world=data["world"],
        world_hash=data["world_hash"],
        anchor={k: (None if anchor[k] is None else float(anchor[k])) for k in sorted(ANCHOR_KEYS)},
        inflation_m=inflation,
        map_access=data["map_access"],
        scenarios=scenarios,
        name=name,
        extra={k: data[k] for k in OPTIONAL_KEYS if k in data},
        prior_margin_m=prior_margin,
    )


def required_margin_m(robot: str | None = None) -> float:
    """Footprint circumscribed radius + d_s (m, 4 decimals): the least margin a suite may use.

    ``robot``: a robot profile's name (:data:`corobot_env.core.robot.ROBOT_FOOTPRINTS`; None:
    the Corobot, whose d_s is :data:`corobot_env.core.margins.SAFETY_DISTANCE_M`).
    """
    if robot is None:
        return round(footprint_radius_m() + SAFETY_DISTANCE_M, 4)
    if robot not in ROBOT_FOOTPRINTS:
        raise WorldError(f"unknown robot {robot!r}; known robots: {', '.join(ROBOT_FOOTPRINTS)}")
    return proof_margin_m(robot)


def _scenario_json(s: Scenario) -> dict[str, Any]:
    out = {**asdict(s), "start": list(s.start), "goal": list(s.goal)}
    for key in SCENARIO_OPTIONAL:
        if not out[key]:
            del out[key]
    out.pop("witness")
    if s.witness:
        out["witness"] = [list(p) for p in s.witness]
    return out


def _env_rules(data: dict[str, Any], where: str) -> str | None:
    """Validate the optional ``env`` object; returns its robot (None: the default robot)."""
    env = data.get("env")
    if env is None:
        return None
    if not isinstance(env, dict):
        raise WorldError(f"{where}: 'env' must be an object with keys from {sorted(ENV_KEYS)}")
    _check_keys(env, frozenset(), ENV_KEYS, f"{where}: env")
    for key in ("goal_tolerance_m", "time_limit_s"):
        if key in env and _number(env[key], f"{where}: env.{key}") <= 0:
            raise WorldError(f"{where}: env.{key} must be > 0")
    robot = env.get("robot")
    if robot is not None and not isinstance(robot, str):
        raise WorldError(f"{where}: env.robot must be a robot profile name")
    return robot


def _margins(data: dict[str, Any], where: str) -> tuple[float, float | None]:
    """``(inflation_m, prior_margin_m)``, each checked against :func:`required_margin_m`."""
    need = required_margin_m(_env_rules(data, where))
    inflation = _number(data["inflation_m"], f"{where}: inflation_m")
    if inflation < need - 1e-9:
        raise WorldError(
            f"{where}: inflation_m {inflation} m is below footprint radius + d_s = {need} m "
            "(corobot_env.core.margins); regenerate the suite with `corobot worlds suites`"
        )
    raw = data["prior_margin_m"]
    if raw is None:
        if data["map_access"] == "prior":
            raise WorldError(
                f"{where}: prior_margin_m is null, but a map_access='prior' suite must be "
                "proved reachable on the prior map (a number, m)"
            )
        return inflation, None
    prior = _number(raw, f"{where}: prior_margin_m")
    if prior < need - 1e-9:
        raise WorldError(
            f"{where}: prior_margin_m {prior} m is below footprint radius + d_s = {need} m"
        )
    return inflation, prior


def _check_keys(
    obj: dict[str, Any], required: frozenset[str], optional: frozenset[str], where: str
) -> None:
    unknown = sorted(set(obj) - required - optional)
    if unknown:
        raise WorldError(f"{where}: unknown keys {unknown}; allowed: {sorted(required | optional)}")
    missing = sorted(required - set(obj))
    if missing:
        raise WorldError(f"{where}: missing keys {missing}")


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise WorldError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _vector(value: Any, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise WorldError(f"{where}: expected a list of {n} numbers, got {value!r}")
    return tuple(_number(v, where) for v in value)


def _parse_scenario(s: Any, where: str) -> Scenario:
    if not isinstance(s, dict):
        raise WorldError(f"{where}: a scenario is a JSON object")
    _check_keys(s, SCENARIO_KEYS, SCENARIO_OPTIONAL | SCENARIO_OPTIONAL_KEYS, where)
    for key in SCENARIO_OPTIONAL:
        if key in s and not isinstance(s[key], str):
            raise WorldError(f"{where}: {key!r} must be a string (a world name or path; hash)")
    if not isinstance(s["id"], str) or not s["id"]:
        raise WorldError(f"{where}: 'id' must be a non-empty string")
    if s["split"] not in SPLITS:
        raise WorldError(f"{where} ({s['id']}): split {s['split']!r} is not one of {SPLITS}")
    start = _vector(s["start"], 3, f"{where} ({s['id']}): start")
    goal = _vector(s["goal"], 2, f"{where} ({s['id']}): goal")
    shortest = _number(s["shortest_m"], f"{where} ({s['id']}): shortest_m")
    difficulty = _number(s["difficulty"], f"{where} ({s['id']}): difficulty")
    if shortest <= 0 or difficulty < 1.0 - 1e-9:
        raise WorldError(f"{where} ({s['id']}): shortest_m must be > 0 and difficulty ≥ 1")
    raw = s.get("witness", [])
    if not isinstance(raw, (list, tuple)) or (raw and len(raw) < 2):
        raise WorldError(f"{where} ({s['id']}): witness must be a list of ≥ 2 [N, E] points")
    pts = [list(p) if isinstance(p, (list, tuple)) else p for p in raw]
    witness = tuple(_vector(p, 2, f"{where} ({s['id']}): witness") for p in pts)
    return Scenario(
        id=s["id"],
        split=s["split"],
        start=(start[0], start[1], start[2]),
        goal=(goal[0], goal[1]),
        shortest_m=shortest,
        difficulty=difficulty,
        witness=tuple((p[0], p[1]) for p in witness),
        world=s.get("world", ""),
        world_hash=s.get("world_hash", ""),
    )
