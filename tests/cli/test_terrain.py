import re

import numpy as np
import pytest
from terrain_scenes import planar_cloud

from corobot_env.cli import main
from corobot_env.terrain import ImplicitTerrain


@pytest.fixture
def cloud_path(tmp_path):
    return planar_cloud().save(tmp_path / "CLOUD.npz")


def test_terrain_writes_map_mesh_png_and_summary(tmp_path, cloud_path, capsys):
    out, mesh, png = tmp_path / "MAP.npz", tmp_path / "MAP.ply", tmp_path / "MAP.png"
    args = ["terrain", str(cloud_path), "--out", str(out), "--mesh", str(mesh), "--png", str(png)]
    assert main([*args, "--min-cell-m", "0.05", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "planar" in text and "finest level reached" in text and "GiB" in text
    assert re.search(r"surface: \d+ vertices, \d+ faces, [\d.]+ m², \d+ components", text)
    assert out.stat().st_size > 0 and mesh.stat().st_size > 0 and png.stat().st_size > 0
    t = ImplicitTerrain.load(out)
    assert t.params.min_cell_m == 0.05 and t.planar
    assert np.isfinite(t.distance([[3.0, 0.0, 0.0]])).all()


def test_isolevel_report(tmp_path, cloud_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = ["terrain", str(cloud_path), "--isolevel", "0.1", "0.5", "1.0", "--report", "--quiet"]
    assert main(args) == 0
    text = capsys.readouterr().out
    rows = re.findall(r"^\s+([\d.]+)\s+([\d.]+)\s+(\d+)\s+(\d+)\s+[\d.]+\s+[\d.]+$", text, re.M)
    assert [float(r[0]) for r in rows] == [0.1, 0.5, 1.0]
    comps = [int(r[2]) for r in rows]
    assert comps[0] >= comps[1] >= comps[2] >= 1
    assert sorted(p.name for p in tmp_path.glob("*.png")) == [
        f"CLOUD-terrain.iso{v}.png" for v in ("0.1", "0.5", "1")
    ]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--isolevel", "-1"], "isolevel"),
        (["--occupancy", "0"], "occupancy"),
        (["--isolevel", "0.1", "0.5"], "--report"),
    ],
)
def test_bad_options_give_one_line_errors(cloud_path, capsys, extra, message):
    assert main(["terrain", str(cloud_path), "--quiet", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("corobot terrain: error:") and message in err[0]


def test_missing_cloud_is_a_clear_error(tmp_path, capsys):
    assert main(["terrain", str(tmp_path / "nope.npz"), "--quiet"]) == 2
    assert "nope.npz" in capsys.readouterr().err
