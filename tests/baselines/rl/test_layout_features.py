"""The observation-layout fingerprint and the in-network encoder, against closed forms."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import corobot_env  # noqa: F401
from corobot_env.baselines.rl.errors import LayoutMismatchError
from corobot_env.baselines.rl.layout import check_layout, differences, digest, env_layout

torch = pytest.importorskip("torch")


@pytest.fixture(scope="module")
def env() -> gym.Env:
    e = gym.make("Corobot-RHC-v0", world="small-test")
    yield e
    e.close()


def test_env_layout_names_keys_beams_and_is_stable(env: gym.Env) -> None:
    lay = env_layout(env)
    assert sorted(lay["keys"]) == ["goal", "pose", "scan", "scan_valid", "velocity"]
    assert lay["keys"]["scan"]["shape"] == [1081]
    assert lay["beams"] == {"n": 1081, "first_deg": -135.0, "step_deg": 0.25}
    assert digest(lay) == digest(env_layout(env))
    assert len(digest(lay)) == 16


def test_other_beam_count_and_field_are_reported(env: gym.Env) -> None:
    other = gym.make(
        "Corobot-RHC-v0",
        world="small-test",
        lidar={"n_beams": 721, "angle_min_rad": math.radians(-90.0)},
    )
    diffs = differences(env_layout(env), env_layout(other))
    other.close()
    text = "; ".join(diffs)
    assert "scan: shape [1081] in the checkpoint, [721] here" in text
    assert "beams.first_deg: -135.0 in the checkpoint, -90.0 here" in text
    with pytest.raises(LayoutMismatchError, match="scan_valid: shape"):
        check_layout(env_layout(env), env_layout(other), "ckpt")


def test_missing_key_is_reported(env: gym.Env) -> None:
    saved = env_layout(env)
    current = {"keys": {k: v for k, v in saved["keys"].items() if k != "pose"}}
    assert differences(saved, current) == [
        "observation key 'pose' is in the checkpoint but not here"
    ]


def _features(env: gym.Env, obs: dict, **kw: float) -> np.ndarray:
    from corobot_env.baselines.rl.features import CorobotFeatures

    fx = CorobotFeatures(env.observation_space, **kw)
    batch = {k: torch.as_tensor(np.asarray(v, np.float32))[None] for k, v in obs.items()}
    return fx(batch)[0].numpy()


def _obs(scan: np.ndarray, valid: np.ndarray, goal=(5.0, 0.0), vel=(0.1, -0.2)) -> dict:
    return {
        "scan": scan,
        "scan_valid": valid,
        "goal": np.array(goal),
        "pose": np.zeros(3),
        "velocity": np.array(vel),
    }


def test_sector_min_pooling_keeps_the_nearest_return(env: gym.Env) -> None:
    scan = np.full(1081, 30.0, np.float32)
    valid = np.ones(1081, np.float32)
    scan[530] = 2.0  # 7.5° left of ahead
    f = _features(env, _obs(scan, valid), n_sectors=36, scan_clip_m=10.0)
    assert f.shape == (36 + 3 + 2,)
    # adaptive pooling: sector i spans beams floor(i·1081/36) … ceil((i+1)·1081/36) − 1
    holds = [math.floor(i * 1081 / 36) <= 530 < math.ceil((i + 1) * 1081 / 36) for i in range(36)]
    assert sum(holds) == 1
    expected = np.where(holds, 0.2, 1.0)
    assert f[:36] == pytest.approx(expected)


def test_invalid_beams_count_as_far_not_as_obstacles(env: gym.Env) -> None:
    scan = np.zeros(1081, np.float32)  # a driver that reports 0 for no return
    valid = np.zeros(1081, np.float32)
    f = _features(env, _obs(scan, valid), n_sectors=12)
    assert np.all(f[:12] == pytest.approx(1.0))


def test_goal_and_velocity_encoding(env: gym.Env) -> None:
    scan, valid = np.full(1081, 30.0, np.float32), np.ones(1081, np.float32)
    f = _features(
        env,
        _obs(scan, valid, goal=(40.0, math.pi / 2), vel=(0.3, 1.0)),
        n_sectors=4,
        goal_clip_m=20.0,
    )
    assert f[4:] == pytest.approx([1.0, 1.0, 0.0, 0.3, 1.0], abs=1e-6)
    f = _features(env, _obs(scan, valid, goal=(5.0, -math.pi / 6)), n_sectors=4)
    assert f[4:7] == pytest.approx([0.25, -0.5, math.sqrt(3) / 2], abs=1e-6)
