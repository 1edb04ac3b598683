"""Simulated Corobot sensors: wheel encoders, the 3DM-GX3-45 INS and the BU-353 GPS.

Each sensor is a frozen parameter dataclass plus a small simulator that holds only the state the
physics needs (tick remainders, the INS yaw bias, the GPS error process). Every random draw comes
from the ``numpy.random.Generator`` passed to the call (the env's ``np_random``), and each call
draws a fixed number of variates, so a seeded run replays exactly. Times are int64 ns.

Frames: positions are local NED ``[N, E]`` m of the CM (the GPS antenna lever arm is not modelled),
angles rad, yaw clockwise from North and wrapped to [-π, π).

:func:`estimator_params_for` maps these noise models onto the EKF's
:class:`~corobot_env.fusion.estimator.EstimatorParams`, so the simulated fused state and the
filter agree about the noise (the env owns that choice; on the robot the same mapping applies to
calibrated parameters).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import numpy.typing as npt

from corobot_env.core.records import require_numbers
from corobot_env.core.timebase import NS_PER_S
from corobot_env.envs.kinematics import DiffDriveParams, ModelError
from corobot_env.fusion.estimator import EstimatorParams
from corobot_env.fusion.noise import GpsNoise, InsNoise, gauss_markov_step, ins_attitude, ins_yaw

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

__all__ = [
    "EncoderParams",
    "GpsFix",
    "GpsParams",
    "GpsSim",
    "InsParams",
    "InsSample",
    "InsSim",
    "WheelEncoderSim",
    "due_times",
    "encoder_advance",
    "encoder_wheel_speeds",
    "estimator_params_for",
    "gps_advance",
    "ins_yaw_sample",
]


def _need(ok: bool, message: str) -> None:
    if not ok:
        raise ModelError(message)


def due_times(t_prev_ns: int, t_now_ns: int, rate_hz: float) -> IntArray:
    """Sample times ``k / rate_hz`` (int64 ns) in the half-open interval ``(t_prev, t_now]``.

    A sensor running at ``rate_hz`` produces its samples on this fixed grid, whatever the
    control period, so its rate is exact over any number of steps.
    """
    if t_now_ns < t_prev_ns:
        raise ModelError(f"due_times: t_now_ns {t_now_ns} is before t_prev_ns {t_prev_ns}")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ModelError(f"due_times: rate_hz must be > 0, got {rate_hz!r}")
    period = NS_PER_S / rate_hz
    k0 = math.floor(t_prev_ns / period) + 1
    k1 = math.floor(t_now_ns / period)
    return np.rint(np.arange(k0, k1 + 1) * period).astype(np.int64)


# -- wheel encoders --------------------------------------------------------------------------
@dataclass(frozen=True)
class EncoderParams:
    """Wheel encoders of one Corobot (counts per metre of wheel travel) and wheel slip.

    ``ticks_per_m`` 9,400: CoroWare's odometry default (``corobot_state_tf``; the launch files
    use 9,405). Real robots calibrate to 9,400–9,750; give each wheel its own value for a
    per-robot calibration. Slip: the wheel surface travels ``(1 + slip_bias)`` times the ground
    distance plus a white error of variance ``slip_var_per_m`` per metre (both assumptions).

    Attributes:
        ticks_per_m_left: counts per metre of left-wheel travel.
        ticks_per_m_right: counts per metre of right-wheel travel.
        slip_var_per_m: variance of wheel travel per metre of ground travel, m²/m.
        slip_bias: mean relative extra wheel travel (0.01 = wheels turn 1 % more than the ground).
    """

    ticks_per_m_left: float = 9400.0
    ticks_per_m_right: float = 9400.0
    slip_var_per_m: float = 0.03**2
    slip_bias: float = 0.0

    def __post_init__(self) -> None:
        require_numbers(
            self,
            ModelError,
            positive=("ticks_per_m_left", "ticks_per_m_right"),
            non_negative=("slip_var_per_m",),
        )
        _need(
            math.isfinite(self.slip_bias) and abs(self.slip_bias) < 0.5,
            f"EncoderParams.slip_bias must be in (-0.5, 0.5), got {self.slip_bias!r}",
        )


class WheelEncoderSim:
    """Cumulative encoder counts of both wheels, like the Phidget encoder positions.

    Args:
        params: the encoders and slip.
    """

    def __init__(self, params: EncoderParams) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Counts back to zero (no random draws)."""
        self._travel_m = np.zeros(2)  # wheel-surface travel since reset, m
        self.counts = np.zeros(2, dtype=np.int64)

    def step(self, v_left: float, v_right: float, dt: float, rng: np.random.Generator) -> IntArray:
        """Advance by ``dt`` s at ground wheel speeds ``v_left``, ``v_right`` (m/s).

        Returns a copy of the cumulative counts ``[left, right]`` (int64). Draws 2 normals.
        """
        if not (math.isfinite(v_left) and math.isfinite(v_right) and math.isfinite(dt) and dt >= 0):
            raise ModelError(
                "WheelEncoderSim.step needs finite speeds and dt ≥ 0, "
                f"got {v_left!r}, {v_right!r}, {dt!r}"
            )
        p = self.params
        z = rng.standard_normal(2)
        encoder_advance(
            self._travel_m,
            self.counts,
            v_left,
            v_right,
            dt,
            z[0],
            z[1],
            p.slip_var_per_m,
            p.slip_bias,
            p.ticks_per_m_left,
            p.ticks_per_m_right,
        )
        return self.counts.copy()


def encoder_wheel_speeds(
    delta_counts: npt.ArrayLike, dt: float, ticks_per_m: tuple[float, float]
) -> FloatArray:
    """Count increments over ``dt`` s → mean wheel speeds ``[V_l, V_r]`` (m/s), for the EKF.

    ``ticks_per_m`` is the calibration the estimator believes in (it may differ from the truth).
    """
    if not (math.isfinite(dt) and dt > 0):
        raise ModelError(f"encoder_wheel_speeds: dt must be > 0 s, got {dt!r}")
    d = np.asarray(delta_counts, dtype=np.float64)
    return np.asarray(d / np.asarray(ticks_per_m, dtype=np.float64) / dt, dtype=np.float64)


# -- INS -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class InsParams(InsNoise):
    """MicroStrain 3DM-GX3-45 attitude output (assumed noise levels; see docs/env-models.md).

    The white errors are fusion's :class:`~corobot_env.fusion.noise.InsNoise` (the model the
    synthetic INS of planar logs uses too); this adds the rate and the walking yaw bias.

    Attributes:
        roll_pitch_sigma_rad: white σ of roll and pitch, rad (from ``InsNoise``).
        yaw_sigma_rad: white σ of yaw, rad (from ``InsNoise``).
        rate_hz: output rate, Hz (the thesis logged ~50 Hz).
        yaw_bias0_sigma_rad: σ of the yaw bias drawn at reset, rad (magnetic/alignment error).
        yaw_bias_walk_rad_per_sqrt_s: random walk of the yaw bias, rad/√s.
    """

    error: ClassVar[type[Exception]] = ModelError

    rate_hz: float = 50.0
    yaw_bias0_sigma_rad: float = math.radians(1.0)
    yaw_bias_walk_rad_per_sqrt_s: float = math.radians(0.02)

    def __post_init__(self) -> None:
        super().__post_init__()
        require_numbers(
            self,
            ModelError,
            positive=("rate_hz",),
            non_negative=("yaw_bias0_sigma_rad", "yaw_bias_walk_rad_per_sqrt_s"),
        )


@dataclass(frozen=True)
class InsSample:
    """One INS attitude sample: ``t_ns`` (int64 ns) and roll, pitch, yaw (rad, NED 3-2-1)."""

    t_ns: int
    roll: float
    pitch: float
    yaw: float


class InsSim:
    """INS attitude with white noise and a random-walk yaw bias.

    Args:
        params: the noise model.
    """

    def __init__(self, params: InsParams) -> None:
        self.params = params
        self.yaw_bias = 0.0
        self._t_ns: int | None = None

    def reset(self, rng: np.random.Generator) -> None:
        """Draw a new yaw bias (1 normal) and forget the last sample time."""
        self.yaw_bias = float(rng.standard_normal()) * self.params.yaw_bias0_sigma_rad
        self._t_ns = None

    def sample(
        self, t_ns: int, roll: float, pitch: float, yaw: float, rng: np.random.Generator
    ) -> InsSample:
        """Measure the true attitude (rad) at ``t_ns``; the bias walks since the last sample.

        Draws 4 normals (bias step, roll, pitch, yaw).
        """
        if not (math.isfinite(roll) and math.isfinite(pitch) and math.isfinite(yaw)):
            raise ModelError(f"InsSim.sample: attitude must be finite, got {roll, pitch, yaw!r}")
        z = self._draw(t_ns, rng).tolist()
        p = self.params
        rpy = ins_attitude(
            roll,
            pitch,
            yaw,
            (z[1], z[2], z[3]),
            p.roll_pitch_sigma_rad,
            p.yaw_sigma_rad,
            self.yaw_bias,
        )
        return InsSample(int(t_ns), *rpy)

    def sample_yaw(self, t_ns: int, yaw: float, rng: np.random.Generator) -> float:
        """Only the yaw (rad) of :meth:`sample` (same draws, same result): the env's hot path.

        The true yaw must be finite (the env's own state; not re-checked here).
        """
        if self._t_ns is not None and t_ns < self._t_ns:
            raise ModelError(f"InsSim.sample: time went back to {t_ns} ns from {self._t_ns} ns")
        z = rng.standard_normal(4)
        p = self.params
        prev = -1 if self._t_ns is None else self._t_ns
        meas, self.yaw_bias = ins_yaw_sample(
            self.yaw_bias,
            prev,
            int(t_ns),
            yaw,
            float(z[0]),
            float(z[3]),
            p.yaw_bias_walk_rad_per_sqrt_s,
            p.yaw_sigma_rad,
        )
        self._t_ns = int(t_ns)
        return float(meas)

    def _draw(self, t_ns: int, rng: np.random.Generator) -> FloatArray:
        """The 4 normals of one sample; walks the bias to ``t_ns`` (time must not go back)."""
        if self._t_ns is not None and t_ns < self._t_ns:
            raise ModelError(f"InsSim.sample: time went back to {t_ns} ns from {self._t_ns} ns")
        z = rng.standard_normal(4)
        dt = 0.0 if self._t_ns is None else (t_ns - self._t_ns) / NS_PER_S
        self.yaw_bias += float(z[0]) * self.params.yaw_bias_walk_rad_per_sqrt_s * math.sqrt(dt)
        self._t_ns = int(t_ns)
        return z


# -- GPS -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GpsParams(GpsNoise):
    """GlobalSat BU-353 position fixes in local NED.

    The error per axis is fusion's :class:`~corobot_env.fusion.noise.GpsNoise` (the model the
    synthetic GPS of planar logs uses too): a first-order Gauss–Markov process (stationary σ
    ``markov_sigma_m``, correlation time ``markov_tau_s``) plus white noise ``white_sigma_m``,
    the slowly wandering error of a consumer receiver. This adds the rate, dropouts and a
    switch: ``enabled=False`` models an indoor world, no fixes at all.

    Attributes:
        markov_sigma_m: stationary σ of the correlated error, m, per axis (from ``GpsNoise``).
        markov_tau_s: its correlation time, s (from ``GpsNoise``).
        white_sigma_m: white σ per fix and axis, m (from ``GpsNoise``).
        enabled: whether the receiver produces fixes.
        rate_hz: fix rate, Hz (the BU-353 gives 1 Hz).
        dropout_prob: probability that a due fix is missing.
    """

    error: ClassVar[type[Exception]] = ModelError

    enabled: bool = True
    rate_hz: float = 1.0
    dropout_prob: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        require_numbers(self, ModelError, positive=("rate_hz",))
        _need(
            0.0 <= self.dropout_prob <= 1.0,
            f"GpsParams.dropout_prob must be in [0, 1], got {self.dropout_prob!r}",
        )


@dataclass(frozen=True)
class GpsFix:
    """One fix: ``t_ns`` (int64 ns), ``ne`` (2,) local NED m, ``sigma_m`` its white σ per axis."""

    t_ns: int
    ne: FloatArray
    sigma_m: float


class GpsSim:
    """GPS fixes with a Gauss–Markov + white error, optional dropouts, switchable off.

    Args:
        params: the error model.
    """

    def __init__(self, params: GpsParams) -> None:
        self.params = params
        self.error_ne = np.zeros(2)
        self._t_ns: int | None = None

    def reset(self, rng: np.random.Generator) -> None:
        """Draw the correlated error from its stationary law (2 normals; none when disabled)."""
        self._t_ns = None
        self.error_ne = np.zeros(2)
        if self.params.enabled:
            self.error_ne = rng.standard_normal(2) * self.params.markov_sigma_m

    def sample(self, t_ns: int, true_ne: npt.ArrayLike, rng: np.random.Generator) -> GpsFix | None:
        """The fix due at ``t_ns`` for the true CM position ``true_ne`` (NED m), or ``None``.

        ``None`` when disabled (no draws) or dropped out. When enabled, draws 5 variates per call
        (2 process, 2 white, 1 dropout), so dropouts do not shift later draws.
        """
        if not self.params.enabled:
            return None
        ne = np.asarray(true_ne, dtype=np.float64)
        if ne.shape != (2,) or not np.isfinite(ne).all():
            raise ModelError(f"GpsSim.sample: true_ne must be 2 finite numbers, got {true_ne!r}")
        if self._t_ns is not None and t_ns < self._t_ns:
            raise ModelError(f"GpsSim.sample: time went back to {t_ns} ns from {self._t_ns} ns")
        p = self.params
        z = rng.standard_normal(4).tolist()
        u = rng.random()
        prev = -1 if self._t_ns is None else self._t_ns
        ok, fn, fe = gps_advance(
            self.error_ne,
            prev,
            int(t_ns),
            z[0],
            z[1],
            z[2],
            z[3],
            u,
            p.markov_sigma_m,
            p.markov_tau_s,
            p.white_sigma_m,
            p.dropout_prob,
            float(ne[0]),
            float(ne[1]),
        )
        self._t_ns = int(t_ns)
        if not ok:
            return None
        return GpsFix(int(t_ns), np.array([fn, fe]), p.white_sigma_m)


def estimator_params_for(
    drive: DiffDriveParams,
    encoders: EncoderParams,
    ins: InsParams,
    gps: GpsParams,
    **overrides: object,
) -> EstimatorParams:
    """The EKF noise model that matches these simulated sensors (keyword ``overrides`` win).

    The simulator has no motion noise besides slip, so ``pose_walk`` is zero; the encoder speed
    floor is the σ of tick quantisation over a 0.1 s control period (one tick / √6).
    """
    ticks = min(encoders.ticks_per_m_left, encoders.ticks_per_m_right)
    kwargs: dict[str, object] = {
        "track_m": drive.effective_track_m,
        "wheel_var_per_m": encoders.slip_var_per_m,
        "wheel_speed_floor_mps": 1.0 / ticks / 0.1 / math.sqrt(6.0),
        "pose_walk": (0.0, 0.0, 0.0),
        "ins_bias0_sigma_rad": ins.yaw_bias0_sigma_rad,
        "ins_bias_walk_rad_per_sqrt_s": ins.yaw_bias_walk_rad_per_sqrt_s,
        "gps_markov_sigma_m": gps.markov_sigma_m,
        "gps_markov_tau_s": gps.markov_tau_s,
    }
    kwargs.update(overrides)
    return EstimatorParams(**kwargs)  # type: ignore[arg-type]


# -- the sensors' arithmetic, shared by the simulators above and the batched env ---------------
# Scalar functions of the state and the draws (compiled by numba when it is installed), so
# :class:`~corobot_env.envs.batch.RobotBatch`'s kernel and the classes compute the same numbers
# from the same draws. Times are int64 ns; ``-1`` stands for "no previous sample". The error
# models themselves are fusion/noise.py's (the one implementation), compiled here for the kernels.
_gm_step = gauss_markov_step
_ins_yaw = ins_yaw


def encoder_advance(
    travel: FloatArray,
    counts: IntArray,
    v_left: float,
    v_right: float,
    dt: float,
    z_left: float,
    z_right: float,
    slip_var: float,
    slip_bias: float,
    ticks_left: float,
    ticks_right: float,
) -> None:
    """Advance the wheel-surface travel (2,) m and the counts (2,) int64 in place by ``dt`` s.

    ``z_left``, ``z_right`` are the two standard normals of the slip noise.
    """
    gl, gr = v_left * dt, v_right * dt
    travel[0] += gl * (1.0 + slip_bias) + z_left * math.sqrt(slip_var * abs(gl))
    travel[1] += gr * (1.0 + slip_bias) + z_right * math.sqrt(slip_var * abs(gr))
    counts[0] = math.floor(travel[0] * ticks_left)
    counts[1] = math.floor(travel[1] * ticks_right)


def ins_yaw_sample(
    bias: float,
    t_prev_ns: int,
    t_ns: int,
    yaw: float,
    z_walk: float,
    z_yaw: float,
    walk: float,
    sigma: float,
) -> tuple[float, float]:
    """(measured yaw rad wrapped to [-π, π), new bias rad) of an INS sample at ``t_ns``.

    The bias walks by ``z_walk·walk·√dt`` since ``t_prev_ns`` (none when −1); the reading is
    :func:`corobot_env.fusion.noise.ins_yaw` of the true ``yaw``, ``z_yaw``, ``sigma`` and the
    walked bias.
    """
    dt = 0.0 if t_prev_ns < 0 else (t_ns - t_prev_ns) / NS_PER_S
    bias = bias + z_walk * walk * math.sqrt(dt)
    return _ins_yaw(yaw, z_yaw, sigma, bias), bias


def gps_advance(
    error: FloatArray,
    t_prev_ns: int,
    t_ns: int,
    z0: float,
    z1: float,
    z2: float,
    z3: float,
    u: float,
    markov_sigma: float,
    tau: float,
    white: float,
    dropout: float,
    true_n: float,
    true_e: float,
) -> tuple[bool, float, float]:
    """A GPS fix at ``t_ns``: ``(present, N, E)`` m; the error (2,) m advances in place.

    The Gauss–Markov error steps from ``t_prev_ns`` (not when −1) with ``z0, z1``
    (:func:`corobot_env.fusion.noise.gauss_markov_step`); the fix adds white noise
    ``z2, z3``·``white``; it is missing when the uniform ``u`` < ``dropout``.
    """
    if t_prev_ns >= 0:
        dt = (t_ns - t_prev_ns) / NS_PER_S
        error[0] = _gm_step(error[0], dt, markov_sigma, tau, z0)
        error[1] = _gm_step(error[1], dt, markov_sigma, tau, z1)
    if u < dropout:
        return False, math.nan, math.nan
    return True, true_n + error[0] + z2 * white, true_e + error[1] + z3 * white


try:  # numba is optional: the functions run as plain Python without it
    from numba import njit

    _jit = njit(cache=True, error_model="numpy")
    _gm_step = _jit(gauss_markov_step)  # type: ignore[assignment]  # generic X: numba specialises
    _ins_yaw = _jit(ins_yaw)  # type: ignore[assignment]
    encoder_advance = _jit(encoder_advance)
    ins_yaw_sample = _jit(ins_yaw_sample)
    gps_advance = _jit(gps_advance)
except ImportError:  # pragma: no cover - exercised only where numba is absent
    pass
