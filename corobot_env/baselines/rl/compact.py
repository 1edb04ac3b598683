"""Compact a model zip for shipping: the optimizer's moment buffers are dropped.

An SB3 zip holds the policy weights (``policy.pth``) and the Adam optimizer's state
(``policy.optimizer.pth``: two moment tensors per parameter, twice the weights' size), which only
a resumed run needs. :func:`strip_optimizer` rewrites ``policy.optimizer.pth`` as the optimizer's
parameter groups with an empty per-parameter state (what a fresh optimizer holds), so the model
loads and acts exactly as before (``SB3's load`` accepts it; the weights are untouched) at about
a third of the size. A shipped model is for acting; to continue training, resume from the run's
own checkpoint.

    python -m corobot_env.baselines.rl.compact MODEL.zip
"""

from __future__ import annotations

import io
import sys
import zipfile
from pathlib import Path

from corobot_env.baselines.rl.errors import RLError

OPTIMIZER_ENTRY = "policy.optimizer.pth"


def strip_optimizer(path: str | Path) -> tuple[int, int]:
    """Rewrite ``path`` without the optimizer's moments; returns (bytes before, bytes after).

    Raises:
        RLError: not a zip, or no ``policy.optimizer.pth`` entry.
    """
    import torch

    path = Path(path)
    before = path.stat().st_size
    try:
        with zipfile.ZipFile(path) as zf:
            entries = {info.filename: zf.read(info.filename) for info in zf.infolist()}
    except (OSError, zipfile.BadZipFile) as exc:
        raise RLError(f"{path}: not a model zip ({exc})") from exc
    if OPTIMIZER_ENTRY not in entries:
        raise RLError(f"{path}: no {OPTIMIZER_ENTRY} entry (not an SB3 model zip)")
    state = torch.load(io.BytesIO(entries[OPTIMIZER_ENTRY]), weights_only=True)
    state["state"] = {}
    buf = io.BytesIO()
    torch.save(state, buf)
    entries[OPTIMIZER_ENTRY] = buf.getvalue()
    tmp = path.with_suffix(".zip.tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, data in entries.items():
            zf.writestr(name, data)
    tmp.replace(path)
    return before, path.stat().st_size


def main(argv: list[str] | None = None) -> int:
    """``python -m corobot_env.baselines.rl.compact ZIP…``: compact each, print the sizes."""
    args = sys.argv[1:] if argv is None else argv
    if not args:
        print(__doc__.strip().splitlines()[-1].strip(), file=sys.stderr)
        return 2
    for arg in args:
        try:
            before, after = strip_optimizer(arg)
        except RLError as exc:
            print(f"compact: {exc}", file=sys.stderr)
            return 1
        print(f"{arg}: {before:,} → {after:,} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
