"""An SB3 ``VecEnv`` over the batched ``Corobot-RHC-v0``: ``corobot train --vec-env batched``.

:class:`BatchedVecEnv` drives a :class:`~corobot_env.envs.vector.CorobotVectorEnv` (all robots
in one :class:`~corobot_env.envs.batch.RobotBatch`, no worker processes) and speaks SB3's
``VecEnv`` protocol: ``reset()`` → observations, ``step_wait()`` → (obs, rewards, dones, infos)
with ``infos[i]["terminal_observation"]`` and ``"TimeLimit.truncated"`` on an episode's end.
What the Subproc/DummyVecEnv path gets from its wrappers it gets here per robot: a
:class:`~.scenario_draw.ScenarioDraw` supplies every reset's options (the same
sampling, augmentation and curriculum as ``ScenarioSampler``; ``env_method
("set_curriculum_level", x)`` reaches them), and the episode statistics of SB3's ``Monitor``
(``info["episode"]`` and ``monitor/env<k>.monitor.csv``) are written for each robot.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.baselines.rl.errors import RLError
from corobot_env.baselines.rl.scenario_draw import ScenarioDraw

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError:  # pragma: no cover - the rl extra is not installed
    VecEnv = object  # type: ignore[assignment,misc]

__all__ = ["BatchedVecEnv", "prefer_workqueue_threads"]


def prefer_workqueue_threads() -> bool:
    """Run numba's parallel kernels on its own ``workqueue`` pool, not OpenMP, in this process.

    Training steps the batch and torch in one process. Once numba's OpenMP pool has run, every
    torch op pays for the shared OpenMP runtime (``benchmarks/bench_rl_threads.py``, one torch
    thread, load 4: a 64 × 64 ``sqrt`` 3.3 → 58.7 CPU-µs, a 128 × 1081 max-pool 307 → 3,255;
    with the workqueue pool 3.3 and 298, unchanged). Only possible before numba's first
    parallel call in the process, and only when the user chose no layer
    (``NUMBA_THREADING_LAYER``); returns whether the workqueue layer is set.
    """
    import os

    try:
        from numba.core import config
        from numba.np.ufunc import parallel
    except ImportError:  # pragma: no cover - numba is a core dependency
        return False
    if "NUMBA_THREADING_LAYER" in os.environ or parallel._is_initialized:
        return str(getattr(config, "THREADING_LAYER", "")).lower() == "workqueue"
    setattr(config, "THREADING_LAYER", "workqueue")  # noqa: B010 - numba's config is dynamic
    return True


class BatchedVecEnv(VecEnv):
    """SB3 ``VecEnv`` over one batched vector env (see the module docstring).

    Args:
        venv: the batched env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``).
        draws: one :class:`ScenarioDraw` per robot, or ``None`` (the env's own resets).
        monitor_dir: where ``env<k>.monitor.csv`` go (``None``: no files).
    """

    def __init__(
        self,
        venv: Any,
        draws: Sequence[ScenarioDraw] | None = None,
        monitor_dir: Path | None = None,
    ) -> None:
        n = venv.num_envs
        if draws is not None and len(draws) != n:
            raise RLError(f"BatchedVecEnv: {len(draws)} scenario draws for {n} robots")
        prefer_workqueue_threads()  # before the batch's first parallel step (the docstring)
        self.venv = venv  # before VecEnv.__init__, which reads render_mode through get_attr
        super().__init__(n, venv.single_observation_space, venv.single_action_space)
        self.draws = list(draws) if draws is not None else None
        if self.draws is not None:
            draws_ = self.draws
            venv.options_fn = lambda i: draws_[i].options()
        self._actions: np.ndarray | None = None
        self._ret = np.zeros(n)
        self._len = np.zeros(n, dtype=np.int64)
        self._t0 = time.time()
        self._writers: list[Any] = []
        if monitor_dir is not None:
            from stable_baselines3.common.monitor import ResultsWriter

            self._writers = [
                ResultsWriter(
                    str(Path(monitor_dir) / f"env{k}"),
                    header={"t_start": self._t0},
                    extra_keys=("is_success",),
                )
                for k in range(n)
            ]

    # ------------------------------------------------------------------------- protocol
    def reset(self) -> dict[str, np.ndarray]:
        """Reset every robot (seeds from :meth:`seed`, used once; options from the draws)."""
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        if self.draws is not None and seeds is not None:
            for d, s in zip(self.draws, seeds, strict=True):
                if s is not None:
                    d.rng = np.random.default_rng(s)
        obs, _ = self.venv.reset(seed=seeds)
        self._reset_seeds()
        self._reset_options()
        self._ret[:] = 0.0
        self._len[:] = 0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions for :meth:`step_wait`."""
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, list[dict]]:
        """Step the batch; SB3's info conventions for the robots whose episode ended."""
        obs, rew, term, trunc, infos = self.venv.step(self._actions)
        dones = term | trunc
        self._ret += rew
        self._len += 1
        success = (
            infos["final_info"]["is_success"] if "final_info" in infos else infos["is_success"]
        )
        out: list[dict[str, Any]] = [{"is_success": bool(success[i])} for i in range(self.num_envs)]
        for i in np.flatnonzero(dones).tolist():
            info = out[i]
            info["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
            info["terminal_observation"] = infos["final_obs"][i]
            ep = {"r": round(float(self._ret[i]), 6), "l": int(self._len[i])}
            ep["t"] = round(time.time() - self._t0, 6)
            info["episode"] = ep
            if self._writers:
                self._writers[i].write_row({**ep, "is_success": info["is_success"]})
            self._ret[i], self._len[i] = 0.0, 0
        return obs, rew.astype(np.float32), dones, out

    def close(self) -> None:
        """Close the monitor files and the env."""
        for w in self._writers:
            w.close()
        self.venv.close()

    def _targets(self, indices: Any) -> Iterable[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The vector env's attribute (the same for every robot), one entry per index."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._targets(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        """Set an attribute of the vector env."""
        setattr(self.venv, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """``set_curriculum_level`` goes to each robot's draw; other methods to the vector env."""
        if method_name == "set_curriculum_level" and self.draws is not None:
            return [
                self.draws[i].set_curriculum_level(*method_args, **method_kwargs)
                for i in self._targets(indices)
            ]
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._targets(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        """No gym wrappers here (the Monitor's statistics are built in)."""
        return [False for _ in self._targets(indices)]
