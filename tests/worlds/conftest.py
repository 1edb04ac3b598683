"""Worlds tests share the session's built worlds (cache: `world_cache` in tests/conftest.py)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def small_world():  # type: ignore[no-untyped-def]
    from corobot_env.worlds import load_world

    return load_world("small-test")


@pytest.fixture(scope="session")
def campus_world():  # type: ignore[no-untyped-def]
    """The Freiburg campus world, built once per test session (slow tests only)."""
    from corobot_env.worlds import load_world

    return load_world("freiburg-campus")
