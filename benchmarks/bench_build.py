"""A corpus world's first build from an empty cache, phase by phase, for every shipped world.

    PYTHONPATH=. python benchmarks/bench_build.py [--names csail seattle …] [--no-check]

Each world is built in a fresh process whose ``COROBOT_CACHE_DIR`` is a new empty folder, as
a first user meets it. The phases are the package's own functions, timed where they are
called (nothing of the build is re-implemented here):

- ``fuse``: read the log, fuse, register the cloud (``sources.cloud_range_spacing``);
- ``truth``: rasterise the returns, carve the rays, close the ray gaps (``truth.rasterize``,
  ``truth.carve_free``, ``truth.close_gaps``);
- ``edt``: the exact distance transforms: the truth's distance field and clearance table
  (``world.squared_cells``) and the beam-gap filling (``truth.fill_beam_gaps``);
- ``save``: the world's cache entry (``World.save``);
- ``world``: ``load_world`` in all (the goal ``a corpus world's first build ≤ 20 s``);
- ``prior``: the prior map (``World.prior()``: ``ImplicitTerrain.build`` on the same cloud,
  its free space matched to the truth, and its cache entry);
- ``check``: ``corobot worlds check NAME-easy`` (``generate.verify_suite``: the prior's
  traversability grid and every witness re-proved), skipped with ``--no-check``.

Each figure is wall and CPU seconds of that process (CPU does not grow with the machine's
load as wall does; the goal is judged on CPU); the load average is printed beside each row.
The table's last line names the slowest world and whether it meets the goal.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

GOAL_S = 20.0
PHASES = ("fuse", "truth", "edt", "save", "world", "prior", "check")

#: Run in the child process: wraps the phase functions with timers, builds, prints JSON.
_CHILD = r"""
import json, sys, time, warnings
warnings.simplefilter("ignore")
from collections import defaultdict
import corobot_env.worlds.load as load
import corobot_env.worlds.sources as sources
import corobot_env.worlds.truth as truth
import corobot_env.worlds.world as world_mod

spent = defaultdict(lambda: [0.0, 0.0])

def timed(phase, fn):
    def wrapper(*a, **k):
        t, c = time.perf_counter(), time.process_time()
        try:
            return fn(*a, **k)
        finally:
            spent[phase][0] += time.perf_counter() - t
            spent[phase][1] += time.process_time() - c
    return wrapper

load.cloud_range_spacing = timed("fuse", load.cloud_range_spacing)
for fn in ("rasterize", "carve_free", "close_gaps"):
    setattr(truth, fn, timed("truth", getattr(truth, fn)))
truth.fill_beam_gaps = timed("edt", truth.fill_beam_gaps)
load.distance_field = timed("edt", load.distance_field)
load.squared_cells = timed("edt", load.squared_cells)
world_mod.World.save = timed("save", world_mod.World.save)

name, check = sys.argv[1], sys.argv[2] == "1"
w = timed("world", load.load_world)(name)
timed("prior", w.prior)()
if check:
    from corobot_env.worlds.generate import verify_suite
    from corobot_env.worlds.scenarios import load_suite
    suite = load_suite(f"{name}-easy" if name != "freiburg-campus" else "campus-easy")
    report = timed("check", verify_suite)(suite, w)
    spent["proved"] = [float(report["all_proved"]), 0.0]
spent["cells"] = [float(w.truth.shape[0] * w.truth.shape[1]), 0.0]
print(json.dumps(dict(spent)))
"""


def load_average() -> str:
    """The 1, 5 and 15 min load averages, as /proc/loadavg prints them ("n/a" elsewhere)."""
    path = Path("/proc/loadavg")
    return " ".join(path.read_text().split()[:3]) if path.exists() else "n/a"


def goal_line(what: str, seconds: float, goal_s: float, unit: str = "CPU-s") -> str:
    """``WHAT: 6.46 CPU-s (meets the goal of 20 s); load …`` (``MISSES`` above the goal)."""
    verdict = "meets" if seconds <= goal_s else "MISSES"
    goal = f"{verdict} the goal of {goal_s:.0f} s"
    return f"{what}: {seconds:.2f} {unit} ({goal}); load {load_average()}"


def first_build(name: str, check: bool) -> dict[str, list[float]]:
    """Phase → [wall s, CPU s] of ``name``'s first build in a fresh process and empty cache."""
    with tempfile.TemporaryDirectory(prefix="build-cache-") as cache:
        env = {**os.environ, "COROBOT_CACHE_DIR": cache}
        out = subprocess.run(
            [sys.executable, "-c", _CHILD, name, "1" if check else "0"],
            env=env,
            check=True,
            capture_output=True,
            text=True,
        )
    result: dict[str, list[float]] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main(argv: list[str]) -> int:
    from corobot_env.worlds.load import CORPUS_WORLDS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--names", nargs="*", default=list(CORPUS_WORLDS))
    parser.add_argument("--no-check", action="store_true", help="skip `worlds check NAME-easy`")
    args = parser.parse_args(argv)
    print(f"load average at the start: {load_average()}")
    print("CPU s per phase (wall s of the whole build in brackets)")
    head = " ".join(f"{p:>7}" for p in PHASES)
    print(f"{'world':<18} {'Mcells':>6} {head} {'world wall':>10}  proved  load")
    slowest = ("", 0.0)
    for name in args.names:
        r = first_build(name, not args.no_check)
        cpu = " ".join(f"{r[p][1]:7.2f}" if p in r else f"{'-':>7}" for p in PHASES)
        proved = {1.0: "yes", 0.0: "NO"}.get(r.get("proved", [-1])[0], "-")
        print(
            f"{name:<18} {r['cells'][0] / 1e6:6.1f} {cpu} {r['world'][0]:10.2f}"
            f"  {proved:>6}  {load_average()}",
            flush=True,
        )
        if r["world"][1] > slowest[1]:
            slowest = (name, r["world"][1])
    print(goal_line(f"slowest first build ({slowest[0]})", slowest[1], GOAL_S))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
