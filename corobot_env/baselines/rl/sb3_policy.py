"""A stable-baselines3 model behind the :class:`~corobot_env.baselines.policy.Policy` protocol.

The model is loaded through :func:`load_policy`, which runs
no code from the files; this module itself imports neither torch nor SB3.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.policy import Observation, PolicyContext
from corobot_env.baselines.rl import checkpoints
from corobot_env.baselines.rl.layout import check_layout, layout_of
from corobot_env.baselines.rl.obs_stats import load_stats
from corobot_env.core.errors import CorobotError


class SB3Policy:
    """A stable-baselines3 model behind the :class:`Policy` protocol.

    Args:
        model: anything with ``predict(obs, deterministic=True) -> (action, state)``.
        vecnormalize: anything with the ``normalize_obs`` the model was trained with (an SB3
            ``VecNormalize`` or :class:`~corobot_env.baselines.rl.obs_stats.ObsStats`), or None.
        deterministic: passed to ``predict``.
    """

    def __init__(
        self,
        model: Any,
        vecnormalize: Any = None,
        *,
        deterministic: bool = True,
        plan: Any = None,
    ):
        if not callable(getattr(model, "predict", None)):
            raise BaselineError(f"SB3Policy needs a model with predict(), got {type(model)}")
        self.model, self.vecnormalize, self.deterministic = model, vecnormalize, deterministic
        self.context = PolicyContext()
        self.plan = plan  # a PlanTracker when the model reads the plan observation
        self._plan_started = False

    @classmethod
    def load(cls, path: str, algo: str = "PPO", vecnormalize_path: str | None = None) -> SB3Policy:
        """Load a saved model (``STEM.zip`` + ``STEM.json`` + ``STEM.vecnormalize.npz``).

        Goes through :func:`load_policy`, which runs no
        code from the files (pickled entries are rebuilt, ``.pkl`` statistics refused);
        ``vecnormalize_path`` is accepted for compatibility and must be the checkpoint's own
        statistics file. Needs the ``rl`` extra.
        """
        try:
            import stable_baselines3  # noqa: F401  (the rl extra)
        except ImportError as exc:
            raise BaselineError(
                "SB3Policy.load needs stable-baselines3: pip install 'corobot-env[rl]'"
            ) from exc
        own = checkpoints.vecnormalize_path(checkpoints.stem_of(path))
        if vecnormalize_path is not None and Path(vecnormalize_path) != own:
            raise BaselineError(
                f"SB3Policy.load: statistics {vecnormalize_path} are not the checkpoint's own "
                f"({own})"
            )
        policy: SB3Policy = load_policy(path, algo.lower())
        return policy

    def reset(self, seed: int | None = None, *, context: PolicyContext | None = None) -> None:
        """Start an episode (a feed-forward SB3 model keeps no episode state).

        A model with the plan observation builds its field on the first ``act`` (it needs
        ``context.prior_map``).
        """
        self.context = context if context is not None else PolicyContext()
        self._plan_started = False

    def act(self, observation: Observation) -> npt.NDArray[np.float32]:
        """``predict`` on the (normalised) observation, clipped to [−1, 1] float32 (2,)."""
        obs: Any = {k: np.asarray(v, dtype=np.float32) for k, v in observation.items()}
        if self.plan is not None:
            if not self._plan_started:
                try:
                    self.plan.start(self.context.prior_map, observation)
                except CorobotError as exc:
                    raise BaselineError(str(exc)) from exc
                self._plan_started = True
            obs["plan"] = self.plan.features(observation)[0]
        if self.vecnormalize is not None:
            obs = self.vecnormalize.normalize_obs(obs)
        fast = _mean_action_net(self.model) if self.deterministic else None
        if fast is not None:
            action = fast(obs)
        else:
            action, _ = self.model.predict(obs, deterministic=self.deterministic)
        action = np.asarray(action, dtype=np.float32).reshape(-1)
        if action.shape != (2,) or not np.all(np.isfinite(action)):
            raise BaselineError(f"the SB3 model returned action {action!r}; expected 2 finite")
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def _mean_action_net(model: Any) -> Any:
    """``obs → deterministic action`` straight through an SB3 actor-critic's networks, or None.

    ``predict`` spends most of each call on checks and conversions of one observation; the
    deterministic action of a PPO Gaussian or gSDE policy without squashing is the action net's
    mean on the actor's latent, one forward pass under ``no_grad`` (the same numbers,
    ``test_the_fast_forward_equals_predict``): 0.21 instead of 0.53 ms CPU per call for
    ``ppo-campus-easy`` (``benchmarks/bench_rl_eval.py --act-only``, load ~19).
    """
    cached = getattr(model, "_corobot_fast", None)
    if cached is not None:
        return cached or None
    policy: Any = getattr(model, "policy", None)
    ok = (
        policy is not None
        and all(hasattr(policy, a) for a in ("mlp_extractor", "action_net", "extract_features"))
        and not getattr(policy, "squash_output", True)
    )
    fn: Any = False
    if ok:  # the model's own networks, so a policy class without these falls back to predict
        import torch
        from stable_baselines3.common.preprocessing import preprocess_obs

        features = getattr(policy, "pi_features_extractor", None) or policy.features_extractor
        space, norm = policy.observation_space, policy.normalize_images

        def fn(obs: dict[str, np.ndarray]) -> np.ndarray:
            with torch.no_grad():
                t = {
                    k: torch.as_tensor(np.asarray(v, dtype=np.float32)[None])
                    for k, v in obs.items()
                }
                feats = features(preprocess_obs(t, space, normalize_images=norm))
                mean = policy.action_net(policy.mlp_extractor.forward_actor(feats))
            return np.asarray(mean.numpy()[0])

    model._corobot_fast = fn
    return fn or None


def load_policy(path: str | Path, algo: str | None = None, *, env: Any = None) -> Any:
    """A checkpoint as an :class:`SB3Policy` (raw observations).

    With ``env`` (a ``Corobot-RHC-v0``), the checkpoint's layout is checked against it first:
    a model made for another observation layout raises
    :class:`~corobot_env.baselines.rl.errors.LayoutMismatchError` saying what differs.
    """
    from corobot_env.baselines.rl.config import TrainConfig

    ckpt = checkpoints.read_checkpoint(path, algo)
    config = TrainConfig.from_dict(ckpt.meta["config"], where=f"sidecar of {ckpt.model_path}")
    plan = None
    spaces = None
    if config.plan.enabled:
        from corobot_env.baselines.rl.plan_obs import PlanTracker, with_plan

        plan = PlanTracker(config.plan)
    if env is not None:
        obs_space = with_plan(env.observation_space) if plan is not None else env.observation_space
        beams = getattr(getattr(env, "unwrapped", env), "beam_angles", None)
        current = layout_of(obs_space, beam_angles_rad=beams, features=ckpt.layout.get("features"))
        check_layout(ckpt.layout, current, f"checkpoint {ckpt.model_path}")
        spaces = (obs_space, env.action_space)
    elif plan is not None:
        obs_space, act_space = checkpoints.default_spaces()
        spaces = (with_plan(obs_space), act_space)
    stats = load_stats(ckpt.vecnormalize_path) if ckpt.vecnormalize_path else None
    model = checkpoints.load_model(ckpt, spaces=spaces)
    policy = SB3Policy(model, stats, plan=plan)
    policy.checkpoint = ckpt  # type: ignore[attr-defined]
    return policy
