from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np
import pytest

from corobot_env.fusion.cloud import PointCloud
from corobot_env.worlds import World, WorldError, load_world
from corobot_env.worlds.crop import crop_cloud
from corobot_env.worlds.load import SMALL_TEST_BOX, cache_entry, load_cloud


def test_small_test_is_a_real_piece_of_the_campus(small_world: World) -> None:
    m = small_world.meta
    assert m.name == "small-test" and m.kind == "cloud"
    assert "freiburg-campus-corrected.log.gz cropped" in load_cloud("small-test").source
    assert small_world.truth.shape == (600, 600)
    assert 3_000 < small_world.truth.occupied.sum() < 20_000
    assert 0.5 < small_world.free.mean() < 0.95
    size = Path(__file__).parents[2] / "corobot_env/worlds/data/small-test.cloud.npz"
    assert size.stat().st_size < 600_000


def test_a_second_load_comes_from_the_cache(small_world: World) -> None:
    again = load_world("small-test")
    assert again is small_world  # one World per cache entry and process
    entry = cache_entry("small-test")
    assert entry.parent == Path(os.environ["COROBOT_CACHE_DIR"]) / "worlds"
    # the entry of this code version; others (older CODE_VERSIONs, other parameters) may lie
    # beside it in a cache folder that outlived a bump, and are never read
    again = World.load(entry)  # the entry on disk holds the same truth
    assert again.meta.world_hash == small_world.meta.world_hash
    assert np.array_equal(again.truth.occupied, small_world.truth.occupied)
    assert np.array_equal(again.clearance_sq, small_world.clearance_sq)


def test_an_older_code_versions_entry_is_another_file(monkeypatch: pytest.MonkeyPatch) -> None:
    from corobot_env.worlds import cache

    now = cache_entry("small-test")
    monkeypatch.setattr(cache, "CODE_VERSION", cache.CODE_VERSION - 1)
    old = cache_entry("small-test")
    assert old != now and old.parent == now.parent and old.name.startswith("small-test-")
    with pytest.raises(WorldError, match="BARN"):
        cache_entry("barn-0")


def test_a_cloud_path_and_a_saved_world_build_the_same_world(
    small_world: World, tmp_path: Path
) -> None:
    cloud_path = load_cloud("small-test").save(tmp_path / "mine.npz")
    mine = load_world(cloud_path, crop_ne=SMALL_TEST_BOX, beam_gap_fill=False)  # its defaults
    assert mine.meta.world_hash == small_world.meta.world_hash
    assert mine.meta.source == str(cloud_path)
    saved = small_world.save(tmp_path / "w.npz")
    assert load_world(saved).meta.world_hash == small_world.meta.world_hash


def test_parameters_change_the_world_and_its_key(small_world: World) -> None:
    coarse = load_world("small-test", resolution_m=0.1)
    assert coarse.truth.shape == (300, 300)
    assert coarse.meta.world_hash != small_world.meta.world_hash


def test_world_pickles_without_its_memo(small_world: World) -> None:
    small_world.traversable(0.36)
    clone = pickle.loads(pickle.dumps(small_world))
    assert clone._memo == {} and clone.meta == small_world.meta
    assert np.array_equal(clone.traversable(0.36), small_world.traversable(0.36))
    assert np.array_equal(clone.truth.distance_m, small_world.truth.distance_m)


def test_clearance_is_the_exact_distance_to_blocked_cells(small_world: World) -> None:
    blocked = small_world.truth.occupied | ~small_world.free
    i, j = 300, 300
    bi, bj = np.nonzero(blocked)
    exact_sq = int(np.min((bi - i) ** 2 + (bj - j) ** 2))
    assert int(small_world.clearance_sq[i, j]) == min(exact_sq, 65535)
    assert small_world.clearance_m([[0.0, 0.0]])[0] == pytest.approx(
        np.sqrt(small_world.clearance_sq[240, 240]) * 0.05
    )


def test_crop_keeps_only_returns_in_the_box() -> None:
    cloud = load_cloud("small-test")
    small = crop_cloud(cloud, (0.0, 5.0, 0.0, 5.0))
    p = small.points
    assert p.shape[0] > 0 and (p[:, 0] >= 0).all() and (p[:, 1] <= 5).all()
    assert small.scan_index.max() == small.n_scans - 1
    with pytest.raises(WorldError, match="no return"):
        crop_cloud(cloud, (500.0, 501.0, 500.0, 501.0))


@pytest.mark.parametrize("bad", ["no-such-world", "/no/such/file.npz"])
def test_unknown_worlds_raise_naming_the_shipped_ones(bad: str) -> None:
    with pytest.raises(WorldError, match="csail, fhw, fr079, fr101, freiburg-campus"):
        load_world(bad)


def test_an_npz_that_is_neither_cloud_nor_world_raises(tmp_path: Path) -> None:
    path = tmp_path / "junk.npz"
    np.savez(path, a=np.zeros(3))
    with pytest.raises(WorldError, match=r"neither a CLOUD\.npz nor a saved world"):
        load_world(path)


def test_a_corrupt_log_raises_a_world_error(tmp_path: Path) -> None:
    path = tmp_path / "broken.log"
    path.write_text("FLASER 3 1.0 nan\nthis is not carmen\n")
    with pytest.raises(WorldError, match=r"broken\.log"):
        load_world(path)


def test_a_truncated_cloud_raises_a_world_error(tmp_path: Path) -> None:
    good = load_cloud("small-test").save(tmp_path / "c.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(good.read_bytes()[:1000])
    with pytest.raises(WorldError):
        load_world(bad)


def test_cloud_roundtrip_type() -> None:
    assert isinstance(load_cloud("small-test"), PointCloud)


def test_the_prior_map_is_the_implicit_terrain_of_the_same_cloud(
    small_world: World, tmp_path: Path
) -> None:
    from corobot_env.terrain.terrain import ImplicitTerrain

    prior = small_world.prior()
    assert isinstance(prior, ImplicitTerrain)
    occ = np.argwhere(small_world.truth.occupied)[:50]
    ne = small_world.truth.origin_ne + (occ + 0.5) * small_world.resolution_m
    pts = np.column_stack([ne, np.zeros(len(ne))])
    # A planner's clearance is measured from the returns (within one 0.1 m cell), not from the
    # isosurface the isolevel puts 0.3 m outside them (which shapes only the mesh).
    assert np.all(prior.distance(pts) <= 0.071)
    assert prior.isolevel == 0.0 and prior.params.isolevel == 0.3
    again = load_world("small-test").prior()  # a new World object: from the disk cache
    assert np.allclose(again.distance(pts), prior.distance(pts))
    # A saved world rebuilds its prior from its source; once the source is gone, it cannot.
    cloud = load_cloud("small-test").save(tmp_path / "gone.npz")
    saved = load_world(cloud, crop_ne=SMALL_TEST_BOX).save(tmp_path / "w.npz")
    cloud.unlink()
    with pytest.raises(WorldError, match=r"gone\.npz"):
        load_world(saved).prior()
