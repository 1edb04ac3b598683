"""Input validation of the Corobot env, in one place the env and batched callers share.

:func:`check_action` is the exact action contract (real numbers, shape (2,) or (n, 2), finite,
clipped to [−1, 1]); :func:`check_reset_options` the ``reset(options=…)`` contract. Both raise
:class:`~corobot_env.envs.EnvError` naming what is wrong.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.envs.errors import EnvError
from corobot_env.worlds import World

F64 = npt.NDArray[np.float64]

#: The keys ``reset(options=…)`` accepts.
RESET_OPTIONS = frozenset({"start", "goal", "world", "scenario"})


def check_action(action: Any, n: int = 1) -> F64:
    """An action (or ``n`` stacked actions) validated exactly, clipped to [−1, 1], float64.

    Accepted: a real numeric array of shape (2,) when ``n == 1`` or (n, 2) for a batch (a list
    or tuple of numbers counts); shapes such as (1, 2) or (2, 1), complex, boolean, string or
    object values and NaN/inf raise :class:`EnvError` naming what is wrong. Batched envs call
    this with ``n`` = their number of envs.
    """
    want = (2,) if n == 1 else (n, 2)
    if isinstance(action, (str, bytes)):
        raise EnvError(f"step: action must be numbers (left, right), got {action!r}")
    try:
        raw = np.asarray(action)
    except (TypeError, ValueError) as exc:
        raise EnvError(f"step: action must be numbers (left, right), got {action!r}") from exc
    if raw.dtype.kind not in "iuf":
        raise EnvError(
            f"step: action must be real numbers (an int or float array), got dtype {raw.dtype}"
        )
    if raw.shape != want:
        raise EnvError(f"step: action must have shape {want} (left, right), got {raw.shape}")
    a = raw.astype(np.float64)
    if not np.isfinite(a).all():
        raise EnvError(f"step: action {a.tolist()} contains NaN or inf; actions must be finite")
    return np.minimum(np.maximum(a, -1.0), 1.0)


def check_reset_options(options: Any) -> dict[str, Any]:
    """``reset(options=…)`` as a dict, validated: raises :class:`EnvError` naming a bad one.

    Allowed keys: ``start`` ([N, E] or [N, E, yaw] m, m, rad), ``goal`` ([N, E] m), ``world``
    (a name or path string, or a World) and ``scenario`` (a Scenario, its dict, or an id).
    """
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise EnvError(f"reset: options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(str(k) for k in set(options) - RESET_OPTIONS)
    if unknown:
        raise EnvError(f"reset: unknown options {unknown}; allowed: {sorted(RESET_OPTIONS)}")
    world = options.get("world")
    if world is not None and not isinstance(world, (str, os.PathLike, World)):
        raise EnvError(f"reset: world must be a world name or path, got {world!r}")
    scenario = options.get("scenario")
    if scenario is not None and (isinstance(scenario, (int, float, bytes)) or not scenario):
        raise EnvError(f"reset: scenario must be a Scenario, its dict or an id, got {scenario!r}")
    return dict(options)
