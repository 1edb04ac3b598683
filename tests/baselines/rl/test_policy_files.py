"""Case 1 of the reliability issue: loading a policy runs no code from its files."""

from __future__ import annotations

import base64
import json
import pickle
import shutil
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from corobot_env.baselines.rl.checkpoints import shipped_policy_path, stem_of
from corobot_env.baselines.rl.errors import RLError
from corobot_env.baselines.rl.obs_stats import load_stats, save_stats
from corobot_env.baselines.rl.sb3_policy import load_policy
from corobot_env.cli import main


class _Payload:
    """Unpickling this creates ``marker``: proof that a file's code ran."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[Any, tuple[str, str]]:
        return (open, (str(self.marker), "w"))


def _copy_shipped(tmp_path: Path) -> Path:
    stem = stem_of(shipped_policy_path("ppo"))
    for suffix in (".zip", ".json", ".vecnormalize.npz"):
        shutil.copy(stem.with_name(stem.name + suffix), tmp_path / f"m{suffix}")
    return tmp_path / "m.zip"


def _poison_zip(zpath: Path, marker: Path, key: str) -> None:
    """Replace (or add) the ``data`` entry ``key`` with a pickled payload, as SB3 stores one."""
    with zipfile.ZipFile(zpath) as z:
        members = {n: z.read(n) for n in z.namelist()}
    data = json.loads(members["data"])
    blob = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    data[key] = {":type:": "<class 'x'>", ":serialized:": blob}
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(zpath, "w") as z:
        for name, content in members.items():
            z.writestr(name, content)


def test_case1_loading_a_policy_runs_code_from_the_file_pickled_stats_refused(
    tmp_path: Path,
) -> None:
    model = _copy_shipped(tmp_path)
    (tmp_path / "m.vecnormalize.npz").unlink()
    marker = tmp_path / "ran"
    (tmp_path / "m.vecnormalize.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(RLError, match=r"is a pickle; corobot does not unpickle"):
        load_policy(model, "ppo")
    assert not marker.exists()


@pytest.mark.parametrize("key", ["observation_space", "policy_class", "lr_schedule"])
def test_case1_loading_a_policy_runs_code_from_the_file_zip_entries_replaced(
    tmp_path: Path, key: str
) -> None:
    model = _copy_shipped(tmp_path)
    marker = tmp_path / "ran"
    _poison_zip(model, marker, key)
    policy = load_policy(model, "ppo")
    assert not marker.exists()
    obs = {
        "scan": np.full(1081, 5.0, np.float32),
        "scan_valid": np.ones(1081, np.float32),
        "pose": np.zeros(3, np.float32),
        "velocity": np.zeros(2, np.float32),
        "goal": np.array([5.0, 0.1], np.float32),
    }
    if policy.plan is not None:  # the plan observation: the field needs a prior map
        from corobot_env.baselines.maps import PointClearanceMap
        from corobot_env.baselines.policy import PolicyContext

        wall = PointClearanceMap([[3.0, e, 0.0] for e in np.arange(-3.0, 1.0, 0.05)], planar=True)
        policy.reset(context=PolicyContext(prior_map=wall, map_access="prior"))
    a = policy.act(obs)
    assert a.shape == (2,) and np.all(np.abs(a) <= 1.0)


def test_case1_loading_a_policy_runs_code_from_the_file_unknown_entry_refused(
    tmp_path: Path, tiny_suite: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = _copy_shipped(tmp_path)
    marker = tmp_path / "ran"
    _poison_zip(model, marker, "surprise")
    with pytest.raises(RLError, match=r"entry 'surprise' is a pickle"):
        load_policy(model, "ppo")
    args = ["--suite", str(tiny_suite), "--episodes", "1", "--out", str(tmp_path / "ev")]
    assert main(["eval", "--policy", f"ppo:{model}", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("corobot eval: error: ") and "surprise" in err[0]
    assert not marker.exists()


def test_stats_round_trip_normalise_as_the_shipped_vecnormalize_did() -> None:
    stem = stem_of(shipped_policy_path("ppo"))
    stats = load_stats(stem.with_name(stem.name + ".vecnormalize.npz"))
    assert stats.norm_obs_keys == ["velocity"]
    obs = {"velocity": np.array([0.3, -0.2], np.float32), "scan": np.ones(3, np.float32)}
    out = stats.normalize_obs(obs)
    s = stats.obs["velocity"]
    want = np.clip((obs["velocity"] - s.mean) / np.sqrt(s.var + stats.epsilon), -10, 10)
    assert np.allclose(out["velocity"], want) and out["scan"] is obs["scan"]


def test_stats_file_that_is_not_ours_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / "x.npz"
    np.savez(bad, format=np.array("something-else"))
    with pytest.raises(RLError, match="not corobot normalisation statistics"):
        load_stats(bad)
    (tmp_path / "y.npz").write_bytes(b"\x00garbage")
    with pytest.raises(RLError, match="not readable"):
        load_stats(tmp_path / "y.npz")
    stem = stem_of(shipped_policy_path("ppo"))
    good = load_stats(stem.with_name(stem.name + ".vecnormalize.npz"))
    again = load_stats(save_stats(good, tmp_path / "z.npz"))
    assert np.array_equal(again.obs["velocity"].var, good.obs["velocity"].var)
