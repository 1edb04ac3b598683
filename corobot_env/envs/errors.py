"""The env stage's one error type."""

from __future__ import annotations

from corobot_env.core.errors import CorobotError


class EnvError(CorobotError, ValueError):
    """The env was given something it cannot use.

    An unknown or out-of-range ``gym.make`` argument, a start or goal inside an obstacle or
    off the map, a NaN action. The message names the argument or input and says what is allowed.
    """
