"""Each episode's reset options drawn from a suite's scenarios (augmentation, curriculum).

Shared by the per-process envs (:mod:`.envs`) and the batched VecEnv (:mod:`.batched`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from corobot_env.baselines.rl.errors import RLError


class ScenarioDraw:
    """Each episode's reset options from ``scenarios`` (suite entries), with augmentation.

    Args:
        scenarios: the pool, ranked easiest first when a curriculum is used.
        mode: ``"random"`` (draw with this object's own seeded generator) or ``"cycle"`` (in
            order, for evaluation).
        reverse_prob: chance to swap start and goal (start yaw then uniform), 0–1.
        yaw_jitter_rad: start yaw perturbation, uniform ±this, rad.
        level: initial curriculum level, the share of the pool drawn from (0, 1].
    """

    def __init__(
        self,
        scenarios: Sequence[Any],
        *,
        mode: str = "random",
        reverse_prob: float = 0.0,
        yaw_jitter_rad: float = 0.0,
        level: float = 1.0,
    ) -> None:
        if not scenarios:
            raise RLError("ScenarioSampler: empty scenario pool")
        if mode not in ("random", "cycle"):
            raise RLError(f"ScenarioSampler: mode {mode!r} is not 'random' or 'cycle'")
        self.scenarios = tuple(scenarios)
        self.mode, self.reverse_prob, self.yaw_jitter_rad = mode, reverse_prob, yaw_jitter_rad
        self.level = 1.0
        self.set_curriculum_level(level)
        self.rng = np.random.default_rng()
        self._next = 0

    def set_curriculum_level(self, level: float) -> int:
        """Draw from the first ``ceil(level · pool)`` scenarios; returns that count."""
        self.level = min(1.0, max(1e-9, float(level)))
        return self.pool_size

    @property
    def pool_size(self) -> int:
        """How many scenarios the current level draws from."""
        return max(1, math.ceil(self.level * len(self.scenarios) - 1e-9))

    def options(self) -> list[dict[str, Any]]:
        """The next episode's reset options, then a fallback if the env rejects them.

        An augmented start (reversed pair, jittered yaw) may be too close to a wall: then the
        plain scenario is the fallback.
        """
        if self.mode == "cycle":
            sc = self.scenarios[self._next % len(self.scenarios)]
            self._next += 1
            return [{"scenario": sc}]
        sc = self.scenarios[int(self.rng.integers(self.pool_size))]
        start, goal = np.asarray(sc.start, float), np.asarray(sc.goal, float)
        if self.rng.random() < self.reverse_prob:
            start = np.array([goal[0], goal[1], self.rng.uniform(-math.pi, math.pi)])
            goal = np.asarray(sc.start, float)[:2]
        elif self.yaw_jitter_rad > 0:
            start[2] += self.rng.uniform(-self.yaw_jitter_rad, self.yaw_jitter_rad)
        return [{"start": start, "goal": goal}, {"scenario": sc}]
