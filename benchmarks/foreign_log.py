"""The user path on a CARMEN log treated as one from another lab: fuse → terrain → worlds → bench.

    PYTHONPATH=. python benchmarks/foreign_log.py [--logs csail orebro …] [--policies rhc]
        [--split all] [--out DIR] [--log PATH …]

Each log is copied to a temporary folder under a name no shipped table knows (``lab-N.log.gz``),
so nothing of the shipped world table applies (rig, anchor, world parameters, suites): the
commands see it as any user's log would be seen. Then, as a user would type them:

    corobot fuse lab-N.log.gz --out lab-N.cloud.npz
    corobot terrain lab-N.cloud.npz --out lab-N.map.npz --no-surface
    corobot worlds build lab-N.cloud.npz
    corobot worlds suites --world lab-N.cloud.npz --out suites
    corobot bench --suite suites/lab-N-easy.json --policies rhc --seeds 1 --split all

and prints, per log, the figures that say whether such a log works: the share of its FLASER scans
kept (goal ≥ 95 %), the cloud's points at its no-return code (goal < 0.1 %; the code is
recomputed here from the raw lines as the mode of the per-scan maxima, independently of the
reader), the suites written (train + test, easy and hard), and each policy's success on the
easy suite (goal for RHC ≥ 80 %), over every scenario and over the test split alone, with the
wall time of each command and the load average. ``--log PATH`` takes any other CARMEN log.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from bench_build import load_average
from raw_carmen import read_flaser

GOALS = {"scans_kept": 0.95, "at_code": 0.001, "rhc_easy": 0.80}


def raw_scans(path: Path) -> tuple[int, float]:
    """(FLASER scans, no-return code m) from the raw lines, the mode of the per-scan maxima.

    Read by ``tests/raw_carmen.py`` (the corpus tests' reading), never the package's reader.
    """
    try:
        raw = read_flaser(path)
    except ValueError as exc:
        raise SystemExit(str(exc)) from None
    return len(raw.ranges), raw.code


def _corobot(args: list[str], cwd: Path) -> tuple[str, float]:
    """Run ``corobot ARGS`` in ``cwd``: (stdout + stderr, wall s); a failure stops the script."""
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "corobot_env.cli", *args], cwd=cwd, capture_output=True, text=True
    )
    wall = time.perf_counter() - t0
    text = done.stdout + done.stderr
    if done.returncode != 0:
        raise SystemExit(f"corobot {' '.join(args)} failed ({done.returncode}):\n{text}")
    return text, wall


def _points_at_code(cloud_path: Path, code: float) -> tuple[int, int, int]:
    """(points within 5 cm of range ``code``, points, scans) of a CLOUD.npz."""
    from corobot_env.fusion import PointCloud

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        pc = PointCloud.load(cloud_path)
    rng = np.linalg.norm(pc.points - pc.scan_origin[pc.scan_index], axis=1)
    return int(np.count_nonzero(np.abs(rng - code) <= 0.05)), pc.n_points, pc.n_scans


def _success(episodes: Path) -> dict[str, dict[str, tuple[int, int, int]]]:
    """Per policy, per split (``all``, ``test``): (episodes, successes, collisions)."""
    out: dict[str, dict[str, list[int]]] = {}
    with open(episodes, newline="") as fh:
        for row in csv.DictReader(fh):
            for split in ("all", row["split"]):
                tally = out.setdefault(row["policy"], {}).setdefault(split, [0, 0, 0])
                tally[0] += 1
                tally[1] += int(row["success"])
                tally[2] += int(row["collision"])
    return {p: {s: (t[0], t[1], t[2]) for s, t in d.items()} for p, d in out.items()}


@dataclass(frozen=True)
class Figures:
    """What one log gave on the user path (counts, m, s)."""

    log: str
    scans: tuple[int, int]  # (registered, FLASER lines)
    code: float  # no-return code, m, recomputed from the raw lines
    at_code: tuple[int, int]  # (points within 5 cm of the code, points)
    readings: list[str]  # the fuse summary's `readings` lines
    occupied: int  # world's occupied cells
    suites: dict[str, str]  # easy/hard -> "N train + M test"
    success: dict[str, dict[str, tuple[int, int, int]]]  # policy -> split -> (n, ok, collisions)
    walls: dict[str, float]  # command -> wall s
    load: str


def run_log(src: Path, k: int, work: Path, policies: str, split: str) -> Figures:
    """The whole user path on one log copied to ``work/lab-K.log.gz``; its figures."""
    stem = f"lab-{k}"
    log = work / f"{stem}.log.gz"
    if src.suffix == ".gz":
        shutil.copy(src, log)
    else:
        with open(src, "rb") as fi, gzip.open(log, "wb") as fo:
            shutil.copyfileobj(fi, fo)
    n_raw, code = raw_scans(log)
    walls: dict[str, float] = {}
    fuse_out, walls["fuse"] = _corobot(
        ["fuse", log.name, "--out", f"{stem}.cloud.npz", "--quiet"], work
    )
    _, walls["terrain"] = _corobot(
        ["terrain", f"{stem}.cloud.npz", "--out", f"{stem}.map.npz", "--no-surface", "--quiet"],
        work,
    )
    build_out, walls["build"] = _corobot(["worlds", "build", f"{stem}.cloud.npz"], work)
    suites_out, walls["suites"] = _corobot(
        ["worlds", "suites", "--world", f"{stem}.cloud.npz", "--out", "suites"], work
    )
    written = dict(re.findall(r"wrote \S+?-(easy|hard)\.json: (\d+ train \+ \d+ test)", suites_out))
    bench_dir = work / f"bench-{stem}"
    _, walls["bench"] = _corobot(
        ["bench", "--suite", f"suites/{stem}-easy.json", "--policies", policies]
        + ["--seeds", "1", "--split", split, "--out", str(bench_dir), "--no-plots"],
        work,
    )
    at_code, n_points, n_kept = _points_at_code(work / f"{stem}.cloud.npz", code)
    occupied = re.search(r"occupied\s+(\d+) cells", build_out)
    readings = [ln.split(None, 1)[1] for ln in fuse_out.splitlines() if ln.startswith("readings")]
    return Figures(
        log=src.name,
        scans=(n_kept, n_raw),
        code=code,
        at_code=(at_code, n_points),
        readings=readings,
        occupied=int(occupied.group(1)) if occupied else -1,
        suites=written,
        success=_success(bench_dir / "episodes.csv"),
        walls=walls,
        load=load_average(),
    )


def _verdict(ok: bool, goal: str) -> str:
    return f"({'meets' if ok else 'MISSES'} {goal})"


def report(r: Figures) -> list[str]:
    """The lines printed for one log's figures, each with its verdict against the goal."""
    (n_kept, n_raw), (at_code, n_points) = r.scans, r.at_code
    kept, share = n_kept / n_raw, at_code / max(n_points, 1)
    lines = [
        f"== {r.log} (as a lab's log) ==",
        f"scans kept    {n_kept} of {n_raw} FLASER scans = {kept:.1%} "
        + _verdict(kept >= GOALS["scans_kept"], "≥ 95 %"),
        f"at no-return  {at_code} of {n_points:,} points within 5 cm of {r.code:g} m "
        f"(mode of the raw per-scan maxima) = {share:.3%} "
        + _verdict(share < GOALS["at_code"], "< 0.1 %"),
        *(f"reader        {line}" for line in r.readings),
        f"world         {r.occupied:,} occupied cells",
        f"suites        easy {r.suites.get('easy', 'none')}; hard {r.suites.get('hard', 'none')}",
    ]
    for policy, splits in r.success.items():
        for split, (n, ok, hit) in sorted(splits.items()):
            goal = " " + _verdict(ok / n >= GOALS["rhc_easy"], "≥ 80 %") if policy == "rhc" else ""
            lines.append(
                f"bench easy    {policy:<9} {split:<5} {ok}/{n} = {ok / n:.2f} success, "
                f"{hit} collisions{goal}"
            )
    walls = ", ".join(f"{k} {v:.1f}" for k, v in r.walls.items())
    lines.append(f"wall s        {walls}; load {r.load}")
    return lines


def main(argv: list[str]) -> int:
    from corobot_env.data import CORPUS_LOGS, shipped_log_path

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--logs", nargs="*", default=list(CORPUS_LOGS), help="corpus log names")
    parser.add_argument("--log", type=Path, action="append", default=[], help="any CARMEN log")
    parser.add_argument("--policies", default="rhc", help="for corobot bench (default rhc)")
    parser.add_argument("--split", default="all", choices=("test", "train", "all"))
    parser.add_argument("--out", type=Path, help="keep the working folder here (default: temp)")
    args = parser.parse_args(argv)
    sources = [shipped_log_path(n) for n in args.logs] + [p.resolve() for p in args.log]
    print(f"load average at the start: {load_average()}", flush=True)
    work = args.out or Path(tempfile.mkdtemp(prefix="foreign-log-"))
    work.mkdir(parents=True, exist_ok=True)
    os.environ["COROBOT_CACHE_DIR"] = str(work / "cache")  # nothing cached from the shipped worlds
    for k, src in enumerate(sources):
        print("\n".join(report(run_log(src, k, work, args.policies, args.split))), flush=True)
    if args.out is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
