"""Speed of the vehicle and sensor models the env steps every control period.

Run: ``python benchmarks/bench_models.py [--repeat N] [--poses K] [--synthetic]``. Prints:

- ``diff_drive_step``: single-pose calls per second and batched poses per second;
- ``cast_scan``: µs per 1081-beam scan on the Freiburg campus truth (``load_world``; 5 cm cells,
  ~6,200 × 6,100), from K logged scan origins, numba and numpy backends (best of N per pose,
  then median and mean over poses), plus the first call with JIT compilation or cache load;
- the EKF: µs per ``predict``, INS-yaw update, GPS update, and one 0.1 s control step
  (predict to 5 INS samples + 0.1 GPS fix);
- contacts: µs per ``footprint_collides`` in the open, near an obstacle, and ``check_contact``
  in contact.

Goal: ``cast_scan`` ≲ 150 µs, so the whole env can reach 3,000 steps/s.
``--synthetic`` uses a 4,300 × 3,600 random-clutter grid instead of the campus (no world build).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from collections.abc import Callable

import numpy as np

from corobot_env.envs.contacts import check_contact, footprint_collides
from corobot_env.envs.kinematics import DiffDriveParams, apply_wheel_limits, diff_drive_step
from corobot_env.envs.lidar import HAVE_NUMBA, LidarParams, cast_scan
from corobot_env.fusion.estimator import CorobotEkf, EstimatorParams
from corobot_env.worlds.grid import OccupancyGrid2D


def best_of(repeat: int, fn: Callable[[], object]) -> float:
    """Fastest wall time of ``repeat`` calls, s."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def per_call(n: int, fn: Callable[[], object], repeat: int) -> float:
    """Best-of-``repeat`` mean time of one call over ``n`` calls, s."""
    return best_of(repeat, lambda: [fn() for _ in range(n)]) / n


def campus(n_poses: int, synthetic: bool) -> tuple[OccupancyGrid2D, np.ndarray, str]:
    rng = np.random.default_rng(0)
    if synthetic:
        occ = rng.random((4300, 3600)) < 0.003
        grid = OccupancyGrid2D(np.zeros(2), 0.05, occ)
        free = np.argwhere(grid.distance_m > 0.5)
        pick = free[rng.choice(len(free), n_poses)]
        origins = (pick + 0.5) * 0.05
        label = "synthetic 4300x3600 random clutter (0.3 %)"
    else:
        from corobot_env.worlds import load_world

        world = load_world("freiburg-campus")
        grid, origins = world.truth, world.scan_origins_ne
        origins = origins[:: max(len(origins) // n_poses, 1)][:n_poses]
        label = "freiburg-campus truth (load_world)"
    yaws = rng.uniform(-math.pi, math.pi, len(origins))
    poses = np.column_stack([origins, yaws])
    return grid, poses, f"{label}, {grid.shape[0]}x{grid.shape[1]} cells of {grid.resolution_m} m"


def bench_kinematics(repeat: int) -> None:
    p = DiffDriveParams()
    pose = np.array([1.0, 2.0, 0.3])
    t1 = per_call(20_000, lambda: diff_drive_step(pose, 0.3, 0.2, 0.1, p), repeat)
    batch = np.zeros((10_000, 3))
    vl = np.linspace(-0.33, 0.33, 10_000)
    tb = best_of(repeat, lambda: diff_drive_step(batch, vl, 0.2, 0.1, p))
    tl = per_call(
        20_000, lambda: apply_wheel_limits(np.array([0.3, -0.2]), np.zeros(2), 0.1, p), repeat
    )
    print(
        f"diff_drive_step: {1 / t1:,.0f} single-pose calls/s ({t1 * 1e6:.1f} µs); "
        f"batched {10_000 / tb:,.0f} poses/s"
    )
    print(f"apply_wheel_limits: {tl * 1e6:.1f} µs per call")


def bench_lidar(grid: OccupancyGrid2D, poses: np.ndarray, label: str, repeat: int) -> None:
    params = LidarParams()
    print(f"cast_scan world: {label}")
    t0 = time.perf_counter()
    cast_scan(grid, poses[0], params)  # builds the step table; JIT-compiles or loads the cache
    first = time.perf_counter() - t0
    print(f"  first call (distance field, step table, numba compile or cache load): {first:.2f} s")
    rng = np.random.default_rng(1)
    backends = ["numba", "numpy"] if HAVE_NUMBA else ["numpy"]
    for backend in backends:
        sel = poses if backend == "numba" else poses[: max(len(poses) // 5, 1)]
        exact = _scan_times(grid, sel, params, None, backend, repeat)
        noisy = _scan_times(grid, sel, params, rng, backend, repeat)
        print(
            f"  {backend:5s}: {np.median(exact) * 1e6:7.0f} µs/scan median, "
            f"{exact.mean() * 1e6:7.0f} mean, {exact.max() * 1e6:7.0f} max over {len(sel)} poses; "
            f"with noise {np.median(noisy) * 1e6:.0f} median"
        )
    ranges, valid = cast_scan(grid, poses, params)
    print(f"  valid returns {valid.mean():.1%}, mean range {ranges[valid].mean():.1f} m")


def _scan_times(
    grid: OccupancyGrid2D,
    poses: np.ndarray,
    params: LidarParams,
    rng: np.random.Generator | None,
    backend: str,
    repeat: int,
) -> np.ndarray:
    return np.array(
        [
            best_of(repeat, lambda q=q: cast_scan(grid, q, params, rng, backend=backend))
            for q in poses
        ]
    )


def bench_ekf(repeat: int) -> None:
    ekf = CorobotEkf(EstimatorParams())

    def control_step() -> None:
        for k in range(1, 6):
            ekf.predict_to(ekf.t_ns + 20_000_000, 0.3, 0.25)
            ekf.update_ins_yaw(float(ekf.pose[2]) + 0.001 * k, 0.01)
        if ekf.t_ns % 1_000_000_000 == 0:
            ekf.update_gps(ekf.pose[:2] + 0.3, 0.5)

    tp = per_call(5_000, lambda: ekf.predict(0.1, 0.3, 0.25), repeat)
    ti = per_call(5_000, lambda: ekf.update_ins_yaw(float(ekf.pose[2]) + 0.001, 0.01), repeat)
    tg = per_call(5_000, lambda: ekf.update_gps(ekf.pose[:2] + 0.1, 0.5), repeat)
    ts = per_call(1_000, control_step, repeat)
    print(
        f"EKF: predict {tp * 1e6:.1f} µs, INS-yaw update {ti * 1e6:.1f} µs, "
        f"GPS update {tg * 1e6:.1f} µs; one 0.1 s step (5 × predict+INS, GPS at 1 Hz) "
        f"{ts * 1e6:.0f} µs"
    )


def bench_contacts(grid: OccupancyGrid2D, poses: np.ndarray, repeat: int) -> None:
    p = DiffDriveParams()
    clear = poses[0]
    near = None
    # a pose next to an obstacle: walk towards the nearest occupied cell until contact
    occ = np.argwhere(grid.occupied[::7, ::7])[:200] * 7
    for i, j in occ:
        c = grid.origin_ne + (np.array([i, j]) + 0.5) * grid.resolution_m
        for d in np.linspace(0.6, 0.0, 61):
            q = np.array([c[0] - d, c[1], 0.0])
            if footprint_collides(grid, q, p):
                near = q + [-0.03, 0.0, 0.0], q
                break
        if near is not None:
            break
    tc = per_call(5_000, lambda: footprint_collides(grid, clear, p), repeat)
    msg = f"contacts: footprint_collides {tc * 1e6:.1f} µs in the open"
    if near is not None:
        tn = per_call(5_000, lambda: footprint_collides(grid, near[0], p), repeat)
        tk = per_call(200, lambda: check_contact(grid, near[1], p), repeat)
        msg += f", {tn * 1e6:.1f} µs near an obstacle; check_contact in contact {tk * 1e6:.0f} µs"
    print(msg)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="best of N per measurement")
    ap.add_argument("--poses", type=int, default=50, help="scan poses for cast_scan")
    ap.add_argument("--synthetic", action="store_true", help="random-clutter grid, no world build")
    args = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, load {load:.2f}, "
        f"python {platform.python_version()}, numpy {np.__version__}, numba: {HAVE_NUMBA}"
    )
    bench_kinematics(args.repeat)
    grid, poses, label = campus(args.poses, args.synthetic)
    bench_lidar(grid, poses, label, args.repeat)
    bench_ekf(args.repeat)
    bench_contacts(grid, poses, args.repeat)


if __name__ == "__main__":
    main()
