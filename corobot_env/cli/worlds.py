"""``corobot worlds``: build and inspect worlds, crop clouds, generate scenario suites.

Sub-actions::

    corobot worlds build freiburg-campus            # build (or fetch) and summarise a world
    corobot worlds crop freiburg-campus --box -12 18 -12 18 --out OUT.npz   # small-test
    corobot worlds suites --world freiburg-campus --seed 0 --out corobot_env/worlds/suites/
    corobot worlds check campus-easy                # validate a suite against its world
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``corobot worlds``."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    b = sub.add_parser("build", help="build (or load from the cache) a world and summarise it")
    b.add_argument("world", help="shipped world name, or a CLOUD.npz, saved world or log path")
    b.add_argument("--resolution", type=float, default=None, help="truth cell size, m")
    b.add_argument("--save", type=Path, help="also write the built world (.npz) here")
    b.add_argument("--png", type=Path, help="write a top view of the whole world here")
    c = sub.add_parser("crop", help="crop a world's source cloud to a box (N0 N1 E0 E1, m)")
    c.add_argument("world", help="shipped world name, or a CLOUD.npz or log path")
    c.add_argument("--box", type=float, nargs=4, required=True, metavar=("N0", "N1", "E0", "E1"))
    c.add_argument("--origin-margin", type=float, default=10.0, help="m around the box")
    c.add_argument("--out", type=Path, required=True, help="CLOUD.npz to write")
    s = sub.add_parser("suites", help="generate the campus-easy, campus-hard and thesis suites")
    s.add_argument("--world", default="freiburg-campus")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", type=Path, default=Path("corobot_env/worlds/suites"))
    s.add_argument("--only", nargs="*", help="generate only these suites")
    k = sub.add_parser("check", help="validate a suite and re-prove its scenarios")
    k.add_argument("suite", help="shipped suite name or path")


def run(args: argparse.Namespace) -> int:
    """Run the chosen action; returns the exit status."""
    return int(
        {"build": _build, "crop": _crop, "suites": _suites, "check": _check}[args.action](args)
    )


def _build(args: argparse.Namespace) -> int:
    from corobot_env.worlds import load_world

    params = {} if args.resolution is None else {"resolution_m": args.resolution}
    t0 = time.perf_counter()
    world = load_world(args.world, **params)
    elapsed = time.perf_counter() - t0
    m = world.meta
    (lo, hi) = world.truth.extent_ne.T
    print(f"world      {m.name} ({m.kind}: {m.source})")
    print(f"hash       {m.world_hash}")
    h, w = world.truth.shape
    print(f"grid       {h} x {w} cells of {world.resolution_m} m")
    print(f"extent     N {lo[0]:.1f}..{hi[0]:.1f} m, E {lo[1]:.1f}..{hi[1]:.1f} m")
    print(f"occupied   {int(world.truth.occupied.sum())} cells; free {int(world.free.sum())} cells")
    print(f"source     {m.n_points} returns of {m.n_scans} scans; origin {m.origin_lla}")
    print(f"time       {elapsed:.2f} s (build or cache load)")
    if args.save:
        world.save(args.save)
        print(f"saved      {args.save}")
    if args.png:
        _png(world, args.png)
        print(f"png        {args.png}")
    return 0


def _png(world: object, path: Path) -> None:
    import matplotlib.pyplot as plt

    from corobot_env.envs.rendering import View, map_layer

    g = world.truth  # type: ignore[attr-defined]
    (n0, n1), (e0, e1) = g.extent_ne
    size = max(n1 - n0, e1 - e0)
    view = View(((n0 + n1) / 2, (e0 + e1) / 2), size, 1600)
    path.parent.mkdir(parents=True, exist_ok=True)
    plt.imsave(path, map_layer(g.occupied, g.known_free, g.origin_ne, g.resolution_m, view))


def _crop(args: argparse.Namespace) -> int:
    from corobot_env.worlds.crop import crop_cloud
    from corobot_env.worlds.load import load_cloud

    cloud = crop_cloud(load_cloud(args.world), tuple(args.box), args.origin_margin)
    cloud.save(args.out)
    size = args.out.stat().st_size
    print(f"wrote {args.out}: {cloud.n_points} returns of {cloud.n_scans} scans, {size} bytes")
    return 0


def _suites(args: argparse.Namespace) -> int:
    from corobot_env.worlds.generate import generate_suites

    for path, suite in generate_suites(args.world, args.seed, args.out, only=args.only):
        n_train = len(suite.split("train"))
        n_test = len(suite.split("test"))
        print(f"wrote {path}: {n_train} train + {n_test} test scenarios")
    return 0


def _check(args: argparse.Namespace) -> int:
    from corobot_env.worlds.generate import verify_suite
    from corobot_env.worlds.scenarios import load_suite

    suite = load_suite(args.suite, check_world=True)
    report = verify_suite(suite)
    print(json.dumps(report, indent=1))
    if not report["all_proved"]:
        failed = report["failed"]
        print(
            f"corobot worlds check: {suite.name}: {len(failed)} scenario(s) no longer hold: "
            + ", ".join(failed),
            file=sys.stderr,
        )
    return 0 if report["all_proved"] else 1
