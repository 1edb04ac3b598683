from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from corobot_env.cli import main
from corobot_env.fusion import PointCloud


def _fuse(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(["fuse", *args, "--quiet"])
    out, err = capsys.readouterr()
    return code, out, err


def test_fuse_freiburg_writes_cloud_ply_and_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "campus.npz"
    code, text, err = _fuse(
        capsys,
        "freiburg-campus",
        "--out",
        str(out),
        "--ply",
        str(tmp_path / "c.ply"),
        "--plot",
        str(tmp_path / "c.png"),
    )
    assert code == 0, err
    cloud = PointCloud.load(out)
    assert cloud.n_scans == 2008 and cloud.n_points == 535_821
    assert "returns  535,821 kept, 187,059 dropped" in text
    assert "readings 187,059 readings at 81.91 m (≥ 81.666 m) treated as no return" in text
    assert cloud.readings["counts"]["no_return"] == 187_059
    assert "rig      freiburg-campus" in text and "assumed anchor" in text
    assert "no usable clock" in err
    ply = (tmp_path / "c.ply").read_bytes()
    head, _, body = ply.partition(b"end_header\n")
    assert b"element vertex 535821" in head and len(body) == 535_821 * 24
    np.testing.assert_array_equal(np.frombuffer(body, "<f8").reshape(-1, 3), cloud.points)
    assert (tmp_path / "c.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(("name", "heading"), [("bu353s4", "gps-course"), ("husky-test1", "ins")])
def test_fuse_gps_logs_without_lidar(
    name: str, heading: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / f"{name}.npz"
    code, text, err = _fuse(capsys, name, "--out", str(out), "--altitude", "flat")
    assert code == 0, err
    cloud = PointCloud.load(out)
    assert cloud.n_points == 0 and cloud.n_scans == 0
    assert len(cloud.trajectory) > 700
    assert f"heading from {heading}" in text and f"rig      {name}" in text
    assert np.isfinite(cloud.origin_lla).all()


def test_synth_then_fuse_the_csv_log(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        [
            "synth",
            "freiburg-campus",
            "--out",
            str(tmp_path / "campus"),
            "--max-poses",
            "120",
            "--seed",
            "5",
            "--gps-rate",
            "2",
        ]
    )
    text = capsys.readouterr().out
    assert code == 0
    assert "synthetic gps: synthesised at 2 Hz" in text
    stem = tmp_path / "campus.synthetic"
    assert (tmp_path / "campus.synthetic_lidar.csv").is_file()
    code, text, err = _fuse(capsys, str(stem), "--out", str(tmp_path / "c.npz"))
    assert code == 0, err
    cloud = PointCloud.load(tmp_path / "c.npz")
    assert cloud.n_scans == 120 and cloud.n_points > 30_000
    assert any(s.startswith("gps: synthesised at 2 Hz") for s in cloud.synthetic)
    assert "(csv)" in text and "heading from ins" in text


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["no-such-log"], "no such file"),
        (["freiburg-campus", "--anchor", "48,7"], "expected LAT,LON,HEADING"),
        (["bu353s4", "--format", "shapefile"], "unknown log format"),
    ],
)
def test_bad_input_is_one_clear_line(
    args: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = _fuse(capsys, *args, "--out", str(tmp_path / "x.npz"))
    assert code == 2
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "x.npz").exists()


def test_bad_rig_file_is_reported(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rig = tmp_path / "rig.toml"
    rig.write_text("lever = [0, 0, 0]\n")
    code, _, err = _fuse(capsys, "bu353s4", "--out", str(tmp_path / "x.npz"), "--rig", str(rig))
    assert code == 2 and "unknown rig key(s) lever" in err


def test_summary_reports_excluded_scans_gaps_and_drops() -> None:
    from corobot_env.cli.fuse import FuseSummary
    from corobot_env.fusion.geodesy import ned_to_geodetic
    from corobot_env.fusion.pipeline import fuse_report, register
    from corobot_env.fusion.types import Attitude, GpsFixes, LaserScans, SensorLog

    s = 1_000_000_000
    t = np.concatenate([np.arange(10), np.arange(20, 30)]) * s
    lla = ned_to_geodetic(np.column_stack([t / s, np.zeros((t.size, 2))]), 48.0, 7.8, 300.0)
    gps = GpsFixes(t, lla[:, 0], lla[:, 1], lla[:, 2], np.full(t.size, np.nan))
    att = Attitude(t, np.zeros((t.size, 3)), np.full((t.size, 3), np.nan))
    st = np.arange(-3, 33) * s  # 3 scans before the first fix, 3 after the last
    ranges = np.tile([1.0, np.nan, 90.0], (st.size, 1))
    scans = LaserScans(st, ranges, np.ones(ranges.shape, bool), np.array([-0.1, 0, 0.1]), 0.1, 60)
    log = SensorLog("mem", "csv", gps=gps, attitude=att, scans=scans)
    fused = fuse_report(log)
    summary = FuseSummary.build(fused, register(log, fused.trajectory))
    text = "\n".join(summary.lines())
    assert summary.scans_total == 36 and summary.scans_used == 30
    assert summary.scans_excluded == {"gps": 6, "attitude": 6}
    assert "scans    30 of 36 registered (6 outside gps, 6 outside attitude)" in text
    assert "gaps     1 in the position stream (11.0 s in all)" in text
    assert "returns  36 kept, 72 dropped (nan 36, below min 0, at/above max 36" in text
    assert "points   30 in the cloud" in text
