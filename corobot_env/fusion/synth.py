"""Synthesise thesis-format GPS and INS streams from logged planar poses, with stated noise.

The shipped real scans (Freiburg campus, CARMEN) come with SLAM poses but no GPS or INS. To run
the whole thesis chain on them (thesis CSV → :func:`~.pipeline.fuse` → :func:`~.pipeline.register`),
this module turns the poses into what the Corobot's sensors would have logged:

- **truth**: the poses placed in NED by an :class:`~.anchor.Anchor` (taken as CM poses, level
  ground: roll = pitch = 0, Down = 0), times synthesised from path length where the log has no
  clock (:func:`~.anchor.with_synthetic_stamps`);
- **GPS** (default 1 Hz, the BU-353's rate): the antenna (``CM + R_B^G (r_S^B + R_S^B r_GA^S)``
  for the rig) in WGS-84, with N/E errors = first-order Gauss–Markov (σ, τ) + white noise and a
  Gauss–Markov altitude error (the "wandering" consumer-GPS height);
- **INS** (default 50 Hz, the 3DM-GX3-45's): the INS angles the rig implies (inverse of
  :func:`~.pipeline.body_attitude`), plus white noise on roll, pitch and yaw;
- **LIDAR**: the logged scans unchanged, at their (synthesised) times.

Every random draw comes from ``numpy.random.default_rng(seed)``. The result is labelled in
``metadata["synthetic"]`` (which :func:`~.pipeline.fuse` copies into the trajectory and the
cloud) and, by :func:`write_synthetic`, in the file names (``<stem>.synthetic_gps.csv`` …).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from corobot_env.core.records import require_numbers
from corobot_env.core.rotations import dcm_from_euler, euler_from_dcm, yaw_dcm
from corobot_env.core.timebase import NS_PER_S
from corobot_env.fusion import align
from corobot_env.fusion.anchor import Anchor, planar_to_ned, with_synthetic_stamps
from corobot_env.fusion.errors import LogError
from corobot_env.fusion.geodesy import ned_to_geodetic
from corobot_env.fusion.noise import GpsNoise, InsNoise, gauss_markov, ins_attitude
from corobot_env.fusion.rig import SensorRig
from corobot_env.fusion.types import F64, I64, Attitude, GpsFixes, SensorLog

#: Suffix of the stem of written synthetic logs: ``campus`` → ``campus.synthetic_gps.csv``.
SYNTHETIC_SUFFIX = ".synthetic"


#: Default horizontal GPS error of synthesised logs: 1 m Gauss–Markov over 30 s + 0.3 m white.
SYNTH_GPS = GpsNoise(markov_sigma_m=1.0, markov_tau_s=30.0, white_sigma_m=0.3)
#: Default INS error of synthesised logs: white 0.25° roll/pitch, 0.5° yaw.
SYNTH_INS = InsNoise(roll_pitch_sigma_rad=math.radians(0.25), yaw_sigma_rad=math.radians(0.5))


@dataclass(frozen=True)
class SynthNoise:
    """Sensor errors of the synthesised streams (1-σ values).

    The horizontal GPS and the INS errors are the classes of :mod:`.noise` that the env's
    simulated sensors extend (``GpsParams``, ``InsParams``); only the values differ.

    Attributes:
        gps: N and E error: Gauss–Markov (σ, τ) + white, per fix.
        gps_vertical_m: altitude error, Gauss–Markov (τ = 2 × ``gps.markov_tau_s``), m.
        ins: white error of roll, pitch and yaw.
    """

    gps: GpsNoise = SYNTH_GPS
    gps_vertical_m: float = 3.0
    ins: InsNoise = SYNTH_INS

    def __post_init__(self) -> None:
        if not (isinstance(self.gps, GpsNoise) and isinstance(self.ins, InsNoise)):
            raise LogError(
                f"synth noise: gps must be a GpsNoise and ins an InsNoise, "
                f"got {type(self.gps).__name__} and {type(self.ins).__name__}"
            )
        require_numbers(self, LogError, non_negative=("gps_vertical_m",))

    @classmethod
    def none(cls) -> SynthNoise:
        """No noise at all (the fused chain then reproduces the poses)."""
        return cls(GpsNoise(0.0, 30.0, 0.0), 0.0, InsNoise(0.0, 0.0))

    def scaled(self, factor: float) -> SynthNoise:
        """Every σ multiplied by ``factor`` (τ unchanged)."""
        if not (math.isfinite(factor) and factor >= 0):
            raise LogError(f"noise scale {factor} must be a finite number >= 0")
        g, i = self.gps, self.ins
        return SynthNoise(
            GpsNoise(g.markov_sigma_m * factor, g.markov_tau_s, g.white_sigma_m * factor),
            self.gps_vertical_m * factor,
            InsNoise(i.roll_pitch_sigma_rad * factor, i.yaw_sigma_rad * factor),
        )

    def describe(self) -> str:
        """One line stating the noise model."""
        g, i = self.gps, self.ins
        return (
            f"GPS N/E Gauss-Markov sigma {g.markov_sigma_m:g} m, tau {g.markov_tau_s:g} s "
            f"+ white {g.white_sigma_m:g} m; altitude Gauss-Markov {self.gps_vertical_m:g} m; "
            f"INS white roll/pitch {math.degrees(i.roll_pitch_sigma_rad):g} deg, "
            f"yaw {math.degrees(i.yaw_sigma_rad):g} deg"
        )


def sample_times(t0_ns: int, t1_ns: int, rate_hz: float) -> I64:
    """Times (ns) every 1/rate from ``t0`` up to ``t1``, plus ``t1`` itself if off the grid."""
    if not (math.isfinite(rate_hz) and 0 < rate_hz <= 10_000):
        raise LogError(f"sample rate {rate_hz} Hz must be in (0, 10000]")
    step = NS_PER_S / rate_hz
    n = int((t1_ns - t0_ns) // step) + 1
    t = t0_ns + np.rint(np.arange(n) * step).astype(np.int64)
    return t if t[-1] == t1_ns else np.append(t, np.int64(t1_ns))


def _truth(log: SensorLog, anchor: Anchor) -> tuple[I64, F64, F64]:
    """Truth times (ns), CM NED (m) and body rpy (rad) from the log's planar poses."""
    poses = log.poses
    if poses is None or len(poses) < 2:
        raise LogError(f"{log.source}: synthesis needs at least 2 planar poses")
    align.check_sorted(f"{log.source}: poses", poses.t_ns)
    ned, yaw = planar_to_ned(poses.xy, poses.theta, anchor.heading_deg)
    rpy = np.column_stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw])
    return poses.t_ns, ned, rpy


def _gps(
    truth: tuple[I64, F64, F64],
    times: I64,
    rig: SensorRig,
    anchor: Anchor,
    noise: SynthNoise,
    rng: np.random.Generator,
) -> GpsFixes:
    """Antenna fixes (WGS-84) at ``times`` (ns) along the truth (t ns, NED m, rpy rad)."""
    t, ned, rpy = truth
    pos = align.interp_linear(t, ned, times)
    att = align.slerp_rpy(t, rpy, times)
    R_B_G = np.swapaxes(dcm_from_euler(att[:, 0], att[:, 1], att[:, 2]), -1, -2)
    ant = pos + R_B_G @ rig.antenna_from_cm_body_m
    gps = noise.gps
    for k in range(2):
        ant[:, k] += gauss_markov(times, gps.markov_sigma_m, gps.markov_tau_s, rng)
        ant[:, k] += gps.white_sigma_m * rng.standard_normal(times.size)
    ant[:, 2] += gauss_markov(times, noise.gps_vertical_m, 2 * gps.markov_tau_s, rng)
    lla = ned_to_geodetic(ant, *anchor.origin_lla)
    std = gps.total_sigma_m
    return GpsFixes(times, lla[:, 0], lla[:, 1], lla[:, 2], np.full(times.size, std))


def ins_angles(body_rpy: F64, rig: SensorRig) -> F64:
    """INS angles (N, 3 rad) a rig reports for body angles: inverse of ``body_attitude``.

    ``R_Gref^INS = R_B^INS R_G^B R3(−c)``, ``c`` the rig's heading correction.
    """
    R_G_B = dcm_from_euler(body_rpy[:, 0], body_rpy[:, 1], body_rpy[:, 2])
    return euler_from_dcm(rig.R_INS_B.T @ R_G_B @ yaw_dcm(-rig.heading_correction_rad))


def synthesise(
    log: SensorLog,
    *,
    anchor: Anchor | None,
    rig: SensorRig | None = None,
    gps_rate_hz: float = 1.0,
    ins_rate_hz: float = 50.0,
    noise: SynthNoise | None = None,
    seed: int = 0,
    max_poses: int | None = None,
) -> SensorLog:
    """A thesis-format log (GPS + INS + the logged scans) synthesised from planar poses.

    Args:
        log: a log with planar poses (and usually scans), e.g. the Freiburg CARMEN log.
        anchor: where the first pose lies and which way the map's +x points (required).
        rig: the rig whose antenna and INS are simulated; the thesis rig by default.
        gps_rate_hz: GPS fix rate, Hz (1 by default, the BU-353's).
        ins_rate_hz: INS rate, Hz (50 by default).
        noise: sensor errors; :class:`SynthNoise` defaults when None.
        seed: seed of every random draw.
        max_poses: use only the first this many poses (and the scans up to the last of them).

    Returns:
        A :class:`SensorLog` of format ``csv`` with ``gps``, ``attitude`` and ``scans``;
        ``metadata["synthetic"]`` names what was synthesised and how.
    """
    if anchor is None:
        raise LogError(f"{log.source}: synthesising GPS needs an anchor (LAT,LON,HEADING)")
    rig = rig or SensorRig()
    noise = noise if noise is not None else SynthNoise()
    rng = np.random.default_rng(seed)
    timed = head(with_synthetic_stamps(log), max_poses)
    truth = _truth(timed, anchor)
    t, rpy = truth[0], truth[2]
    t_gps = sample_times(int(t[0]), int(t[-1]), gps_rate_hz)
    t_ins = sample_times(int(t[0]), int(t[-1]), ins_rate_hz)
    gps = _gps(truth, t_gps, rig, anchor, noise, rng)
    body = align.slerp_rpy(t, rpy, t_ins)
    ins = ins_angles(body, rig)
    w = rng.standard_normal(ins.shape)
    ins = np.column_stack(
        ins_attitude(
            ins[:, 0],
            ins[:, 1],
            ins[:, 2],
            (w[:, 0], w[:, 1], w[:, 2]),
            noise.ins.roll_pitch_sigma_rad,
            noise.ins.yaw_sigma_rad,
        )
    )
    labels = _labels(timed, anchor, rig, gps_rate_hz, ins_rate_hz, noise, seed)
    return SensorLog(
        source=f"{log.source} (synthetic GPS/INS)",
        format="csv",
        gps=gps,
        attitude=Attitude(t_ins, ins, np.full(ins.shape, np.nan)),
        scans=timed.scans,
        metadata={
            "synthetic": labels,
            "synth_source": log.source,
            "synth_seed": seed,
            "synth_anchor": str(anchor),
            "synth_rig": rig.name,
        },
    )


def head(log: SensorLog, max_poses: int | None) -> SensorLog:
    """The log cut to its first ``max_poses`` poses and the scans up to the last of them."""
    if max_poses is None or log.poses is None:
        return log
    if max_poses < 2:
        raise LogError(f"max_poses must be at least 2, got {max_poses}")
    p = log.poses
    poses = dataclasses.replace(
        p, t_ns=p.t_ns[:max_poses], xy=p.xy[:max_poses], theta=p.theta[:max_poses]
    )
    scans = log.scans
    if scans is not None:
        k = int(np.searchsorted(scans.t_ns, poses.t_ns[-1], side="right"))
        scans = dataclasses.replace(
            scans, t_ns=scans.t_ns[:k], ranges=scans.ranges[:k], valid=scans.valid[:k]
        )
    return dataclasses.replace(log, poses=poses, scans=scans, odometry=None)


def _labels(
    log: SensorLog,
    anchor: Anchor,
    rig: SensorRig,
    gps_rate_hz: float,
    ins_rate_hz: float,
    noise: SynthNoise,
    seed: int,
) -> list[str]:
    labels = [
        f"gps: synthesised at {gps_rate_hz:g} Hz from the planar poses of {Path(log.source).name} "
        f"(anchor {anchor}, rig {rig.name}, seed {seed})",
        f"ins: synthesised at {ins_rate_hz:g} Hz from the same poses (level: roll = pitch = 0)",
        f"noise: {noise.describe()}",
    ]
    if log.stamps_synthetic:
        labels.append("time: scan times from path length at 0.33 m/s (the log has no clock)")
    return labels


def write_synthetic(log: SensorLog, out: str | os.PathLike[str]) -> Path:
    """Write a synthesised log as thesis CSV files with ``.synthetic`` in their names.

    ``out`` is a stem: ``out/campus`` writes ``out/campus.synthetic_gps.csv``,
    ``…_ins.csv`` and ``…_lidar.csv`` (the suffix is added unless present). Returns the stem to
    pass to :func:`~corobot_env.fusion.read_log`.
    """
    from corobot_env.fusion.readers.csv_log import write_csv_log

    stem = Path(out)
    if not stem.name.endswith(SYNTHETIC_SUFFIX):
        stem = stem.with_name(stem.name + SYNTHETIC_SUFFIX)
    stem.parent.mkdir(parents=True, exist_ok=True)
    write_csv_log(stem.parent, log, stem=stem.name)
    return stem
