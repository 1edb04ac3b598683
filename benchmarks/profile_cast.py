"""Work counts per 1081-beam scan of the boundary-run cast (where its time goes).

Run: ``python benchmarks/profile_cast.py [--world freiburg-campus] [--poses 6]``. Runs the
cast's Python source (numba's JIT disabled, so its helpers can be wrapped with counters) on
the first poses of ``bench_env.py``'s cast poses and prints, per scan: tiles visited, tiles
given an occlusion test and the beams it read, tiles projected, runs projected, per-run beam
spans handed to the slab test and their beams, and the beams actually slab-tested (not
already nearer than the run). Counts, not times: the
per-item cost comes from ``bench_env.py``'s CPU-µs per scan divided by them.
"""

from __future__ import annotations

import os

os.environ["NUMBA_DISABLE_JIT"] = "1"  # before numba is imported: plain Python, wrappable

import argparse
import collections
from collections.abc import Callable
from typing import Any

import numpy as np

from corobot_env.envs import lidar_boundary as lb
from corobot_env.envs.lidar import LidarParams, _trace
from corobot_env.worlds import load_world


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--world", default="freiburg-campus")
    p.add_argument("--poses", type=int, default=6)
    args = p.parse_args()
    w = load_world(args.world)
    g, params = w.truth, LidarParams()
    rng = np.random.default_rng(7)  # the poses of bench_env.bench_cast
    n = 200
    idx = np.argwhere(w.free & (g.distance_m > 0.2))
    sel = idx[rng.integers(len(idx), size=n)]
    poses = np.column_stack(
        [g.origin_ne + (sel + rng.random((n, 2))) * g.resolution_m, rng.uniform(-4, 4, n)]
    )[: args.poses]
    counts: collections.Counter[str] = collections.Counter()

    def wrap(name: str, count: Callable[..., None]) -> None:
        inner = getattr(lb, name)

        def counted(*a: Any) -> Any:
            count(*a)
            return inner(*a)

        setattr(lb, name, counted)

    def tile(*a: Any) -> None:
        counts["tiles visited"] += 1

    def hidden(out: np.ndarray, b0: int, b1: int, near: float) -> None:
        counts["occlusion tests (a span each)"] += 1
        counts["beams read by occlusion tests"] += max(b1 - b0, 0)

    def polar(cn: np.ndarray, *a: Any) -> None:
        counts["tiles projected"] += 1
        counts["runs projected"] += cn.shape[0]

    def slabs(*a: Any) -> None:
        near, b0, b1, out = a[6], a[8], a[9], a[11]  # _slabs(i, j, j1, on, oe, res, near, …)
        counts["run beam spans"] += 1
        counts["beams in the spans"] += max(b1 - b0, 0)
        counts["beams slab-tested"] += int(np.sum(out[b0:b1] > near))

    wrap("_tile", tile)
    wrap("_hidden", hidden)
    wrap("_polar", polar)
    wrap("_slabs", slabs)
    for pose in poses:
        _trace(g, pose[None], params, "boundary")
    for name, v in counts.items():
        print(f"{name:32s} {v / len(poses):9.0f} per scan")


if __name__ == "__main__":
    main()
