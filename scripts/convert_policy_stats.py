"""Convert SB3 ``VecNormalize`` statistics you trust from a pickle to corobot's ``.npz``.

Usage::

    python scripts/convert_policy_stats.py STEM.vecnormalize.pkl [...]

corobot never unpickles a file (unpickling can run code from it); this one-off script does, so
run it only on files you made yourself. It writes ``STEM.vecnormalize.npz`` beside each input
(:mod:`corobot_env.baselines.rl.obs_stats`), checks that the two normalise a sample observation
identically, and prints what it wrote.
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np

from corobot_env.baselines.rl.obs_stats import load_stats, save_stats


def convert(path: Path) -> Path:
    """Write ``path`` (a pickled ``VecNormalize``) as the ``.npz`` beside it; returns that path."""
    with path.open("rb") as fh:
        vecnorm = pickle.load(fh)  # a trusted, local file: the point of this script
    out = path.with_suffix(".npz")
    save_stats(vecnorm, out)
    stats = load_stats(out)
    rng = np.random.default_rng(0)
    sample = {k: rng.normal(size=np.shape(stats.obs[k].mean)).astype(np.float32) for k in stats.obs}
    want, got = vecnorm.normalize_obs(sample), stats.normalize_obs(sample)
    for key in sample:
        if not np.array_equal(want[key], got[key]):
            raise SystemExit(f"{path}: {key} normalises differently after conversion")
    return out


def main(argv: list[str]) -> int:
    """Convert every path in ``argv``; exit status 2 on a bad argument."""
    if not argv:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    for arg in argv:
        out = convert(Path(arg))
        print(f"wrote {out} (keys {', '.join(load_stats(out).norm_obs_keys) or 'none'})")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
