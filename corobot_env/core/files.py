"""The package's own files: written atomically, read back with the file named on failure.

Every file the package writes for later reading (clouds, terrain maps, cached worlds and
priors) goes through :func:`atomic_write`: the content is written to a temporary file beside
the target, which is then renamed over it (``os.replace`` is atomic on one file system), so a
reader (or a parallel worker) only ever sees a complete file. :func:`read_npz` reads such an
``.npz`` whole, without pickles.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["atomic_write", "read_npz"]


def atomic_write(path: Path, write: Callable[[Path], None], *, suffix: str = ".tmp") -> None:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary name ends in ``suffix`` (``.tmp.npz`` for writers that append ``.npz``
    otherwise); it gets the permissions a new file would (the umask, not ``mkstemp``'s 0600).
    On any error the temporary file is removed and ``path`` is left as it was.
    """
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_current_umask())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_npz(path: Path, error: type[Exception], what: str) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` at ``path`` (no pickles).

    Raises:
        error: the file is missing, truncated or not an ``.npz`` ("``path``: not a readable
            ``what`` (reason)").
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError) as exc:
        raise error(f"{path}: not a readable {what} ({exc})") from exc


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
