"""``vec_env="batched"``: PPO trains on the native batch; the SB3 adapter keeps SB3 conventions."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from corobot_env.baselines.rl.envs import load_suite, make_vec_env, split_pool
from corobot_env.baselines.rl.train import train

pytest.importorskip("torch")


def test_ppo_trains_on_the_batched_vec_env(tmp_path: Path, make_config: Any) -> None:
    cfg = make_config(timesteps=512, n_envs=4, vec_env="batched")
    result = train(cfg, tmp_path)
    assert result.num_timesteps == 512 and result.steps_per_s > 0
    assert (tmp_path / "ppo.zip").is_file()
    assert sorted(p.name for p in (tmp_path / "monitor").glob("*.monitor.csv")) == [
        f"env{k}.monitor.csv" for k in range(4)
    ]


def test_adapter_reports_episode_ends_like_dummy_vec_env(make_config: Any) -> None:
    cfg = make_config(n_envs=3, vec_env="batched", max_episode_steps=20)
    pool, _ = split_pool(load_suite(cfg.suite), cfg)
    venv = make_vec_env(cfg, cfg.suite, pool, n_envs=3, vec_env="batched", training=False)
    venv.seed(4)
    obs = venv.reset()
    assert obs["scan"].shape == (3, 1081)
    ends = 0
    for _ in range(25):
        obs, rew, dones, infos = venv.step(np.zeros((3, 2), dtype=np.float32))
        assert rew.shape == (3,) and len(infos) == 3
        for i in np.flatnonzero(dones):
            ends += 1
            assert infos[i]["TimeLimit.truncated"] is True
            assert infos[i]["episode"]["l"] == 20
            assert infos[i]["terminal_observation"]["scan"].shape == (1081,)
    assert ends == 3  # every robot stood still for 20 steps: one truncation each
    assert venv.env_method("set_curriculum_level", 0.5) == venv.env_method(
        "set_curriculum_level", 0.5
    )
    assert len(venv.get_attr("beam_angles")) == 3
    venv.close()


def test_training_process_runs_numba_on_the_workqueue_pool() -> None:
    # A fresh process: the threading layer can only be chosen before numba's first parallel
    # call (the adapter calls this in __init__); torch ops then keep their cost (docstring).
    import os
    import subprocess
    import sys

    code = (
        "import numpy as np, numba\n"
        "from corobot_env.baselines.rl.batched import prefer_workqueue_threads\n"
        "assert prefer_workqueue_threads()\n"
        "@numba.njit(parallel=True)\n"
        "def f(a):\n"
        "    for i in numba.prange(a.shape[0]):\n"
        "        a[i] += 1.0\n"
        "f(np.zeros(8))\n"
        "assert numba.threading_layer() == 'workqueue', numba.threading_layer()\n"
        "assert prefer_workqueue_threads()  # already running: reports, changes nothing\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_THREADING_LAYER"}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
