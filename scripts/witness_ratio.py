"""Print each scenario's witness length over its shortest path (how long the proved way is).

Usage::

    python scripts/witness_ratio.py SUITE [--split test]

``SUITE`` is a shipped suite name or a path. A scenario's ``witness`` is the polyline proved
traversable on every grid its ``map_access`` needs (the prior map too for ``prior``), and
``shortest_m`` the grid shortest path on the inflated truth: a ratio well above 1 says the
prior map allows only a longer way than the truth, which bounds the SPL any policy can reach
there (docs/benchmarks.md). Scenarios without a witness are skipped.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys

from corobot_env.worlds.scenarios import load_suite


def main(argv: list[str]) -> int:
    """Print ``id ratio`` per scenario of the chosen split."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("suite", help="shipped suite name or path")
    ap.add_argument("--split", choices=("train", "test", "all"), default="test", help="which split")
    args = ap.parse_args(argv)
    for sc in load_suite(args.suite).scenarios:
        if (args.split != "all" and sc.split != args.split) or len(sc.witness) < 2:
            continue
        length = sum(math.dist(a, b) for a, b in itertools.pairwise(sc.witness))
        print(f"{sc.id} {length / sc.shortest_m:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
