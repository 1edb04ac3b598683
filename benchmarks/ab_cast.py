"""A/B of builds of the boundary-run cast: CPU µs per 1081-beam scan, alternating in one process.

Run: ``python benchmarks/ab_cast.py OLD.py NEW.py [--rounds R] [--world freiburg-campus]``,
each path a copy of ``corobot_env/envs/lidar_boundary.py`` (e.g. an older one from
``git show REV:corobot_env/envs/lidar_boundary.py > /tmp/lb_old.py``). The builds take turns on
the same 200 poses of ``bench_env.py``'s cast (free cells ≥ 0.2 m from obstacles, seeded), and
each prints the least CPU time per scan over the rounds: on a shared machine the load moves
between rounds, and alternating exposes both builds to the same load. Each build's ranges are
compared with the marching cast (the exact reference): largest |Δ| and hit mismatches. The
builds share the grid's cached boundary index where its key (its tile and run sizes) is the
same, so builds with one key must build it the same way. Each build
is copied into a temporary folder as an importable module (numba's on-disk cache re-imports a
compiled function's module by name), so it compiles afresh on every run.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.envs.lidar import LidarParams, _body_dirs, _trace
from corobot_env.worlds import load_world

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_env import cast_poses


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("builds", nargs="+", type=Path)
    p.add_argument("--rounds", type=int, default=10)
    p.add_argument("--world", default="freiburg-campus")
    args = p.parse_args()
    w = load_world(args.world)
    g, params = w.truth, LidarParams()
    poses = cast_poses(w)
    ref = np.concatenate([_trace(g, q[None], params, "numba") for q in poses])
    body = _body_dirs(params)
    mods = []
    folder = Path(tempfile.mkdtemp(prefix="ab_cast-"))
    sys.path.insert(0, str(folder))
    try:
        for k, path in enumerate(args.builds):
            shutil.copy(path, folder / f"_ab_cast_{k}.py")
            mod = importlib.import_module(f"_ab_cast_{k}")
            mod.trace_poses(g, poses[:2], params, body)  # compile
            mods.append(mod)
        run_rounds(args, g, mods, poses, ref)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def run_rounds(
    args: argparse.Namespace, g: Any, mods: list[Any], poses: np.ndarray, ref: np.ndarray
) -> None:
    """Alternate the builds for ``args.rounds`` rounds; print each one's least CPU per scan."""
    params = LidarParams()
    body = _body_dirs(params)
    best = [math.inf] * len(mods)
    ranges: list[np.ndarray] = [ref] * len(mods)
    for _ in range(args.rounds):
        for k, mod in enumerate(mods):
            c0 = time.process_time()
            ranges[k] = np.concatenate([mod.trace_poses(g, q[None], params, body) for q in poses])
            best[k] = min(best[k], time.process_time() - c0)
    for path, t, r in zip(args.builds, best, ranges, strict=True):
        both = np.isfinite(r) & np.isfinite(ref)
        diff = float(np.max(np.abs(r[both] - ref[both]), initial=0.0))
        miss = int(np.sum(np.isfinite(r) != np.isfinite(ref)))
        us = 1e6 * t / len(poses)
        print(f"{path}: {us:.1f} CPU-µs per scan, max |Δ| {diff:.1e} m, {miss} mismatches")
    print(f"load average {os.getloadavg()}")


if __name__ == "__main__":
    main()
