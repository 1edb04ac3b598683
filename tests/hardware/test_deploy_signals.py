"""Case 2 of the reliability issue: SIGTERM, SIGHUP and SIGKILL to an emulated deploy."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest

from corobot_env.cli import main
from corobot_env.hardware.emulators.kill_drill import drill

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_case2_sigterm_or_sighup_to_deploy_stops_writes_summary_and_a_readable_bag(
    tmp_path: Path, sig: int, capsys: pytest.CaptureFixture[str]
) -> None:
    r = drill(sig, tmp_path / "run")
    assert r.returncode == 128 + sig, r.output
    assert r.summary_written and r.stop_latency_s is not None
    assert 0.0 <= r.stop_latency_s <= 0.1, r.stop_latency_s
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["reason"] == "interrupted" and summary["motors_last_sent"] == [0.0, 0.0]
    assert summary["message"].startswith(signal.Signals(sig).name)
    assert r.bag_loss_s <= 1.0 and r.bag_messages > 0
    run = tmp_path / "run"
    args = ["fuse", str(run / "bag"), "--rig", str(run / "rig.toml"), "--out", str(run / "c.npz")]
    assert main([*args, "--quiet"]) == 0


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_case2_sigkill_to_deploy_leaves_a_bag_fuse_reads_with_at_most_1_s_lost(
    tmp_path: Path, storage: str, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    r = drill(signal.SIGKILL, run, storage=storage)
    assert r.returncode == -signal.SIGKILL and not r.summary_written
    assert not (run / "bag" / "metadata.yaml").exists()  # never closed
    assert 0.0 <= r.bag_loss_s <= 1.0, r.bag_loss_s
    rig = Path(__file__).resolve().parents[2] / "corobot_env" / "data" / "rigs" / "thesis.toml"
    code = main(["fuse", str(run / "bag"), "--rig", str(rig), "--out", str(run / "c.npz")])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "was not closed" in captured.err and "truncated" in captured.out
