"""A few thousand steps of PPO and SAC on ``small-test``: save → load → predict, seeds, resume."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import corobot_env  # noqa: F401
from corobot_env.baselines.rl.checkpoints import load_model, read_checkpoint
from corobot_env.baselines.rl.errors import LayoutMismatchError, RLError
from corobot_env.baselines.rl.sb3_policy import load_policy
from corobot_env.baselines.rl.train import train

torch = pytest.importorskip("torch")


def _params(path: Path) -> dict[str, Any]:
    return dict(load_model(read_checkpoint(path)).policy.state_dict())


def _env(**kw: object) -> gym.Env:
    return gym.make("Corobot-RHC-v0", world="small-test", **kw)


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory: pytest.TempPathFactory, make_config: Any) -> tuple[Path, Any]:
    out = tmp_path_factory.mktemp("ppo")
    cfg = make_config(timesteps=2048, checkpoint_freq=1024, eval_freq=1024, eval_episodes=1)
    return out, train(cfg, out)


def test_ppo_run_writes_model_stats_sidecar_checkpoints_and_curve(ppo_run: tuple) -> None:
    out, result = ppo_run
    assert result.num_timesteps == result.steps_this_run == 2048
    assert result.steps_per_s > 0
    for name in (
        "ppo.zip",
        "ppo.vecnormalize.npz",
        "ppo.json",
        "config.json",
        "curve.png",
        "checkpoints/ppo_1024_steps.zip",
        "checkpoints/ppo_2048_steps.vecnormalize.npz",
        "best/ppo.zip",
        "best/ppo.json",
        "eval/evaluations.npz",
    ):
        assert (out / name).is_file(), name
    side = json.loads((out / "ppo.json").read_text())
    assert side["algo"] == "ppo" and side["num_timesteps"] == 2048
    assert side["config"]["ppo"]["n_steps"] == 128
    assert side["layout"]["keys"]["scan"]["shape"] == [1081]
    assert not set(side["train_scenarios"]) & {"easy-test-004", "easy-test-005"}
    assert list((out / "monitor").glob("*.monitor.csv"))


def test_saved_ppo_round_trips_to_the_same_actions(ppo_run: tuple) -> None:
    out, _ = ppo_run
    env = _env()
    obs, _ = env.reset(seed=3)
    policy = load_policy(out / "ppo.zip", env=env)
    policy.reset(seed=3)
    a = policy.act(obs)
    assert a.shape == (2,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
    # the same model loaded again, fed the normalised observation by hand, agrees exactly
    model = load_model(read_checkpoint(out / "ppo.zip"))
    stats = policy.vecnormalize
    assert stats is not None and stats.norm_obs_keys == ["velocity"]
    raw, _ = model.predict(stats.normalize_obs(obs), deterministic=True)
    assert np.allclose(np.clip(raw, -1, 1), a)
    for _ in range(5):  # drives the env
        obs, *_ = env.step(policy.act(obs))
    env.close()


def test_checkpoint_for_another_layout_raises_saying_what_differs(ppo_run: tuple) -> None:
    out, _ = ppo_run
    other = _env(lidar={"n_beams": 721})
    with pytest.raises(LayoutMismatchError, match=r"scan: shape \[1081\] in the checkpoint"):
        load_policy(out / "ppo.zip", env=other)
    other.close()


def test_resume_continues_from_a_checkpoint(
    ppo_run: tuple, make_config: Any, tmp_path: Path
) -> None:
    out, _ = ppo_run
    cfg = make_config(timesteps=2304)
    result = train(cfg, tmp_path, resume=out / "checkpoints" / "ppo_2048_steps.zip")
    assert result.num_timesteps == 2304 and result.steps_this_run == 256
    assert json.loads((tmp_path / "ppo.json").read_text())["num_timesteps"] == 2304
    with pytest.raises(RLError, match="already has 2304 steps"):
        train(cfg, tmp_path / "again", resume=tmp_path / "ppo.zip")
    with pytest.raises(RLError, match="is a ppo model, not sac"):
        train(make_config("sac", timesteps=3000), tmp_path / "sac", resume=tmp_path / "ppo.zip")


def test_same_seed_same_parameters_other_seed_other(make_config: Any, tmp_path: Path) -> None:
    cfg = make_config(timesteps=512)  # two PPO updates
    a = train(cfg, tmp_path / "a").model_path
    b = train(cfg, tmp_path / "b").model_path
    c = train(cfg.replace(seed=1), tmp_path / "c").model_path
    pa, pb, pc = _params(a), _params(b), _params(c)
    assert pa.keys() == pb.keys()
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    assert not all(torch.equal(pa[k], pc[k]) for k in pa)


def test_sac_trains_saves_loads_and_predicts(
    make_config: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scratch = tmp_path / "tmpdir"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # where SB3's default logger writes
    result = train(make_config("sac", timesteps=2000), tmp_path / "run")
    assert list(scratch.glob("SB3-*")) == []  # no SB3-<time> log folder left behind
    tmp_path = tmp_path / "run"
    assert result.model_path.name == "sac.zip" and result.num_timesteps >= 2000  # 4 × 2 envs
    env = _env()
    obs, _ = env.reset(seed=0)
    policy = load_policy(tmp_path, "sac", env=env)
    a = policy.act(obs)
    assert a.shape == (2,) and np.all(np.isfinite(a))
    model = load_model(read_checkpoint(tmp_path / "sac.zip"))
    raw, _ = model.predict(policy.vecnormalize.normalize_obs(obs), deterministic=True)
    assert np.allclose(np.clip(raw, -1, 1), a)
    env.close()


def test_bad_inputs_raise_rl_errors(make_config: Any, tmp_path: Path) -> None:
    with pytest.raises(RLError, match="neither a shipped suite"):
        train(make_config().replace(suite="no-such-suite"), tmp_path)
    with pytest.raises(RLError, match="no checkpoint at"):
        read_checkpoint(tmp_path / "missing.zip")
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"not a zip")
    with pytest.raises(RLError, match=r"has no sidecar junk\.json"):
        read_checkpoint(junk, "ppo")
    with pytest.raises(RLError, match="unknown algorithm 'dqn'"):
        read_checkpoint(junk, "dqn")


def test_the_bench_registry_drives_a_trained_model_identically(ppo_run: tuple) -> None:
    from corobot_env.baselines.registry import make_policy

    out, _ = ppo_run
    env = _env()
    obs, _ = env.reset(seed=1)
    ours = load_policy(out / "ppo.zip", env=env)
    bench = make_policy("ppo", path=str(out / "ppo.zip"))  # what `corobot bench` builds
    for _ in range(3):
        a = ours.act(obs)
        assert np.array_equal(a, bench.act(obs))
        obs, *_ = env.step(a)
    env.close()
