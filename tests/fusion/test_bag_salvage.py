"""Case 2 (reader side): the committed part of a ROS 2 bag that was cut or never closed."""

from __future__ import annotations

import warnings
from typing import Any

import pytest

from corobot_env.fusion import LogError, read_log


def _read(path: Any) -> tuple[Any, list[str]]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        log = read_log(path)
    return log, [str(w.message) for w in caught]


def test_case2_mcap_cut_at_99_percent_is_read_not_refused(bagkit: Any) -> None:
    bag = bagkit.make("mcap")
    full, _ = _read(bag)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(0.99 * len(data))])
    log, notes = _read(bag)
    assert log.streams() == full.streams()  # the cut fell in the summary: nothing lost
    assert any("not closed" in n and "bytes (an incomplete record) are lost" in n for n in notes)
    assert log.skipped["truncated"] == 1


def test_case2_sqlite3_bag_never_closed_is_read_up_to_its_last_commit(bagkit: Any) -> None:
    bag = bagkit.make("ros2")
    full, _ = _read(bag)
    (bag / "metadata.yaml").unlink()  # what a killed recorder leaves
    log, notes = _read(bag)
    assert log.streams() == full.streams()
    assert any("was not closed (no metadata.yaml)" in n for n in notes)


def test_an_mcap_cut_before_any_channel_is_a_clear_log_error(bagkit: Any) -> None:
    bag = bagkit.make("mcap")
    mcap = next(bag.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[:40])
    (bag / "metadata.yaml").unlink()
    with pytest.raises(LogError, match="cut before any complete channel record"):
        _read(bag)
