"""Fusion speed: registration of the whole Freiburg log, and geodesy side by side with pymap3d.

Run: ``python benchmarks/bench_fusion.py [--repeat N]``. Prints rates (best of N runs) and, for
geodesy, the ratio to pymap3d on the same 1M points. Goals: registration ≥ 5 M
returns/s; geodesy not slower than pymap3d.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
import warnings
from collections.abc import Callable

import numpy as np

from corobot_env.fusion import read_log
from corobot_env.fusion.anchor import FREIBURG_ANCHOR, with_synthetic_stamps
from corobot_env.fusion.geodesy import geodetic_to_ned, ned_to_geodetic
from corobot_env.fusion.pipeline import fuse, register, valid_returns


def best_of(repeat: int, fn: Callable[[], object]) -> float:
    """Fastest wall time of ``repeat`` calls, s."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bench_registration(repeat: int) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = with_synthetic_stamps(read_log("freiburg-campus"))
    assert log.scans is not None
    traj = fuse(log, anchor=FREIBURG_ANCHOR)
    returns = log.scans.ranges.size
    kept = int(valid_returns(log.scans).sum())
    t_fuse = best_of(repeat, lambda: fuse(log, anchor=FREIBURG_ANCHOR))
    t_reg = best_of(repeat, lambda: register(log, traj))
    print(f"freiburg-campus: {len(log.scans)} scans, {returns:,} returns, {kept:,} kept")
    print(f"  fuse (anchor, SLERP)   {t_fuse * 1e3:8.1f} ms")
    print(
        f"  register               {t_reg * 1e3:8.1f} ms  = "
        f"{returns / t_reg / 1e6:6.1f} M returns/s"
        f"  ({kept / t_reg / 1e6:.1f} M points/s)   goal >= 5 M returns/s"
    )


def bench_geodesy(repeat: int, n: int = 1_000_000) -> None:
    import pymap3d as pm

    rng = np.random.default_rng(0)
    lat0, lon0, h0 = 48.0133, 7.8340, 280.0
    ned = np.column_stack(
        [rng.uniform(-10e3, 10e3, n), rng.uniform(-10e3, 10e3, n), rng.uniform(-100, 100, n)]
    )
    lla = ned_to_geodetic(ned, lat0, lon0, h0)
    lat, lon, h = lla[:, 0], lla[:, 1], lla[:, 2]
    ours = best_of(repeat, lambda: geodetic_to_ned(lat, lon, h, lat0, lon0, h0))
    ref = best_of(repeat, lambda: pm.geodetic2ned(lat, lon, h, lat0, lon0, h0))
    ours_inv = best_of(repeat, lambda: ned_to_geodetic(ned, lat0, lon0, h0))
    ref_inv = best_of(
        repeat, lambda: pm.ned2geodetic(ned[:, 0], ned[:, 1], ned[:, 2], lat0, lon0, h0)
    )
    err = np.abs(
        geodetic_to_ned(lat, lon, h, lat0, lon0, h0)
        - np.column_stack(pm.geodetic2ned(lat, lon, h, lat0, lon0, h0))
    ).max()
    print(f"geodesy on {n:,} points (pymap3d {pm.__version__}), max |ours - pymap3d| = {err:.2e} m")
    for name, a, b in (("geodetic_to_ned", ours, ref), ("ned_to_geodetic", ours_inv, ref_inv)):
        print(
            f"  {name}  ours {n / a / 1e6:6.2f} M/s   pymap3d {n / b / 1e6:6.2f} M/s   "
            f"ratio {b / a:5.2f}x  (goal >= 1x)"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}")
    print("load average (1, 5, 15 min) at the start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    bench_registration(args.repeat)
    bench_geodesy(args.repeat)
    print("load average (1, 5, 15 min) at the end: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
