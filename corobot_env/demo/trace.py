"""A recording wrapper around the RHC policy, and the trace of one demo run.

The evaluation loop (:func:`corobot_env.evaluation.episode.run_episode`) steps the env and
records the true poses; it has no per-step hook, so :class:`TracingPolicy` sits between it and
the policy: each ``act`` notes the fused pose the policy saw and which replans it made, and
calls an optional callback (the progress bar). It changes nothing the policy does.

>>> from corobot_env.baselines import RHCPolicy
>>> tp = TracingPolicy(RHCPolicy())
>>> tp.reset()
>>> obs = {"scan": np.full(1081, 30.0, np.float32), "scan_valid": np.zeros(1081, np.float32),
...        "pose": np.zeros(3, np.float32), "velocity": np.zeros(2, np.float32),
...        "goal": np.array([5.0, 0.0], np.float32)}
>>> _ = tp.act(obs)
>>> tp.fused.shape, tp.plan_steps
((1, 3), [0])
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.policy import Observation, Overlay, PolicyContext
from corobot_env.baselines.rhc import Plan
from corobot_env.baselines.rhc_policy import RHCPolicy

F64 = npt.NDArray[np.float64]


class TracingPolicy:
    """An :class:`~corobot_env.baselines.rhc_policy.RHCPolicy` that records what it did.

    Args:
        policy: the wrapped policy (its plans are read from ``policy.plans``).
        on_step: called after every ``act`` with the step index (0-based).
    """

    def __init__(
        self, policy: RHCPolicy | Any, on_step: Callable[[int], None] | None = None
    ) -> None:
        self.policy = policy
        self.on_step = on_step
        self._fused: list[F64] = []
        self._used: list[F64] = []
        self.plan_steps: list[int] = []

    def reset(self, seed: int | None = None, *, context: PolicyContext | None = None) -> None:
        """Reset the policy and forget the records."""
        self.policy.reset(seed=seed, context=context)
        self._fused = []
        self._used = []
        self.plan_steps = []

    def act(self, observation: Observation) -> npt.NDArray[np.float32]:
        """The policy's action; records the fused pose and the step of every new plan."""
        action = self.policy.act(observation)
        step = len(self._fused)
        fused = np.asarray(observation["pose"], dtype=np.float64).reshape(3)
        self._fused.append(fused)
        used = getattr(self.policy, "last_pose", None)  # RHCPolicy: the (scan-corrected) pose
        self._used.append(fused if used is None else np.asarray(used, dtype=np.float64))
        self.plan_steps.extend([step] * (len(self.policy.plans) - len(self.plan_steps)))
        if self.on_step is not None:
            self.on_step(step)
        return action

    def overlay(self) -> Overlay:
        """The wrapped policy's overlay (planned, executed, travelled points)."""
        return self.policy.overlay()

    @property
    def fused(self) -> F64:
        """(T, 3) the env's fused [N, E, yaw] (observation) at each step, m / rad."""
        return np.array(self._fused, dtype=np.float64).reshape(-1, 3)

    @property
    def used(self) -> F64:
        """(T, 3) the pose the planner used: the fused one, or the policy's scan-matched one."""
        return np.array(self._used, dtype=np.float64).reshape(-1, 3)


@dataclass(frozen=True, eq=False)
class DemoTrace:
    """Everything the figures need from one run (NED m, rad, s).

    Attributes:
        true: (T + 1, 3) true poses [N, E, yaw]: at reset, then after each step.
        fused: (T, 3) the env's fused poses (the observation) before each step.
        used: (T, 3) the poses the planner used (fused, or corrected by a localizer).
        plans: every replan, in order.
        plan_steps: the step at which each plan was made.
        dt_s: control period, s.
        start: (3,) start pose; goal: (2,) goal N-E.
        goal_tolerance_m: the env's success radius, m.
        footprint: (4, 2) chassis corners in the body frame (x forward, y right), m.
        title: a one-line description (suite / scenario / map access / seed).
    """

    true: F64
    fused: F64
    used: F64
    plans: list[Plan]
    plan_steps: list[int]
    dt_s: float
    start: F64
    goal: F64
    goal_tolerance_m: float
    footprint: F64
    title: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """Control periods run."""
        return int(self.true.shape[0] - 1)

    def plans_until(self, step: int) -> list[Plan]:
        """The plans made at or before ``step``."""
        return [p for p, k in zip(self.plans, self.plan_steps, strict=True) if k <= step]

    def executed_until(self, step: int) -> F64:
        """(m, 2) N-E points handed to the controller at or before ``step`` (green)."""
        pts = [p.executed[:, :2] for p in self.plans_until(step) if p.executed.size]
        return np.concatenate(pts) if pts else np.empty((0, 2))

    def current_plan(self, step: int) -> Plan | None:
        """The latest plan with points at or before ``step`` (yellow), or None."""
        moving = [p for p in self.plans_until(step) if p.points.size]
        return moving[-1] if moving else None
