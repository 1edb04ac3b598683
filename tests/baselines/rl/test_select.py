"""Choosing the shipped model of a run from its validation evaluations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from corobot_env.baselines.rl.errors import RLError
from corobot_env.baselines.rl.select import main, select_model


def _run(tmp_path: Path, steps: list[int], success: list[list[bool]], saved: list[int]) -> Path:
    (tmp_path / "eval").mkdir()
    (tmp_path / "checkpoints").mkdir()
    np.savez(
        tmp_path / "eval" / "evaluations.npz",
        timesteps=np.array(steps),
        results=np.zeros((len(steps), len(success[0]))),
        successes=np.array(success),
    )
    for t in saved:
        (tmp_path / "checkpoints" / f"ppo_{t}_steps.zip").write_bytes(b"z")
    (tmp_path / "ppo.zip").write_bytes(b"z")
    return tmp_path


def test_highest_validation_success_wins_and_ties_go_to_the_latest(tmp_path: Path) -> None:
    run = _run(
        tmp_path,
        [40, 80, 120, 160],
        [[1, 1, 0], [1, 1, 0], [1, 0, 0], [1, 1, 0]],
        saved=[40, 80, 120, 160],
    )
    assert select_model(run) == run / "checkpoints" / "ppo_160_steps.zip"


def test_only_evaluations_with_a_checkpoint_count(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    run = _run(tmp_path, [40, 80], [[1, 1], [1, 0]], saved=[80])
    assert select_model(run) == run / "checkpoints" / "ppo_80_steps.zip"
    assert main([str(run)]) == 0
    assert capsys.readouterr().out.strip() == str(run / "checkpoints" / "ppo_80_steps")


def test_without_evaluations_the_final_model_and_without_it_an_error(tmp_path: Path) -> None:
    (tmp_path / "ppo.zip").write_bytes(b"z")
    assert select_model(tmp_path) == tmp_path / "ppo.zip"
    with pytest.raises(RLError, match="neither"):
        select_model(tmp_path / "missing")
