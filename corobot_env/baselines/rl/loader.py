"""``load_policy``: a saved checkpoint as the policy the benchmark and ``corobot eval`` run.

Above both :mod:`.checkpoints` (the files) and :class:`~corobot_env.baselines.policy.SB3Policy`
(the policy), so neither imports the other in a circle.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from corobot_env.baselines.policy import SB3Policy

__all__ = ["load_policy"]


def load_policy(path: str | Path, algo: str | None = None, *, env: Any = None) -> SB3Policy:
    """A checkpoint as an :class:`~corobot_env.baselines.policy.SB3Policy` (raw observations).

    With ``env`` (a ``Corobot-RHC-v0``), the checkpoint's layout is checked against it first:
    a model made for another observation layout raises
    :class:`~corobot_env.baselines.rl.errors.LayoutMismatchError` saying what differs.
    """
    return SB3Policy.from_checkpoint(path, algo, env=env)
