"""Case 4 of the reliability issue: a damaged world-cache entry is rebuilt with a message."""

from __future__ import annotations

import weakref
from pathlib import Path

import gymnasium as gym
import pytest

import corobot_env  # noqa: F401  (registers the ids)
from corobot_env.worlds import cache, load


def _damage_bitflip(p: Path) -> None:
    data = bytearray(p.read_bytes())
    data[len(data) // 2] ^= 0xFF
    p.write_bytes(bytes(data))


def _damage_truncate(p: Path) -> None:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 3])


def _damage_replace(p: Path) -> None:
    p.write_text('{"not": "a world"}')
    cache.checksum_path(p).unlink()  # no checksum to catch it: the format check must


@pytest.mark.parametrize("damage", [_damage_bitflip, _damage_truncate, _damage_replace])
def test_case4_a_damaged_world_cache_entry_is_rebuilt(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, damage: object
) -> None:
    monkeypatch.setenv("COROBOT_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(load, "_LOADED", weakref.WeakValueDictionary())
    good = load.load_world("small-test")
    (entry,) = (tmp_path / "worlds").glob("small-test-*.npz")
    damage(entry)  # type: ignore[operator]
    monkeypatch.setattr(load, "_LOADED", weakref.WeakValueDictionary())
    with pytest.warns(cache.CacheWarning, match=r"small-test-.*\.npz is damaged .*rebuilding"):
        env = gym.make("Corobot-RHC-v0", world="small-test")
    again = env.unwrapped.world
    assert again.meta.world_hash == good.meta.world_hash  # the SHA-256 of the rebuilt truth
    env.close()
    monkeypatch.setattr(load, "_LOADED", weakref.WeakValueDictionary())
    load.load_world("small-test")  # sound again: no warning (pytest's filter would show one)


def test_entries_written_without_a_checksum_are_adopted(tmp_path: Path) -> None:
    entry = tmp_path / "e.txt"
    entry.write_text("old")
    got = cache.cached(entry, lambda: "new", lambda v, p: p.write_text(v), lambda p: p.read_text())
    assert got == "old" and cache.checksum_path(entry).read_text() == cache.file_sha256(entry)
