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
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["atomic_write", "read_npz", "savez_fast"]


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


def savez_fast(file: Any, **arrays: Any) -> None:
    """``np.savez_compressed`` at deflate level 1: a fifth of the time, about 10 % larger.

    ``file`` is a path or a binary file object; the result is an ordinary ``.npz`` (``np.load``
    reads it). Arrays over 4 GiB are written as zip64 members.
    """
    with zipfile.ZipFile(file, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, value in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
