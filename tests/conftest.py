"""Test-wide settings: a headless matplotlib, a Hypothesis profile sized for 2 cores, and one
world cache per test session."""

from __future__ import annotations

import os
from collections.abc import Iterator

os.environ.setdefault("MPLBACKEND", "Agg")

import pytest
from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile(  # scripts/fuzz_readers.py: the long fuzz run
    "fuzz-long", max_examples=10_000, deadline=None, suppress_health_check=list(HealthCheck)
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


@pytest.fixture(scope="session", autouse=True)
def world_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The cache folder of built worlds for the whole session (``$COROBOT_CACHE_DIR``).

    CI points ``COROBOT_CACHE_DIR`` at a fresh folder and that one is kept; otherwise the
    session gets its own, so no test reads or writes the user's cache.
    """
    path = os.environ.get("COROBOT_CACHE_DIR") or str(
        tmp_path_factory.getbasetemp() / "corobot-cache"
    )
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COROBOT_CACHE_DIR", path)
        yield path
