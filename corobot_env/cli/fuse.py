"""``corobot fuse LOG --out CLOUD.npz``: a sensor log → NED trajectory → registered point cloud.

LOG is a path or a shipped log name (``freiburg-campus``, ``bu353s4``, ``husky-test1``); for a
shipped name the shipped rig (and, for planar logs, the shipped anchor) are the defaults. The
summary printed at the end lists streams, rates, spans, gaps, returns kept and dropped and the
path length; ``--plot`` draws the thesis's figures (:mod:`corobot_env.fusion.plots`).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.core.timebase import ns_to_seconds
from corobot_env.data import SHIPPED_LOGS, shipped_rig_path
from corobot_env.fusion import align
from corobot_env.fusion.anchor import SHIPPED_ANCHORS, Anchor
from corobot_env.fusion.cloud import PointCloud
from corobot_env.fusion.errors import LogError
from corobot_env.fusion.pipeline import Fused, fuse_report, register, return_counts
from corobot_env.fusion.rig import SensorRig
from corobot_env.fusion.types import SensorLog


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the ``fuse`` options."""
    parser.add_argument("log", metavar="LOG", help="log file/folder or shipped log name")
    parser.add_argument("--out", required=True, type=Path, help="CLOUD.npz to write")
    parser.add_argument("--rig", type=Path, help="rig TOML (default: shipped rig or thesis rig)")
    parser.add_argument("--ply", type=Path, help="also write the points as a PLY file")
    parser.add_argument("--plot", type=Path, help="write a PNG of trajectory, cloud and states")
    parser.add_argument("--format", help="log format: carmen, nmea, rosbag, csv (default: detect)")
    parser.add_argument(
        "--altitude",
        default="smoothed",
        choices=align.ALTITUDE_MODELS,
        help="GPS altitude model (default: smoothed)",
    )
    parser.add_argument(
        "--anchor",
        metavar="LAT,LON,HEADING",
        help="geo-reference of a planar log without GPS, degrees (heading of its +x axis)",
    )
    parser.add_argument(
        "--max-range",
        type=float,
        metavar="M",
        help="no-return threshold, m: readings at or above M are no return (default: the "
        "log's no-return code, learnt from its readings)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


@dataclass(frozen=True)
class FuseSummary:
    """What one fusion run used, dropped and produced (for the CLI and reports).

    Attributes:
        source, format: the log.
        streams: stream name → samples.
        rates_hz: stream name → median rate, Hz (synthetic for logs without a clock).
        spans_s: stream name → duration, s.
        gaps: dropouts found in the position stream.
        time_base, heading_source: see :class:`~corobot_env.fusion.pipeline.Fused`.
        scans_total, scans_used: scans in the log and scans registered.
        scans_excluded: time-base instants outside a stream's span, by stream.
        returns: returns by fate (``kept``, ``nan``, ``below_min``, ``at_or_above_max``,
            ``flagged``), over all scans of the log.
        points: points in the cloud (returns kept in the registered scans).
        path_length_m: horizontal path length of the trajectory, m.
        origin_lla: NED origin (lat deg, lon deg, alt m).
        synthetic: what was synthesised.
        skipped: records the reader skipped, by kind (unknown types, bad rows).
        readings: the reader's account of its readings (no-return rule, counts by reason).
    """

    source: str
    format: str
    streams: dict[str, int]
    rates_hz: dict[str, float]
    spans_s: dict[str, float]
    gaps: tuple[align.Gap, ...]
    time_base: str
    heading_source: str
    scans_total: int
    scans_used: int
    scans_excluded: dict[str, int]
    returns: dict[str, int]
    points: int
    path_length_m: float
    origin_lla: tuple[float, float, float]
    synthetic: tuple[str, ...]
    skipped: dict[str, int]
    readings: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def build(cls, fused: Fused, cloud: PointCloud) -> FuseSummary:
        """Summarise a fusion (the log as fused, its trajectory and its cloud)."""
        log = fused.log
        rates, spans = {}, {}
        for name in log.streams():
            t = getattr(log, name).t_ns
            rates[name] = align.nominal_rate_hz(t)
            spans[name] = float(ns_to_seconds(t[-1] - t[0])) if t.size else 0.0
        return cls(
            source=log.source,
            format=log.format,
            streams=log.streams(),
            rates_hz=rates,
            spans_s=spans,
            gaps=fused.gaps,
            time_base=fused.time_base,
            heading_source=fused.heading_source,
            scans_total=len(log.scans) if log.scans is not None else 0,
            scans_used=cloud.n_scans,
            scans_excluded={s.stream: s.n_excluded for s in fused.spans if s.n_excluded},
            returns=return_counts(log.scans),
            points=cloud.n_points,
            path_length_m=fused.trajectory.path_length_m(),
            origin_lla=fused.trajectory.origin_lla,
            synthetic=fused.trajectory.synthetic,
            skipped=dict(log.skipped),
            readings=cloud.readings,
        )

    def lines(self) -> list[str]:
        """Human-readable summary lines."""
        skipped = ", ".join(f"{k} {v}" for k, v in sorted(self.skipped.items())) or "none"
        out = [f"log      {self.source} ({self.format}); skipped records: {skipped}"]
        for name, n in self.streams.items():
            out.append(
                f"stream   {name:<9} {n:>7} samples  {self.rates_hz[name]:8.2f} Hz  "
                f"span {self.spans_s[name]:9.1f} s"
            )
        gap_s = sum(g.duration_s for g in self.gaps)
        out.append(f"gaps     {len(self.gaps)} in the position stream ({gap_s:.1f} s in all)")
        out.append(f"aligned  to {self.time_base} stamps; heading from {self.heading_source}")
        excluded = ", ".join(f"{n} outside {k}" for k, n in self.scans_excluded.items())
        out.append(
            f"scans    {self.scans_used} of {self.scans_total} registered"
            + (f" ({excluded})" if excluded else "")
        )
        r = self.returns
        dropped = sum(v for k, v in r.items() if k != "kept")
        out.append(
            f"returns  {r['kept']:,} kept, {dropped:,} dropped (nan {r['nan']:,}, below min "
            f"{r['below_min']:,}, at/above max {r['at_or_above_max']:,}, flagged {r['flagged']:,})"
        )
        if self.readings.get("no_return_rule"):
            out.append(f"readings {self.readings['no_return_rule']}")
        out.extend(f"readings {line}" for line in self.readings.get("lines", ()))
        out.append(f"points   {self.points:,} in the cloud")
        out.append(f"path     {self.path_length_m:,.1f} m")
        lat, lon, alt = self.origin_lla
        origin = "not geo-referenced" if math.isnan(lat) else f"{lat:.7f}, {lon:.7f}, {alt:.2f} m"
        out.append(f"origin   {origin}")
        out.extend(f"synthetic {s}" for s in self.synthetic)
        return out


def _shipped_name(log_arg: str) -> str | None:
    return log_arg if log_arg in SHIPPED_LOGS and not Path(log_arg).exists() else None


def _rig(args: argparse.Namespace, shipped: str | None) -> SensorRig:
    if args.rig is not None:
        return SensorRig.from_toml(args.rig)
    if shipped is not None:
        return SensorRig.from_toml(shipped_rig_path(shipped))
    return SensorRig()


def _anchor(args: argparse.Namespace, shipped: str | None) -> Anchor | None:
    if args.anchor:
        return Anchor.parse(args.anchor)
    return SHIPPED_ANCHORS.get(shipped or "")


def _read(args: argparse.Namespace) -> SensorLog:
    from corobot_env.fusion.read import read_log

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        options = {} if args.max_range is None else {"max_range_m": args.max_range}
        log = read_log(args.log, args.format, **options)
    for w in caught:
        print(f"corobot fuse: note: {w.message}", file=sys.stderr)
    return log


def write_ply(points: np.ndarray, path: str | os.PathLike[str]) -> Path:
    """Write (N, 3) points (m, NED: x North, y East, z Down) as a binary little-endian PLY."""
    out = Path(path)
    pts = np.ascontiguousarray(points, dtype="<f8")
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        "comment corobot-env CLOUD points, local NED metres (x North, y East, z Down)\n"
        f"element vertex {pts.shape[0]}\nproperty double x\nproperty double y\n"
        "property double z\nend_header\n"
    )
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with out.open("wb") as fh:
            fh.write(header.encode("ascii"))
            fh.write(pts.tobytes())
    except OSError as exc:
        raise LogError(f"{out}: cannot write PLY ({exc})") from exc
    return out


def _register(log: SensorLog, fused: Fused, rig: SensorRig, quiet: bool) -> PointCloud:
    n = len(log.scans) if log.scans is not None else 0
    if quiet or n == 0:
        return register(log, fused.trajectory, rig)
    from tqdm import tqdm

    with tqdm(total=len(fused.trajectory), unit="scan", desc="register", file=sys.stderr) as bar:

        def step(done: int) -> None:
            bar.update(done - bar.n)

        return register(log, fused.trajectory, rig, progress=step)


def run(args: argparse.Namespace) -> int:
    """Read, fuse, register, save; print the summary. Returns the exit status."""
    shipped = _shipped_name(args.log)
    rig = _rig(args, shipped)
    anchor = _anchor(args, shipped)
    log = _read(args)
    fused = fuse_report(log, rig, altitude=args.altitude, anchor=anchor)
    cloud = _register(fused.log, fused, rig, args.quiet)
    try:
        written = cloud.save(args.out)
    except OSError as exc:
        raise LogError(f"{args.out}: cannot write CLOUD.npz ({exc})") from exc
    summary = FuseSummary.build(fused, cloud)
    print("\n".join(summary.lines()))
    print(f"rig      {rig.name}")
    print(f"wrote    {written}")
    if args.ply is not None:
        print(f"wrote    {write_ply(cloud.points, args.ply)}")
    if args.plot is not None:
        from corobot_env.fusion.plots import plot_fusion

        print(f"wrote    {plot_fusion(cloud, args.plot)}")
    return 0
