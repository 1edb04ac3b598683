"""``corobot worlds``: build and inspect worlds, crop clouds, generate scenario suites.

Sub-actions::

    corobot worlds list                             # the shipped worlds, one row each
    corobot worlds build freiburg-campus            # build (or fetch) and summarise a world
    corobot worlds crop freiburg-campus --box -12 18 -12 18 --out OUT.npz   # small-test
    corobot worlds suites --world csail --out DIR --easy 16 --hard 8  # DIR/csail-easy.json …
    corobot worlds suites --world freiburg-campus --out corobot_env/worlds/suites/ \
        --only campus-easy campus-hard thesis        # the campus's own suites
    corobot worlds check campus-easy                # validate a suite against its world
    corobot worlds suites --barn DIR --out barn-mine.json   # a suite over BARN world files
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``corobot worlds``."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    sub.add_parser("list", help="the shipped worlds: name, source, size, scans, cells, setting")
    b = sub.add_parser("build", help="build (or load from the cache) a world and summarise it")
    b.add_argument("world", help="shipped world name, or a CLOUD.npz, saved world or log path")
    b.add_argument("--resolution", type=float, default=None, help="truth cell size, m")
    b.add_argument("--save", type=Path, help="also write the built world (.npz) here")
    b.add_argument("--png", type=Path, help="write a top view of the whole world here")
    c = sub.add_parser("crop", help="crop a world's source cloud to a box (N0 N1 E0 E1, m)")
    c.add_argument("world", help="shipped world name, or a CLOUD.npz or log path")
    c.add_argument(
        "--box",
        type=float,
        nargs=4,
        required=True,
        metavar=("N0", "N1", "E0", "E1"),
        help="the box to keep, local NED m",
    )
    c.add_argument("--origin-margin", type=float, default=10.0, help="m around the box")
    c.add_argument("--out", type=Path, required=True, help="CLOUD.npz to write")
    s = sub.add_parser(
        "suites",
        help="generate NAME-easy.json and NAME-hard.json of a world (or, with --only, the "
        "campus's campus-easy, campus-hard and thesis)",
    )
    s.add_argument("--world", default="freiburg-campus", help="shipped world name or path")
    s.add_argument("--seed", type=int, default=0, help="seed of the scenario draws (default 0)")
    s.add_argument(
        "--out",
        type=Path,
        default=Path("."),
        help="folder for the suite JSON files (default: working directory)",
    )
    s.add_argument("--easy", type=int, default=16, metavar="N", help="easy scenarios (16)")
    s.add_argument("--hard", type=int, default=8, metavar="N", help="hard scenarios (8)")
    s.add_argument(
        "--only", nargs="*", help="the campus's own suites: campus-easy, campus-hard, thesis"
    )
    s.add_argument(
        "--corpus", action="store_true", help="also (re)write corpus-easy/-hard.json in --out"
    )
    s.add_argument(
        "--barn",
        metavar="DIR",
        default=None,
        help="instead: a suite over the BARN world files in DIR (world_N.world[.gz] with "
        "path_N.npy beside, in path_files/ or ../path_files/); 'shipped' = the package's",
    )
    s.add_argument("--name", default=None, help="suite name for --barn (default: from DIR)")
    k = sub.add_parser("check", help="validate a suite and re-prove its scenarios")
    k.add_argument("suite", help="shipped suite name or path")


def run(args: argparse.Namespace) -> int:
    """Run the chosen action; returns the exit status."""
    return int(
        {"list": _list, "build": _build, "crop": _crop, "suites": _suites, "check": _check}[
            args.action
        ](args)
    )


def _list(args: argparse.Namespace) -> int:
    """One row per corpus world (built on first use, then read from the cache)."""
    from corobot_env.data import PLACES, SHIPPED_LOGS
    from corobot_env.worlds.load import CORPUS_WORLDS, load_world

    head = (
        f"{'name':<18} {'source':<36} {'size (m)':>11} {'scans':>6} {'occupied':>9}  setting  place"
    )
    print(head)
    for name in CORPUS_WORLDS:
        world = load_world(name)
        (n0, n1), (e0, e1) = world.truth.extent_ne
        size = f"{n1 - n0:.0f} × {e1 - e0:.0f}"
        source = SHIPPED_LOGS[name][0].split("/")[-1]
        place, setting = PLACES[name]
        occ = int(world.truth.occupied.sum())
        print(
            f"{name:<18} {source:<36} {size:>11} {world.meta.n_scans:>6} {occ:>9,}  "
            f"{setting:<7}  {place}"
        )
    return 0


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
    for line in m.readings.get("lines", ()):
        print(f"readings   {line}")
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
    if args.barn is not None:
        return _barn_suite(args)
    if args.only is not None:
        from corobot_env.worlds.generate import generate_suites

        for path, suite in generate_suites(args.world, args.seed, args.out, only=args.only):
            n_train = len(suite.split("train"))
            n_test = len(suite.split("test"))
            print(f"wrote {path}: {n_train} train + {n_test} test scenarios")
        return 0
    from corobot_env.worlds.world_suites import rule_text, world_suites, write_corpus_suites

    for written, found in world_suites(
        args.world, args.out, n_easy=args.easy, n_hard=args.hard, seed=args.seed
    ):
        got = len(found.scenarios)
        if written is None:
            print(
                f"found no {found.kind} scenario in {found.draws} draws (a {found.kind} pair: "
                f"{rule_text(found.kind)}): none written"
            )
            continue
        n_test = sum(s.split == "test" for s in found.scenarios)
        fewer = f" (only {got} of the {found.asked} asked)" if got < found.asked else ""
        print(f"wrote {written}: {got - n_test} train + {n_test} test scenarios{fewer}")
    if args.corpus:
        for path in write_corpus_suites(args.out):
            print(f"wrote {path}")
    return 0


def _barn_suite(args: argparse.Namespace) -> int:
    """``--barn DIR``: one scenario per BARN world file, under the challenge's rules."""
    from corobot_env.worlds import barn
    from corobot_env.worlds.scenarios import parse_suite

    t0 = time.perf_counter()
    if args.barn == "shipped":
        name = args.name or "barn"
        sources = [barn.shipped_source(n) for n in barn.shipped_barn_names()]
    else:
        name = args.name or f"barn-{Path(args.barn).resolve().name}"
        sources = barn.folder_sources(args.barn)
    data = barn.make_suite(sources, name)
    out = Path(args.out)
    path = out if out.suffix == ".json" else out / f"{name}.json"
    suite = parse_suite(data, name=path.stem, where=str(path))
    suite.save(path)
    n_train, n_test = len(suite.split("train")), len(suite.split("test"))
    took = time.perf_counter() - t0
    print(f"wrote {path}: {n_train} train + {n_test} test scenarios ({took:.1f} s)")
    return 0


def _check(args: argparse.Namespace) -> int:
    from corobot_env.worlds.generate import verify_suite
    from corobot_env.worlds.scenarios import load_suite
    from corobot_env.worlds.world_suites import is_corpus, load_suites

    if is_corpus(args.suite):  # a corpus suite: every member, on its test split as it is run
        name, members = load_suites(args.suite)
        reports = [verify_suite(member) for member in members]
        lost = [f"{r['suite']}/{i}" for r in reports for i in r["failed"]]
        report: dict[str, Any] = {
            "suite": name,
            "all_proved": not lost,
            "failed": lost,
            "members": reports,
        }
    else:
        suite = load_suite(args.suite, check_world=True)
        name, report = suite.name, verify_suite(suite)
    print(json.dumps(report, indent=1))
    if not report["all_proved"]:
        failed = report["failed"]
        print(
            f"corobot worlds check: {name}: {len(failed)} scenario(s) no longer hold: "
            + ", ".join(failed),
            file=sys.stderr,
        )
    return 0 if report["all_proved"] else 1
