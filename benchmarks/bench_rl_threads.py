"""Torch op cost in a process that also runs the batched env, per numba threading layer.

Run: ``python benchmarks/bench_rl_threads.py``. For each layer (``omp``: numba's OpenMP pool;
``workqueue``: numba's own pool, what ``baselines/rl/batched.py::prefer_workqueue_threads``
chooses for training), a fresh process times three torch ops of the PPO policy with
``torch.set_num_threads(1)`` (CPU-µs and wall-µs per call, 2,000 calls), then steps an
8-robot batched env (numba's parallel kernel) and times them again. The figures behind
docs/env.md, *Performance* (Training).
"""

from __future__ import annotations

import os
import subprocess
import sys

CHILD = r"""
import time
import numpy as np
import torch
torch.set_num_threads(1)


pool = torch.nn.functional.adaptive_max_pool1d


def bench(label):
    x, w = torch.rand(128, 1081), torch.rand(64, 64)
    ops = (
        ("sqrt 64x64", lambda: torch.sqrt(w)),
        ("tanh 128x64", lambda: torch.tanh(torch.rand(128, 64))),
        ("max-pool 128x1081 -> 36", lambda: pool(x[:, None], 36)),
    )
    for name, f in ops:
        for _ in range(50):
            f()
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(2000):
            f()
        cpu, wall = (time.process_time() - c0) / 2e-3, (time.perf_counter() - t0) / 2e-3
        print(f"{label:26s} {name:24s} {cpu:8.1f} CPU-us {wall:8.1f} wall-us")


bench("torch alone")
import gymnasium as gym
import numba
import corobot_env  # noqa: F401
v = gym.make_vec(
    "Corobot-RHC-v0", num_envs=8, vectorization_mode="vector_entry_point", world="small-test"
)
v.reset(seed=0)
for _ in range(5):
    v.step(np.zeros((8, 2)))
bench(f"after a batch step ({numba.threading_layer()})")
"""


def main() -> None:
    print(f"load average {os.getloadavg()}")
    for layer in ("omp", "workqueue"):
        env = {**os.environ, "NUMBA_THREADING_LAYER": layer}
        done = subprocess.run(
            [sys.executable, "-c", CHILD], env=env, capture_output=True, text=True
        )
        print(done.stdout.strip() or done.stderr.strip()[-500:])


if __name__ == "__main__":
    main()
