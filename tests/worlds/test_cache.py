from __future__ import annotations

import multiprocessing as mp
import os
import time
from pathlib import Path

import pytest

from corobot_env.worlds import cache


def _build_once(entry: str, log: str) -> str:
    def build() -> str:
        with open(log, "a") as f:
            f.write(f"{os.getpid()}\n")
        time.sleep(0.5)  # hold the lock long enough for the other process to wait on it
        return f"built by {os.getpid()}"

    return cache.cached(Path(entry), build, lambda v, p: p.write_text(v), lambda p: p.read_text())


def _load_small(cache_dir: str) -> str:
    os.environ["COROBOT_CACHE_DIR"] = cache_dir
    from corobot_env.worlds import load_world

    return str(load_world("small-test").meta.world_hash)


def test_two_processes_build_an_entry_once(tmp_path: Path) -> None:
    entry, log = str(tmp_path / "e" / "thing.txt"), str(tmp_path / "builds.log")
    ctx = mp.get_context("spawn")
    with ctx.Pool(2) as pool:
        results = pool.starmap(_build_once, [(entry, log), (entry, log)])
    assert len(Path(log).read_text().split()) == 1
    assert results[0] == results[1] == Path(entry).read_text()
    names = sorted(p.name for p in Path(entry).parent.iterdir())
    assert names == ["thing.txt", "thing.txt.lock", "thing.txt.sha256"]


@pytest.mark.slow
def test_two_processes_load_the_same_world_into_one_entry(tmp_path: Path) -> None:
    ctx = mp.get_context("spawn")
    with ctx.Pool(2) as pool:
        hashes = pool.map(_load_small, [str(tmp_path)] * 2)
    assert hashes[0] == hashes[1]
    worlds = sorted(p.name for p in (tmp_path / "worlds").iterdir())
    assert len([w for w in worlds if w.endswith(".npz")]) == 1
    assert not [w for w in worlds if w.endswith(".tmp")]


def test_atomic_write_leaves_nothing_on_failure(tmp_path: Path) -> None:
    target = tmp_path / "x.bin"

    def bad(p: Path) -> None:
        p.write_bytes(b"half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        cache.atomic_write(target, bad)
    assert list(tmp_path.iterdir()) == []


def test_cache_dir_follows_the_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COROBOT_CACHE_DIR", str(tmp_path / "c"))
    assert cache.cache_dir() == tmp_path / "c" and (tmp_path / "c").is_dir()


def test_cache_key_changes_with_data_params_and_code(monkeypatch: pytest.MonkeyPatch) -> None:
    k = cache.cache_key("abc", {"resolution_m": 0.05})
    assert k == cache.cache_key("abc", {"resolution_m": 0.05})
    assert k != cache.cache_key("abd", {"resolution_m": 0.05})
    assert k != cache.cache_key("abc", {"resolution_m": 0.1})
    monkeypatch.setattr(cache, "CODE_VERSION", cache.CODE_VERSION + 1)
    assert k != cache.cache_key("abc", {"resolution_m": 0.05})
