"""Fusion: a :class:`SensorLog` → NED CM trajectory (ch. 3.3–3.4) → point cloud (ch. 3.5).

:func:`fuse` builds the CM trajectory on one time base: the LIDAR stamps when the log has
scans (the thesis resamples everything to them), else the GPS fix times, else the pose times.
Target times outside the span of a source stream are excluded (see :mod:`.align`).

- **GPS (+ INS)**: NED origin at the CM at the first fix, ``r0_cm^E = r0_GPS^E − R_G^E
  R0_B^G (r_S^B + R_S^B r_GA^S)``; then ``r_CM^G = r_GPS^G − R_B^G (r_S^B + R_S^B r_GA^S)``.
  Body attitude ``R_G^B = R_S^B R_INS^S R_G^INS`` with the rig's heading correction applied
  to the INS reference (``R_G^INS = R_Gref^INS R3(offset + declination)``).
- **GPS without INS**: heading from the course over ground while moving (faster than
  :data:`~.align.MOVING_SPEED_MPS`), held while stopped; roll = pitch = 0. Flagged synthetic.
- **Planar poses only** (CARMEN): the anchor of :mod:`.anchor` maps the log frame into NED;
  the poses are taken as CM poses (the Freiburg rig has zero offsets because its FLASER pose
  is the laser pose). Logs without a clock get path-length times.

:func:`register` turns every valid return into a NED point by the thesis equation
``r_P^G = r_CM^G + R_B^G r_S^B + R_B^G R_S^B r_L^S + R_B^G R_S^B R_L^S r_P^L`` with
``r_P^L = (d cos ψaz, d sin ψaz, 0)`` and ``ψaz = −(ROS beam angle)``. Invalid returns (NaN,
below ``range_min``, at or above ``range_max``, or flagged) become ``no_return``, not points.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from corobot_env.core.rotations import dcm_from_euler, euler_from_dcm, yaw_dcm
from corobot_env.fusion import align
from corobot_env.fusion.anchor import (
    NO_ORIGIN,
    Anchor,
    anchor_label,
    planar_to_ned,
    time_label,
    with_synthetic_stamps,
)
from corobot_env.fusion.cloud import PointCloud
from corobot_env.fusion.errors import LogError
from corobot_env.fusion.geodesy import (
    ecef_to_geodetic,
    ecef_to_ned_matrix,
    geodetic_to_ecef,
    geodetic_to_ned,
)
from corobot_env.fusion.rig import SensorRig
from corobot_env.fusion.types import F64, I64, Attitude, GpsFixes, LaserScans, SensorLog, Trajectory

#: Scans registered per vectorised block (bounds the (S, B, 3) temporaries).
CHUNK_SCANS = 1024
COURSE_LABEL = "attitude: heading from GPS course over ground, roll = pitch = 0 (no INS)"


@dataclass(frozen=True)
class Fused:
    """A trajectory with what was excluded or noticed on the way.

    Attributes:
        trajectory: the fused CM trajectory (NED, m; rpy rad).
        time_base: ``scans``, ``gps`` or ``poses``.
        spans: per source stream, which time-base instants were inside its span.
        gaps: dropouts found in the position stream.
        heading_source: ``ins``, ``gps-course`` or ``poses``.
        log: the log as fused (with synthesised stamps where it had none).
    """

    trajectory: Trajectory
    time_base: str
    spans: tuple[align.SpanReport, ...]
    gaps: tuple[align.Gap, ...]
    heading_source: str
    log: SensorLog


def fuse(
    log: SensorLog,
    rig: SensorRig | None = None,
    *,
    altitude: str = "smoothed",
    anchor: Anchor | None = None,
) -> Trajectory:
    """Fuse a log into the CM trajectory in local NED (see the module docstring).

    Args:
        log: the sensor log.
        rig: lever arms and mountings; the thesis rig (identity) by default.
        altitude: ``gps``, ``smoothed`` (default) or ``flat`` (:func:`.align.model_altitude`).
        anchor: geo-reference of a planar log without GPS (ignored when GPS is present).

    Returns:
        The trajectory: t_ns (ns), ned (m, origin = CM at the first fix), rpy (rad).

    Raises:
        LogError: no position stream, empty or non-finite streams, unsorted stamps, or no
            time-base instant inside every stream's span.
    """
    return fuse_report(log, rig, altitude=altitude, anchor=anchor).trajectory


def fuse_report(
    log: SensorLog,
    rig: SensorRig | None = None,
    *,
    altitude: str = "smoothed",
    anchor: Anchor | None = None,
) -> Fused:
    """:func:`fuse`, returning also the excluded instants, gaps and heading source."""
    rig = rig or SensorRig()
    if altitude not in align.ALTITUDE_MODELS:
        raise LogError(f"altitude model {altitude!r} unknown; use one of gps, smoothed, flat")
    log = with_synthetic_stamps(log)
    if log.gps is not None and len(log.gps):
        return _labelled(_fuse_gps(log, rig, altitude))
    if log.poses is not None and len(log.poses):
        return _labelled(_fuse_poses(log, rig, anchor))
    raise LogError(
        f"{log.source}: no position stream (GPS fixes or planar poses) to fuse; "
        f"streams present: {', '.join(log.streams()) or 'none'}"
    )


def _labelled(fused: Fused) -> Fused:
    """Add the log's own ``metadata["synthetic"]`` labels (e.g. a synthesised CSV log's)."""
    labels = fused.log.metadata.get("synthetic", ())
    if isinstance(labels, str):
        labels = (labels,)
    extra = tuple(str(s) for s in labels if str(s) not in fused.trajectory.synthetic)
    if not extra:
        return fused
    traj = dataclasses.replace(fused.trajectory, synthetic=extra + fused.trajectory.synthetic)
    return dataclasses.replace(fused, trajectory=traj)


def _time_base(log: SensorLog, fallback: I64, fallback_name: str) -> tuple[I64, str]:
    if log.scans is not None and len(log.scans):
        align.check_sorted(f"{log.source}: scans", log.scans.t_ns)
        return log.scans.t_ns, "scans"
    return fallback, fallback_name


def _restrict(t: I64, spans: list[align.SpanReport], source: str) -> I64:
    inside = np.logical_and.reduce([s.inside for s in spans])
    if not inside.any():
        names = ", ".join(s.stream for s in spans)
        raise LogError(f"{source}: no time-base instant lies inside the span of {names}")
    return t[inside]


def _check_finite(source: str, stream: str, **arrays: np.ndarray) -> None:
    for name, a in arrays.items():
        bad = ~np.isfinite(a).reshape(a.shape[0], -1).all(axis=1)
        if bad.any():
            raise LogError(
                f"{source}: {stream}: {int(bad.sum())} non-finite {name} value(s), first at "
                f"sample {int(np.argmax(bad))}"
            )


def _fuse_poses(log: SensorLog, rig: SensorRig, anchor: Anchor | None) -> Fused:
    poses = log.poses
    assert poses is not None
    _check_finite(log.source, "poses", xy=poses.xy, theta=poses.theta)
    align.check_sorted(f"{log.source}: poses", poses.t_ns)
    ned, yaw = planar_to_ned(poses.xy, poses.theta, anchor.heading_deg if anchor else 0.0)
    rpy = np.column_stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw])
    t, base = _time_base(log, poses.t_ns, "poses")
    spans = [align.span_report("poses", poses.t_ns, t)]
    t = _restrict(t, spans, log.source)
    synthetic = [anchor_label(anchor)]
    if log.stamps_synthetic:
        synthetic.append(time_label())
    traj = Trajectory(
        t_ns=t,
        ned=align.interp_linear(poses.t_ns, ned, t),
        rpy=align.slerp_rpy(poses.t_ns, rpy, t),
        origin_lla=anchor.origin_lla if anchor else NO_ORIGIN,
        synthetic=tuple(synthetic),
    )
    gaps = align.find_gaps("poses", poses.t_ns) if not log.stamps_synthetic else ()
    return Fused(traj, base, tuple(spans), gaps, "poses", log)


def body_attitude(att: Attitude, rig: SensorRig) -> F64:
    """Body 3-2-1 angles (N, 3 rad) from INS angles: ``R_G^B = R_INS^B R_Gref^INS R3(c)``.

    ``c`` is the rig's heading correction (``yaw_offset + declination``, rad, clockwise).
    """
    R_ref_ins = dcm_from_euler(att.rpy[:, 0], att.rpy[:, 1], att.rpy[:, 2])
    R_G_B = rig.R_INS_B @ R_ref_ins @ yaw_dcm(rig.heading_correction_rad)
    return euler_from_dcm(R_G_B)


def _attitude_source(
    log: SensorLog, gps: GpsFixes, rig: SensorRig
) -> tuple[I64, F64, str, tuple[str, ...]]:
    if log.attitude is not None and len(log.attitude):
        att = log.attitude
        _check_finite(log.source, "attitude", rpy=att.rpy)
        align.check_sorted(f"{log.source}: attitude", att.t_ns)
        return att.t_ns, body_attitude(att, rig), "ins", ()
    yaw, label = course_heading(log, gps)
    rpy = np.column_stack([np.zeros_like(yaw), np.zeros_like(yaw), yaw])
    return gps.t_ns, rpy, "gps-course", (label,)


def course_heading(log: SensorLog, gps: GpsFixes) -> tuple[F64, str]:
    """Heading (N,) rad at the fixes for a log without INS, and its ``synthetic`` label.

    The receiver's own course over ground (NMEA RMC, ``metadata["course_rad"]`` and
    ``["speed_mps"]``, Doppler-based) is used where given, else the course of the positions
    (:func:`.align.course_over_ground`); both only while faster than
    :data:`.align.MOVING_SPEED_MPS`, the last heading held while stopped.
    """
    course = np.asarray(log.metadata.get("course_rad", ()), dtype=np.float64)
    speed = np.asarray(log.metadata.get("speed_mps", ()), dtype=np.float64)
    if course.shape == speed.shape == gps.t_ns.shape and np.isfinite(course).any():
        with np.errstate(invalid="ignore"):
            moving = np.isfinite(course) & (speed > align.MOVING_SPEED_MPS)
        return align.hold_heading(course, moving), COURSE_LABEL + " (receiver's RMC course)"
    ned = geodetic_to_ned(gps.lat_deg, gps.lon_deg, gps.alt_m, gps.lat_deg[0], gps.lon_deg[0], 0.0)
    return align.course_over_ground(gps.t_ns, ned)[0], COURSE_LABEL + " (from positions)"


def _origin_lla(gps: GpsFixes, alt: F64, R0_B_G: F64, lever_b: F64) -> tuple[float, float, float]:
    """Geodetic position of the CM at the first fix (thesis ch. 3.3.3)."""
    ant = geodetic_to_ecef(gps.lat_deg[0], gps.lon_deg[0], alt[0])
    R_G_E = ecef_to_ned_matrix(gps.lat_deg[0], gps.lon_deg[0]).T
    lla = ecef_to_geodetic(ant - R_G_E @ (R0_B_G @ lever_b))
    return (float(lla[0]), float(lla[1]), float(lla[2]))


def _fuse_gps(log: SensorLog, rig: SensorRig, altitude: str) -> Fused:
    gps = log.gps
    assert gps is not None
    _check_finite(log.source, "gps", lat=gps.lat_deg, lon=gps.lon_deg, alt=gps.alt_m)
    align.check_sorted(f"{log.source}: gps", gps.t_ns)
    alt = align.model_altitude(gps.t_ns, gps.alt_m, altitude)
    att_t, body_rpy, heading, synthetic = _attitude_source(log, gps, rig)
    t, base = _time_base(log, gps.t_ns, "gps")
    spans = [align.span_report("gps", gps.t_ns, t), align.span_report("attitude", att_t, t)]
    t = _restrict(t, spans, log.source)
    # Attitude at the first fix defines the origin; before the INS span, its first sample.
    t0 = np.clip(gps.t_ns[:1], att_t[0], att_t[-1])
    R0_B_G = dcm_from_euler(*align.slerp_rpy(att_t, body_rpy, t0)[0]).T
    lever = rig.antenna_from_cm_body_m
    origin = _origin_lla(gps, alt, R0_B_G, lever)
    ant_ned = geodetic_to_ned(gps.lat_deg, gps.lon_deg, alt, *origin)
    rpy = align.slerp_rpy(att_t, body_rpy, t)
    R_B_G = np.swapaxes(dcm_from_euler(rpy[:, 0], rpy[:, 1], rpy[:, 2]), -1, -2)
    ned = align.interp_linear(gps.t_ns, ant_ned, t) - R_B_G @ lever
    traj = Trajectory(t_ns=t, ned=ned, rpy=rpy, origin_lla=origin, synthetic=synthetic)
    return Fused(traj, base, tuple(spans), align.find_gaps("gps", gps.t_ns), heading, log)


# ----------------------------------------------------------------------------- registration


def valid_returns(scans: LaserScans) -> np.ndarray:
    """(S, B) True where a return is usable: finite, ≥ range_min, < range_max, not flagged."""
    r = scans.ranges
    with np.errstate(invalid="ignore"):
        return scans.valid & np.isfinite(r) & (r >= scans.range_min) & (r < scans.range_max)


def return_counts(scans: LaserScans | None) -> dict[str, int]:
    """Returns by fate: ``kept``, and dropped as ``nan``, ``below_min``, ``at_or_above_max``.

    Also ``flagged`` (invalid by the sensor or reader though in range). Each dropped return
    is counted once, in that order of precedence.
    """
    if scans is None:
        return {"kept": 0, "nan": 0, "below_min": 0, "at_or_above_max": 0, "flagged": 0}
    r = scans.ranges
    finite = np.isfinite(r)
    with np.errstate(invalid="ignore"):
        below = finite & (r < scans.range_min)
        above = finite & ~below & (r >= scans.range_max)
    flagged = finite & ~below & ~above & ~scans.valid
    return {
        "kept": int(np.count_nonzero(valid_returns(scans))),
        "nan": int(np.count_nonzero(~finite)),
        "below_min": int(np.count_nonzero(below)),
        "at_or_above_max": int(np.count_nonzero(above)),
        "flagged": int(np.count_nonzero(flagged)),
    }


def _poses_at(traj: Trajectory, t: I64) -> tuple[F64, F64]:
    """CM NED (S, 3) and body rpy (S, 3) at scan times inside the trajectory's span."""
    if traj.t_ns.shape == t.shape and np.array_equal(traj.t_ns, t):
        return traj.ned, traj.rpy
    return align.interp_linear(traj.t_ns, traj.ned, t), align.slerp_rpy(traj.t_ns, traj.rpy, t)


def readings_of(log: SensorLog) -> dict[str, Any]:
    """What became of the log's readings: the reader's account, else one from the scans."""
    given = log.metadata.get("readings")
    if isinstance(given, dict):
        return given
    if log.scans is None:
        return {}
    counts = return_counts(log.scans)
    rmax = float(log.scans.range_max)
    lines = []
    if counts["at_or_above_max"]:
        lines.append(f"{counts['at_or_above_max']:,} readings at or above {rmax:g} m: no return")
    if counts["nan"]:
        lines.append(f"{counts['nan']:,} readings NaN or infinite: no return")
    return {
        "no_return_threshold_m": rmax,
        "no_return_source": "range_max",
        "counts": counts,
        "lines": lines,
    }


def _empty_cloud(
    traj: Trajectory, source: str, n_beams: int, angles: F64, readings: dict[str, Any]
) -> PointCloud:
    return PointCloud(
        points=np.zeros((0, 3)),
        scan_index=np.zeros(0, np.int64),
        t_ns=np.zeros(0, np.int64),
        scan_t_ns=np.zeros(0, np.int64),
        scan_origin=np.zeros((0, 3)),
        scan_rpy=np.zeros((0, 3)),
        no_return=np.zeros((0, n_beams), bool),
        beam_angles=angles,
        trajectory=traj,
        source=source,
        synthetic=traj.synthetic,
        readings=readings,
    )


def register(
    log: SensorLog,
    trajectory: Trajectory,
    rig: SensorRig | None = None,
    *,
    progress: Callable[[int], None] | None = None,
    chunk_scans: int = CHUNK_SCANS,
) -> PointCloud:
    """Register the log's LIDAR returns in NED along ``trajectory`` (thesis ch. 3.5).

    Args:
        log: the log whose ``scans`` are registered (stamps synthesised as in :func:`fuse`).
        trajectory: the CM trajectory from :func:`fuse` (NED m, rpy rad).
        rig: the rig used for :func:`fuse`; the thesis rig by default.
        progress: called with the number of scans done after each block.
        chunk_scans: scans per vectorised block (memory ~ 40 bytes × chunk × beams).

    Returns:
        The cloud (schema v1): one point per valid return of the scans inside the
        trajectory's span; scans outside it are left out (not extrapolated). A log without
        LIDAR gives N = S = 0 and the trajectory.
    """
    if chunk_scans < 1:
        raise LogError(f"chunk_scans must be at least 1, got {chunk_scans}")
    rig = rig or SensorRig()
    log = with_synthetic_stamps(log)
    scans = log.scans
    if scans is None or len(scans) == 0:
        return _empty_cloud(trajectory, log.source, 0, np.zeros(0), readings_of(log))
    if len(trajectory) == 0:
        raise LogError(f"{log.source}: empty trajectory, nothing to register the scans on")
    span = align.span_report("trajectory", trajectory.t_ns, scans.t_ns)
    keep = np.flatnonzero(span.inside)
    if keep.size == 0:
        return _empty_cloud(
            trajectory, log.source, scans.ranges.shape[1], scans.beam_angles, readings_of(log)
        )
    t = scans.t_ns[keep]
    cm, rpy = _poses_at(trajectory, t)
    valid = valid_returns(scans)[keep]
    parts = []
    for i in range(0, keep.size, chunk_scans):
        j = slice(i, i + chunk_scans)
        ranges = scans.ranges[keep[j]]
        parts.append(_register_block(ranges, valid[j], cm[j], rpy[j], scans.beam_angles, rig, i))
        if progress is not None:
            progress(min(i + chunk_scans, keep.size))
    scan_index = np.concatenate([p[1] for p in parts])
    return PointCloud(
        points=np.concatenate([p[0] for p in parts]),
        scan_index=scan_index,
        t_ns=t[scan_index],
        scan_t_ns=t,
        scan_origin=np.concatenate([p[2] for p in parts]),
        scan_rpy=np.concatenate([p[3] for p in parts]),
        no_return=~valid,
        beam_angles=scans.beam_angles.copy(),
        trajectory=trajectory,
        source=log.source,
        synthetic=trajectory.synthetic,
        readings=readings_of(log),
    )


def _register_block(
    ranges: F64, valid: np.ndarray, cm: F64, rpy: F64, angles: F64, rig: SensorRig, first: int
) -> tuple[F64, I64, F64, F64]:
    """Points (N, 3), scan index (N,), LIDAR origins (S, 3) and rpy (S, 3) of one block.

    Dense over (S, B) per NED component, then masked: ``r_P^G = o + d cos ψ · R_L^G e1 +
    d sin ψ · R_L^G e2`` with ``o`` the LIDAR origin and ``ψ = −angle``.
    """
    R_B_G = np.swapaxes(dcm_from_euler(rpy[:, 0], rpy[:, 1], rpy[:, 2]), -1, -2)
    origin = cm + R_B_G @ rig.lidar_from_cm_body_m  # r_CM + R_B^G (r_S^B + R_S^B r_L^S)
    R_L_G = R_B_G @ rig.R_L_B  # R_B^G R_S^B R_L^S
    psi = -angles  # thesis ψaz, positive to the right
    dx = ranges * np.cos(psi)  # r_P^L = (d cos ψ, d sin ψ, 0)
    dy = ranges * np.sin(psi)
    pts = np.empty((int(np.count_nonzero(valid)), 3))
    for k in range(3):
        comp = origin[:, k, None] + dx * R_L_G[:, k, 0, None] + dy * R_L_G[:, k, 1, None]
        pts[:, k] = comp[valid]
    s_idx = np.nonzero(valid)[0].astype(np.int64) + first
    lidar_rpy = euler_from_dcm(np.swapaxes(R_L_G, -1, -2))
    return pts, s_idx, origin, lidar_rpy
