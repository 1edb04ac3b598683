"""The GPS and INS error models every stage shares.

GPS: a consumer receiver's position error wanders slowly: per axis it is a first-order
Gauss–Markov process of stationary σ and correlation time τ (plus white noise per fix, added
by the caller). The env's simulated BU-353 (:class:`~corobot_env.envs.sensors.GpsSim`) and
the synthetic GPS of planar logs (:mod:`.synth`) draw from this one model, and the EKF's
GPS-bias state (:mod:`.estimator`) propagates it with the same φ; only their σ and τ differ
(each says why).

INS: the attitude output is the true roll, pitch and yaw plus white noise per axis (and, in
the env's simulator, a slowly walking yaw bias), yaw wrapped into [−π, π):
:func:`ins_attitude` and its yaw part :func:`ins_yaw`. The env's simulated 3DM-GX3-45
(:class:`~corobot_env.envs.sensors.InsSim`) and the synthetic INS of planar logs
(:mod:`.synth`) both measure through them. Both take the standard normal draws as an
argument, so each caller keeps its own draw order; they work on Python floats (the env's hot
path) and on arrays alike.

Their parameters are one pair of classes, :class:`GpsNoise` and :class:`InsNoise`: the env's
sensor parameters (:class:`~corobot_env.envs.sensors.GpsParams`, ``InsParams``) extend them
with rates, dropouts and the INS bias, and :class:`~.synth.SynthNoise` holds one of each.

>>> import numpy as np
>>> float(gauss_markov_step(1.0, 0.0, 2.0, 60.0, 0.5))  # no time passed: unchanged
1.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, TypeVar

import numpy as np
import numpy.typing as npt

from corobot_env.core.records import require_numbers
from corobot_env.core.timebase import NS_PER_S
from corobot_env.fusion.errors import LogError

X = TypeVar("X", float, npt.NDArray[np.float64])

__all__ = ["GpsNoise", "InsNoise", "gauss_markov", "gauss_markov_step", "ins_attitude", "ins_yaw"]


@dataclass(frozen=True)
class GpsNoise:
    """Horizontal error of a consumer GPS fix, per axis (N and E): Gauss–Markov + white.

    The defaults are the env's GlobalSat BU-353 (docs/env-models.md says why).

    Attributes:
        markov_sigma_m: stationary σ of the correlated (Gauss–Markov) error, m, per axis.
        markov_tau_s: its correlation time, s.
        white_sigma_m: white σ per fix and axis, m.
    """

    #: The error type a bad value raises (each package's subclass names its own).
    error: ClassVar[type[Exception]] = LogError

    markov_sigma_m: float = 2.0
    markov_tau_s: float = 60.0
    white_sigma_m: float = 0.5

    def __post_init__(self) -> None:
        require_numbers(
            self,
            self.error,
            positive=("markov_tau_s",),
            non_negative=("markov_sigma_m", "white_sigma_m"),
        )

    @property
    def total_sigma_m(self) -> float:
        """Stationary σ of the whole error per axis, m."""
        return math.hypot(self.markov_sigma_m, self.white_sigma_m)


@dataclass(frozen=True)
class InsNoise:
    """White error of an INS's roll, pitch and yaw output (the measurement :func:`ins_attitude`).

    The defaults are the env's MicroStrain 3DM-GX3-45 (assumed levels, docs/env-models.md).

    Attributes:
        roll_pitch_sigma_rad: white σ of roll and pitch, rad.
        yaw_sigma_rad: white σ of yaw, rad.
    """

    #: The error type a bad value raises (each package's subclass names its own).
    error: ClassVar[type[Exception]] = LogError

    roll_pitch_sigma_rad: float = math.radians(0.2)
    yaw_sigma_rad: float = math.radians(0.5)

    def __post_init__(self) -> None:
        require_numbers(self, self.error, non_negative=("roll_pitch_sigma_rad", "yaw_sigma_rad"))


def gauss_markov_step(x: X, dt_s: float, sigma: float, tau_s: float, w: X) -> X:
    """The process ``dt_s`` seconds after the value ``x``: ``φ·x + w·σ·√(1 − φ²)``, φ = e^(−dt/τ).

    ``w`` are standard normal draws (one per axis); σ (m) and τ (s) are the stationary
    standard deviation and the correlation time.
    """
    phi = math.exp(-dt_s / tau_s)
    return phi * x + w * sigma * math.sqrt(1.0 - phi * phi)


def gauss_markov(
    t_ns: npt.NDArray[np.int64], sigma: float, tau_s: float, rng: np.random.Generator
) -> npt.NDArray[np.float64]:
    """A stationary sequence of the process (σ m, τ s) at times ``t_ns`` (int64 ns, rising).

    The first value is drawn from the stationary law (σ·w₀), the rest by
    :func:`gauss_markov_step`; one standard normal per time.
    """
    x = np.zeros(t_ns.size)
    if sigma == 0 or t_ns.size == 0:
        return x
    w = rng.standard_normal(t_ns.size)
    dt = np.diff(t_ns).astype(np.float64) / NS_PER_S
    x[0] = sigma * w[0]
    for k in range(1, t_ns.size):  # a recursion: not vectorisable without a scan
        x[k] = gauss_markov_step(float(x[k - 1]), float(dt[k - 1]), sigma, tau_s, float(w[k]))
    return x


def ins_yaw(yaw: X, w: X, sigma_rad: float, bias_rad: float = 0.0) -> X:
    """Measured yaw: ``yaw + bias + w·σ`` wrapped into [−π, π), rad.

    ``w`` are standard normal draws (one per yaw); ``sigma_rad`` the white σ, rad;
    ``bias_rad`` the sensor's current yaw bias, rad (0 for a sensor without one).
    """
    y = yaw + bias_rad + w * sigma_rad
    return (y + math.pi) % (2.0 * math.pi) - math.pi


def ins_attitude(
    roll: X,
    pitch: X,
    yaw: X,
    w: tuple[X, X, X],
    sigma_roll_pitch_rad: float,
    sigma_yaw_rad: float,
    yaw_bias_rad: float = 0.0,
) -> tuple[X, X, X]:
    """Measured roll, pitch, yaw (rad, NED 3-2-1) from the true ones: white noise per axis.

    ``w`` holds the standard normal draws of roll, pitch and yaw; roll and pitch get
    ``w·σ_roll_pitch`` (not wrapped), yaw is :func:`ins_yaw` with ``σ_yaw`` and the bias.
    """
    return (
        roll + w[0] * sigma_roll_pitch_rad,
        pitch + w[1] * sigma_roll_pitch_rad,
        ins_yaw(yaw, w[2], sigma_yaw_rad, yaw_bias_rad),
    )
