"""Parameter dataclasses from mappings (TOML tables, JSON, keyword arguments), keys checked.

Every stage builds its frozen parameter classes from parsed files or ``**kwargs`` the same way:
a key the class does not have is an error naming it and the valid ones (a typo never passes
silently as a default), and JSON/TOML lists become the tuples the classes hold.

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Box:
...     size_m: tuple[float, float] = (1.0, 1.0)
>>> from_mapping(Box, {"size_m": [2.0, 3.0]}, ValueError, "box")
Box(size_m=(2.0, 3.0))
>>> from_mapping(Box, {"sise_m": 2.0}, ValueError, "box")
Traceback (most recent call last):
...
ValueError: box: unknown keys ['sise_m']; known: ['size_m']
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Mapping
from typing import Any, TypeVar

T = TypeVar("T")

#: The default message: ``where`` and the two sorted lists.
UNKNOWN_KEYS = "{where}: unknown keys {unknown}; known: {known}"

__all__ = [
    "UNKNOWN_KEYS",
    "check_keys",
    "field_names",
    "from_mapping",
    "lists_to_tuples",
    "require_numbers",
]


def field_names(cls: Any) -> list[str]:
    """The field names of a dataclass (class or instance), in declaration order."""
    return [f.name for f in dataclasses.fields(cls)]


def check_keys(
    cls: Any,
    data: Mapping[str, Any],
    error: type[Exception],
    where: str,
    message: str = UNKNOWN_KEYS,
    *,
    also: tuple[str, ...] = (),
) -> None:
    """Raise ``error`` if ``data`` has a key that is no field of ``cls`` (nor in ``also``).

    ``message`` is formatted with ``where``, ``unknown`` and ``known`` (sorted lists), or
    ``unknown_text`` and ``known_text`` (the same, comma-separated).
    """
    known = sorted({*field_names(cls), *also})
    unknown = sorted(set(data) - set(known))
    if unknown:
        text = {"unknown_text": ", ".join(unknown), "known_text": ", ".join(known)}
        raise error(message.format(where=where, unknown=unknown, known=known, **text))


def lists_to_tuples(data: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of ``data`` whose list values are tuples (parsed JSON/TOML → frozen fields)."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}


def from_mapping(
    cls: type[T],
    data: Mapping[str, Any],
    error: type[Exception],
    where: str,
    message: str = UNKNOWN_KEYS,
) -> T:
    """``cls(**data)`` after :func:`check_keys`, with lists turned into tuples."""
    check_keys(cls, data, error, where, message)
    return cls(**lists_to_tuples(data))


def require_numbers(
    obj: Any,
    error: type[Exception],
    *,
    positive: tuple[str, ...] = (),
    non_negative: tuple[str, ...] = (),
    finite: tuple[str, ...] = (),
    owner: str | None = None,
) -> None:
    """Raise ``error`` naming the first field of ``obj`` that is not the number it must be.

    ``positive`` fields must be finite and > 0, ``non_negative`` finite and ≥ 0, ``finite``
    just finite. The message reads ``<owner>.<field> must be a finite number > 0, got <value>``,
    ``owner`` being the class name unless given (e.g. the TOML table the values came from).
    """
    owner = owner if owner is not None else type(obj).__name__
    rules = (
        (positive, "a finite number > 0", lambda x: x > 0),
        (non_negative, "a finite number ≥ 0", lambda x: x >= 0),
        (finite, "finite", lambda x: True),
    )
    for names, what, ok in rules:
        for name in names:
            value = getattr(obj, name)
            good = isinstance(value, numbers.Real) and not isinstance(value, bool)
            if not (good and math.isfinite(value) and ok(value)):
                raise error(f"{owner}.{name} must be {what}, got {value!r}")
