"""Training configuration: frozen dataclasses, loaded from TOML or JSON (unknown keys raise).

The defaults, with the source of each value, are documented in ``defaults.toml`` beside this
module (a test checks that the file and the dataclasses agree). ``TrainConfig.to_dict()`` is
what ``corobot train`` saves beside the model, and ``TrainConfig.from_dict`` reads it back.

>>> cfg = TrainConfig.from_dict({"algo": "sac", "ppo": {"n_steps": 128}})
>>> cfg.algo, cfg.ppo.n_steps, cfg.ppo.batch_size
('sac', 128, 64)
>>> TrainConfig.from_dict({"timestep": 5})
Traceback (most recent call last):
...
corobot_env.baselines.rl.errors.RLError: train config: unknown keys ['timestep']; allowed: ...
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from corobot_env.baselines.rl.errors import RLError
from corobot_env.core.records import check_keys, lists_to_tuples
from corobot_env.envs.rewards import RewardWeights

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ALGOS = ("ppo", "sac")
VEC_ENVS = ("subproc", "dummy", "batched")
CURRICULUM_KEYS = ("shortest_m", "difficulty")
LR_SCHEDULES = ("constant", "linear")


def _need(ok: bool, what: str) -> None:
    if not ok:
        raise RLError(f"train config: {what}")


@dataclass(frozen=True)
class FeatureParams:
    """The observation encoder in the policy network (:mod:`.features`).

    Attributes:
        n_sectors: the 1081-beam scan is min-pooled into this many equal sectors.
        scan_clip_m: ranges are clipped to this and scaled to 0..1, m.
        goal_clip_m: the goal range is clipped to this and scaled to 0..1, m.
    """

    n_sectors: int = 36
    scan_clip_m: float = 10.0
    goal_clip_m: float = 20.0

    def __post_init__(self) -> None:
        _need(1 <= self.n_sectors <= 1081, f"features.n_sectors={self.n_sectors}: 1–1081")
        _need(0.1 <= self.scan_clip_m <= 100.0, "features.scan_clip_m must be in 0.1–100 m")
        _need(0.1 <= self.goal_clip_m <= 1000.0, "features.goal_clip_m must be in 0.1–1000 m")


@dataclass(frozen=True)
class PPOParams:
    """``stable_baselines3.PPO`` arguments (sources in ``defaults.toml``); net_arch per head."""

    learning_rate: float = 3e-4
    lr_schedule: str = "constant"
    n_steps: int = 1024
    batch_size: int = 64
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    target_kl: float = 0.0
    use_sde: bool = False
    sde_sample_freq: int = -1
    log_std_init: float = -1.0
    net_arch: tuple[int, ...] = (64, 64)

    def __post_init__(self) -> None:
        _need(self.n_steps >= 2 and self.batch_size >= 2, "ppo.n_steps and batch_size ≥ 2")
        _need(self.n_epochs >= 1, "ppo.n_epochs ≥ 1")
        _need(0.0 < self.gamma <= 1.0 and 0.0 < self.gae_lambda <= 1.0, "ppo.gamma, gae_lambda")
        _need(self.learning_rate > 0 and self.clip_range > 0, "ppo.learning_rate, clip_range > 0")
        _need(self.lr_schedule in LR_SCHEDULES, f"ppo.lr_schedule: one of {LR_SCHEDULES}")
        _need(self.target_kl >= 0.0, "ppo.target_kl ≥ 0 (0: off)")
        _check_arch(self.net_arch, "ppo")

    def sb3_kwargs(self) -> dict[str, Any]:
        """Constructor keyword arguments of ``PPO`` (policy_kwargs apart; imports SB3)."""
        out = dataclasses.asdict(self)
        del out["log_std_init"], out["net_arch"], out["lr_schedule"]
        out["target_kl"] = self.target_kl or None
        if self.lr_schedule == "linear":
            from stable_baselines3.common.utils import LinearSchedule

            out["learning_rate"] = LinearSchedule(self.learning_rate, 0.0, 1.0)
        return out


@dataclass(frozen=True)
class SACParams:
    """``stable_baselines3.SAC`` arguments (sources in ``defaults.toml``)."""

    learning_rate: float = 7.3e-4
    buffer_size: int = 50_000
    batch_size: int = 256
    tau: float = 0.02
    gamma: float = 0.98
    train_freq: int = 8
    gradient_steps: int = 8
    learning_starts: int = 10_000
    ent_coef: str | float = "auto"
    use_sde: bool = True
    log_std_init: float = -3.0
    net_arch: tuple[int, ...] = (64, 64)

    def __post_init__(self) -> None:
        _need(self.buffer_size >= self.batch_size >= 1, "sac.buffer_size ≥ batch_size ≥ 1")
        _need(self.train_freq >= 1 and self.gradient_steps >= 1, "sac.train_freq, gradient_steps")
        _need(self.learning_starts >= 0, "sac.learning_starts ≥ 0")
        _need(0.0 < self.tau <= 1.0 and 0.0 < self.gamma <= 1.0, "sac.tau, gamma in (0, 1]")
        _check_arch(self.net_arch, "sac")

    def sb3_kwargs(self) -> dict[str, Any]:
        """Constructor keyword arguments of ``SAC`` (policy_kwargs apart)."""
        out = dataclasses.asdict(self)
        del out["log_std_init"], out["net_arch"]
        return out


@dataclass(frozen=True)
class CurriculumParams:
    """Curriculum over the train scenarios, easiest first.

    Attributes:
        enabled: off: every train scenario from the start.
        key: rank by ``"shortest_m"`` (proved path length, m) or ``"difficulty"`` (detour ratio).
        start_fraction: share of the ranked scenarios drawn from at step 0.
        full_at: share of the total timesteps at which all scenarios are drawn (linear ramp).
    """

    enabled: bool = False
    key: str = "shortest_m"
    start_fraction: float = 0.3
    full_at: float = 0.5

    def __post_init__(self) -> None:
        _need(self.key in CURRICULUM_KEYS, f"curriculum.key {self.key!r}: one of {CURRICULUM_KEYS}")
        _need(0.0 < self.start_fraction <= 1.0, "curriculum.start_fraction in (0, 1]")
        _need(0.0 < self.full_at <= 1.0, "curriculum.full_at in (0, 1]")

    def level(self, progress: float) -> float:
        """Share of the ranked scenarios drawn from at training progress 0..1."""
        if not self.enabled:
            return 1.0
        ramp = min(1.0, max(0.0, progress) / self.full_at)
        return self.start_fraction + (1.0 - self.start_fraction) * ramp


@dataclass(frozen=True)
class RandomizeParams:
    """Upper bounds of the per-episode randomisation (``[randomize]`` in the train config).

    Attributes:
        enabled: off: the training envs' observations pass through unchanged.
        scan_sigma_m: extra range noise σ, drawn per episode in [0, this], m.
        dropout_prob: beam dropout probability, drawn per episode in [0, this].
        goal_range_error: relative goal-range bias, per episode in ±this.
        goal_bearing_error_deg: goal-bearing bias, per episode in ±this, deg.
        goal_bearing_sigma_deg: goal-bearing jitter σ, every step, deg.
        velocity_sigma: velocity noise σ (m/s and rad/s), every step.
    """

    enabled: bool = False
    scan_sigma_m: float = 0.03
    dropout_prob: float = 0.1
    goal_range_error: float = 0.05
    goal_bearing_error_deg: float = 5.0
    goal_bearing_sigma_deg: float = 1.0
    velocity_sigma: float = 0.02

    def __post_init__(self) -> None:
        ok = (
            0.0 <= self.scan_sigma_m <= 1.0
            and 0.0 <= self.dropout_prob <= 0.9
            and 0.0 <= self.goal_range_error <= 0.5
            and 0.0 <= self.goal_bearing_error_deg <= 45.0
            and 0.0 <= self.goal_bearing_sigma_deg <= 45.0
            and 0.0 <= self.velocity_sigma <= 1.0
        )
        if not ok:
            raise RLError(
                "train config: [randomize] bounds: scan_sigma_m 0–1, dropout_prob 0–0.9, "
                "goal_range_error 0–0.5, goal_bearing_*_deg 0–45, velocity_sigma 0–1"
            )


@dataclass(frozen=True)
class PlanParams:
    """The global plan as an observation (``[plan]`` in the train config, :mod:`.plan_obs`).

    Attributes:
        enabled: add the ``plan`` key (the prior map's cost-to-go field in the robot frame).
        lookahead_m: the two distances down the field whose body-frame bearings are given, m.
        ctg_clip_m: the cost-to-go is clipped to this and scaled to 0..1, m.
        near_m: a robot off the field reads the nearest field cell within this, m.
        shaping: add ``w_progress · (Δ cost-to-go − Δ goal range)`` to the training reward.
        shaping_clip_m: each step's shaping progress is clipped to ±this, m.
        cache_size: fields kept per process (LRU; one per start and goal).
        reverse_weight: training-reward penalty per step on reverse driving,
            ``−w · max(0, −(left + right) / 2)`` of the normalised wheel command (0: off).
    """

    enabled: bool = False
    lookahead_m: tuple[float, float] = (1.0, 2.5)
    ctg_clip_m: float = 30.0
    near_m: float = 1.0
    shaping: bool = True
    shaping_clip_m: float = 0.3
    cache_size: int = 256
    reverse_weight: float = 0.0

    def __post_init__(self) -> None:
        la = tuple(self.lookahead_m)
        _need(
            len(la) == 2 and 0.1 <= la[0] <= la[1] <= 20.0,
            f"plan.lookahead_m={list(la)}: two distances 0.1 ≤ a ≤ b ≤ 20 m",
        )
        _need(1.0 <= self.ctg_clip_m <= 1000.0, "plan.ctg_clip_m in 1–1000 m")
        _need(0.1 <= self.near_m <= 5.0, "plan.near_m in 0.1–5 m")
        _need(0.01 <= self.shaping_clip_m <= 5.0, "plan.shaping_clip_m in 0.01–5 m")
        _need(1 <= self.cache_size <= 100_000, "plan.cache_size in 1–100000")
        _need(0.0 <= self.reverse_weight <= 10.0, "plan.reverse_weight in 0–10")


def _check_arch(arch: tuple[int, ...], where: str) -> None:
    _need(
        len(arch) >= 1 and all(isinstance(n, int) and 1 <= n <= 1024 for n in arch),
        f"{where}.net_arch={list(arch)}: 1+ layer widths in 1–1024",
    )


NESTED: dict[str, type] = {
    "features": FeatureParams,
    "ppo": PPOParams,
    "sac": SACParams,
    "curriculum": CurriculumParams,
    "reward": RewardWeights,
    "randomize": RandomizeParams,
    "plan": PlanParams,
}


@dataclass(frozen=True)
class TrainConfig:
    """Everything one training run uses (see ``defaults.toml`` for each field's meaning)."""

    algo: str = "ppo"
    suite: str = "campus-easy"
    suites: tuple[str, ...] = ()
    exclude_worlds: tuple[str, ...] = ()
    timesteps: int = 200_000
    max_wall_s: float = 0.0
    seed: int = 0
    n_envs: int = 2
    vec_env: str = "subproc"
    torch_threads: int = 1
    max_episode_steps: int = 0
    normalize_obs_keys: tuple[str, ...] = ("velocity",)
    normalize_reward: bool = True
    clip_obs: float = 10.0
    reverse_prob: float = 0.5
    yaw_jitter_deg: float = 45.0
    val_fraction: float = 0.1
    eval_freq: int = 20_000
    eval_episodes: int = 6
    checkpoint_freq: int = 50_000
    progress_bar: bool = True
    tensorboard: bool = True
    features: FeatureParams = field(default_factory=FeatureParams)
    ppo: PPOParams = field(default_factory=PPOParams)
    sac: SACParams = field(default_factory=SACParams)
    curriculum: CurriculumParams = field(default_factory=CurriculumParams)
    reward: RewardWeights = field(default_factory=RewardWeights)
    randomize: RandomizeParams = field(default_factory=RandomizeParams)
    plan: PlanParams = field(default_factory=PlanParams)

    def __post_init__(self) -> None:
        _need(self.algo in ALGOS, f"unknown algorithm {self.algo!r}; use one of {ALGOS}")
        _need(self.vec_env in VEC_ENVS, f"vec_env {self.vec_env!r}: one of {VEC_ENVS}")
        _need(self.timesteps >= 1, f"timesteps={self.timesteps} must be ≥ 1")
        _need(0.0 <= self.max_wall_s < 1e7, f"max_wall_s={self.max_wall_s}: 0 (off) or > 0 s")
        _need(1 <= self.n_envs <= 256, f"n_envs={self.n_envs}: 1–256")
        _need(self.torch_threads >= 1 and self.max_episode_steps >= 0, "torch_threads ≥ 1")
        _need(0.0 <= self.reverse_prob <= 1.0, "reverse_prob in 0–1")
        _need(0.0 <= self.yaw_jitter_deg <= 180.0, "yaw_jitter_deg in 0–180")
        _need(0.0 <= self.val_fraction < 1.0, "val_fraction in [0, 1)")
        _need(min(self.eval_freq, self.checkpoint_freq) >= 0, "eval/checkpoint freq ≥ 0")
        _need(self.eval_episodes >= 1, "eval_episodes ≥ 1")
        _need(
            all(isinstance(x, str) and x for x in (*self.suites, *self.exclude_worlds)),
            "suites and exclude_worlds are lists of names",
        )
        _need(not self.exclude_worlds or bool(self.suites), "exclude_worlds needs suites")
        _need(math.isfinite(self.clip_obs) and self.clip_obs > 0, "clip_obs > 0")
        for key in self.normalize_obs_keys:
            _need(
                key in ("goal", "pose", "velocity"),
                f"normalize_obs_keys: {key!r} is not "
                "one of goal, pose, velocity (scan is scaled in the network)",
            )

    @property
    def algo_params(self) -> PPOParams | SACParams:
        """The parameter block of ``algo``."""
        return self.ppo if self.algo == "ppo" else self.sac

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with top-level fields changed (validated); blocks may be dataclasses."""
        plain = {
            k: dataclasses.asdict(v)
            if dataclasses.is_dataclass(v) and not isinstance(v, type)
            else v
            for k, v in changes.items()
        }
        return TrainConfig.from_dict(json.loads(json.dumps({**self.to_dict(), **plain})))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (tuples as lists)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "train config") -> TrainConfig:
        """Validate a dict (as from TOML/JSON); unknown keys raise :class:`RLError`."""
        fixed = _known(data, cls, where)
        for key, kind in NESTED.items():
            if key in fixed:
                value = fixed[key]
                if not isinstance(value, dict):
                    raise RLError(f"{where}: [{key}] must be a table of {kind.__name__} fields")
                fixed[key] = _build(kind, _known(value, kind, f"{where}: [{key}]"), where)
        return _build(cls, fixed, where)

    @classmethod
    def from_file(cls, path: str | Path) -> TrainConfig:
        """Read a TOML (``.toml``) or JSON file; raises :class:`RLError` naming the file."""
        path = Path(path)
        try:
            text = path.read_text()
            data = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
        except (OSError, ValueError) as exc:
            raise RLError(f"train config {path}: cannot read it ({exc})") from exc
        if "config" in data and isinstance(data["config"], dict) and "algo" not in data:
            data = data["config"]  # a model's saved sidecar JSON
        return cls.from_dict(data, where=f"train config {path}")


def _known(data: dict[str, Any], cls: type, where: str) -> dict[str, Any]:
    check_keys(cls, data, RLError, where, "{where}: unknown keys {unknown}; allowed: {known}")
    return lists_to_tuples(data)


def _build(cls: type, kwargs: dict[str, Any], where: str) -> Any:
    try:
        return cls(**kwargs)
    except RLError:
        raise
    except (TypeError, ValueError) as exc:
        raise RLError(f"{where}: {exc}") from exc
