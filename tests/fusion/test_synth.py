from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from corobot_env.fusion import LogError, fuse, read_log, register
from corobot_env.fusion.anchor import FREIBURG_ANCHOR, Anchor, with_synthetic_stamps
from corobot_env.fusion.noise import GpsNoise, InsNoise
from corobot_env.fusion.pipeline import fuse_report
from corobot_env.fusion.rig import SensorRig
from corobot_env.fusion.synth import (
    SynthNoise,
    gauss_markov,
    head,
    sample_times,
    synthesise,
    write_synthetic,
)
from corobot_env.fusion.types import LaserScans, PlanarPoses, SensorLog

S = 1_000_000_000
ANCHOR = Anchor(42.0, -71.0, 30.0)
RIG = SensorRig(
    name="odd",
    r_S_B_m=(0.3, 0.1, -0.4),
    r_GA_S_m=(0.0, -0.1, -0.3),
    rpy_S_INS_deg=(90.0, 0.0, 90.0),
    yaw_offset_deg=-90.0,
    declination_deg=-14.8,
)


def _circle_log(n: int = 601, dt_s: float = 0.1) -> SensorLog:
    """Poses on a 10 m circle (counter-clockwise in the map frame), densely sampled."""
    t = np.arange(n, dtype=np.int64) * int(dt_s * S)
    a = np.linspace(0.0, 1.5 * math.pi, n)
    xy = np.column_stack([10 * np.sin(a), 10 * (1 - np.cos(a))])
    theta = a  # heading along the circle
    ranges = np.full((n, 3), 5.0)
    scans = LaserScans(t, ranges, np.ones((n, 3), bool), np.radians([-90.0, 0.0, 90.0]), 0.1, 30)
    return SensorLog("circle.log", "carmen", scans=scans, poses=PlanarPoses(t, xy, theta))


def test_noise_free_chain_reproduces_the_poses_through_a_rotated_rig(tmp_path: Path) -> None:
    log = _circle_log()
    truth = fuse(log, anchor=ANCHOR)
    syn = synthesise(log, anchor=ANCHOR, rig=RIG, noise=SynthNoise.none(), gps_rate_hz=10.0)
    stem = write_synthetic(syn, tmp_path / "circle")
    back = read_log(str(stem))
    traj = fuse(back, RIG, altitude="gps")
    np.testing.assert_allclose(traj.ned, truth.ned, atol=1e-3)
    np.testing.assert_allclose(np.cos(traj.rpy - truth.rpy), 1.0, atol=1e-9)
    assert traj.origin_lla[:2] == pytest.approx(ANCHOR.origin_lla[:2], abs=1e-9)
    # the rig matters: fused with the thesis rig, the heading is off by the INS mount
    wrong = fuse(back, altitude="gps")
    assert np.abs(np.cos(wrong.rpy[:, 2] - truth.rpy[:, 2]) - 1).max() > 0.5


def test_files_and_metadata_say_synthetic(tmp_path: Path) -> None:
    syn = synthesise(_circle_log(), anchor=ANCHOR, seed=3)
    stem = write_synthetic(syn, tmp_path / "run")
    assert stem.name == "run.synthetic"
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [f"run.synthetic_{s}.csv" for s in ("gps", "ins", "lidar")]
    assert write_synthetic(syn, tmp_path / "x.synthetic").name == "x.synthetic"
    back = read_log(str(stem))
    labels = back.metadata["synthetic"]
    assert any(s.startswith("gps: synthesised at 1 Hz") and "seed 3" in s for s in labels)
    assert any(s.startswith("ins: synthesised at 50 Hz") for s in labels)
    assert any(s.startswith("noise: GPS N/E Gauss-Markov sigma 1 m") for s in labels)
    cloud = register(back, fuse(back))
    assert set(labels) <= set(cloud.synthetic)
    assert cloud.n_points == 3 * len(back.scans or ())


def test_rates_seed_and_noise_levels() -> None:
    log = _circle_log(n=3001)  # 300 s
    a = synthesise(log, anchor=ANCHOR, seed=1)
    b = synthesise(log, anchor=ANCHOR, seed=1)
    c = synthesise(log, anchor=ANCHOR, seed=2, gps_rate_hz=2.0, ins_rate_hz=25.0)
    assert a.gps is not None and b.gps is not None and c.gps is not None
    np.testing.assert_array_equal(a.gps.lat_deg, b.gps.lat_deg)
    assert not np.array_equal(a.gps.lat_deg, c.gps.lat_deg[::2])
    assert len(a.gps) == 301 and len(c.gps) == 601
    assert a.attitude is not None and c.attitude is not None
    assert len(a.attitude) == 15001 and len(c.attitude) == 7501
    clean = synthesise(log, anchor=ANCHOR, noise=SynthNoise.none())
    assert clean.attitude is not None and clean.gps is not None
    yaw_err = np.degrees(np.angle(np.exp(1j * (a.attitude.rpy[:, 2] - clean.attitude.rpy[:, 2]))))
    assert np.std(yaw_err) == pytest.approx(0.5, rel=0.05)
    assert np.std(np.degrees(a.attitude.rpy[:, 0])) == pytest.approx(0.25, rel=0.05)
    dn = (a.gps.lat_deg - clean.gps.lat_deg) * 111_000.0
    assert 0.3 < np.std(dn) < 2.5  # Gauss-Markov over ~10 correlation times
    np.testing.assert_allclose(a.gps.std_m, math.hypot(1.0, 0.3))


def test_gauss_markov_is_stationary_with_the_stated_sigma() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(20_000) * S
    x = gauss_markov(t, 2.0, 10.0, rng)
    assert np.std(x) == pytest.approx(2.0, rel=0.1)
    lag = 10
    rho = np.corrcoef(x[:-lag], x[lag:])[0, 1]
    assert rho == pytest.approx(math.exp(-1.0), abs=0.05)


def test_sample_times_cover_the_span() -> None:
    np.testing.assert_array_equal(sample_times(0, 2_500_000_000, 1.0), [0, S, 2 * S, 2_500_000_000])
    np.testing.assert_array_equal(sample_times(0, 2 * S, 1.0), [0, S, 2 * S])
    with pytest.raises(LogError, match="sample rate"):
        sample_times(0, S, 0.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"anchor": None}, "needs an anchor"),
        ({"anchor": ANCHOR, "gps_rate_hz": -1.0}, "sample rate"),
        ({"anchor": ANCHOR, "max_poses": 1}, "max_poses"),
    ],
)
def test_bad_parameters_raise(kwargs: dict, message: str) -> None:
    with pytest.raises(LogError, match=message):
        synthesise(_circle_log(), **kwargs)


def test_bad_noise_and_poseless_logs_raise() -> None:
    with pytest.raises(LogError, match=r"GpsNoise\.white_sigma_m must be a finite number ≥ 0"):
        SynthNoise(gps=GpsNoise(white_sigma_m=-1.0))
    with pytest.raises(LogError, match="markov_tau_s"):
        SynthNoise(gps=GpsNoise(markov_tau_s=0.0))
    with pytest.raises(LogError, match=r"SynthNoise\.gps_vertical_m"):
        SynthNoise(gps_vertical_m=float("nan"))
    with pytest.raises(LogError, match="gps must be a GpsNoise"):
        SynthNoise(gps=1.0)  # type: ignore[arg-type]
    with pytest.raises(LogError, match="noise scale"):
        SynthNoise().scaled(float("nan"))
    scans_only = SensorLog("x", "csv", scans=_circle_log().scans)
    with pytest.raises(LogError, match="at least 2 planar poses"):
        synthesise(scans_only, anchor=ANCHOR)


@pytest.fixture(scope="module")
def freiburg() -> SensorLog:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_log("freiburg-campus")


def test_real_scans_through_the_thesis_chain(freiburg: SensorLog, tmp_path: Path) -> None:
    """Freiburg poses → 1 Hz GPS + 50 Hz INS CSV → fuse → register ≈ the direct registration."""
    sub = head(with_synthetic_stamps(freiburg), 150)
    ref = register(sub, fuse(sub, anchor=FREIBURG_ANCHOR))
    syn = synthesise(freiburg, anchor=FREIBURG_ANCHOR, noise=SynthNoise.none(), max_poses=150)
    back = read_log(str(write_synthetic(syn, tmp_path / "campus")))
    fused = fuse_report(back, altitude="flat")
    cloud = register(back, fused.trajectory)
    assert fused.heading_source == "ins" and fused.time_base == "scans"
    assert cloud.n_points == ref.n_points
    d = np.linalg.norm(cloud.points - ref.points, axis=1)
    # only resampling the poses at 1 Hz / 50 Hz and re-interpolating separates them
    assert np.median(d) < 0.02 and np.percentile(d, 90) < 0.1
    noisy = register(
        back,
        fuse(
            read_log(
                str(
                    write_synthetic(
                        synthesise(freiburg, anchor=FREIBURG_ANCHOR, max_poses=150),
                        tmp_path / "noisy",
                    )
                )
            )
        ),
    )
    noisy_m = float(np.median(np.linalg.norm(noisy.points - ref.points, axis=1)))
    # Printed for docs/fusion.md (``pytest tests/fusion/test_synth.py -s -k thesis_chain``).
    print(
        f"synth chain: median offset {np.median(d) * 1e3:.1f} mm noise-free, {noisy_m:.2f} m noisy"
    )
    assert noisy_m > 0.3


def test_synth_noise_holds_the_shared_noise_classes() -> None:
    assert isinstance(SynthNoise().gps, GpsNoise) and isinstance(SynthNoise().ins, InsNoise)
    assert SynthNoise().describe() == (
        "GPS N/E Gauss-Markov sigma 1 m, tau 30 s + white 0.3 m; altitude Gauss-Markov 3 m; "
        "INS white roll/pitch 0.25 deg, yaw 0.5 deg"
    )
    half = SynthNoise().scaled(0.5)
    assert (half.gps.markov_sigma_m, half.gps.markov_tau_s, half.gps_vertical_m) == (0.5, 30.0, 1.5)
    assert half.ins.yaw_sigma_rad == pytest.approx(math.radians(0.25))
