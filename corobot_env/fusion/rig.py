# ruff: noqa: N802, N815  (thesis notation: r_S^B, R_B^S, … keep their capitals)
"""The sensor rig: lever arms and mounting angles of the thesis (ch. 3.2–3.5), as data.

Frames (Singh 2015, ch. 3): **B** body (CM origin, FRD), **S** sensor box (axes like B, origin
at the box), **L** LIDAR, **INS**, **GA** GPS antenna, each fixed to S. A mounting matrix has the
form of :func:`~corobot_env.core.rotations.dcm_from_euler` in its own angles: ``R_B^S =
dcm_from_euler(*rpy_B_S)`` maps body components into sensor-box components, so the angles are
the roll, pitch and yaw of S relative to B (3-2-1, FRD, clockwise yaw). Likewise ``R_S^L``,
``R_S^INS`` and ``R_S^GA``. The transposes (``R_S^B``, ``R_L^S``, ``R_INS^S``) are properties.

Heading reference: an INS whose yaw is not true-North/clockwise (a magnetometer, or a ROS IMU
with an odd zero) is corrected by ``yaw_offset_deg + declination_deg``, both in the NED sense
(clockwise positive), applied to the reference frame: ``ψ_true = ψ_reported + offset + decl``
for a level sensor, and in general ``R_G^INS = R_Gref^INS · R3(offset + decl)``. The
declination is the geomagnetic one, east positive (true = magnetic + declination).

Rig files are TOML with the field names below (angles in degrees, lengths in metres); unknown
keys raise :class:`~corobot_env.fusion.errors.LogError` listing the valid ones. The thesis rig
(all identity, no offsets) is the default.

>>> rig = SensorRig()
>>> rig.R_B_S.tolist() == np.eye(3).tolist()
True
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from corobot_env.core.records import check_keys
from corobot_env.core.rotations import FloatArray, dcm_from_euler
from corobot_env.fusion.errors import LogError

Vec3 = tuple[float, float, float]
_ZERO: Vec3 = (0.0, 0.0, 0.0)

#: Largest lever arm accepted, m: anything longer is not a sensor on a small ground robot.
MAX_LEVER_ARM_M = 10.0
#: Largest mounting angle magnitude accepted, degrees.
MAX_ANGLE_DEG = 360.0


@dataclass(frozen=True)
class SensorRig:
    """Lever arms (m) and mounting angles (deg) of one robot's sensors.

    Attributes:
        name: a label for reports.
        description: free text (where the numbers come from).
        r_S_B_m: sensor-box origin from the CM, body FRD components, m (thesis ``r_S^B``).
        r_L_S_m: LIDAR origin from the box origin, S components, m (``r_L^S``).
        r_GA_S_m: GPS antenna from the box origin, S components, m (``r_GA^S``).
        r_INS_S_m: INS from the box origin, S components, m (``r_INS^S``; recorded only,
            orientation does not depend on it).
        rpy_B_S_deg: roll, pitch, yaw of S relative to B, deg (→ ``R_B^S``).
        rpy_S_L_deg: of L relative to S, deg (→ ``R_S^L``).
        rpy_S_INS_deg: of the INS relative to S, deg (→ ``R_S^INS``).
        rpy_S_GA_deg: of the antenna relative to S, deg (→ ``R_S^GA``; no effect on a
            position fix, recorded for completeness).
        yaw_offset_deg: clockwise offset of the INS heading reference from true North, deg.
        declination_deg: magnetic declination, east positive, deg (0 for a true-North INS).
    """

    name: str = "thesis"
    description: str = "Singh (2015) Corobot rig: all sensors aligned with the body, no offsets"
    r_S_B_m: Vec3 = _ZERO
    r_L_S_m: Vec3 = _ZERO
    r_GA_S_m: Vec3 = _ZERO
    r_INS_S_m: Vec3 = _ZERO
    rpy_B_S_deg: Vec3 = _ZERO
    rpy_S_L_deg: Vec3 = _ZERO
    rpy_S_INS_deg: Vec3 = _ZERO
    rpy_S_GA_deg: Vec3 = _ZERO
    yaw_offset_deg: float = 0.0
    declination_deg: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("name", "description"):
                if not isinstance(value, str):
                    raise LogError(f"rig {self.name!r}: {f.name} must be a string")
            elif f.name.endswith("_m") or f.name.startswith("rpy_"):
                object.__setattr__(self, f.name, _vec3(self.name, f.name, value))
            else:
                object.__setattr__(self, f.name, _scalar(self.name, f.name, value))

    # --- mounting matrices (thesis notation: R_X^Y maps X components into Y components) ---
    @property
    def R_B_S(self) -> FloatArray:
        """``R_B^S`` (3, 3): body → sensor-box components."""
        return _dcm_deg(self.rpy_B_S_deg)

    @property
    def R_S_B(self) -> FloatArray:
        """``R_S^B`` (3, 3): sensor-box → body components."""
        return self.R_B_S.T

    @property
    def R_S_L(self) -> FloatArray:
        """``R_S^L`` (3, 3): sensor-box → LIDAR components."""
        return _dcm_deg(self.rpy_S_L_deg)

    @property
    def R_L_S(self) -> FloatArray:
        """``R_L^S`` (3, 3): LIDAR → sensor-box components."""
        return self.R_S_L.T

    @property
    def R_S_INS(self) -> FloatArray:
        """``R_S^INS`` (3, 3): sensor-box → INS components."""
        return _dcm_deg(self.rpy_S_INS_deg)

    @property
    def R_INS_S(self) -> FloatArray:
        """``R_INS^S`` (3, 3): INS → sensor-box components."""
        return self.R_S_INS.T

    @property
    def R_S_GA(self) -> FloatArray:
        """``R_S^GA`` (3, 3): sensor-box → antenna components."""
        return _dcm_deg(self.rpy_S_GA_deg)

    @property
    def heading_correction_rad(self) -> float:
        """``yaw_offset + declination`` (rad, clockwise): added to the INS reference yaw."""
        return math.radians(self.yaw_offset_deg + self.declination_deg)

    @property
    def antenna_from_cm_body_m(self) -> FloatArray:
        """``r_S^B + R_S^B r_GA^S`` (3,): antenna from the CM in body FRD, m (ch. 3.3)."""
        return np.asarray(self.r_S_B_m) + self.R_S_B @ np.asarray(self.r_GA_S_m)

    @property
    def lidar_from_cm_body_m(self) -> FloatArray:
        """``r_S^B + R_S^B r_L^S`` (3,): LIDAR origin from the CM in body FRD, m (ch. 3.5)."""
        return np.asarray(self.r_S_B_m) + self.R_S_B @ np.asarray(self.r_L_S_m)

    @property
    def R_L_B(self) -> FloatArray:
        """``R_S^B R_L^S`` (3, 3): LIDAR → body components."""
        return self.R_S_B @ self.R_L_S

    @property
    def R_INS_B(self) -> FloatArray:
        """``R_S^B R_INS^S`` (3, 3): INS → body components.

        The thesis's body attitude is ``R_G^B = R_S^B R_INS^S R_G^INS`` (ch. 3.4).
        """
        return self.R_S_B @ self.R_INS_S

    # --- files ---
    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "rig") -> SensorRig:
        """Build a rig from a mapping of field names (e.g. a parsed TOML table).

        Raises:
            LogError: unknown keys (the message lists the valid ones) or impossible values.
        """
        message = "{where}: unknown rig key(s) {unknown_text}; valid keys are {known_text}"
        check_keys(cls, data, LogError, source, message)
        try:
            return cls(**data)
        except LogError as exc:
            raise LogError(f"{source}: {exc}") from exc

    @classmethod
    def from_toml(cls, path: str | os.PathLike[str]) -> SensorRig:
        """Load a rig TOML file (angles deg, lengths m); see the module docstring for keys."""
        path = Path(path)
        loads = _toml_loads()
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise LogError(f"{path}: cannot read rig file ({exc})") from exc
        try:
            data = loads(text)
        except ValueError as exc:  # tomllib.TOMLDecodeError is a ValueError
            raise LogError(f"{path}: not valid TOML ({exc})") from exc
        return cls.from_dict(data, source=str(path))

    def to_toml(self) -> str:
        """The rig as TOML text that :meth:`from_toml` reads back to an equal rig."""
        lines = []
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, str):
                lines.append(f"{f.name} = {_toml_str(value)}")
            elif isinstance(value, tuple):
                lines.append(f"{f.name} = [{', '.join(repr(float(v)) for v in value)}]")
            else:
                lines.append(f"{f.name} = {float(value)!r}")
        return "\n".join(lines) + "\n"


def _toml_str(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _toml_loads() -> Any:
    try:
        import tomllib

        return tomllib.loads
    except ModuleNotFoundError:  # Python 3.10
        try:
            import tomli  # type: ignore[import-not-found,unused-ignore]
        except ModuleNotFoundError as exc:
            raise LogError("reading rig TOML on Python 3.10 needs 'pip install tomli'") from exc
        return tomli.loads


def _dcm_deg(rpy_deg: Vec3) -> FloatArray:
    r, p, y = (math.radians(a) for a in rpy_deg)
    return dcm_from_euler(r, p, y)


def _scalar(rig: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise LogError(f"rig {rig!r}: {key} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or abs(v) > MAX_ANGLE_DEG:
        raise LogError(
            f"rig {rig!r}: {key} = {v} deg is not in [-{MAX_ANGLE_DEG}, {MAX_ANGLE_DEG}]"
        )
    return v


def _vec3(rig: str, key: str, value: Any) -> Vec3:
    try:
        items = list(value)
    except TypeError:
        items = []
    if len(items) != 3 or any(isinstance(v, bool) or not isinstance(v, int | float) for v in items):
        raise LogError(f"rig {rig!r}: {key} must be 3 numbers, got {value!r}")
    x, y, z = (float(v) for v in items)
    limit = MAX_LEVER_ARM_M if key.endswith("_m") else MAX_ANGLE_DEG
    unit = "m" if key.endswith("_m") else "deg"
    if not all(math.isfinite(v) and abs(v) <= limit for v in (x, y, z)):
        raise LogError(
            f"rig {rig!r}: {key} = {value!r} is impossible (each component finite and within "
            f"±{limit} {unit})"
        )
    return (x, y, z)
