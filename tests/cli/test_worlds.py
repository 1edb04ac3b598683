from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from corobot_env.cli import main
from corobot_env.worlds import load_suite


def test_build_prints_a_summary_and_saves(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "w.npz"
    png = tmp_path / "w.png"
    assert main(["worlds", "build", "small-test", "--save", str(out), "--png", str(png)]) == 0
    text = capsys.readouterr().out
    assert "600 x 600 cells of 0.05 m" in text and "hash" in text
    assert out.stat().st_size > 0 and png.stat().st_size > 0


def test_crop_writes_a_cloud(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "c.npz"
    assert (
        main(["worlds", "crop", "small-test", "--box", "0", "5", "0", "5", "--out", str(out)]) == 0
    )
    assert "returns of" in capsys.readouterr().out and out.exists()


def test_thesis_suite_for_the_small_world_and_its_check(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    args = ["worlds", "suites", "--world", "small-test", "--seed", "3", "--out", str(tmp_path)]
    assert main([*args, "--only", "thesis"]) == 0
    suite = load_suite(tmp_path / "thesis.json")
    assert suite.world == "small-test" and suite.extra["generator"]["seed"] == 3
    capsys.readouterr()
    assert main(["worlds", "check", str(tmp_path / "thesis.json")]) == 0
    assert json.loads(capsys.readouterr().out)["all_proved"] is True
    # a witness moved onto an occupied cell: the check fails and names that scenario
    data = json.loads((tmp_path / "thesis.json").read_text())
    from corobot_env.worlds import load_world

    world = load_world("small-test")
    occ = world.truth.origin_ne + (np.argwhere(world.truth.occupied)[0] + 0.5) * 0.05
    victim = data["scenarios"][0]
    victim["witness"] = [victim["witness"][0], occ.round(4).tolist(), victim["witness"][-1]]
    (tmp_path / "broken.json").write_text(json.dumps(data))
    assert main(["worlds", "check", str(tmp_path / "broken.json")]) == 1
    out = capsys.readouterr()
    assert json.loads(out.out)["failed"] == [victim["id"]]
    assert victim["id"] in out.err and "no longer hold" in out.err


def test_bad_input_is_one_clear_line(capsys: pytest.CaptureFixture) -> None:
    assert main(["worlds", "build", "atlantis"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "atlantis" in err[0] and "freiburg-campus" in err[0]
    assert main(["worlds", "check", "no-such-suite"]) == 2
