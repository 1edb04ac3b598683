"""The CARMEN reader learns a log's quirks from its data: no-return code, clock, beam geometry.

Fixtures are written here (no file names, no per-file constants): a reader that passes them
treats a log from any lab the same way.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from corobot_env.fusion import LogError, read_log
from corobot_env.fusion.readers._no_return import detect_no_return, reading_fates
from corobot_env.fusion.readers.carmen import flaser_geometry, read_carmen

RNG = np.random.default_rng(7)


def _flaser(ranges: np.ndarray, x: float, ts: str = "0") -> str:
    r = " ".join(f"{v:.2f}" for v in ranges)
    return f"FLASER {len(ranges)} {r} {x} 0 0 {x} 0 0 {ts} host {ts}\n"


def _room(n_scans: int, n_beams: int, code: float, open_frac: float = 0.2) -> np.ndarray:
    """Scans of a room (returns 1–20 m) with an open side reading ``code``."""
    r = RNG.uniform(1.0, 20.0, size=(n_scans, n_beams))
    r[:, : int(open_frac * n_beams)] = code
    return r


def _write(tmp_path: Path, lines: list[str], name: str = "q.log") -> Path:
    p = tmp_path / name
    p.write_text("".join(lines))
    return p


def _read(path: Path, **kw: float) -> object:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return read_carmen(path, **kw)


@pytest.mark.parametrize("code", [32.77, 50.0, 51.15, 81.91])
def test_no_return_code_is_learnt_from_the_readings_not_a_param(
    tmp_path: Path, code: float
) -> None:
    r = _room(40, 180, code)
    # a PARAM naming a wrong maximum (a hint only)
    lines = ["PARAM robot_front_laser_max 80.99 0 host 0\n"]
    lines += [_flaser(row, i, str(100.0 + i)) for i, row in enumerate(r)]
    log = _read(_write(tmp_path, lines))
    assert log.scans is not None
    readings = log.metadata["readings"]
    assert readings["no_return_source"] == "data" and readings["no_return_code_m"] == code
    assert not np.any(log.scans.valid[:, :36])  # the code is never a return
    assert np.all(log.scans.valid[:, 36:])  # every room reading is
    assert readings["counts"]["no_return"] == 40 * 36
    assert readings["lines"][0].startswith(f"1,440 readings at {code:g} m")


def test_jittered_code_and_a_second_code_below_it_are_both_no_return() -> None:
    r = _room(60, 100, 51.15)
    r[::2, :20] = 51.14  # a corrected log jitters the code
    r[:, 20:25] = 50.0  # a second code, never the scan's maximum
    r[0, 30] = 49.2  # a real far return stays a return
    code = detect_no_return(r)
    valid, counts, _ = reading_fates(r, 0.0, code.threshold_m, code)
    assert code.source == "data" and 50.0 in code.codes_m
    assert not valid[:, :25].any() and valid[0, 30]
    assert counts["no_return"] == 60 * 25


def test_override_and_hint(tmp_path: Path) -> None:
    r = RNG.uniform(1.0, 20.0, size=(10, 50))  # no code in the data
    assert detect_no_return(r).source == "none"
    assert detect_no_return(r, hint_m=15.0).threshold_m == 15.0
    over = detect_no_return(_room(10, 50, 81.91), override_m=12.0)
    assert over.source == "option" and over.threshold_m == 12.0
    p = _write(tmp_path, [_flaser(row, i, str(1.0 + i)) for i, row in enumerate(r)])
    log = read_log(p, max_range_m=10.0)
    assert log.scans is not None and log.scans.range_max == 10.0
    assert not np.any(log.scans.valid & (log.scans.ranges >= 10.0))


def test_coarse_clock_is_line_order_and_drops_no_scan(tmp_path: Path) -> None:
    r = _room(50, 361, 81.91)
    # six significant digits: 50 scans, 2 distinct stamps
    stamps = ["1.13486e+09"] * 40 + ["1.13487e+09"] * 10
    lines = [_flaser(row, 0.1 * i, s) for i, (row, s) in enumerate(zip(r, stamps, strict=True))]
    with pytest.warns(UserWarning, match="no usable clock"):
        log = read_carmen(_write(tmp_path, lines))
    assert log.scans is not None and len(log.scans) == 50
    assert log.stamps_synthetic and np.all(np.diff(log.scans.t_ns) > 0)
    assert log.metadata["clock_problem"].startswith("50 scans share 2 distinct")
    assert [i.location for i in log.issues] == ["clock"]
    assert "unsorted_stamp" not in log.skipped


def test_all_stamps_equal_keeps_every_scan(tmp_path: Path) -> None:
    r = _room(20, 180, 50.0)
    lines = [_flaser(row, 0.1 * i, "1234.5") for i, row in enumerate(r)]
    log = _read(_write(tmp_path, lines))
    assert log.scans is not None and len(log.scans) == 20 and log.stamps_synthetic


@pytest.mark.parametrize(
    ("n", "first_deg", "last_deg"),
    [
        (180, -90.0, 89.0),
        (181, -90.0, 90.0),
        (360, -90.0, 89.5),
        (361, -90.0, 90.0),
        (401, -50.0, 50.0),
    ],
)
def test_carmen_beam_geometry(n: int, first_deg: float, last_deg: float, tmp_path: Path) -> None:
    start, inc = flaser_geometry(n)
    assert math.degrees(start) == pytest.approx(first_deg)
    assert math.degrees(start + (n - 1) * inc) == pytest.approx(last_deg)
    log = _read(_write(tmp_path, [_flaser(np.full(n, 3.0), 0.0, "1.0")]))
    assert log.scans is not None
    np.testing.assert_allclose(np.degrees(log.scans.beam_angles[[0, -1]]), [first_deg, last_deg])


def test_other_beam_counts_use_the_logs_resolution(tmp_path: Path) -> None:
    lines = ["PARAM laser_front_laser_resolution 0.25 0 host 0\n", _flaser(np.full(5, 3.0), 0)]
    log = _read(_write(tmp_path, lines))
    assert log.scans is not None
    np.testing.assert_allclose(np.degrees(log.scans.beam_angles), [-0.5, -0.25, 0, 0.25, 0.5])


def test_one_scan_log_finds_its_code_from_the_beams(tmp_path: Path) -> None:
    row = _room(1, 180, 81.91)[0]
    log = _read(_write(tmp_path, [_flaser(row, 0.0, "5.0")]))
    assert log.scans is not None and len(log.scans) == 1
    assert log.metadata["readings"]["no_return_source"] == "data"
    assert log.scans.valid[0].sum() == 180 - 36


def test_every_reading_at_the_maximum_leaves_no_return(tmp_path: Path) -> None:
    lines = [_flaser(np.full(90, 81.91), 0.1 * i, str(1.0 + i)) for i in range(30)]
    log = _read(_write(tmp_path, lines))
    assert log.scans is not None and not log.scans.valid.any()
    assert log.metadata["readings"]["lines"] == [
        "2,700 readings at 81.91 m (≥ 81.746 m) treated as no return"
    ]


def test_log_without_laser_reads_odometry_only(tmp_path: Path) -> None:
    lines = [f"ODOM {0.1 * i} 0 0 0.2 0 0 {1.0 + i} host {1.0 + i}\n" for i in range(10)]
    log = _read(_write(tmp_path, lines))
    assert log.scans is None and log.odometry is not None and len(log.odometry) == 10
    with pytest.raises(LogError, match="no usable FLASER"):
        _read(_write(tmp_path, ["PARAM robot_front_laser_max 50 0 host 0\n"], "p.log"))
