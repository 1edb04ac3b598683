"""Case 7 of the reliability issue: reader edge cases (huge times, counts, cut lines)."""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Any

from corobot_env.fusion import read_log


def test_case7_readers_csv_time_1e308_is_a_bad_row(tmp_path: Path) -> None:
    (tmp_path / "gps.csv").write_text(
        "t_s,lat_deg,lon_deg,alt_m,std_m\n1.0,48,7.8,10,2\n1e308,48,7.8,10,2\n2.0,48,7.8,10,2\n"
    )
    log = read_log(tmp_path, format="csv")
    assert log.gps is not None and len(log.gps) == 2
    assert any("int64 ns range" in i.problem for i in log.issues)


def test_case7_readers_half_cut_last_line_is_dropped(tmp_path: Path) -> None:
    (tmp_path / "gps.csv").write_text(
        "t_s,lat_deg,lon_deg,alt_m,std_m\n1.0,48,7.8,10,5.5\n2.0,48,7.8,10,5.5\n3.0,48,7.8,10,5"
    )
    log = read_log(tmp_path, format="csv")
    assert log.gps is not None and log.gps.std_m.tolist() == [5.5, 5.5]
    assert log.skipped["truncated"] == 1


def test_case7_readers_ros2_metadata_message_count_not_an_integer(bagkit: Any) -> None:
    bag = bagkit.make("ros2")
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    assert "message_count:" in text
    meta.write_text(re.sub(r"message_count: \d+", "message_count: lots", text, count=3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = read_log(bag)
    assert log.gps is not None and len(log.gps) > 0
