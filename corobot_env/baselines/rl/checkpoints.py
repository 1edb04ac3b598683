"""Saving and loading models: ``STEM.zip`` + ``STEM.vecnormalize.pkl`` + ``STEM.json``.

Every model this package writes (final, best, periodic checkpoints, the shipped policy) is three
files with one stem: the stable-baselines3 zip, its ``VecNormalize`` statistics (pickled, as
``VecNormalize.save`` writes them) and a JSON sidecar with the algorithm, the observation-layout
fingerprint (:mod:`.layout`), the full training config, the env arguments, the step count and
the package versions. The registry's ``ppo`` and ``SB3Policy.load`` read the first two; the
loaders here also read the sidecar and check the layout against the env first.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from corobot_env.baselines.rl.config import ALGOS
from corobot_env.baselines.rl.errors import RLError
from corobot_env.baselines.rl.layout import check_layout, env_layout, layout_of

SIDECAR_FORMAT = "corobot-rl-model/1"


def stem_of(path: str | Path) -> Path:
    """``dir/name`` of ``dir/name.zip`` (or of ``dir/name``)."""
    p = Path(path)
    return p.with_suffix("") if p.suffix == ".zip" else p


def vecnormalize_path(stem: Path) -> Path:
    """Where the ``VecNormalize`` statistics of ``stem`` live."""
    return stem.with_name(stem.name + ".vecnormalize.pkl")


def sidecar_path(stem: Path) -> Path:
    """Where the JSON sidecar of ``stem`` lives."""
    return stem.with_name(stem.name + ".json")


def versions() -> dict[str, str]:
    """Versions of the packages a model depends on."""
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for pkg in ("corobot-env", "stable-baselines3", "torch", "gymnasium", "numpy"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            continue
    return out


# The last rollout observations (raw, one per env: 8.7 kB each, twice) would make the zip grow
# with n_envs; a resumed run resets its envs instead (SB3 does when ``_last_obs`` is None).
UNSAVED = ("_last_obs", "_last_original_obs")


def save_agent(model: Any, vecnormalize: Any, stem: str | Path, meta: dict[str, Any]) -> Path:
    """Write ``stem.zip``, ``stem.vecnormalize.pkl`` (if any) and ``stem.json``; returns the zip."""
    stem = stem_of(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    model.save(str(stem) + ".zip", exclude=list(UNSAVED))
    if vecnormalize is not None:
        vecnormalize.save(str(vecnormalize_path(stem)))
    side = {
        "format": SIDECAR_FORMAT,
        **meta,
        "num_timesteps": int(model.num_timesteps),
        "versions": versions(),
    }
    sidecar_path(stem).write_text(json.dumps(side, indent=1, default=str) + "\n")
    return Path(str(stem) + ".zip")


@dataclass(frozen=True)
class Checkpoint:
    """A model on disk: its files, algorithm, layout and sidecar metadata."""

    model_path: Path
    vecnormalize_path: Path | None
    algo: str
    layout: dict[str, Any]
    meta: dict[str, Any]


def _find_zip(path: Path, algo: str | None) -> Path:
    if path.is_dir():
        names = [f"{algo}.zip"] if algo else [f"{a}.zip" for a in ALGOS]
        found = [path / n for n in names if (path / n).is_file()]
        if not found:
            raise RLError(f"checkpoint folder {path} holds no {' or '.join(names)}")
        return found[0]
    zpath = path if path.suffix == ".zip" else Path(str(path) + ".zip")
    if not zpath.is_file():
        raise RLError(f"no checkpoint at {path} (expected a stable-baselines3 .zip)")
    return zpath


def _zip_layout(zpath: Path) -> dict[str, Any]:
    """The layout from the zip's own stored observation space (models without a sidecar)."""
    from stable_baselines3.common.save_util import load_from_zip_file

    try:
        data, _, _ = load_from_zip_file(zpath, device="cpu")
    except (zipfile.BadZipFile, ValueError, KeyError, OSError, RuntimeError) as exc:
        raise RLError(
            f"checkpoint {zpath} is not a readable stable-baselines3 zip ({exc})"
        ) from exc
    if not data or "observation_space" not in data:
        raise RLError(f"checkpoint {zpath} stores no observation space")
    fx = (data.get("policy_kwargs") or {}).get("features_extractor_kwargs")
    return layout_of(data["observation_space"], features=fx)


def read_checkpoint(path: str | Path, algo: str | None = None) -> Checkpoint:
    """Locate a model's files and read its sidecar (or, lacking one, the zip's own space).

    Args:
        path: ``STEM.zip``, ``STEM`` or a run folder holding ``ppo.zip`` / ``sac.zip``.
        algo: ``"ppo"`` or ``"sac"``; required only when the model has no sidecar.
    """
    if algo is not None and algo not in ALGOS:
        raise RLError(f"unknown algorithm {algo!r}; use one of {ALGOS}")
    zpath = _find_zip(Path(path), algo)
    stem = stem_of(zpath)
    side = sidecar_path(stem)
    meta: dict[str, Any] = {}
    if side.is_file():
        try:
            meta = json.loads(side.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise RLError(f"checkpoint sidecar {side} is not readable JSON ({exc})") from exc
    found = meta.get("algo", algo)
    if found not in ALGOS:
        raise RLError(f"checkpoint {zpath}: unknown algorithm {found!r}; name it (ppo:PATH)")
    if algo is not None and found != algo:
        raise RLError(f"checkpoint {zpath} is a {found} model, not {algo}")
    layout = meta.get("layout") or _zip_layout(zpath)
    stats = vecnormalize_path(stem)
    return Checkpoint(zpath, stats if stats.is_file() else None, found, layout, meta)


def algo_class(algo: str) -> Any:
    """The stable-baselines3 class of ``"ppo"`` / ``"sac"``."""
    if algo not in ALGOS:
        raise RLError(f"unknown algorithm {algo!r}; use one of {ALGOS}")
    import stable_baselines3 as sb3

    return getattr(sb3, algo.upper())


def load_model(ckpt: Checkpoint, env: Any = None, **kwargs: Any) -> Any:
    """The SB3 model of a checkpoint (CPU), attached to ``env`` when given."""
    try:
        return algo_class(ckpt.algo).load(str(ckpt.model_path), env=env, device="cpu", **kwargs)
    except (zipfile.BadZipFile, KeyError, OSError, RuntimeError, EOFError) as exc:
        raise RLError(f"checkpoint {ckpt.model_path} cannot be loaded ({exc})") from exc


def load_policy(path: str | Path, algo: str | None = None, *, env: Any = None) -> Any:
    """A checkpoint as an :class:`~corobot_env.baselines.policy.SB3Policy` (raw observations).

    With ``env`` (a ``Corobot-RHC-v0``), the checkpoint's layout is checked against it first:
    a model made for another observation layout raises
    :class:`~corobot_env.baselines.rl.errors.LayoutMismatchError` saying what differs.
    """
    from corobot_env.baselines.errors import BaselineError
    from corobot_env.baselines.policy import SB3Policy

    ckpt = read_checkpoint(path, algo)
    if env is not None:
        current = env_layout(env, features=ckpt.layout.get("features"))
        check_layout(ckpt.layout, current, f"checkpoint {ckpt.model_path}")
    stats = str(ckpt.vecnormalize_path) if ckpt.vecnormalize_path else None
    try:
        policy = SB3Policy.load(str(ckpt.model_path), ckpt.algo.upper(), stats)
    except (zipfile.BadZipFile, KeyError, OSError, RuntimeError, EOFError, BaselineError) as exc:
        raise RLError(f"checkpoint {ckpt.model_path} cannot be loaded ({exc})") from exc
    policy.checkpoint = ckpt  # type: ignore[attr-defined]
    return policy


def shipped_policy_path(algo: str = "ppo") -> Path:
    """The shipped model ``corobot_env/data/policies/<algo>-*.zip`` (first in name order)."""
    folder = Path(str(resources.files("corobot_env.data"))) / "policies"
    found = sorted(folder.glob(f"{algo}-*.zip")) if folder.is_dir() else []
    if not found:
        raise RLError(
            f"no shipped {algo} policy in {folder}; produce it with scripts/train_shipped_policy.sh"
        )
    return found[0]
