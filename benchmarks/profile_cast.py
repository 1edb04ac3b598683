"""Work counts per 1081-beam scan of the boundary-run cast (where its time goes).

Run: ``python benchmarks/profile_cast.py [--world freiburg-campus] [--poses 6]``. Runs the
cast's Python source (numba's JIT disabled, so its helpers can be wrapped with counters) on
the first poses of ``bench_env.py``'s cast poses and prints, per scan: tiles visited, tiles
given an occlusion test and the beams it read, tiles projected, runs projected, the runs whose
span went through the fixed four-beam block and the wider spans with their beams (and, for a
scan with a beam parallel to a grid axis, the spans of the exact per-axis form). Counts, not
times: the per-item cost comes from ``bench_env.py``'s CPU-µs per scan divided by them.
"""

from __future__ import annotations

import os

os.environ["NUMBA_DISABLE_JIT"] = "1"  # before numba is imported: plain Python, wrappable

import argparse
import collections
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.envs import lidar_boundary as lb
from corobot_env.envs.lidar import LidarParams, _trace
from corobot_env.worlds import load_world

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_env import cast_poses


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--world", default="freiburg-campus")
    p.add_argument("--poses", type=int, default=6)
    args = p.parse_args()
    w = load_world(args.world)
    g, params = w.truth, LidarParams()
    poses = cast_poses(w)[: args.poses]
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

    def block(*a: Any) -> None:
        counts["runs: four-beam blocks"] += 1

    def span(*a: Any) -> None:  # (i, j, j1, on, oe, res, t_max, b0, b1, …)
        counts["runs: wider spans"] += 1
        counts["beams in the wider spans"] += max(a[8] - a[7], 0)

    def axis(*a: Any) -> None:
        counts["runs: per-axis spans (axis-parallel beam)"] += 1

    wrap("_tile", tile)
    wrap("_hidden", hidden)
    wrap("_polar", polar)
    wrap("_slab_block", block)
    wrap("_slab_span", span)
    wrap("_slabs", axis)
    for pose in poses:
        _trace(g, pose[None], params, "boundary")
    for name, v in counts.items():
        print(f"{name:32s} {v / len(poses):9.0f} per scan")


if __name__ == "__main__":
    main()
