"""A laser's no-return code, learnt from its readings, and every reading's fate by reason.

A scanner reports "nothing seen" as a fixed maximum reading (a SICK LMS: near 32.8, 50, 51.1
or 81.9 m depending on its mode; a corrected log may jitter it by a few centimetres). A
configured maximum (CARMEN's ``PARAM robot_front_laser_max``) is often absent or wrong for the
file, so the code is found in the data: a value that **recurs as the per-scan maximum** across
scans (to the log's printed precision) and stands out as a spike over the readings just below
it. Values recurring within a few percent below the top code (a second code of the same
scanner, e.g. 50 m beside 51.15 m) join it; the no-return threshold is the lowest of them
less a tolerance of a few printed digits, and every reading at or above it is "no return".

>>> r = np.array([[1.0, 2.0, 81.91], [1.5, 81.91, 3.0], [81.91, 2.5, 2.0], [1.2, 2.2, 3.3]])
>>> c = detect_no_return(r)
>>> c.source, round(c.code_m, 2), c.threshold_m < 81.91
('data', 81.91, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]

#: A per-scan maximum must recur in at least this many scans …
MIN_RECURRING_SCANS = 3
#: … and in at least this fraction of the scans to count as a code.
MIN_RECURRING_FRACTION = 0.01
#: Recurring maxima this close below the top code (fraction of it) are codes of the same laser.
CODE_FAMILY_FRACTION = 0.05
#: The band of readings at the code must hold this many times the readings just below it.
MIN_SPIKE_RATIO = 3.0
#: An exact value near the top code this many times more frequent than the median is a code.
SPIKE_FACTOR = 30.0
#: Tolerance below the lowest code: this fraction of it, but at least 3 printed digits.
CODE_TOLERANCE_FRACTION = 0.002


@dataclass(frozen=True)
class NoReturnCode:
    """How a log's no-return readings were recognised.

    Attributes:
        threshold_m: readings at or above this (m) are no return.
        code_m: the code (m): the most frequent recurring per-scan maximum (NaN: none found).
        codes_m: every recurring maximum taken as a code, m.
        source: ``"option"`` (the user's ``max_range_m``), ``"data"`` (found in the readings),
            ``"hint"`` (a configured maximum, used because the data show no code) or
            ``"none"`` (no code anywhere: every finite positive reading is a return).
        hint_m: the configured maximum the log carried, m (None: none).
        scans_at_code: scans whose maximum is one of the codes.
    """

    threshold_m: float
    code_m: float = math.nan
    codes_m: tuple[float, ...] = ()
    source: str = "none"
    hint_m: float | None = None
    scans_at_code: int = 0

    def describe(self) -> str:
        """One line: what was taken as no return and why."""
        if self.source == "option":
            return f"readings at or above {self.threshold_m:g} m are no return (--max-range)"
        if self.source == "data":
            codes = ", ".join(f"{c:g}" for c in self.codes_m)
            hint = "" if self.hint_m is None else f"; configured maximum {self.hint_m:g} m"
            return (
                f"no-return code {codes} m found in the readings (the maximum of "
                f"{self.scans_at_code} scans); readings at or above {self.threshold_m:.3f} m "
                f"are no return{hint}"
            )
        if self.source == "hint":
            return (
                f"no recurring maximum in the readings; the log's configured maximum "
                f"{self.threshold_m:g} m is the no-return threshold"
            )
        return "no no-return code in the readings: every finite positive reading is a return"


def printed_step(values: F64) -> float:
    """The finest decimal step (m) the values are printed to (1 … 1e-6)."""
    v = np.abs(values[np.isfinite(values)])
    for digits in range(7):
        step = 10.0**-digits
        if v.size == 0 or np.all(np.abs(v / step - np.rint(v / step)) < 1e-6 * np.maximum(1, v)):
            return step
    return 1e-6


def detect_no_return(
    ranges: npt.ArrayLike, *, hint_m: float | None = None, override_m: float | None = None
) -> NoReturnCode:
    """The no-return threshold of (S, B) raw readings (m; NaN, inf, ≤ 0 ignored).

    ``override_m`` (the user's) wins; otherwise the code is learnt from the readings (module
    docstring); a configured ``hint_m`` is used only when the readings show none.
    """
    if override_m is not None:
        return NoReturnCode(float(override_m), source="option", hint_m=hint_m)
    r = np.asarray(ranges, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        r = np.where(np.isfinite(r) & (r > 0), r, np.nan)
    has = ~np.all(np.isnan(r), axis=1) if r.size else np.zeros(0, dtype=bool)
    if not has.any():
        return _fallback(hint_m, math.nan)
    maxima = np.nanmax(r[has], axis=1)
    top = float(maxima.max())
    if maxima.size >= MIN_RECURRING_SCANS:
        values, counts = np.unique(maxima, return_counts=True)
    else:  # too few scans to recur across: count the beams that read a scan's maximum
        values, counts = np.unique(r[has][r[has] == maxima[:, None]], return_counts=True)
    need = max(MIN_RECURRING_SCANS, math.ceil(MIN_RECURRING_FRACTION * maxima.size))
    recurring = values[counts >= need]
    if recurring.size:
        c_top = float(recurring.max())
        family = recurring[recurring >= (1.0 - CODE_FAMILY_FRACTION) * c_top]
        flat = r[np.isfinite(r)]
        near = flat[(flat >= (1.0 - CODE_FAMILY_FRACTION) * c_top) & (flat <= c_top)]
        v_near, c_near = np.unique(near, return_counts=True)
        # Codes that are never a scan's maximum (the Freiburg campus log's 81.83 m beside its
        # 81.91 m): an exact value far more frequent than its neighbours near the top code.
        rare = c_near[c_near < need]
        base = float(np.median(rare)) if rare.size else 1.0
        spikes = v_near[c_near >= max(need, SPIKE_FACTOR * base)]
        family = np.union1d(family, spikes)
        lowest = float(family.min())
        tol = max(CODE_TOLERANCE_FRACTION * lowest, 3.0 * printed_step(maxima))
        threshold = lowest - tol
        in_band = int(np.count_nonzero(flat >= threshold))
        width = max(c_top - threshold, tol)
        below = int(np.count_nonzero((flat >= threshold - 2 * width) & (flat < threshold)))
        if in_band >= MIN_SPIKE_RATIO * max(below, 1):
            at_code = np.isin(maxima, family)
            best = float(values[counts >= need][np.argmax(counts[counts >= need])])
            return NoReturnCode(
                threshold_m=threshold,
                code_m=best,
                codes_m=tuple(float(c) for c in family),
                source="data",
                hint_m=hint_m,
                scans_at_code=int(np.count_nonzero(at_code)),
            )
    return _fallback(hint_m, top)


def _fallback(hint_m: float | None, top: float) -> NoReturnCode:
    if hint_m is not None and math.isfinite(hint_m) and hint_m > 0:
        return NoReturnCode(float(hint_m), source="hint", hint_m=hint_m)
    # No code: the threshold lies just above the longest reading, so every reading is a return.
    threshold = float(np.nextafter(top, math.inf)) if math.isfinite(top) else 1.0
    return NoReturnCode(threshold, source="none", hint_m=hint_m)


def reading_fates(
    raw: npt.ArrayLike, range_min_m: float, threshold_m: float, code: NoReturnCode | None = None
) -> tuple[npt.NDArray[np.bool_], dict[str, int], list[str]]:
    """(valid mask, counts by reason, one summary line per non-zero reason) of (S, B) readings.

    Reasons, each reading counted once in this order: ``non_finite`` (NaN, ±inf),
    ``zero_or_negative``, ``below_min`` (< ``range_min_m``), ``no_return`` (≥ ``threshold_m``).
    """
    r = np.asarray(raw, dtype=np.float64)
    finite = np.isfinite(r)
    with np.errstate(invalid="ignore"):
        nonpos = finite & (r <= 0)
        below = finite & ~nonpos & (r < range_min_m)
        nr = finite & ~nonpos & ~below & (r >= threshold_m)
    valid = finite & ~nonpos & ~below & ~nr
    counts = {
        "returns": int(np.count_nonzero(valid)),
        "non_finite": int(np.count_nonzero(~finite)),
        "zero_or_negative": int(np.count_nonzero(nonpos)),
        "below_min": int(np.count_nonzero(below)),
        "no_return": int(np.count_nonzero(nr)),
    }
    lines = []
    if counts["no_return"]:
        at = (
            f"at {code.code_m:g} m (≥ {threshold_m:.3f} m)"
            if code is not None and code.source == "data"
            else f"at or above {threshold_m:g} m"
        )
        lines.append(f"{counts['no_return']:,} readings {at} treated as no return")
    if counts["non_finite"]:
        lines.append(f"{counts['non_finite']:,} readings NaN or infinite: no return")
    if counts["zero_or_negative"]:
        lines.append(f"{counts['zero_or_negative']:,} readings zero or negative: invalid")
    if counts["below_min"]:
        lines.append(f"{counts['below_min']:,} readings below {range_min_m:g} m: invalid")
    return valid, counts, lines
