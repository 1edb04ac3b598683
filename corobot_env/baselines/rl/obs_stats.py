"""Observation/return normalisation statistics as data: ``STEM.vecnormalize.npz``.

SB3's ``VecNormalize.save`` pickles the whole wrapper, and unpickling a file can run any code
it names, so this package never reads a pickle. The statistics are a few arrays; they are
stored as an ``.npz`` read with ``allow_pickle=False``:

- ``format``: ``"corobot-obs-stats/1"``; ``meta``: JSON text with ``norm_obs``, ``norm_reward``,
  ``norm_obs_keys``, ``clip_obs``, ``clip_reward``, ``gamma``, ``epsilon``;
- ``obs/<key>/mean``, ``obs/<key>/var`` (the observation key's shape), ``obs/<key>/count`` ();
- ``ret/mean``, ``ret/var``, ``ret/count`` (the return statistics, scalars).

:class:`ObsStats` normalises observations exactly as ``VecNormalize.normalize_obs`` does
(``clip((x − mean) / sqrt(var + ε), ±clip_obs)`` per normalised key) and can be written into a
fresh ``VecNormalize`` to resume training.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.rl.errors import RLError

STATS_FORMAT = "corobot-obs-stats/1"
F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class RunningStats:
    """Mean, variance and sample count of one normalised quantity (SB3 ``RunningMeanStd``)."""

    mean: F64
    var: F64
    count: float


@dataclass(frozen=True)
class ObsStats:
    """What a ``VecNormalize`` knows, as arrays: see the module docstring."""

    obs: dict[str, RunningStats]
    ret: RunningStats
    norm_obs: bool = True
    norm_reward: bool = True
    norm_obs_keys: list[str] = field(default_factory=list)
    clip_obs: float = 10.0
    clip_reward: float = 10.0
    gamma: float = 0.99
    epsilon: float = 1e-8

    def normalize_obs(self, obs: dict[str, Any]) -> dict[str, Any]:
        """A copy of the observation dict with the normalised keys normalised (float32)."""
        out = dict(obs)
        if not self.norm_obs:
            return out
        for key in self.norm_obs_keys:
            s = self.obs[key]
            x = (np.asarray(obs[key]) - s.mean) / np.sqrt(s.var + self.epsilon)
            out[key] = np.clip(x, -self.clip_obs, self.clip_obs).astype(np.float32)
        return out

    @classmethod
    def of(cls, vecnormalize: Any) -> ObsStats:
        """The statistics of an SB3 ``VecNormalize`` (dict observations)."""
        rms = vecnormalize.obs_rms
        keys = list(vecnormalize.norm_obs_keys or (rms.keys() if isinstance(rms, dict) else []))
        obs = {k: _running(rms[k]) for k in keys} if isinstance(rms, dict) else {}
        return cls(
            obs=obs,
            ret=_running(vecnormalize.ret_rms),
            norm_obs=bool(vecnormalize.norm_obs),
            norm_reward=bool(vecnormalize.norm_reward),
            norm_obs_keys=keys,
            clip_obs=float(vecnormalize.clip_obs),
            clip_reward=float(vecnormalize.clip_reward),
            gamma=float(vecnormalize.gamma),
            epsilon=float(vecnormalize.epsilon),
        )

    def apply_to(self, vecnormalize: Any) -> Any:
        """Write these statistics into a ``VecNormalize`` (to resume training); returns it."""
        if list(vecnormalize.norm_obs_keys or []) != self.norm_obs_keys:
            raise RLError(
                f"normalisation statistics are for keys {self.norm_obs_keys}, the env "
                f"normalises {vecnormalize.norm_obs_keys}"
            )
        for key, s in self.obs.items():
            _assign(vecnormalize.obs_rms[key], s)
        _assign(vecnormalize.ret_rms, self.ret)
        vecnormalize.clip_obs, vecnormalize.clip_reward = self.clip_obs, self.clip_reward
        vecnormalize.gamma, vecnormalize.epsilon = self.gamma, self.epsilon
        return vecnormalize


def _running(rms: Any) -> RunningStats:
    return RunningStats(
        np.asarray(rms.mean, np.float64), np.asarray(rms.var, np.float64), float(rms.count)
    )


def _assign(rms: Any, s: RunningStats) -> None:
    rms.mean, rms.var, rms.count = s.mean.copy(), s.var.copy(), s.count


def save_stats(stats: ObsStats | Any, path: str | Path) -> Path:
    """Write ``stats`` (an :class:`ObsStats` or a ``VecNormalize``) as ``path`` (.npz)."""
    if not isinstance(stats, ObsStats):
        stats = ObsStats.of(stats)
    meta = {
        "norm_obs": stats.norm_obs,
        "norm_reward": stats.norm_reward,
        "norm_obs_keys": stats.norm_obs_keys,
        "clip_obs": stats.clip_obs,
        "clip_reward": stats.clip_reward,
        "gamma": stats.gamma,
        "epsilon": stats.epsilon,
    }
    arrays: dict[str, Any] = {"format": np.array(STATS_FORMAT), "meta": np.array(json.dumps(meta))}
    for key, s in stats.obs.items():
        arrays |= {f"obs/{key}/mean": s.mean, f"obs/{key}/var": s.var}
        arrays[f"obs/{key}/count"] = np.array(s.count)
    arrays |= {"ret/mean": stats.ret.mean, "ret/var": stats.ret.var}
    arrays["ret/count"] = np.array(stats.ret.count)
    path = Path(path)
    with path.open("wb") as fh:
        np.savez(fh, **arrays)
    return path


def load_stats(path: str | Path) -> ObsStats:
    """Read ``STEM.vecnormalize.npz`` (never unpickling); :class:`RLError` if it is not one."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        if str(arrays.get("format", "")) != STATS_FORMAT:
            raise RLError(f"{path} is not corobot normalisation statistics ({STATS_FORMAT})")
        meta = json.loads(str(arrays["meta"]))
        keys = [str(k) for k in meta["norm_obs_keys"]]
        obs = {k: _read(arrays, f"obs/{k}/") for k in keys}
        return ObsStats(
            obs=obs,
            ret=_read(arrays, "ret/"),
            norm_obs=bool(meta["norm_obs"]),
            norm_reward=bool(meta["norm_reward"]),
            norm_obs_keys=keys,
            clip_obs=float(meta["clip_obs"]),
            clip_reward=float(meta["clip_reward"]),
            gamma=float(meta["gamma"]),
            epsilon=float(meta["epsilon"]),
        )
    except RLError:
        raise
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile, EOFError) as exc:
        raise RLError(f"normalisation statistics {path} are not readable ({exc})") from exc


def _read(arrays: dict[str, Any], prefix: str) -> RunningStats:
    mean = np.asarray(arrays[prefix + "mean"], np.float64)
    var = np.asarray(arrays[prefix + "var"], np.float64)
    count = float(arrays[prefix + "count"])
    if mean.shape != var.shape or not (np.isfinite(mean).all() and (var >= 0).all()):
        raise ValueError(f"{prefix}: mean/var must be finite, of one shape, var ≥ 0")
    return RunningStats(mean, var, count)
