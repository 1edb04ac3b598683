"""Which scenarios a Corobot can drive within the time limit at all: a kinematic lower bound.

Run: ``python benchmarks/feasibility.py [--suite campus-hard] [--limit-s 150] [--split test]``.

For each scenario the suite's own proof path (8-connected shortest path on the truth inflated by
the suite's ``inflation_m``, :func:`corobot_env.worlds.generate.prove`) is pulled taut by a
line-of-sight shortcut on the same traversable grid (a shorter, still collision-free polyline),
then timed for an ideal robot at the env's limits: straight legs at ``v_max`` (0.33 m/s), and at
each vertex (and at the start, from the start yaw) a turn on the spot at ``ω_max`` (π/2 rad/s).
Accelerations are ignored (1 m/s²: 0.33 s to full speed), so the figure is a lower bound for a
real controller. It prints, per scenario, the grid length, the taut length, the turning angle,
the ideal time and the share of the limit; ``infeasible`` where the ideal time already exceeds
the limit, ``tight`` where it exceeds 80 % (a controller that slows at corners and keeps
clearance needs more).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from corobot_env.envs.kinematics import DiffDriveParams
from corobot_env.worlds import search
from corobot_env.worlds.generate import prove
from corobot_env.worlds.load import load_world
from corobot_env.worlds.scenarios import load_suite

TIGHT = 0.8  # ideal time above this share of the limit: "tight"


def taut(trav: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(K, 2) cells → the greedy line-of-sight vertices (cells) of the same path."""
    keep, i, n = [0], 0, len(cells)
    centre = cells.astype(np.float64) + 0.5
    while i < n - 1:
        j = n - 1
        while j > i + 1 and not search.segment_is_clear(trav, centre[i], centre[j]):
            j -= 1
        keep.append(j)
        i = j
    return cells[keep]


def ideal_time_s(pts_ne: np.ndarray, yaw0: float, veh: DiffDriveParams) -> tuple[float, float]:
    """(time s, total turn rad) along a polyline (N-E m) from yaw0 (rad), turning on the spot."""
    legs = np.diff(pts_ne, axis=0)
    headings = np.arctan2(legs[:, 1], legs[:, 0])
    turns = np.diff(np.concatenate([[yaw0], headings]))
    turn = float(np.abs((turns + math.pi) % (2 * math.pi) - math.pi).sum())
    length = float(np.hypot(legs[:, 0], legs[:, 1]).sum())
    return length / veh.max_speed_mps + turn / veh.max_yaw_rate_rps, turn


def main() -> None:
    """Print the table (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="campus-hard")
    ap.add_argument("--limit-s", type=float, default=150.0, help="episode time limit, s")
    ap.add_argument("--split", default="test", help="train, test or all")
    args = ap.parse_args()
    suite = load_suite(args.suite)
    world = load_world(suite.world)
    trav = world.traversable(suite.inflation_m)
    veh, res = DiffDriveParams(), world.resolution_m
    origin = np.asarray(world.truth.origin_ne, dtype=np.float64)
    print(
        f"suite {args.suite}: limit {args.limit_s:.0f} s, v_max {veh.max_speed_mps} m/s, "
        f"omega_max {veh.max_yaw_rate_rps:.3f} rad/s"
    )
    print("scenario        grid_m  taut_m  turn_deg  ideal_s  share  verdict")
    counts = {"infeasible": 0, "tight": 0, "ok": 0}
    for sc in suite.scenarios:
        if args.split != "all" and sc.split != args.split:
            continue
        proof = prove(world, suite.inflation_m, sc.start[:2], sc.goal)
        if proof is None:
            print(f"{sc.id:14s}  no proof path on the inflated truth")
            continue
        cells = taut(trav, proof.cells)
        pts = origin + (cells + 0.5) * res
        pts[0], pts[-1] = sc.start[:2], sc.goal
        t, turn = ideal_time_s(pts, sc.start[2], veh)
        share = t / args.limit_s
        verdict = "infeasible" if share > 1.0 else ("tight" if share > TIGHT else "ok")
        counts[verdict] += 1
        length = float(np.hypot(*np.diff(pts, axis=0).T).sum())
        print(
            f"{sc.id:14s}  {proof.shortest_m:6.1f}  {length:6.1f}  {math.degrees(turn):8.0f}"
            f"  {t:7.1f}  {share:5.2f}  {verdict}"
        )
    print(" ".join(f"{k}: {v}" for k, v in counts.items()))


if __name__ == "__main__":
    main()
