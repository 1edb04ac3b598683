"""Oracle cross-check: the env's scan equals ir-sim's on the same world (skipped without ir-sim)."""

from __future__ import annotations

import math
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import corobot_env  # noqa: F401

IRSIM_DIR = Path(__file__).resolve().parents[2] / "benchmarks" / "irsim"


@pytest.mark.slow
def test_scan_matches_irsim_on_the_exported_small_world() -> None:
    irsim = pytest.importorskip("irsim")
    cwd = os.getcwd()
    os.chdir(IRSIM_DIR)
    try:
        sim = irsim.make("small_test.yaml", display=False, disable_all_plot=True, log_level="ERROR")
    finally:
        os.chdir(cwd)
    sim.step(np.zeros((2, 1)))  # ir-sim: x = East, y = North, theta CCW from East (0 = East)
    theirs = np.minimum(np.asarray(sim.get_lidar_scan()["ranges"]), 30.0)
    exact = {"sigma_near_m": 0.0, "sigma_far_m": 0.0}
    env = gym.make("Corobot-RHC-v0", world="small-test", lidar=exact)
    obs, _ = env.reset(seed=0, options={"start": [0.0, 0.0, math.pi / 2], "goal": [3.0, 3.0]})
    ours = obs["scan"].astype(np.float64)
    # ir-sim adds 1 cm noise to its ranges; the geometry (beam order, mount, frames) must agree.
    assert theirs.shape == ours.shape == (1081,)
    assert np.median(np.abs(theirs - ours)) < 0.02
    assert np.mean(np.abs(theirs - ours) < 0.1) > 0.97
