"""BARN worlds: the reader, the shipped pack, the world and suite, the bad-input errors."""

from __future__ import annotations

import dataclasses
import gzip
import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from corobot_env.worlds import WorldError, barn, load_suite, load_world
from corobot_env.worlds.generate import verify_suite

SHARED = Path("/work/shared/data/barn")


def _sdf(centres: np.ndarray, radius: float = 0.075) -> bytes:
    """A minimal Gazebo SDF world of cylinders at ``centres`` (ENU m), as BARN writes them."""
    models = "".join(
        f"<model name='unit_cylinder_{k}'><static>1</static>"
        f"<pose frame=''>{x:.6f} {y:.6f} 0.000000 0.000000 0.000000 0.000000</pose>"
        f"<link name='link'><collision name='collision'><geometry><cylinder>"
        f"<radius>{radius:.6f}</radius><length>1</length></cylinder></geometry></collision>"
        f"</link></model>"
        for k, (x, y) in enumerate(centres)
    )
    ground = "<model name='ground_plane'><static>1</static><link name='link'/></model>"
    return f"<sdf version='1.6'><world name='default'>{ground}{models}</world></sdf>".encode()


def _write_pair(folder: Path, name: str, n: int, *, gz: bool = True) -> Path:
    """Write shipped world ``name`` as ``world_n.world[.gz]`` + ``path_files/path_n.npy``."""
    src = barn.shipped_source(name)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "path_files").mkdir(exist_ok=True)
    np.save(folder / "path_files" / f"path_{n}.npy", src.path_cells)
    raw = _sdf(src.centres_enu)
    path = folder / (f"world_{n}.world.gz" if gz else f"world_{n}.world")
    path.write_bytes(gzip.compress(raw) if gz else raw)
    return path


def _run_py_length(cells: np.ndarray) -> float:
    """run.py's path length, written out independently (start x = −2.25 for BARN worlds)."""
    pts = [(-2.25, 3.0)]
    pts += [(x * 0.15 - 0.075 - 30 * 0.15, y * 0.15 + 0.075 + 5) for x, y in cells]
    pts.append((-2.25, 13.0))
    return sum(math.dist(a, b) for a, b in itertools.pairwise(pts))


def test_the_pack_ships_250_worlds_with_their_paths() -> None:
    names = barn.shipped_barn_names()
    assert len(names) == 250 and names[0] == "barn-0" and names[-1] == "barn-249"
    src = barn.shipped_source("barn-0")
    assert src.centres_enu.shape == (209, 2) and np.allclose(src.radii_m, 0.075)
    assert src.path_cells.shape == (43, 2)
    assert src.reference_length_m == pytest.approx(_run_py_length(src.path_cells), abs=1e-9)
    assert src.optimal_time_s == pytest.approx(src.reference_length_m / 2.0)
    with pytest.raises(WorldError, match=r"barn-250.*not shipped"):
        barn.shipped_source("barn-250")


def test_the_world_has_the_cylinders_the_corridor_and_the_open_goal() -> None:
    world = load_world("barn-0")
    g = world.truth
    assert world.meta.kind == "barn" and world.resolution_m == 0.05
    # a cylinder at ENU (−0.075, 0.075) → NED (0.075, −0.075): a 3 × 3 block of cells
    i, j = g.cell_index(np.array([0.075, -0.075]))
    assert g.occupied[i - 1 : i + 2, j - 1 : j + 2].all()
    assert not g.occupied[i - 2, j]  # south of the bottom wall
    assert int(g.occupied.sum()) == 9 * 209  # lattice blocks tile without overlap: 9 each
    (start_n, start_e, psi), goal = barn.start_goal_ned()
    assert (start_n, start_e) == (3.0, -2.25) and psi == pytest.approx(math.pi / 2 - 1.57)
    assert world.in_free_space(np.array([[start_n, start_e], goal])).all()
    # behind the corridor's east wall (E > −0.075 m, N 2–8 m) nothing was observed
    assert not world.in_free_space(np.array([5.0, 0.5]))
    assert load_world("barn-0") is world  # one World per cache entry and process


def test_a_world_file_reads_like_the_shipped_world(tmp_path: Path) -> None:
    gz = _write_pair(tmp_path, "barn-17", 17)
    plain = _write_pair(tmp_path / "plain", "barn-17", 17, gz=False)
    shipped = barn.shipped_source("barn-17")
    for path in (gz, plain):
        src = barn.read_barn(path)
        assert src.data_hash == shipped.data_hash and src.index == 17
    world = load_world(gz)
    assert world.meta.world_hash == load_world("barn-17").meta.world_hash
    assert world.meta.source == str(gz)


def test_a_world_without_cylinders_is_named(tmp_path: Path) -> None:
    path = tmp_path / "world_3.world"
    path.write_bytes(_sdf(np.empty((0, 2))))
    with pytest.raises(WorldError, match=r"world_3\.world: no cylinder models"):
        barn.read_world_file(path)


def test_a_truncated_gzip_is_named(tmp_path: Path) -> None:
    good = _write_pair(tmp_path, "barn-3", 3)
    bad = tmp_path / "world_4.world.gz"
    bad.write_bytes(good.read_bytes()[:200])
    with pytest.raises(WorldError, match=r"world_4\.world\.gz: not a complete gzip"):
        barn.read_world_file(bad)
    with pytest.raises(WorldError, match=r"world_4\.world\.gz"):
        load_world(bad, path_file=str(tmp_path / "path_files" / "path_3.npy"))


def test_a_path_file_of_another_world_is_rejected(tmp_path: Path) -> None:
    world = _write_pair(tmp_path, "barn-0", 0)
    other = barn.shipped_source("barn-1").path_cells
    np.save(tmp_path / "path_files" / "path_0.npy", other)  # world 1's path under world 0's name
    with pytest.raises(WorldError, match=r"path_0\.npy.*runs through cylinder.*another world"):
        barn.read_barn(world)
    np.save(tmp_path / "path_9.npy", barn.shipped_source("barn-0").path_cells)
    with pytest.raises(WorldError, match=r"path_9\.npy is path 9, but the world .* is world 0"):
        barn.read_barn(world, tmp_path / "path_9.npy")


def test_missing_and_malformed_path_files_are_named(tmp_path: Path) -> None:
    world = tmp_path / "world_5.world"
    world.write_bytes(_sdf(np.array([[-0.075, 0.075]])))
    with pytest.raises(WorldError, match=r"world_5\.world: no path file path_5\.npy"):
        barn.read_barn(world)
    np.save(tmp_path / "path_5.npy", np.zeros((4, 3), dtype=np.int64))
    with pytest.raises(WorldError, match=r"path_5\.npy: expected \(P, 2\)"):
        barn.read_barn(world)


def test_the_shipped_suite_follows_the_challenge() -> None:
    suite = load_suite("barn")
    assert len(suite.scenarios) == 250 and len(suite.split("test")) == 42
    assert all(int(s.id.split("-")[1]) % 6 == 0 for s in suite.split("test"))
    assert suite.env_kwargs == {
        "robot": "jackal",
        "goal_tolerance_m": 1.0,
        "max_episode_steps": 1000,
    }
    sc = suite.scenario("barn-42")
    assert sc.world == "barn-42" and sc.world_hash == load_world("barn-42").meta.world_hash
    assert sc.start[:2] == (3.0, -2.25) and sc.goal == (13.0, -2.25)
    assert sc.shortest_m == pytest.approx(barn.shipped_source("barn-42").reference_length_m)


def test_suites_from_a_folder_of_world_files(tmp_path: Path) -> None:
    from corobot_env.cli import main

    folder = tmp_path / "mine" / "worlds"
    folder.mkdir(parents=True)
    _write_pair(folder.parent, "barn-6", 6).rename(folder / "world_6.world.gz")  # ../path_files
    _write_pair(folder, "barn-7", 7, gz=False)  # path in path_files/ beside it
    out = tmp_path / "s.json"
    assert main(["worlds", "suites", "--barn", str(folder), "--out", str(out)]) == 0
    suite = load_suite(out)
    assert [s.id for s in suite.scenarios] == ["world_6", "world_7"]
    assert [s.split for s in suite.scenarios] == ["test", "train"]
    assert suite.scenarios[1].world.endswith("world_7.world")
    assert suite.inflation_m == pytest.approx(0.3628)
    # `worlds check` proves each scenario on its own world, by connectivity (BARN's rule) ...
    assert main(["worlds", "check", str(out)]) == 0
    report = verify_suite(suite)
    assert report["all_proved"] and [r["world"] for r in report["scenarios"]] == [
        s.world for s in suite.scenarios
    ]
    # ... and names a scenario whose goal lies inside a cylinder of its world.
    world = load_world(suite.scenarios[1].world)
    occupied = np.argwhere(world.truth.occupied)
    cell = occupied[len(occupied) // 2]
    goal = tuple(float(v) for v in world.truth.origin_ne + (cell + 0.5) * world.resolution_m)
    blocked = dataclasses.replace(suite.scenarios[1], goal=goal)
    bad = dataclasses.replace(suite, scenarios=(suite.scenarios[0], blocked))
    report = verify_suite(bad)
    assert report["failed"] == ["world_7"]
    assert "not connected on the truth" in report["scenarios"][1]["reason"]


@pytest.mark.skipif(not SHARED.is_dir(), reason="the original BARN files are not on this machine")
def test_the_pack_matches_the_original_files() -> None:
    import hashlib

    pack = barn._pack().arrays
    for n in (0, 99, 249):
        path = SHARED / "worlds" / f"world_{n}.world.gz"
        k = int(np.flatnonzero(pack["index"] == n)[0])
        assert (
            hashlib.sha256(gzip.decompress(path.read_bytes())).hexdigest()
            == (pack["sdf_sha256"][k])
        )
        assert barn.read_barn(path).data_hash == barn.shipped_source(f"barn-{n}").data_hash


def test_bench_and_eval_run_barn_scenarios_on_their_own_worlds(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    import json

    from corobot_env.cli import main

    out = tmp_path / "b"
    args = ["bench", "--suite", "barn", "--policies", "apf", "--seeds", "1", "--split", "all"]
    args += ["--scenarios", "barn-1,barn-6", "--max-steps", "15", "--executor", "serial"]
    assert main([*args, "--no-plots", "--out", str(out)]) == 0
    params = json.loads((out / "params.json").read_text())
    assert params["env_kwargs"] == {
        "goal_tolerance_m": 1.0,
        "max_episode_steps": 15,
        "robot": "jackal",
    }
    rows = (out / "episodes.csv").read_text().splitlines()
    assert len(rows) == 3 and "BARN" in capsys.readouterr().out
    ev = tmp_path / "e"
    assert (
        main(
            [
                "eval",
                "--policy",
                "apf",
                "--suite",
                "barn",
                "--episodes",
                "1",
                "--max-steps",
                "10",
                "--out",
                str(ev),
            ]
        )
        == 0
    )
    assert json.loads((ev / "eval.json").read_text())["episodes"] == 1


def test_mirrored_world_files_are_new_worlds_under_the_same_rules(tmp_path: Path) -> None:
    from corobot_env.cli import main

    src = barn.shipped_source("barn-6")
    centres, radii, cells = barn.mirrored(src)
    path = barn.write_world_files(tmp_path, 606, centres, radii, cells)
    assert path == tmp_path / "worlds" / "world_606.world.gz"
    back = barn.read_barn(path)  # path file found in ../path_files/
    assert back.index == 606 and back.data_hash != src.data_hash
    assert back.reference_length_m == pytest.approx(src.reference_length_m, abs=1e-9)
    assert np.allclose(np.sort(back.centres_enu[:, 0]), np.sort(-4.5 - src.centres_enu[:, 0]))
    out = tmp_path / "m.json"
    assert main(["worlds", "suites", "--barn", str(tmp_path), "--out", str(out)]) == 0
    suite = load_suite(out)
    (sc,) = suite.scenarios
    assert sc.split == "test" and "Not reachable" not in out.read_text()
    assert sc.shortest_m == pytest.approx(src.reference_length_m)
