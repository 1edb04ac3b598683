"""Loading a stable-baselines3 zip without running code from it.

An SB3 zip holds ``data`` (JSON; entries SB3 could not express in JSON are cloudpickled into
``:serialized:`` strings) and ``*.pth`` state dicts that SB3 reads with
``torch.load(weights_only=True)``. Unpickling a ``:serialized:`` entry can run arbitrary code,
so every such entry is replaced through SB3's ``custom_objects`` with an object rebuilt here
from things the package trusts: the env's observation and action spaces, and the training
config of the model's JSON sidecar (policy class and network sizes, schedules). A serialized
entry this module does not know how to rebuild is refused with :class:`RLError` naming it, and
``cloudpickle.loads`` is never reached.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

from corobot_env.baselines.rl.errors import RLError

#: ``data`` entries that SB3 recomputes when they are None (buffers, per-rollout state).
RESET_ON_LOAD = (
    "_last_episode_starts",
    "_last_obs",
    "_last_original_obs",
    "ep_info_buffer",
    "ep_success_buffer",
    "rollout_buffer_class",
    "replay_buffer_class",
    "action_noise",
)


def serialized_keys(zpath: str | Path) -> list[str]:
    """The ``data`` entries of an SB3 zip stored as pickles (read as JSON, not unpickled)."""
    try:
        with zipfile.ZipFile(zpath) as z:
            data = json.loads(z.read("data").decode())
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        raise RLError(f"checkpoint {zpath} is not a readable SB3 zip ({exc})") from exc
    if not isinstance(data, dict):
        raise RLError(f"checkpoint {zpath}: its 'data' entry is not a JSON object")
    return [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]


def custom_objects(
    zpath: str | Path,
    algo_cls: Any,
    config: Any,
    observation_space: Any,
    action_space: Any,
) -> dict[str, Any]:
    """A replacement for every serialized entry of ``zpath``; :class:`RLError` for an unknown one.

    Args:
        zpath: the SB3 zip.
        algo_cls: ``stable_baselines3.PPO`` or ``SAC``.
        config: the :class:`~corobot_env.baselines.rl.config.TrainConfig` of the model's sidecar.
        observation_space: the env's observation space (the model's was checked against it
            through the layout fingerprint).
        action_space: the env's action space.
    """
    from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

    from corobot_env.baselines.rl.features import policy_kwargs

    sb3 = config.algo_params.sb3_kwargs()
    kwargs = policy_kwargs(config)
    if issubclass(algo_cls, OffPolicyAlgorithm) and "use_sde" in sb3:
        kwargs["use_sde"] = sb3["use_sde"]  # what OffPolicyAlgorithm.__init__ adds to them
    known: dict[str, Any] = {
        **sb3,  # constructor arguments (e.g. SAC's train_freq), as the config gives them
        "observation_space": observation_space,
        "action_space": action_space,
        "policy_class": algo_cls.policy_aliases["MultiInputPolicy"],
        "policy_kwargs": kwargs,
        "learning_rate": sb3["learning_rate"],
        "lr_schedule": _constant(float(config.algo_params.learning_rate)),
        "clip_range": sb3.get("clip_range"),
        "clip_range_vf": sb3.get("clip_range_vf"),
        **dict.fromkeys(RESET_ON_LOAD),
    }
    out = {}
    for key in serialized_keys(zpath):
        if key not in known:
            raise RLError(
                f"checkpoint {zpath}: entry {key!r} is a pickle, which corobot does not load "
                "(unpickling can run code); retrain or re-save the model with this package"
            )
        out[key] = known[key]
    return out


def _constant(value: float) -> Any:
    from stable_baselines3.common.utils import ConstantSchedule

    return ConstantSchedule(value)


def refuse_pickle(path: str | Path, what: str) -> None:
    """Raise :class:`RLError` for a pickled file (``.pkl``): corobot never unpickles."""
    raise RLError(
        f"{what} {path} is a pickle; corobot does not unpickle files (that can run code from "
        "them). Convert a file you trust once with `python scripts/convert_policy_stats.py "
        f"{path}` (writes the .npz beside it)"
    )
