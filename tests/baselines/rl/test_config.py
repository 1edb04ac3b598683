"""Training configuration: the documented defaults file, validation, file round trips."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from corobot_env.baselines.rl.config import CurriculumParams, PPOParams, TrainConfig
from corobot_env.baselines.rl.errors import RLError

DEFAULTS = Path(__file__).parents[3] / "corobot_env" / "baselines" / "rl" / "defaults.toml"


def test_defaults_file_documents_exactly_the_dataclass_defaults() -> None:
    assert TrainConfig.from_file(DEFAULTS) == TrainConfig()


def test_every_default_in_the_file_has_a_comment() -> None:
    lines = [ln for ln in DEFAULTS.read_text().splitlines() if "=" in ln and not ln.startswith("#")]
    assert lines
    assert all("#" in ln for ln in lines), [ln for ln in lines if "#" not in ln]


@pytest.mark.parametrize(
    ("data", "words"),
    [
        ({"algo": "dqn"}, "unknown algorithm 'dqn'"),
        ({"timestep": 5}, "unknown keys ['timestep']"),
        ({"ppo": {"n_step": 5}}, "[ppo]: unknown keys ['n_step']"),
        ({"ppo": {"n_steps": 1}}, "ppo.n_steps"),
        ({"ppo": 3}, "[ppo] must be a table"),
        ({"timesteps": "many"}, "train config"),
        ({"normalize_obs_keys": ["scan"]}, "scan is scaled in the network"),
        ({"curriculum": {"key": "colour"}}, "curriculum.key"),
    ],
)
def test_bad_config_raises_naming_the_key(data: dict, words: str) -> None:
    with pytest.raises(RLError) as info:
        TrainConfig.from_dict(data)
    assert words in str(info.value)


def test_json_and_toml_round_trip(tmp_path: Path) -> None:
    cfg = TrainConfig(algo="sac", seed=7, ppo=PPOParams(net_arch=(32, 16)))
    path = tmp_path / "c.json"
    path.write_text(json.dumps(cfg.to_dict()))
    assert TrainConfig.from_file(path) == cfg
    toml = tmp_path / "c.toml"
    toml.write_text('algo = "sac"\nseed = 7\n[ppo]\nnet_arch = [32, 16]\n')
    assert TrainConfig.from_file(toml) == cfg
    assert cfg.replace(seed=8).seed == 8
    assert cfg.replace(ppo=PPOParams(n_steps=64)).ppo.n_steps == 64


def test_unreadable_config_file_raises(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("algo = \n")
    with pytest.raises(RLError, match=r"bad\.toml"):
        TrainConfig.from_file(bad)
    with pytest.raises(RLError, match="cannot read"):
        TrainConfig.from_file(tmp_path / "missing.json")


def test_curriculum_level_ramps_linearly_to_all_scenarios() -> None:
    c = CurriculumParams(enabled=True, start_fraction=0.2, full_at=0.5)
    assert c.level(0.0) == pytest.approx(0.2)
    assert c.level(0.25) == pytest.approx(0.6)
    assert c.level(0.5) == pytest.approx(1.0)
    assert c.level(0.9) == pytest.approx(1.0)
    assert CurriculumParams(enabled=False).level(0.0) == 1.0


def test_reward_weights_reach_the_training_env_only_when_changed() -> None:
    from corobot_env.baselines.rl.envs import env_kwargs

    assert "reward" not in env_kwargs(TrainConfig(), "campus-easy")
    cfg = TrainConfig.from_dict({"reward": {"collision": -20.0}})
    kwargs = env_kwargs(cfg, "campus-easy")
    assert kwargs["reward"]["collision"] == -20.0 and kwargs["reward"]["goal"] == 10.0
    with pytest.raises(RLError, match="collision"):
        TrainConfig.from_dict({"reward": {"collision": float("nan")}})
    with pytest.raises(RLError, match=r"\[reward\]: unknown keys \['clearance'\]"):
        TrainConfig.from_dict({"reward": {"clearance": -1.0}})
