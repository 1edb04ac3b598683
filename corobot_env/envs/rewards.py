"""The env's reward: named terms and one weighted sum.

Each term is a plain physical quantity of one control step; the reward is ``Σ w_k · term_k``
with the weights of :class:`RewardWeights`. The env puts the terms in ``info["reward_terms"]``
so benchmarks never recompute them.

| term | value per step | default weight |
| --- | --- | --- |
| ``progress`` | reduction of the true straight-line distance to the goal, m | +1.0 |
| ``goal`` | 1 on the step the goal is reached, else 0 | +10.0 |
| ``collision`` | 1 on the step the chassis touches an obstacle, else 0 | −10.0 |
| ``time`` | control period, s | −0.1 |
| ``effort`` | mean of the squared normalised wheel commands (0…1) | −0.01 |

>>> terms = reward_terms(5.0, 4.9, reached=False, collided=False, dt_s=0.1, action=[1.0, 1.0])
>>> round(total_reward(terms, RewardWeights()), 6)
0.08
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt

from corobot_env.envs.errors import EnvError

TERMS = ("progress", "goal", "collision", "time", "effort")


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (see the module docstring for each term's unit).

    Attributes:
        progress: per metre of distance-to-goal reduction.
        goal: once, when the goal is reached.
        collision: once, on a collision (negative: a penalty).
        time: per second of simulated time (negative: a penalty).
        effort: per unit of mean squared normalised command (negative: a penalty).
    """

    progress: float = 1.0
    goal: float = 10.0
    collision: float = -10.0
    time: float = -0.1
    effort: float = -0.01

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise EnvError(f"reward weight {name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise EnvError(f"reward weight {name} must be finite, got {value!r}")


def reward_terms(
    prev_distance_m: float,
    distance_m: float,
    *,
    reached: bool,
    collided: bool,
    dt_s: float,
    action: npt.ArrayLike,
) -> dict[str, float]:
    """The named terms of one step (units in the module docstring).

    Args:
        prev_distance_m: true distance from the robot's centre to the goal before the step, m.
        distance_m: the same after the step, m.
        reached: the goal was reached on this step.
        collided: the chassis touched an obstacle on this step.
        dt_s: the control period, s.
        action: the normalised action applied, (2,) in [-1, 1].
    """
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    return {
        "progress": float(prev_distance_m - distance_m),
        "goal": 1.0 if reached else 0.0,
        "collision": 1.0 if collided else 0.0,
        "time": float(dt_s),
        "effort": float(a @ a) / a.size,
    }


def total_reward(terms: dict[str, float], weights: RewardWeights) -> float:
    """``Σ w_k · term_k`` over :data:`TERMS`."""
    return float(sum(getattr(weights, k) * terms[k] for k in TERMS))
