"""One training run: vectorised sampled envs, SB3 PPO/SAC, evaluation, checkpoints, resume.

Writes under ``out``::

    <algo>.zip, <algo>.vecnormalize.npz, <algo>.json   the final model (json: config + layout)
    best/<algo>.*                                     best periodic evaluation (validation pool)
    checkpoints/<algo>_<steps>_steps.*                periodic checkpoints (resumable)
    monitor/env<k>.monitor.csv                        every training episode (return, success)
    eval/evaluations.npz                              the periodic evaluations (EvalCallback)
    tb/                                               TensorBoard logs
    config.json                                       the full config, as given
    curve.png                                         training curve (:mod:`.curve`)
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from corobot_env.baselines.rl.checkpoints import (
    algo_class,
    load_model,
    read_checkpoint,
    save_agent,
)
from corobot_env.baselines.rl.config import TrainConfig
from corobot_env.baselines.rl.envs import env_kwargs, load_suite, make_vec_env, split_pool
from corobot_env.baselines.rl.errors import RLError
from corobot_env.baselines.rl.layout import check_layout, digest, layout_of
from corobot_env.baselines.rl.obs_stats import load_stats


@dataclass(frozen=True)
class TrainResult:
    """What a run produced: the final model, its step count, wall time and throughput.

    Attributes:
        model_path: the final ``<algo>.zip``.
        best_path: the best evaluated model, or None (no evaluation ran).
        num_timesteps: env steps of the model (all runs, when resumed).
        steps_this_run: env steps taken by this call.
        wall_s: wall time of ``learn`` (env stepping and learning), s.
        steps_per_s: ``steps_this_run / wall_s``, env steps/s including learning.
        curve_path: the training-curve PNG, or None.
    """

    model_path: Path
    best_path: Path | None
    num_timesteps: int
    steps_this_run: int
    wall_s: float
    steps_per_s: float
    curve_path: Path | None


def _layout(venv: Any, config: TrainConfig) -> dict[str, Any]:
    beams = venv.get_attr("beam_angles", [0])[0]
    feats = dataclasses.asdict(config.features)
    return layout_of(venv.observation_space, beam_angles_rad=beams, features=feats)


def _new_model(config: TrainConfig, venv: Any, tb: str | None) -> Any:
    from corobot_env.baselines.rl.features import policy_kwargs  # imports torch

    cls = algo_class(config.algo)
    return cls(
        "MultiInputPolicy",
        venv,
        seed=config.seed,
        tensorboard_log=tb,
        verbose=0,
        device="cpu",
        policy_kwargs=policy_kwargs(config),
        **config.algo_params.sb3_kwargs(),
    )


def _resume(config: TrainConfig, venv: Any, layout: dict[str, Any], path: Any, tb: Any) -> Any:
    """(model, venv) continued from a checkpoint, after checking its algorithm and layout."""
    ckpt = read_checkpoint(path, config.algo)
    check_layout(ckpt.layout, layout, f"checkpoint {ckpt.model_path}")
    if ckpt.vecnormalize_path is not None:
        load_stats(ckpt.vecnormalize_path).apply_to(venv)
        venv.training, venv.norm_reward = True, config.normalize_reward
    model = load_model(ckpt, env=venv, tensorboard_log=tb)
    model.set_random_seed(config.seed + int(model.num_timesteps))
    return model, venv


def _callbacks(config: TrainConfig, out: Path, make_eval_env: Any, meta: Any, total: int) -> tuple:
    from stable_baselines3.common.callbacks import EvalCallback

    from corobot_env.baselines.rl import callbacks as cb

    thr = cb.ThroughputCallback()
    items: list[Any] = [thr]
    eval_env = None
    clock = cb.WallClockLimit(config.max_wall_s) if config.max_wall_s > 0 else None
    if clock is not None:
        items.append(clock)
    if config.curriculum.enabled:
        items.append(cb.CurriculumCallback(config.curriculum, total, clock))
    if config.checkpoint_freq:
        items.append(
            cb.CheckpointSaver(config.checkpoint_freq, out / "checkpoints", config.algo, meta)
        )
    if config.eval_freq:
        eval_env = make_eval_env()
        eval_env.seed(config.seed + 10_000)
        items.append(
            EvalCallback(
                eval_env,
                n_eval_episodes=config.eval_episodes,
                eval_freq=max(1, config.eval_freq // config.n_envs),
                log_path=str(out / "eval"),
                deterministic=True,
                verbose=0,
                callback_on_new_best=cb.SaveBest(out / "best" / config.algo, meta),
            )
        )
    return items, thr, eval_env


def train(config: TrainConfig, out: str | Path, *, resume: str | Path | None = None) -> TrainResult:
    """Train ``config.algo`` on ``config.suite``'s train split; see the module docstring.

    Args:
        config: the run's configuration (``config.timesteps`` is the total step target; a
            resumed run continues up to it).
        out: output folder (created).
        resume: a checkpoint (``.zip``, stem or run folder) to continue from.

    Raises:
        RLError: unknown suite, a checkpoint of another algorithm or observation layout, a
            resume target already reached.
    """
    import torch
    from stable_baselines3.common.callbacks import CallbackList

    torch.set_num_threads(config.torch_threads)
    out = Path(out)
    (out / "monitor").mkdir(parents=True, exist_ok=True)
    (out / "config.json").write_text(json.dumps(config.to_dict(), indent=1) + "\n")
    venv, make_eval_env, base = _training_envs(config, out / "monitor")
    eval_env = None
    try:
        layout = _layout(venv, config)
        tb = str(out / "tb") if config.tensorboard else None
        if resume is not None:
            model, venv = _resume(config, venv, layout, resume, tb)
        else:
            model = _new_model(config, venv, tb)
            venv.seed(config.seed)
        if tb is None:
            # SB3's default logger makes a folder $TMPDIR/SB3-<time> even when it writes nothing:
            # a logger without outputs writes nowhere (the run's files all go under ``out``).
            from stable_baselines3.common.logger import Logger

            model.set_logger(Logger(folder=None, output_formats=[]))
        remaining = config.timesteps - int(model.num_timesteps)
        if remaining <= 0:
            raise RLError(
                f"resume: the checkpoint already has {model.num_timesteps} steps ≥ "
                f"--timesteps {config.timesteps}; ask for more"
            )
        meta = _meta_fn(config, layout, base)
        items, _, eval_env = _callbacks(config, out, make_eval_env, meta, config.timesteps)
        n0, t0 = int(model.num_timesteps), time.perf_counter()
        model.learn(
            total_timesteps=remaining,
            callback=CallbackList(items),
            progress_bar=config.progress_bar,
            reset_num_timesteps=resume is None,
            tb_log_name=config.algo,
        )
        wall = time.perf_counter() - t0
        steps = int(model.num_timesteps) - n0
        rate = steps / wall if wall > 0 else 0.0
        final = save_agent(
            model,
            venv,
            out / config.algo,
            {**meta(), "training": {"wall_s": round(wall, 2), "steps_per_s": round(rate, 1)}},
        )
    finally:
        venv.close()
        if eval_env is not None:
            eval_env.close()
    best = out / "best" / f"{config.algo}.zip"
    curve = _curve(out)
    return TrainResult(
        final, best if best.is_file() else None, int(model.num_timesteps), steps, wall, rate, curve
    )


def _training_envs(config: TrainConfig, monitor: Path) -> tuple[Any, Any, dict[str, Any]]:
    """(training VecEnv, validation-env factory, sidecar entries) of one suite or of ``suites``."""
    if config.suites:
        from corobot_env.baselines.rl import corpus

        pools = corpus.world_pools(config)
        base = {
            "suite": {
                "name": "+".join(config.suites),
                "suites": [name for p in pools for name in p.suites],
                "worlds": {p.world: p.world_hash for p in pools},
                "exclude_worlds": list(config.exclude_worlds),
            },
            "train_scenarios": [i for p in pools for i in p.train_ids],
            "validation_scenarios": [i for p in pools for i in p.val_ids],
        }
        venv = corpus.make_corpus_vec_env(config, pools, monitor_dir=monitor)
        val_log = monitor.parent / "eval" / "validation"  # → validation.monitor.csv

        def make_corpus_eval_env() -> Any:
            val_log.parent.mkdir(parents=True, exist_ok=True)
            return corpus.make_corpus_eval_env(config, pools, monitor_file=val_log)

        return venv, make_corpus_eval_env, base
    suite = load_suite(config.suite)
    pool, val = split_pool(suite, config)
    base = {
        "suite": {"name": suite.name, "world": suite.world, "world_hash": suite.world_hash},
        "train_scenarios": [s.id for s in pool],
        "validation_scenarios": [s.id for s in val],
    }
    venv = make_vec_env(
        config,
        config.suite,
        pool,
        n_envs=config.n_envs,
        vec_env=config.vec_env,
        monitor_dir=monitor,
    )

    def make_eval_env() -> Any:
        return make_vec_env(
            config, config.suite, val, n_envs=1, vec_env="dummy", mode="cycle", training=False
        )

    return venv, make_eval_env, base


def _meta_fn(config: TrainConfig, layout: dict[str, Any], base: dict[str, Any]) -> Any:
    def keep(key: str) -> bool:  # a multi-world run's envs get no suite (the draws place them)
        return not (config.suites and key in ("suite", "split"))

    entries = {
        "algo": config.algo,
        "layout": layout,
        "layout_digest": digest(layout),
        "config": config.to_dict(),
        "env_id": "Corobot-RHC-v0",
        "env_kwargs": {k: v for k, v in env_kwargs(config, config.suite).items() if keep(k)},
        **base,
    }
    return lambda: dict(entries)


def _curve(out: Path) -> Path | None:
    try:
        from corobot_env.baselines.rl.curve import plot_training_curve

        return plot_training_curve(out, out / "curve.png")
    except ImportError:  # matplotlib is optional (viz extra)
        return None
