from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from corobot_env.core.margins import SAFETY_DISTANCE_M
from corobot_env.worlds import World, WorldError, load_suite, shipped_suites
from corobot_env.worlds.generate import (
    campus_scenarios,
    hard_max_shortest_m,
    inflation_m,
    make_suite,
    prior_margin_m,
    prove,
    thesis_scenarios,
    verify_suite,
)
from corobot_env.worlds.scenarios import check_world_hash, parse_suite


def test_the_three_suites_are_shipped_and_valid() -> None:
    assert {"campus-easy", "campus-hard", "thesis"} <= set(shipped_suites())
    for name in ("campus-easy", "campus-hard", "thesis"):
        suite = load_suite(name)
        assert suite.world == "freiburg-campus" and suite.map_access == "prior"
        assert suite.split("train") and suite.split("test")
        assert suite.inflation_m == pytest.approx(inflation_m()) == pytest.approx(0.4086)
        assert suite.prior_margin_m == pytest.approx(prior_margin_m())
        assert suite.extra["generator"]["safety_distance_m"] == SAFETY_DISTANCE_M


def test_shipped_suite_rules_hold() -> None:
    easy, hard, thesis = (load_suite(n) for n in ("campus-easy", "campus-hard", "thesis"))
    for s in easy.scenarios:
        assert 5.0 <= s.straight_m <= 15.0 + 1e-9 and s.difficulty <= 1.3
    assert all(s.difficulty > 1.3 for s in hard.scenarios)
    # drivable in the registered time limit: half of 1500 × 0.1 s at 0.33 m/s
    assert hard_max_shortest_m() == pytest.approx(0.5 * 150.0 * 0.33)
    assert hard.extra["generator"]["max_shortest_m"] == hard_max_shortest_m()
    assert all(s.shortest_m <= hard_max_shortest_m() for s in hard.scenarios)
    for s in thesis.scenarios:
        assert np.allclose(np.subtract(s.goal, s.start[:2]), (-10.0, -10.0), atol=1e-6)
        assert s.difficulty >= 1.03
    test = thesis.split("test")
    assert [s.id for s in test] == ["thesis-A-B"] and math.hypot(*test[0].start[:2]) < 1.0
    assert "fence" in thesis.extra["notes"] and thesis.extra["generator"]["seed"] == 0
    for suite in (easy, hard):
        assert (len(suite.split("train")), len(suite.split("test"))) == (30, 10)
    assert (len(thesis.split("train")), len(thesis.split("test"))) == (8, 1)
    narrow = hard.extra["generator"]["narrow_passage"]
    assert narrow["gap_below_m"] == 1.2 and len(set(narrow["ids"])) >= len(hard.scenarios) / 2
    assert set(narrow["ids"]) <= {s.id for s in hard.scenarios}


def _suite_json() -> dict:
    return json.loads(json.dumps(load_suite("thesis").to_json()))


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d.update(colour="red"), "unknown keys"),
        (lambda d: d.pop("world_hash"), "missing keys"),
        (lambda d: d["anchor"].update(alt=3), r"anchor: unknown keys"),
        (lambda d: d.update(map_access="psychic"), "map_access"),
        (lambda d: d.update(inflation_m=-1), "inflation_m"),
        (lambda d: d.update(inflation_m=0.3586), "inflation_m 0.3586 m is below"),
        (lambda d: d.pop("prior_margin_m"), "missing keys"),
        (lambda d: d.update(prior_margin_m=None), "prior_margin_m is null"),
        (lambda d: d.update(prior_margin_m=0.31), "prior_margin_m 0.31 m is below"),
        (lambda d: d.update(prior_margin_m="0.5"), "prior_margin_m: expected a finite"),
        (lambda d: d.update(scenarios=[]), "non-empty"),
        (lambda d: d["scenarios"][0].update(split="val"), "split"),
        (lambda d: d["scenarios"][0].update(start=[0, 0]), "start"),
        (lambda d: d["scenarios"][0].update(goal=[0, float("nan")]), "finite"),
        (lambda d: d["scenarios"][0].update(speed=1), "unknown keys"),
        (lambda d: d["scenarios"][0].update(difficulty=0.5), "difficulty"),
        (lambda d: d["scenarios"].append(copy.deepcopy(d["scenarios"][0])), "duplicate"),
        (lambda d: d.update(proof="trust me"), "'proof' is 'trust me'; known: connected"),
        (lambda d: d.update(proof=None), "'proof' is None"),
    ],
)
def test_bad_suites_raise(mutate, match: str) -> None:  # type: ignore[no-untyped-def]
    data = _suite_json()
    mutate(data)
    with pytest.raises(WorldError, match=match):
        parse_suite(data, name="t")


def test_an_online_suite_may_leave_the_prior_margin_out() -> None:
    data = _suite_json()
    data.update(map_access="online", prior_margin_m=None)
    suite = parse_suite(data, name="t")
    assert suite.prior_margin_m is None and suite.to_json()["prior_margin_m"] is None


def test_unreadable_suite_files_raise(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(WorldError, match="not readable JSON"):
        load_suite(bad)
    with pytest.raises(WorldError, match="neither a shipped suite"):
        load_suite("no-such-suite")


def test_a_world_hash_mismatch_is_a_clear_error(small_world: World) -> None:
    with pytest.raises(WorldError, match="regenerate it"):
        check_world_hash(load_suite("campus-easy"), small_world.meta.world_hash)


def test_suite_round_trip_and_generation_on_the_small_world(
    small_world: World, tmp_path: Path
) -> None:
    rng = np.random.default_rng(0)
    easy = campus_scenarios(small_world, rng, "easy", 3, 2)
    narrow: list[str] = []
    hard = campus_scenarios(small_world, np.random.default_rng(2), "hard", 1, 1, narrow_ids=narrow)
    assert len(narrow) >= 1 and set(narrow) <= {s.id for s in hard}
    suite = make_suite(small_world, "mine", easy + hard, {"generator": {"seed": 0}})
    path = suite.save(tmp_path / "mine.json")
    again = load_suite(path)
    assert again.scenarios == suite.scenarios and again.name == "mine"
    check_world_hash(again, small_world.meta.world_hash)
    report = verify_suite(again, small_world)
    assert report["all_proved"] and report["failed"] == []
    assert all(len(s.witness) >= 2 for s in again.scenarios)
    # A witness pushed through an obstacle no longer holds: the check names that scenario.
    victim = again.scenarios[1]
    occupied = np.argwhere(small_world.truth.occupied)
    wall = (
        small_world.truth.origin_ne
        + (occupied[len(occupied) // 2] + 0.5) * small_world.resolution_m
    )
    broken = dataclasses.replace(
        victim, witness=(victim.witness[0], (float(wall[0]), float(wall[1])), victim.witness[-1])
    )
    bad = dataclasses.replace(again, scenarios=(again.scenarios[0], broken, *again.scenarios[2:]))
    report = verify_suite(bad, small_world)
    assert not report["all_proved"] and report["failed"] == [victim.id]
    row = next(r for r in report["scenarios"] if r["id"] == victim.id)
    assert "witness leaves the truth's traversable cells" in row["reason"]
    # ... and a suite file without witnesses is refused by the check, naming every scenario.
    bare = dataclasses.replace(
        again, scenarios=tuple(dataclasses.replace(s, witness=()) for s in again.scenarios)
    )
    assert verify_suite(bare, small_world)["failed"] == [s.id for s in again.scenarios]
    assert [s.split for s in easy] == ["train"] * 3 + ["test"] * 2
    assert all(s.difficulty <= 1.3 for s in easy) and all(s.difficulty > 1.3 for s in hard)
    assert all(s.shortest_m <= hard_max_shortest_m() for s in hard)
    # Same seed, same scenarios.
    assert campus_scenarios(small_world, np.random.default_rng(0), "easy", 3, 2) == easy


def test_the_proof_is_the_exact_grid_shortest_path(small_world: World) -> None:
    from corobot_env.worlds import search

    start, goal = load_suite_free_pair(small_world)
    proof = prove(small_world, inflation_m(), start, goal)
    assert proof is not None
    trav = small_world.traversable(inflation_m())
    s = tuple(small_world.truth.cell_index(start))
    g = tuple(small_world.truth.cell_index(goal))
    whole, _ = search.shortest_path(trav, s, g, small_world.resolution_m)  # the full grid
    assert proof.shortest_m == pytest.approx(whole, abs=1e-9)
    # The path's cells are traversable and 8-connected.
    steps = np.abs(np.diff(proof.cells, axis=0)).max(axis=1)
    assert trav[proof.cells[:, 0], proof.cells[:, 1]].all() and (steps == 1).all()


def load_suite_free_pair(world: World) -> tuple[np.ndarray, np.ndarray]:
    from corobot_env.worlds.sampling import draw_start_goal

    start, goal = draw_start_goal(world, np.random.default_rng(5), inflation_m(), (8.0, 12.0))
    return start[:2], goal


def test_thesis_scenarios_have_a_blocked_straight_line(small_world: World) -> None:
    from corobot_env.worlds import search

    scen = thesis_scenarios(small_world, n_train=2)
    trav = small_world.traversable(inflation_m())
    for s in scen:
        a = small_world.truth.cell_index(s.start[:2]) + 0.5
        b = small_world.truth.cell_index(s.goal) + 0.5
        assert not search.segment_is_clear(trav, a, b)
    assert scen[0].split == "test" and all(s.split == "train" for s in scen[1:])


@pytest.mark.slow
def test_shipped_suites_match_and_are_proved_on_the_campus(campus_world: World) -> None:
    for name in ("thesis", "campus-easy"):
        suite = load_suite(name)
        check_world_hash(suite, campus_world.meta.world_hash)
        subset = make_suite(campus_world, name, list(suite.scenarios[:6]), {})
        assert verify_suite(subset, campus_world)["all_proved"]
    hard = load_suite("campus-hard")
    subset = make_suite(campus_world, "hard", list(hard.scenarios[:3]), {})
    assert verify_suite(subset, campus_world)["all_proved"]


def test_only_one_suite_draws_the_stream_of_a_full_run(
    monkeypatch: pytest.MonkeyPatch, small_world: World, tmp_path: Path
) -> None:
    """``--only campus-hard`` must give the campus-hard of the full command (same stream)."""
    from corobot_env.worlds import generate, load

    draws: dict[tuple[str, ...], dict[str, float]] = {}

    def fake_campus(world, rng, kind, n_train, n_test, **kw):
        draws.setdefault(tuple(wanted), {})[kind] = float(rng.random())
        return []

    monkeypatch.setattr(load, "load_world", lambda name: small_world)
    monkeypatch.setattr(generate, "campus_scenarios", fake_campus)
    monkeypatch.setattr(generate, "thesis_scenarios", lambda world, n_train: [])

    class _Saved:
        def save(self, path: Path) -> Path:
            return path

    monkeypatch.setattr(generate, "make_suite", lambda *a, **k: _Saved())
    for wanted in (list(generate.SUITE_ORDER), ["campus-hard"]):
        generate.generate_suites("small-test", 0, tmp_path, only=wanted)
    full, alone = draws[tuple(generate.SUITE_ORDER)], draws[("campus-hard",)]
    assert alone["hard"] == full["hard"] and full["easy"] != full["hard"]


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", [n for n in shipped_suites() if not n.startswith("corpus-") and n != "barn"]
)
def test_worlds_check_passes_on_every_shipped_suite(name: str) -> None:
    """Every shipped single-world suite re-proves its witnesses (the corpus suites are lists of
    these; ``barn``'s scenarios each name their own world and carry no witness yet)."""
    suite = load_suite(name)
    assert all(len(s.witness) >= 2 for s in suite.scenarios)
    report = verify_suite(suite)
    assert report["failed"] == [] and report["all_proved"]
    assert len(report["scenarios"]) == len(suite.scenarios)
