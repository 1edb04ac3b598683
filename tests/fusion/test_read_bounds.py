"""Case 3 of the reliability issue: absurd values never reach fusion (physical bounds)."""

from __future__ import annotations

import functools
import operator
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from corobot_env.cli import main
from corobot_env.data import shipped_log_path
from corobot_env.fusion import LogError, read_log
from corobot_env.fusion.readers.bounds import BOUNDS, enforce_bounds
from corobot_env.fusion.readers.csv_log import write_csv_log
from corobot_env.fusion.types import GpsFixes, SensorLog


def _nmea(body: str) -> str:
    check = functools.reduce(operator.xor, body.encode(), 0)
    return f"${body}*{check:02X}\n"


def _nmea_with_altitude(tmp_path: Path, alt: str) -> Path:
    lines = shipped_log_path("bu353s4").read_text().splitlines(keepends=True)[:300]
    k = next(i for i, line in enumerate(lines) if line.startswith("$GPGGA") and i > 100)
    fields = lines[k].strip()[1:].split("*")[0].split(",")
    fields[9] = alt
    lines[k] = _nmea(",".join(fields))
    path = tmp_path / "alt.nmea"
    path.write_text("".join(lines))
    return path


def test_case3_absurd_values_poison_fusion_nmea_altitude(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _nmea_with_altitude(tmp_path, "1e300")
    log = read_log(path)
    assert log.skipped["out_of_bounds"] == 1
    assert any("altitude outside physical bounds" in i.problem for i in log.issues)
    assert log.gps is not None and np.all(np.abs(log.gps.alt_m) < 1000)
    code = main(["fuse", str(path), "--out", str(tmp_path / "c.npz")])
    out = capsys.readouterr().out
    assert code == 0
    path_m = float(re.search(r"path\s+(\S+) m", out).group(1))  # type: ignore[union-attr]
    assert np.isfinite(path_m) and path_m < 10_000


def test_case3_absurd_values_poison_fusion_csv_altitude(tmp_path: Path) -> None:
    t = np.arange(5, dtype=np.int64) * 10**9
    alt = np.array([10.0, 11.0, 1e308, 12.0, 13.0])
    gps = GpsFixes(t, np.full(5, 48.0), np.full(5, 7.8), alt, np.full(5, 2.0))
    write_csv_log(tmp_path / "run", SensorLog("x", "csv", gps=gps))
    log = read_log(tmp_path / "run")
    assert log.skipped["out_of_bounds"] == 1
    assert log.gps is not None and log.gps.alt_m.tolist() == [10.0, 11.0, 12.0, 13.0]


def test_case3_absurd_values_poison_fusion_navsatfix_altitude(bagkit: Any) -> None:
    bag = bagkit.make("ros2", bagkit.Spec(huge_altitude_index=5))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = read_log(bag)
    assert log.skipped["out_of_bounds"] == 1
    assert log.gps is not None and np.all(log.gps.alt_m < 1000)


def test_bounds_cover_speed_range_time_and_keep_good_records() -> None:
    from corobot_env.fusion.types import LaserScans, Odometry

    t = np.arange(4, dtype=np.int64) * 10**8
    odo = Odometry(t, np.zeros((4, 2)), np.zeros(4), np.array([0.3, 500.0, 0.2, 0.1]), np.zeros(4))
    ranges = np.full((4, 3), 5.0)
    ranges[2, 1] = 1e9
    scans = LaserScans(t, ranges, np.ones((4, 3), bool), np.zeros(3), 0.1, 30.0)
    gps_t = np.array([0, 10**9, 2**62], dtype=np.int64)
    gps = GpsFixes(gps_t, np.full(3, 48.0), np.full(3, 7.8), np.zeros(3), np.full(3, np.nan))
    log = enforce_bounds(SensorLog("x", "t", odometry=odo, scans=scans, gps=gps))
    assert log.odometry is not None and log.odometry.v.tolist() == [0.3, 0.2, 0.1]
    assert log.scans is not None and len(log.scans) == 3
    assert log.gps is not None and len(log.gps) == 2
    assert log.skipped["out_of_bounds"] == 3
    with pytest.raises(LogError, match="record 1"):
        enforce_bounds(SensorLog("x", "t", odometry=odo), strict=True)
    assert set(BOUNDS) >= {"alt_m", "speed_mps", "range_m"}
