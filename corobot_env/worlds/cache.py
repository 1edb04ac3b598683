"""The per-user cache of built worlds: keyed, atomic, safe under parallel builders.

A cache entry is one file named by a key that hashes the source data, the build parameters and
:data:`CODE_VERSION`. Writers take an exclusive ``fcntl.flock`` on ``<entry>.lock``, look again
(another process may have built it meanwhile), build, write a temporary file beside the entry
and ``os.replace`` it, so a reader only ever sees a complete file and N parallel envs build a
world once. The folder is ``platformdirs.user_cache_dir("corobot-env")`` unless the environment
variable ``COROBOT_CACHE_DIR`` names another (CI points it at a fresh temporary folder).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar

from corobot_env import __version__
from corobot_env.core.files import atomic_write

#: Bump when a change in the world-building code changes what a built world holds.
CODE_VERSION = 3
ENV_VAR = "COROBOT_CACHE_DIR"

T = TypeVar("T")


def cache_dir() -> Path:
    """The cache folder (created on first use): ``$COROBOT_CACHE_DIR`` or the user cache dir."""
    override = os.environ.get(ENV_VAR)
    if override:
        path = Path(override)
    else:
        import platformdirs

        path = Path(platformdirs.user_cache_dir("corobot-env"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def cache_key(data_hash: str, params: dict[str, Any], kind: str = "world") -> str:
    """A short hex key for (source data hash, build parameters, code version, package version)."""
    blob = json.dumps(
        {"data": data_hash, "params": params, "kind": kind, "code": CODE_VERSION, "v": __version__},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def file_sha256(*paths: str | os.PathLike[str]) -> str:
    """SHA-256 (hex) of the bytes of one or more files, in order."""
    h = hashlib.sha256()
    for path in paths:
        with open(path, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
    return h.hexdigest()


@contextlib.contextmanager
def _locked(lock_path: Path) -> Iterator[None]:
    with open(lock_path, "a+b") as lock:
        fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock.fileno(), fcntl.LOCK_UN)


def cached(
    path: Path,
    build: Callable[[], T],
    save: Callable[[T, Path], None],
    load: Callable[[Path], T],
) -> T:
    """Load ``path`` if present, else build it once under a file lock and write it atomically.

    Args:
        path: the cache entry's file.
        build: makes the object (called at most once per entry across processes).
        save: writes the object to a given (temporary) file.
        load: reads the object back from a file.
    """
    if path.exists():
        return load(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _locked(path.with_name(path.name + ".lock")):
        if path.exists():
            return load(path)
        obj = build()
        atomic_write(path, lambda tmp: save(obj, tmp))
    return obj
