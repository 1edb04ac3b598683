"""The observation contract of ``Corobot-RHC-v0``, shared by the env and the hardware adapter.

One space and one pure builder, so a policy cannot tell the simulator from the robot: the env
(:mod:`corobot_env.envs.corobot_rhc`) and :class:`corobot_env.hardware.adapter.CorobotHardware`
both call :func:`observation_space` and :func:`build_observation`.

>>> from corobot_env.envs.kinematics import DiffDriveParams
>>> from corobot_env.envs.lidar import LidarParams
>>> space = observation_space(DiffDriveParams(), LidarParams())
>>> bounds = observation_bounds(space)
>>> scan = np.full(1081, 30.0, np.float32)
>>> obs = build_observation([0.0, 0.0, 0.0, 0.1, 0.0], [0.0, 2.0], scan, scan * 0, bounds)
>>> [round(float(x), 4) for x in obs["goal"]]   # 2 m away, 90° to the right
[2.0, 1.5708]
>>> space.contains(obs)
True
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from corobot_env.envs.kinematics import DiffDriveParams
from corobot_env.envs.lidar import LidarParams

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]

POSE_BOUND_M = 5000.0  # every world shares one observation space: ±5 km around the origin
GOAL_RANGE_BOUND_M = 15000.0  # m
_SMALL_KEYS = ("goal", "pose", "velocity")


def _box(lo: list[float], hi: list[float]) -> spaces.Box:
    return spaces.Box(np.array(lo, np.float32), np.array(hi, np.float32), dtype=np.float32)


def observation_space(drive: DiffDriveParams, lidar: LidarParams) -> spaces.Dict:
    """The ``Dict`` of bounded float32 boxes: scan (m), scan_valid, pose, velocity, goal.

    ``pose`` is fused N, E (m, ±5 km) and yaw (rad); ``velocity`` fused v (m/s) and ω (rad/s,
    clockwise positive), bounded by twice the drive's limits; ``goal`` range (m) and bearing
    (rad, body frame, positive to the right).
    """
    vmax, wmax = 2.0 * drive.max_speed_mps, 2.0 * drive.max_yaw_rate_rps
    return spaces.Dict(
        {
            "scan": spaces.Box(0.0, lidar.range_max_m, shape=(lidar.n_beams,), dtype=np.float32),
            "scan_valid": spaces.Box(0.0, 1.0, shape=(lidar.n_beams,), dtype=np.float32),
            "pose": _box(
                [-POSE_BOUND_M, -POSE_BOUND_M, -math.pi], [POSE_BOUND_M, POSE_BOUND_M, math.pi]
            ),
            "velocity": _box([-vmax, -wmax], [vmax, wmax]),
            "goal": _box([0.0, -math.pi], [GOAL_RANGE_BOUND_M, math.pi]),
        }
    )


def observation_bounds(space: spaces.Dict) -> tuple[F64, F64]:
    """Low and high of ``[goal, pose, velocity]`` as one (7,) float64 vector each."""
    small = [space.spaces[k] for k in _SMALL_KEYS]
    low = np.concatenate([b.low for b in small]).astype(np.float64)  # type: ignore[attr-defined]
    high = np.concatenate([b.high for b in small]).astype(np.float64)  # type: ignore[attr-defined]
    return low, high


def build_observation(
    state: npt.ArrayLike,
    goal_ne: npt.ArrayLike,
    scan: npt.ArrayLike,
    scan_valid: npt.ArrayLike,
    bounds: tuple[F64, F64],
) -> dict[str, F32]:
    """The observation from a fused state, the goal and a scan (inputs are not modified).

    Args:
        state: EKF state ``[N, E, yaw, v, ω, …]`` (NED m, rad, m/s, rad/s clockwise).
        goal_ne: goal ``[N, E]``, m.
        scan: (B,) ranges, m (no return = range_max).
        scan_valid: (B,) 1 where the beam returned, else 0.
        bounds: :func:`observation_bounds` of the space.

    Returns:
        float32 arrays; NaN/inf read 0 and every value is clipped into the space. The batch of
        one of :func:`build_observations` (the same arithmetic).
    """
    batch = build_observations(
        np.asarray(state, dtype=np.float64)[None, :],
        np.asarray(goal_ne, dtype=np.float64)[None, :],
        np.asarray(scan)[None, :],
        np.asarray(scan_valid)[None, :],
        bounds,
    )
    return {k: v[0] for k, v in batch.items()}


def build_observations(
    states: npt.ArrayLike,
    goals_ne: npt.ArrayLike,
    scans: npt.ArrayLike,
    scan_valid: npt.ArrayLike,
    bounds: tuple[F64, F64],
) -> dict[str, F32]:
    """:func:`build_observation` for N robots: (N, ≥5) states, (N, 2) goals, (N, B) scans.

    Returns (N, …) float32 arrays (new ones; the inputs are not modified). Each robot's row is
    computed with scalar arithmetic of its own inputs only, so it does not depend on N.
    """
    p = np.ascontiguousarray(states, dtype=np.float64)
    g = np.ascontiguousarray(goals_ne, dtype=np.float64)
    lo, hi = bounds
    small = np.empty((p.shape[0], 7), dtype=np.float32)
    _small_kernel(p, g, lo, hi, small)
    return {
        "goal": small[:, 0:2].copy(),
        "pose": small[:, 2:5].copy(),
        "scan": np.array(scans, dtype=np.float32),
        "scan_valid": np.array(scan_valid, dtype=np.float32),
        "velocity": small[:, 5:7].copy(),
    }


def _small_kernel(p: F64, g: F64, lo: F64, hi: F64, out: F32) -> None:
    """Goal range and bearing, pose, velocity of each robot, cleaned and clipped, into ``out``."""
    two_pi = 2.0 * math.pi
    v = np.empty(7)
    for k in range(p.shape[0]):
        dn, de = g[k, 0] - p[k, 0], g[k, 1] - p[k, 1]
        v[0] = math.hypot(dn, de)
        v[1] = (math.atan2(de, dn) - p[k, 2] + math.pi) % two_pi - math.pi
        v[2], v[3] = p[k, 0], p[k, 1]
        v[4] = (p[k, 2] + math.pi) % two_pi - math.pi
        v[5], v[6] = p[k, 3], p[k, 4]
        for m in range(7):
            x = v[m] if math.isfinite(v[m]) else 0.0  # never hand out NaN/inf
            out[k, m] = min(max(x, lo[m]), hi[m])


try:  # numba is optional: the kernel runs as plain Python without it
    from numba import njit

    _small_kernel = njit(cache=True, error_model="numpy")(_small_kernel)
except ImportError:  # pragma: no cover - exercised only where numba is absent
    pass
