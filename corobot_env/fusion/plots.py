"""Figures of a fused log: the thesis's top view (Fig. 6.1.5) and NED states (Figs. 6.1.7–8).

matplotlib is imported lazily (the ``viz`` extra); without it :class:`LogError` says what to
install. Axes: East to the right and North up in the top view (a map seen from above), NED
position in metres and roll, pitch, yaw in degrees against time in seconds from the first
trajectory sample.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.core.figures import new_figure
from corobot_env.core.timebase import ns_to_seconds
from corobot_env.fusion.cloud import PointCloud
from corobot_env.fusion.errors import LogError

#: At most this many points are drawn in the top view (a seeded random subset).
MAX_PLOT_POINTS = 300_000


def plot_fusion(cloud: PointCloud, path: str | os.PathLike[str], *, title: str = "") -> Path:
    """Write a PNG: top view of cloud and trajectory, NED position and attitude over time.

    Args:
        cloud: the registered cloud (its trajectory is drawn even when it has no points).
        path: the PNG to write.
        title: figure title (default: the cloud's source).

    Returns:
        The path written.
    """
    traj = cloud.trajectory
    fig = new_figure(LogError, "plots", figsize=(14, 8), constrained_layout=True)
    grid = fig.add_gridspec(3, 2, width_ratios=[1.3, 1.0])
    top = fig.add_subplot(grid[:, 0])
    _top_view(top, cloud)
    t = ns_to_seconds(traj.t_ns - traj.t_ns[0]) if len(traj) else np.zeros(0)
    pos = fig.add_subplot(grid[0, 1])
    for k, name in enumerate(("North", "East", "Down")):
        pos.plot(t, traj.ned[:, k], label=name, lw=1)
    pos.set_ylabel("position (m)")
    pos.legend(loc="best", fontsize=8)
    att = fig.add_subplot(grid[1, 1], sharex=pos)
    for k, name in enumerate(("roll", "pitch")):
        att.plot(t, np.degrees(traj.rpy[:, k]), label=name, lw=1)
    att.set_ylabel("roll, pitch (deg)")
    att.legend(loc="best", fontsize=8)
    yaw = fig.add_subplot(grid[2, 1], sharex=pos)
    yaw.plot(t, np.degrees(traj.rpy[:, 2]), ".", ms=1.5, color="tab:green")
    yaw.set_ylabel("yaw (deg, CW from N)")
    yaw.set_xlabel("time (s)" + (" [synthetic]" if _synthetic_time(cloud) else ""))
    for ax in (pos, att, yaw):
        ax.grid(True, lw=0.3)
    fig.suptitle(title or Path(cloud.source).name or "fused log")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        fig.savefig(out, dpi=110)
    except OSError as exc:
        raise LogError(f"{out}: cannot write the plot ({exc})") from exc
    return out


def _synthetic_time(cloud: PointCloud) -> bool:
    return any(s.startswith("time") for s in cloud.synthetic)


def _top_view(ax: Any, cloud: PointCloud) -> None:
    traj = cloud.trajectory
    pts = cloud.points
    if pts.shape[0] > MAX_PLOT_POINTS:
        idx = np.random.default_rng(0).choice(pts.shape[0], MAX_PLOT_POINTS, replace=False)
        pts = pts[idx]
    if pts.shape[0]:
        ax.scatter(
            pts[:, 1],
            pts[:, 0],
            s=0.05,
            c="0.25",
            marker=".",
            linewidths=0,
        )
        ax.plot([], [], ".", color="0.25", label=f"{cloud.n_points:,} returns")
    ax.plot(traj.ned[:, 1], traj.ned[:, 0], "-", color="tab:red", lw=1, label="trajectory")
    if len(traj):
        ax.plot(traj.ned[0, 1], traj.ned[0, 0], "o", color="tab:red", ms=5, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("East (m)")
    ax.set_ylabel("North (m)")
    ax.set_title("top view (NED)")
    ax.grid(True, lw=0.3)
    ax.legend(loc="best", fontsize=8)
