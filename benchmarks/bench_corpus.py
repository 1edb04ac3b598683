"""Speed of the world corpus: fuse per log, first world build, and the corpus-easy bench.

    PYTHONPATH=. python benchmarks/bench_corpus.py [--bench OUT] [--names csail seattle …]

Prints, per corpus log, ``corobot fuse`` time (goal ≤ 5 s) and the first build of its world
from an empty cache (goal ≤ 20 s: read, fuse, register, truth; ``bench_build.py`` times its
phases and the prior map), each as wall and CPU seconds
(the CPU figure does not grow with the machine's load; the goals are judged on it), with the
load average; with
``--bench OUT`` also runs ``corobot bench --suite corpus-easy --policies rhc,dwa,astar-pp,apf
--seeds 1 --out OUT`` and prints its wall time (goal ≤ 10 min).
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_build import first_build, goal_line, load_average

GOALS_S = {"fuse": 5.0, "build": 20.0, "bench": 600.0}


def _time_fuse(name: str, out: Path) -> tuple[float, float]:
    """``corobot fuse NAME --out …`` as a user runs it, in a fresh process: (wall, CPU) s."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    cmd = [sys.executable, "-m", "corobot_env.cli", "fuse", name, "--out", str(out / name)]
    subprocess.run(cmd, check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv: list[str]) -> int:
    from corobot_env.worlds.load import CORPUS_WORLDS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--names", nargs="*", default=list(CORPUS_WORLDS))
    parser.add_argument("--bench", type=Path, help="also run the corpus-easy bench into here")
    args = parser.parse_args(argv)
    print(f"load average at the start: {load_average()}")
    print(f"{'world':<18} {'fuse s':>7} {'fuse cpu':>8} {'build s':>8} {'build cpu':>9}  load")
    worst = {"fuse": 0.0, "build": 0.0}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.names:
            f, fc = _time_fuse(name, Path(tmp))
            b, bc = first_build(name, check=False)["world"]
            worst["fuse"], worst["build"] = max(worst["fuse"], fc), max(worst["build"], bc)
            print(f"{name:<18} {f:7.2f} {fc:8.2f} {b:8.2f} {bc:9.2f}  {load_average()}", flush=True)
    for k, v in worst.items():
        print(goal_line(f"slowest {k}", v, GOALS_S[k]))
    if args.bench is not None:
        cmd = [
            sys.executable,
            "-m",
            "corobot_env.cli",
            "bench",
            "--suite",
            "corpus-easy",
            "--policies",
            "rhc,dwa,astar-pp,apf",
            "--seeds",
            "1",
            "--out",
            str(args.bench),
            "--no-plots",
        ]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        wall = time.perf_counter() - t0
        print(goal_line("corpus-easy bench", wall, GOALS_S["bench"], unit="s wall"))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
