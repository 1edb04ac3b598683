"""The training-curve reader: Monitor CSVs of several envs merged in wall-time order."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from corobot_env.baselines.rl.curve import _rolling, plot_training_curve, read_monitor


def _monitor(path: Path, rows: list[tuple[float, int, float, bool]]) -> None:
    lines = ['#{"t_start": 0.0, "env_id": "Corobot-RHC-v0"}', "r,l,t,is_success"]
    lines += [f"{r},{n},{t},{ok}" for r, n, t, ok in rows]
    path.write_text("\n".join(lines) + "\n")


def test_monitor_files_merge_by_time_and_accumulate_steps(tmp_path: Path) -> None:
    (tmp_path / "monitor").mkdir()
    _monitor(
        tmp_path / "monitor" / "env0.monitor.csv", [(1.0, 10, 1.0, True), (3.0, 30, 3.0, False)]
    )
    _monitor(tmp_path / "monitor" / "env1.monitor.csv", [(2.0, 20, 2.0, True)])
    steps, ret, ok = read_monitor(tmp_path / "monitor")
    assert steps.tolist() == [10, 30, 60]
    assert ret.tolist() == [1.0, 2.0, 3.0]
    assert ok.tolist() == [1.0, 1.0, 0.0]
    assert plot_training_curve(tmp_path, tmp_path / "c.png").stat().st_size > 1000


def test_rolling_mean_closed_form() -> None:
    x = np.array([1.0, 2.0, 3.0, 4.0])
    assert _rolling(x, 2) == pytest.approx([1.0, 1.5, 2.5, 3.5])
    assert _rolling(np.empty(0), 5).size == 0
