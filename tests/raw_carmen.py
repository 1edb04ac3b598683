"""An independent reading of a CARMEN log's raw ``FLASER`` lines (never the package's reader).

The corpus tests (``tests/worlds/test_corpus.py``) and the foreign-log check
(``benchmarks/foreign_log.py``) judge the package's reader against this: the simplest rules
written out, so a reader that learnt a wrong no-return code fails them.
"""

from __future__ import annotations

import gzip
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class RawFlaser:
    """What a log's ``FLASER`` lines say, read with no rule of the package.

    Attributes:
        ranges: one (n,) array of ranges, m, per FLASER line, in line order.
        poses: (S, 3) the laser pose of each line, (x m, y m, θ rad) as written.
        code: the no-return code, m: the mode of the per-scan maxima, as printed.
    """

    ranges: list[np.ndarray]
    poses: np.ndarray
    code: float


def read_flaser(path: str | Path) -> RawFlaser:
    """Read every ``FLASER`` line of a CARMEN log (``.gz`` or plain text).

    Raises:
        ValueError: the log has no FLASER line.
    """
    path = Path(path)
    ranges, poses, maxima = [], [], Counter[str]()
    with gzip.open(path, "rt") if path.suffix == ".gz" else open(path) as fh:
        for line in fh:
            tok = line.split()
            if not tok or tok[0] != "FLASER":
                continue
            n = int(tok[1])
            r = np.array(tok[2 : 2 + n], dtype=float)
            maxima[tok[2 + int(np.argmax(r))]] += 1
            ranges.append(r)
            poses.append([float(v) for v in tok[2 + n : 5 + n]])
    if not ranges:
        raise ValueError(f"{path}: no FLASER line (not a CARMEN laser log)")
    return RawFlaser(ranges, np.array(poses), float(maxima.most_common(1)[0][0]))
