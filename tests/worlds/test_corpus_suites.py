"""Worlds true indoors (prior clearance from the returns) and suites of any world."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from corobot_env.data import shipped_log_path
from corobot_env.terrain.terrain import ImplicitTerrain
from corobot_env.worlds import WorldError, load_suite, load_world
from corobot_env.worlds import world_suites as ws
from corobot_env.worlds.generate import inflation_m, prior_margin_m
from corobot_env.worlds.passages import NARROW_GAP_M, narrowest_gap_m
from corobot_env.worlds.prior_reach import PriorGrid


def _wall(n0: float, n1: float, e: float) -> np.ndarray:
    n = np.arange(n0, n1, 0.02)
    return np.stack([n, np.full_like(n, e), np.zeros_like(n)], axis=-1)


def test_a_corridor_and_a_door_keep_the_robots_margin_on_the_prior() -> None:
    # a 1.2 m corridor (walls at E = ±0.6 m) ending in a wall with a 1.0 m door at N = 6 m
    door = np.concatenate(
        [_wall(-3.0, -0.5, 6.0)[:, [1, 0, 2]], _wall(0.5, 3.0, 6.0)[:, [1, 0, 2]]]
    )
    pts = np.concatenate([_wall(-2.0, 6.0, -0.6), _wall(-2.0, 6.0, 0.6), door])
    terrain = ImplicitTerrain.build(pts, min_cell_m=0.1)
    view = terrain.clearance_view()
    centre = np.array([[n, 0.0, 0.0] for n in np.arange(0.0, 5.0, 0.25)])
    np.testing.assert_allclose(view.distance(centre), 0.6, atol=0.071)  # one cell
    door_centre = np.array([[6.0, 0.0, 0.0]])
    assert view.distance(door_centre)[0] == pytest.approx(0.5, abs=0.071)
    # footprint + d_s + the lattice slack fits through both; the isosurface alone would not
    assert np.all(view.is_free(centre, prior_margin_m()))
    assert view.is_free(door_centre, inflation_m())[0]
    assert not np.any(terrain.is_free(centre, prior_margin_m()))
    assert terrain.isolevel == 0.3 and view.isolevel == 0.0
    assert view.params.isolevel == 0.3  # the mesh keeps the thesis's isolevel
    with pytest.raises(Exception, match="read-only"):
        view.insert(pts)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["aces", "csail"])
def test_real_doors_and_corridors_are_open_on_the_prior(name: str) -> None:
    world = load_world(name)
    suite = load_suite(f"{name}-hard", check_world=True)
    grid = PriorGrid.of(world)
    from corobot_env.worlds.generate import prove

    for s in suite.scenarios:
        proof = prove(world, suite.inflation_m, s.start[:2], s.goal)
        assert proof is not None
        assert narrowest_gap_m(world, proof.cells, s.start[:2], s.goal) < NARROW_GAP_M
        assert grid.connected(s.start[:2], s.goal, prior_margin_m())


def test_shipped_corpus_suites_list_every_world() -> None:
    for kind in ("easy", "hard"):
        name, members = ws.load_suites(f"corpus-{kind}")
        assert name == f"corpus-{kind}"
        worlds = [m.world for m in members]
        assert worlds[0] == "freiburg-campus" and "csail" in worlds and len(worlds) == 10
        assert all(s.split == "test" for m in members for s in m.scenarios)
        assert ws.is_corpus(f"corpus-{kind}") and not ws.is_corpus(f"csail-{kind}")


def test_prefix_and_world_reference(tmp_path: Path) -> None:
    assert ws.suite_prefix("freiburg-campus") == "campus"
    assert ws.suite_prefix("csail") == "csail"
    assert ws.suite_prefix("/x/y/lab3.log.gz") == "lab3"
    assert ws.world_reference("csail", tmp_path) == "csail"
    log = tmp_path / "logs" / "lab3.log"
    log.parent.mkdir()
    log.write_text("")
    assert ws.world_reference(str(log), tmp_path / "out") == "../logs/lab3.log"


def test_no_scenario_is_an_error_saying_why(monkeypatch: pytest.MonkeyPatch) -> None:
    def nothing(world: object, rng: object, kind: str, n: int) -> ws.Found:
        return ws.Found(kind, n, [], 123)

    monkeypatch.setattr(ws, "find_scenarios", nothing)
    why = r"246 drawn pairs: none was easy \(5–15 m apart, .*\) or hard \(.*through a gap < 1.2 m"
    with pytest.raises(WorldError, match=why):
        ws.world_suites("small-test", "/tmp/unused-corpus-suites", n_easy=2, n_hard=1)


@pytest.mark.slow
def test_suites_of_a_foreign_log_load_from_any_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # a log passed as a path, not a name: nothing may depend on the shipped names
    foreign = tmp_path / "logs" / "lab.log.gz"
    foreign.parent.mkdir()
    shutil.copy(shipped_log_path("seattle"), foreign)
    out = tmp_path / "suites"
    written = ws.world_suites(str(foreign), out, n_easy=3, n_hard=2, seed=1)
    easy_path, easy = written[0]
    hard_path, hard = written[1]
    assert easy_path == out / "lab-easy.json" and len(easy.scenarios) == 3
    assert hard_path == out / "lab-hard.json" and len(hard.scenarios) == 2
    # fewer found than asked (here: the draws run out) keeps those found
    monkeypatch.setattr(ws, "DRAWS_PER_SCENARIO", 0.25)
    few = ws.find_scenarios(load_world(str(foreign)), np.random.default_rng(2), "hard", 400)
    assert 0 < len(few.scenarios) < 400 and few.draws <= 100
    assert sum(s.split == "test" for s in few.scenarios) == max(1, len(few.scenarios) // 4)
    data = json.loads(easy_path.read_text())
    assert data["world"] == "../logs/lab.log.gz"
    monkeypatch.chdir(tmp_path.parent)
    suite = load_suite(easy_path, check_world=True)  # relative to the suite file
    assert Path(suite.world) == foreign.resolve()
    assert suite.split("test") and suite.split("train")
    assert all(math.isfinite(s.shortest_m) for s in suite.scenarios)


@pytest.mark.slow
def test_a_cloud_fused_from_a_log_builds_the_logs_world(tmp_path: Path) -> None:
    # the user path `corobot fuse LOG --out CLOUD.npz` → `worlds build CLOUD.npz`: the cloud's
    # beam angles give the beam spacing, so its world is the log's (orebro's halls need the fill)
    from corobot_env.cli import main

    log = tmp_path / "lab.log.gz"
    shutil.copy(shipped_log_path("orebro"), log)
    cloud = tmp_path / "lab.cloud.npz"
    assert main(["fuse", str(log), "--out", str(cloud), "--quiet"]) == 0
    from_log, from_cloud = load_world(str(log)), load_world(str(cloud))
    assert from_cloud.meta.beam_spacing_rad == pytest.approx(from_log.meta.beam_spacing_rad)
    assert from_cloud.meta.world_hash == from_log.meta.world_hash
    assert np.array_equal(from_cloud.free, from_log.free)


def test_the_corpus_hard_rule_is_a_narrow_passage_not_a_detour() -> None:
    # through a door on the straight way is hard indoors: the corpus's hard suites keep such
    # pairs, where the campus-hard rule (a detour, shortest/straight > 1.3) would drop them
    from corobot_env.worlds import generate

    world = load_world("orebro")
    direct = [
        s for s in load_suite("orebro-hard").scenarios if s.difficulty <= generate.EASY_MAX_RATIO
    ]
    assert len(direct) >= 4
    for s in direct:
        start, goal = np.asarray(s.start[:2]), np.asarray(s.goal)
        assert ws._accept(world, "hard", start, goal) is not None, s.id
        assert generate._classify(world, "hard", start, goal, "prior") is None, s.id


def test_worlds_check_proves_a_corpus_suite_member_by_member(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from corobot_env.cli import main

    corpus = tmp_path / "two.json"
    corpus.write_text(json.dumps({"corpus": ["fr079-easy", "fr101-easy"], "split": "test"}))
    assert main(["worlds", "check", str(corpus)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["all_proved"] and [m["suite"] for m in report["members"]] == [
        "fr079-easy",
        "fr101-easy",
    ]
    assert all(row["proved"] for m in report["members"] for row in m["scenarios"])
