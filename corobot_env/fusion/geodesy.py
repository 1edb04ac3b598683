"""WGS-84 geodetic ↔ ECEF ↔ local NED (thesis ch. 3.3, with the standard ECEF→NED matrix).

All functions are vectorised over leading axes, work in float64, take degrees and metres at
the edges (as logs give them) and never modify their inputs. The thesis's own permutation for
``R_E^G`` yields a left-handed frame (Singh 2015 explains); the standard matrix is used and
cross-checked against ``pymap3d`` in the tests.

>>> import numpy as np
>>> ned = geodetic_to_ned(48.001, 7.85, 300.0, 48.0, 7.85, 300.0)
>>> bool(110.0 < ned[0] < 112.0 and abs(ned[1]) < 1e-6)
True
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from corobot_env.core.rotations import FloatArray

WGS84_A = 6378137.0  #: semi-major axis, m
WGS84_F = 1.0 / 298.257223563  #: flattening
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)  #: first eccentricity squared (≈ 0.00669438)
WGS84_B = WGS84_A * (1.0 - WGS84_F)  #: semi-minor axis, m


def geodetic_to_ecef(
    lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike, alt_m: npt.ArrayLike
) -> FloatArray:
    """Geodetic latitude/longitude (deg) and ellipsoidal height (m) → (…, 3) ECEF, m."""
    lat = np.radians(np.asarray(lat_deg, dtype=np.float64))
    lon = np.radians(np.asarray(lon_deg, dtype=np.float64))
    h = np.asarray(alt_m, dtype=np.float64)
    slat, clat = np.sin(lat), np.cos(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * slat * slat)  # a / χ
    x = (n + h) * clat * np.cos(lon)
    y = (n + h) * clat * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + h) * slat
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def ecef_to_geodetic(ecef_m: npt.ArrayLike) -> FloatArray:
    """(…, 3) ECEF (m) → (…, 3) latitude (deg), longitude (deg), ellipsoidal height (m).

    Bowring's (1976) method: one iteration from the reduced latitude is exact to about
    10 nm in latitude below 1 km of height and 1 µm at 10 km; points higher than 5 km get a
    second iteration. The height ``r cosφ + z sinφ − a√(1 − e² sin²φ)`` has no division, so
    the poles and the antimeridian need no special case.
    """
    p = np.asarray(ecef_m, dtype=np.float64)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    r = np.hypot(x, y)
    lat = _bowring_step(z, r, np.arctan2(WGS84_A * z, WGS84_B * r))
    h = _height(z, r, lat)
    high = np.abs(h) > 5e3
    if np.any(high):
        beta = np.arctan2((1.0 - WGS84_F) * np.sin(lat[high]), np.cos(lat[high]))
        lat = lat.copy()
        lat[high] = _bowring_step(z[high], r[high], beta)
        h = _height(z, r, lat)
    return np.stack([np.degrees(lat), np.degrees(np.arctan2(y, x)), h], axis=-1)


_EP2 = (WGS84_A**2 - WGS84_B**2) / WGS84_B**2  # second eccentricity squared


def _bowring_step(z: FloatArray, r: FloatArray, beta: FloatArray) -> FloatArray:
    """Geodetic latitude (rad) from the reduced latitude estimate ``beta`` (rad)."""
    sb, cb = np.sin(beta), np.cos(beta)
    return np.asarray(np.arctan2(z + _EP2 * WGS84_B * sb**3, r - WGS84_E2 * WGS84_A * cb**3))


def _height(z: FloatArray, r: FloatArray, lat: FloatArray) -> FloatArray:
    """Ellipsoidal height (m) of a point at distance ``r`` from the axis, given its latitude."""
    sl, cl = np.sin(lat), np.cos(lat)
    return np.asarray(r * cl + z * sl - WGS84_A * np.sqrt(1.0 - WGS84_E2 * sl * sl))


def ecef_to_ned_matrix(lat0_deg: npt.ArrayLike, lon0_deg: npt.ArrayLike) -> FloatArray:
    """``R_E^G`` (…, 3, 3): ECEF components → NED components at the origin (deg)."""
    lat = np.radians(np.asarray(lat0_deg, dtype=np.float64))
    lon = np.radians(np.asarray(lon0_deg, dtype=np.float64))
    sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
    R = np.empty(np.shape(lat) + (3, 3), dtype=np.float64)
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = -sl * co, -sl * so, cl
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = -so, co, 0.0
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -cl * co, -cl * so, -sl
    return R


def ecef_to_ned(
    ecef_m: npt.ArrayLike, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> FloatArray:
    """(…, 3) ECEF (m) → (…, 3) NED (m) about the origin (lat0, lon0 in deg, alt0 in m)."""
    origin = geodetic_to_ecef(lat0_deg, lon0_deg, alt0_m)
    d = np.asarray(ecef_m, dtype=np.float64) - origin
    return d @ ecef_to_ned_matrix(lat0_deg, lon0_deg).T


def ned_to_ecef(
    ned_m: npt.ArrayLike, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> FloatArray:
    """(…, 3) NED (m) about the origin → (…, 3) ECEF (m)."""
    origin = geodetic_to_ecef(lat0_deg, lon0_deg, alt0_m)
    R = ecef_to_ned_matrix(lat0_deg, lon0_deg)
    return np.asarray(ned_m, dtype=np.float64) @ R + origin


def geodetic_to_ned(
    lat_deg: npt.ArrayLike,
    lon_deg: npt.ArrayLike,
    alt_m: npt.ArrayLike,
    lat0_deg: float,
    lon0_deg: float,
    alt0_m: float,
) -> FloatArray:
    """Geodetic (deg, deg, m ellipsoidal) → (…, 3) local NED (m) about the origin.

    The ECEF difference is formed before rotating, so precision is kept far from the
    Earth's centre.
    """
    return ecef_to_ned(geodetic_to_ecef(lat_deg, lon_deg, alt_m), lat0_deg, lon0_deg, alt0_m)


def ned_to_geodetic(
    ned_m: npt.ArrayLike, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> FloatArray:
    """(…, 3) local NED (m) about the origin → (…, 3) lat (deg), lon (deg), height (m)."""
    return ecef_to_geodetic(ned_to_ecef(ned_m, lat0_deg, lon0_deg, alt0_m))
