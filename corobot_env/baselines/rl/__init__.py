"""Reinforcement learning on ``Corobot-RHC-v0`` with stable-baselines3 (the ``rl`` extra).

SB3 glue only: no algorithm is re-implemented here.

- :mod:`.config`: ``TrainConfig`` and its parameter blocks (defaults and their sources in
  ``defaults.toml``), loaded from TOML or JSON.
- :mod:`.features`: the encoder inside the policy network (scan min-pooled into sectors,
  goal as range/sin/cos, velocity), so a model reads the env's raw observation.
- :mod:`.envs`: scenario sampling from a suite's train split, curriculum, ``VecNormalize``.
- :mod:`.train`: ``train(config, out, resume=None)``.
- :mod:`.checkpoints`: save/load (zip + statistics + JSON sidecar).
- :mod:`.sb3_policy`: ``SB3Policy`` and ``load_policy``.
- :mod:`.layout`: the observation-layout fingerprint checked before a model is used.
- :mod:`.curve`: the training-curve PNG.

Imports are lazy: ``import corobot_env.baselines.rl`` needs neither torch nor SB3.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from corobot_env.baselines.rl.errors import LayoutMismatchError, RLError
from corobot_env.core.lazy import lazy_exports

if TYPE_CHECKING:
    from corobot_env.baselines.rl.checkpoints import read_checkpoint, shipped_policy_path
    from corobot_env.baselines.rl.config import TrainConfig
    from corobot_env.baselines.rl.features import CorobotFeatures
    from corobot_env.baselines.rl.sb3_policy import load_policy
    from corobot_env.baselines.rl.train import TrainResult, train

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "CorobotFeatures",
    "LayoutMismatchError",
    "RLError",
    "TrainConfig",
    "TrainResult",
    "load_policy",
    "read_checkpoint",
    "shipped_policy_path",
    "train",
]
