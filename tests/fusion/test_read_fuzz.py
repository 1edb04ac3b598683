"""Fuzz every reader: random bytes, mutated real lines, truncated files → only LogError escapes.

Whatever a reader returns must still keep the SensorLog contract (sorted int64 stamps, valid
beams inside their limits, fixes on the globe).
"""

from __future__ import annotations

import gzip
import itertools
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from corobot_env.data import shipped_log_path
from corobot_env.fusion import LogError, SensorLog, read_log
from corobot_env.fusion.readers.bounds import BOUNDS
from corobot_env.fusion.readers.csv_log import write_csv_log

#: The per-reader fuzz tests: at least 500 cases each in CI, more under a longer profile
#: (``HYPOTHESIS_PROFILE=fuzz-long``, ``scripts/fuzz_readers.py``: 10,000 per reader).
PER_READER = settings(max_examples=max(500, settings().max_examples), deadline=None)

TOKENS = [
    b"nan",
    b"inf",
    b"-",
    b",",
    b"\n",
    b"*",
    b"$",
    b" ",
    b"#",
    b"1e999",
    b"\x00",
    b"\xff",
    b".",
]


def _seed_lines(name: str, start: int, stop: int) -> bytes:
    path = shipped_log_path(name)
    opener: Any = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rb") as fh:
        return b"".join(itertools.islice(fh, start, stop))


CARMEN_SEED = _seed_lines("freiburg-campus", 244, 262)  # PARAM, ODOM, FLASER, NEFF lines
NMEA_SEED = _seed_lines("bu353s4", 0, 40)


@st.composite
def mutated(draw: st.DrawFn, seed: bytes) -> bytes:
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, 8))):
        if not data:
            break
        i = draw(st.integers(0, len(data) - 1))
        op = draw(st.sampled_from(["flip", "insert", "delete", "truncate", "repeat"]))
        if op == "flip":
            data[i] = draw(st.integers(0, 255))
        elif op == "insert":
            data[i:i] = draw(st.sampled_from(TOKENS) | st.binary(min_size=1, max_size=6))
        elif op == "delete":
            del data[i : i + draw(st.integers(1, 40))]
        elif op == "truncate":
            del data[i:]
        else:
            data[i:i] = data[max(0, i - 80) : i]
    return bytes(data)


def check_contract(log: SensorLog) -> None:
    for name in ("gps", "attitude", "scans", "poses", "odometry"):
        stream = getattr(log, name)
        if stream is not None:
            assert stream.t_ns.dtype == np.int64 and len(stream) > 0
            assert np.all(np.diff(stream.t_ns) > 0), name
    if log.gps is not None:
        g = log.gps
        assert np.all(np.isfinite(g.lat_deg)) and np.all(np.abs(g.lat_deg) <= 90)
        assert np.all(np.isfinite(g.lon_deg)) and np.all(np.abs(g.lon_deg) <= 180)
        assert np.all(np.isfinite(g.alt_m))
    if log.scans is not None:
        s = log.scans
        r = s.ranges[s.valid]
        assert np.all(np.isfinite(r)) and np.all(r >= s.range_min) and np.all(r < s.range_max)
        assert np.all(s.ranges[~s.valid] == s.range_max)
    if log.attitude is not None:
        assert np.all(np.isfinite(log.attitude.rpy))
    check_bounds(log)


def check_bounds(log: SensorLog) -> None:
    """Every value the readers return is inside the physical bounds (nothing absurd leaks)."""
    lo, hi = BOUNDS["alt_m"]
    if log.gps is not None:
        assert np.all((log.gps.alt_m >= lo) & (log.gps.alt_m <= hi))
    lo, hi = BOUNDS["speed_mps"]
    if log.odometry is not None:
        assert np.all((log.odometry.v >= lo) & (log.odometry.v <= hi))
        assert np.all(np.abs(log.odometry.xy) <= BOUNDS["position_m"][1])
    if log.scans is not None:
        assert log.scans.range_max <= BOUNDS["range_m"][1]
    for name in ("gps", "attitude", "scans", "poses", "odometry"):
        stream = getattr(log, name)
        if stream is not None:
            assert stream.t_ns.min() >= 0


def read_or_log_error(path: Path, **options: Any) -> SensorLog | None:
    """Read; a LogError is fine (returns None); any other exception fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            log = read_log(path, **options)
        except LogError:
            return None
    check_contract(log)
    return log


@pytest.fixture(scope="module")
def work(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


# ---------------------------------------------------------------- CARMEN


@given(data=st.binary(max_size=3000))
def test_carmen_random_bytes(work: Path, data: bytes) -> None:
    (work / "r.log").write_bytes(data)
    read_or_log_error(work / "r.log", format="carmen")


@PER_READER
@given(data=mutated(CARMEN_SEED))
def test_carmen_mutated_real_lines(work: Path, data: bytes) -> None:
    (work / "m.log").write_bytes(data)
    read_or_log_error(work / "m.log", format="carmen")


@given(cut=st.floats(0.0, 1.0), flip=st.integers(-1, 255))
def test_carmen_truncated_or_corrupt_gzip(work: Path, cut: float, flip: int) -> None:
    data = bytearray(gzip.compress(CARMEN_SEED))
    if flip >= 0:
        data[len(data) // 2] ^= flip
    (work / "t.log.gz").write_bytes(bytes(data[: int(cut * len(data))]))
    read_or_log_error(work / "t.log.gz")


# ---------------------------------------------------------------- NMEA


@given(data=st.binary(max_size=3000))
def test_nmea_random_bytes(work: Path, data: bytes) -> None:
    (work / "r.nmea").write_bytes(data)
    read_or_log_error(work / "r.nmea", format="nmea")


@PER_READER
@given(data=mutated(NMEA_SEED), checksum=st.booleans())
def test_nmea_mutated_real_lines(work: Path, data: bytes, checksum: bool) -> None:
    (work / "m.nmea").write_bytes(data)
    read_or_log_error(work / "m.nmea", format="nmea", require_checksum=checksum)


@given(cut=st.floats(0.0, 1.0))
def test_nmea_truncated_gzip_detected_by_content(work: Path, cut: float) -> None:
    data = gzip.compress(NMEA_SEED)
    (work / "t.log.gz").write_bytes(data[: int(cut * len(data))])
    read_or_log_error(work / "t.log.gz")


# ---------------------------------------------------------------- thesis CSV


@pytest.fixture(scope="module")
def csv_seed(work: Path) -> dict[str, bytes]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = read_log("husky-test1")
    assert log.gps is not None and log.attitude is not None
    small = SensorLog(
        "seed",
        "test",
        gps=type(log.gps)(*(getattr(log.gps, f)[:15] for f in log.gps.__dataclass_fields__)),
        attitude=type(log.attitude)(
            *(getattr(log.attitude, f)[:15] for f in ("t_ns", "rpy", "rate_frd"))
        ),
    )
    written = write_csv_log(work / "seed", small)
    out = {k: p.read_bytes() for k, p in written.items()}
    lidar = "# beams: angle_min_deg=-90 angle_increment_deg=45 range_min_m=0.1 range_max_m=30\n"
    lidar += "t_ms,r1,r2,r3,r4,r5\n" + "".join(f"{i * 25},1,2,{i},nan,40\n" for i in range(8))
    out["lidar"] = lidar.encode()
    return out


@PER_READER
@given(data=st.data())
def test_csv_mutated_files(work: Path, csv_seed: dict[str, bytes], data: st.DataObject) -> None:
    folder = work / "csv"
    folder.mkdir(exist_ok=True)
    for stream, seed in csv_seed.items():
        (folder / f"{stream}.csv").write_bytes(data.draw(mutated(seed) | st.just(seed)))
    read_or_log_error(folder)


@given(data=st.binary(max_size=2000), stream=st.sampled_from(["gps", "ins", "lidar", "odom"]))
def test_csv_random_bytes(work: Path, data: bytes, stream: str) -> None:
    folder = work / f"csvr_{stream}"
    folder.mkdir(exist_ok=True)
    (folder / f"{stream}.csv").write_bytes(data)
    read_or_log_error(folder, format="csv")


# ---------------------------------------------------------------- bags


@pytest.fixture(scope="module")
def bag_seeds(work: Path, bag_tools: Any) -> dict[str, bytes]:
    write_bag, BagSpec = bag_tools
    spec = BagSpec(n_gps=4, n_imu=6, n_scan=2, n_odom=4, extra_gps_topic=False)
    ros1 = write_bag(work / "seed.bag", "ros1", spec).read_bytes()
    mcap_dir = write_bag(work / "seedmcap", "mcap", BagSpec(n_gps=4, n_imu=6, n_scan=2, n_odom=4))
    return {"ros1": ros1, "mcap": next(mcap_dir.glob("*.mcap")).read_bytes()}


@PER_READER
@given(data=st.data(), kind=st.sampled_from(["ros1", "mcap"]))
def test_bags_mutated_or_truncated(
    work: Path, bag_seeds: dict[str, bytes], data: st.DataObject, kind: str
) -> None:
    seed = bag_seeds[kind]
    blob = bytearray(seed)
    for _ in range(data.draw(st.integers(0, 6))):
        i = data.draw(st.integers(0, len(blob) - 1))
        blob[i] = data.draw(st.integers(0, 255))
    blob = blob[: data.draw(st.integers(0, len(blob)))]
    path = work / ("f.bag" if kind == "ros1" else "f.mcap")
    path.write_bytes(bytes(blob))
    read_or_log_error(path, format="rosbag")


@given(data=st.binary(max_size=2000), suffix=st.sampled_from([".bag", ".db3", ".mcap", ".log", ""]))
def test_any_reader_on_random_bytes(work: Path, data: bytes, suffix: str) -> None:
    path = work / f"any{suffix}"
    path.write_bytes(data)
    read_or_log_error(path)
