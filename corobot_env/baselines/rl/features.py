"""The observation encoder inside the policy network (a stable-baselines3 features extractor).

The model reads the env's **raw** observation dict, so any adapter (``SB3Policy``, the benchmark
runner, the hardware loop) can drive it with exactly what the env or the robot produces; the
encoding travels inside the saved model instead of in a wrapper that would have to be
re-applied at every call site. Features, in order:

| features | from | encoding |
| --- | --- | --- |
| ``n_sectors`` | ``scan`` m, ``scan_valid`` | min range per sector, over valid beams (1) |
| 3 | ``goal`` (range m, bearing rad) | min(range, ``goal_clip_m``) / ``goal_clip_m``, sin, cos |
| 2 | ``velocity`` (v m/s, ω rad/s) | as given (VecNormalize normalises it) |
| 7 | ``plan`` (only when the space has it) | as given (:mod:`.plan_obs`, already in −1..1) |

(1) invalid beams count as ``scan_clip_m``; ranges clipped to ``scan_clip_m`` and divided by it
(0 near … 1 far); sectors follow the scan order, sector 0 the rightmost (ROS −135°). The
bearing is positive to the right.

``pose`` (absolute fused N, E, yaw) is not used: a policy should not memorise positions.
Min-pooling (not averaging) keeps the nearest obstacle of each sector, the conservative choice
for a reactive policy; per-beam running statistics (VecNormalize) would break that, so the scan
is scaled by a fixed range instead.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch.nn import functional as F  # noqa: N812

if TYPE_CHECKING:
    from corobot_env.baselines.rl.config import TrainConfig

REQUIRED_KEYS = ("goal", "scan", "scan_valid", "velocity")


class CorobotFeatures(BaseFeaturesExtractor):
    """Sector-pooled scan + goal (range, sin, cos) + velocity, as one float vector.

    Args:
        observation_space: the env's ``Dict`` space (must hold :data:`REQUIRED_KEYS`).
        n_sectors: sectors the scan is min-pooled into (adaptive pooling: any beam count).
        scan_clip_m: range clip and scale, m.
        goal_clip_m: goal range clip and scale, m.
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        n_sectors: int = 36,
        scan_clip_m: float = 10.0,
        goal_clip_m: float = 20.0,
    ) -> None:
        missing = [k for k in REQUIRED_KEYS if k not in observation_space.spaces]
        if missing:
            from corobot_env.baselines.rl.errors import LayoutMismatchError

            raise LayoutMismatchError(f"CorobotFeatures: observation lacks keys {missing}")
        n_vel = int(observation_space.spaces["velocity"].shape[0])  # type: ignore[index]
        plan = observation_space.spaces.get("plan")
        n_plan = int(plan.shape[0]) if plan is not None else 0  # type: ignore[index]
        super().__init__(observation_space, features_dim=n_sectors + 3 + n_vel + n_plan)
        self.use_plan = n_plan > 0
        self.n_sectors = n_sectors
        self.scan_clip_m = float(scan_clip_m)
        self.goal_clip_m = float(goal_clip_m)

    def forward(self, observations: dict[str, Any]) -> torch.Tensor:
        """(batch, features_dim) features of a batch of observation dicts."""
        scan, valid = observations["scan"], observations["scan_valid"]
        clip = self.scan_clip_m
        ranges = torch.where(valid > 0.5, scan, torch.full_like(scan, clip)).clamp(0.0, clip)
        sectors = -F.adaptive_max_pool1d(-ranges.unsqueeze(1), self.n_sectors).squeeze(1)
        goal = observations["goal"]
        rng = goal[:, :1].clamp(0.0, self.goal_clip_m) / self.goal_clip_m
        bearing = goal[:, 1:2]
        parts = [sectors / clip, rng, torch.sin(bearing), torch.cos(bearing)]
        parts.append(observations["velocity"])
        if self.use_plan:
            parts.append(observations["plan"])
        return torch.cat(parts, dim=1)


def policy_kwargs(config: TrainConfig) -> dict[str, Any]:
    """``policy_kwargs`` of the SB3 model: the encoder and the MLP sizes."""
    p = config.algo_params
    return {
        "features_extractor_class": CorobotFeatures,
        "features_extractor_kwargs": dataclasses.asdict(config.features),
        "net_arch": list(p.net_arch),
        "log_std_init": p.log_std_init,
    }
