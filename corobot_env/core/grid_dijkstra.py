"""Dijkstra on an 8-connected grid of per-cell costs: cumulative cost and predecessors.

The edge from a cell to a neighbour costs ``length · (cost_a + cost_b) / 2`` with ``length`` 1
(side) or √2 (diagonal), in cells; cells of infinite, NaN or negative cost are not entered
(a diagonal step between two of them is allowed). This is the metric of
``skimage.graph.MCP_Geometric(costs, fully_connected=True)``, and the cumulative costs are the
same floats: each cell's value is the minimum over its settled neighbours of
``cum_a + edge``, computed in the same order of operations.

The kernel (numba, flat indices into a grid padded by one impassable cell, so no bounds checks)
settles cells through a **bucket queue** when every traversable cost is > 0: buckets of width
``w`` a hair below the cheapest edge (``min cost``), so no cell settled from bucket ``k`` can
lower another cell of bucket ``k``; the cells of one bucket are exact in any order (Dial's
algorithm on real weights). Only ``⌈√2·max cost / w⌉ + 3`` buckets are live at once, kept as a
ring of doubly-linked FIFO lists over the cells (decrease-key by unlinking). Grids with zero-cost
cells, or a cost range too wide for the ring, use an indexed binary heap instead (keys stored
in the heap, decrease-key). On the 40 m × 40 m, 5 cm field (640,000 cells) the bucket queue
settles every cell in about a third of the heap's time (``benchmarks/bench_guided.py``).

>>> import numpy as np
>>> cost = np.ones((3, 4)); cost[1, 1:3] = np.inf
>>> cum, pred = dijkstra(cost, [(0, 0)])
>>> round(float(cum[2, 3]), 3)          # round the blocked cells: 1 + 1 + √2 + 1
4.414
>>> trace(pred, (2, 3))[0], trace(pred, (2, 3))[-1]
((0, 0), (2, 3))
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.core.errors import GridError

F64 = npt.NDArray[np.float64]
I32 = npt.NDArray[np.int32]

MAX_RING = 1 << 20  # the most buckets the ring may hold; wider cost ranges use the heap

try:  # numba is a core dependency; the fallback keeps the module importable without it
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def njit(*_a: Any, **_k: Any) -> Any:  # type: ignore[no-redef]
        """Without numba the kernels run as plain Python (slowly)."""
        return lambda f: f


@njit(cache=True, nogil=True)
def _prepare(c: F64) -> tuple[F64, F64, I32, I32, float, float]:  # pragma: no cover - numba
    """One pass: the padded cost, cum (inf), pred (−1), state and the traversable cost range.

    State per padded cell: −1 traversable and not queued, −2 not traversable (the border too).
    """
    h, w = c.shape
    w2 = w + 2
    n = (h + 2) * w2
    padded = np.full(n, np.inf)
    cum = np.full(n, np.inf)
    pred = np.full(n, -1, dtype=np.int32)
    state = np.full(n, -2, dtype=np.int32)
    lo, hi = np.inf, 0.0
    for i in range(h):
        for j in range(w):
            x = c[i, j]
            k = (i + 1) * w2 + j + 1
            padded[k] = x
            if x >= 0.0 and x < np.inf:
                state[k] = -1
                lo = min(lo, x)
                hi = max(hi, x)
    return padded.reshape(h + 2, w2), cum, pred, state, lo, hi


@njit(cache=True, nogil=True)
def _neighbours(w2: int) -> tuple[npt.NDArray[np.int64], F64]:  # pragma: no cover - numba
    """Index offsets and lengths (cells) of the 8 neighbours on the flat padded grid.

    ``w2`` is the padded row width; sides first, then diagonals.
    """
    d = math.sqrt(2.0)
    offs = np.array([-w2, w2, -1, 1, -w2 - 1, -w2 + 1, w2 - 1, w2 + 1])
    lens = np.array([1.0, 1.0, 1.0, 1.0, d, d, d, d])
    return offs, lens


@njit(cache=True, inline="always")
def _improve(
    flat: F64, cum: F64, pred: I32, a: int, b: int, length: float, ca: float, base: float
) -> float:  # pragma: no cover - numba
    """Reach ``b`` through ``a`` if that is cheaper: its new cost, else −1 (nothing changed).

    ``ca`` is half of ``a``'s cost and ``base`` its cumulative cost; the edge costs
    ``length · (ca + ½·cost_b)``, the order of operations of ``MCP_Geometric``.
    """
    nd = base + length * (ca + 0.5 * flat[b])
    if nd >= cum[b]:
        return -1.0
    cum[b] = nd
    pred[b] = a
    return nd


@njit(cache=True, nogil=True)
def _buckets(  # noqa: C901 (one loop: the kernel's speed is the point)
    cost: F64,
    sources: I32,
    cum: F64,
    pred: I32,
    state: I32,
    width: float,
    nring: int,
    stop: int,
) -> None:  # pragma: no cover - numba
    """Bucket-queue Dijkstra on the padded ``cost`` (see the module docstring).

    Each bucket is a FIFO list: its cells settle in the order they were reached.
    """
    w2 = cost.shape[1]
    flat = cost.ravel()
    n = flat.size
    offs, lens = _neighbours(w2)
    nxt = np.empty(n, dtype=np.int32)
    prv = np.empty(n, dtype=np.int32)
    # state: ≥ 0 the ring slot the cell is queued in, −1 not queued, −2 settled or blocked
    head = np.full(nring, -1, dtype=np.int32)
    tail = np.full(nring, -1, dtype=np.int32)
    inv = 1.0 / width
    mask = nring - 1  # nring is a power of 2
    count = 0
    for s in sources:
        if state[s] == 0:
            continue
        cum[s] = 0.0
        t = tail[0]
        prv[s], nxt[s] = t, -1
        if t >= 0:
            nxt[t] = s
        else:
            head[0] = s
        tail[0] = s
        state[s] = 0
        count += 1
    r = 0
    while count > 0:
        a = head[r]
        if a < 0:
            r = r + 1 if r + 1 < nring else 0
            continue
        na = nxt[a]
        head[r] = na
        if na >= 0:
            prv[na] = -1
        else:
            tail[r] = -1
        state[a] = -2
        count -= 1
        if a == stop:
            break
        ca = 0.5 * flat[a]
        base = cum[a]
        for k in range(8):
            b = a + offs[k]
            old = state[b]
            if old == -2:
                continue
            nd = _improve(flat, cum, pred, a, b, lens[k], ca, base)
            if nd < 0.0:
                continue
            rq = np.int32(np.int64(nd * inv) & mask)
            if old == rq:
                continue
            if old >= 0:  # unlink from its old bucket
                pb, nb = prv[b], nxt[b]
                if pb >= 0:
                    nxt[pb] = nb
                else:
                    head[old] = nb
                if nb >= 0:
                    prv[nb] = pb
                else:
                    tail[old] = pb
            else:
                count += 1
            t = tail[rq]  # append to bucket rq
            prv[b], nxt[b] = t, -1
            if t >= 0:
                nxt[t] = b
            else:
                head[rq] = b
            tail[rq] = b
            state[b] = rq


@njit(cache=True, nogil=True)
def _heap(  # noqa: C901 (one loop: the kernel's speed is the point)
    cost: F64, sources: I32, cum: F64, pred: I32, state: I32, stop: int
) -> None:  # pragma: no cover - numba
    """Indexed binary-heap Dijkstra on the padded ``cost`` (any costs ≥ 0)."""
    w2 = cost.shape[1]
    flat = cost.ravel()
    n = flat.size
    offs, lens = _neighbours(w2)
    heap = np.empty(n, dtype=np.int32)  # cells, heap-ordered by key
    key = np.empty(n, dtype=np.float64)  # their cumulative costs, beside them
    pos = np.full(n, -1, dtype=np.int32)  # a cell's place in the heap (−1: not in it)
    size = 0
    for s in sources:
        if pos[s] >= 0:
            continue
        cum[s] = 0.0
        heap[size], key[size], pos[s] = s, 0.0, size
        size += 1  # all keys 0: already a heap
    while size > 0:
        a = heap[0]
        pos[a] = -1
        state[a] = -2
        if a == stop:  # settled: its cost and path are final
            break
        size -= 1
        if size > 0:  # the last to the root, sifted down
            x, kx = heap[size], key[size]
            i = 0
            while True:
                c = 2 * i + 1
                if c >= size:
                    break
                if c + 1 < size and key[c + 1] < key[c]:
                    c += 1
                if key[c] >= kx:
                    break
                heap[i], key[i] = heap[c], key[c]
                pos[heap[i]] = i
                i = c
            heap[i], key[i], pos[x] = x, kx, i
        ca = 0.5 * flat[a]
        base = cum[a]
        for k in range(8):
            b = a + offs[k]
            if state[b] == -2:
                continue
            nd = _improve(flat, cum, pred, a, b, lens[k], ca, base)
            if nd < 0.0:
                continue
            i = pos[b]
            if i < 0:
                i = size
                size += 1
            while i > 0:  # sift up
                p = (i - 1) >> 1
                if key[p] <= nd:
                    break
                heap[i], key[i] = heap[p], key[p]
                pos[heap[i]] = i
                i = p
            heap[i], key[i], pos[b] = b, nd, i


@njit(cache=True, nogil=True)
def _unpad(cum: F64, pred: I32, h: int, w: int) -> tuple[F64, I32]:  # pragma: no cover
    """The (h, w) interior of the padded results; predecessors as unpadded flat indices."""
    out_c = np.empty((h, w), dtype=np.float64)
    out_p = np.empty((h, w), dtype=np.int32)
    w2 = w + 2
    for i in range(h):
        for j in range(w):
            k = (i + 1) * w2 + j + 1
            out_c[i, j] = cum[k]
            p = pred[k]
            out_p[i, j] = -1 if p < 0 else (p // w2 - 1) * w + (p % w2 - 1)
    return out_c, out_p


def dijkstra(
    cost: npt.ArrayLike,
    sources: Sequence[tuple[int, int]],
    *,
    target: tuple[int, int] | None = None,
) -> tuple[F64, I32]:
    """Cumulative cost from the nearest source and each cell's predecessor.

    Args:
        cost: (H, W) cost of each cell per cell length; inf, NaN or < 0: not traversable.
        sources: (row, col) cells where the cumulative cost is 0 (one on a non-traversable
            cell reaches nothing but itself).
        target: optional (row, col): the search stops once this cell is settled, so its
            ``cum`` and the predecessors back to a source are final; cells settled later
            keep upper bounds (or inf). None: every reachable cell is settled.

    Returns:
        ``cum`` (H, W), the cumulative cost in cell lengths × cost (inf: not reached), and
        ``pred`` (H, W) int32, the flat index ``row·W + col`` of the previous cell on the
        cheapest path from a source (−1 at sources and at cells not reached).

    Raises:
        GridError: ``cost`` is not a 2-D grid or a source lies outside it.
    """
    c = np.asarray(cost, dtype=np.float64)
    if c.ndim != 2:
        raise GridError(f"dijkstra: cost must be a 2-D grid, got shape {c.shape}")
    h, w = c.shape
    src = []
    for r, q in sources:
        if not (0 <= r < h and 0 <= q < w):
            raise GridError(f"dijkstra: source {(r, q)} lies outside the {h}×{w} grid")
        src.append((int(r) + 1) * (w + 2) + int(q) + 1)
    stop = -1
    if target is not None:
        if not (0 <= target[0] < h and 0 <= target[1] < w):
            raise GridError(f"dijkstra: target {tuple(target)} lies outside the {h}×{w} grid")
        stop = (int(target[0]) + 1) * (w + 2) + int(target[1]) + 1
    padded, cum, pred, state, lo, hi = _prepare(c)
    sources_a = np.asarray(src, dtype=np.int32)
    if not math.isfinite(lo):  # nothing traversable
        lo = hi = 1.0
    span = math.ceil(math.sqrt(2.0) * hi / lo) + 3 if lo > 0.0 else MAX_RING + 1
    nring = 1 << max(1, span - 1).bit_length()  # a power of 2 ≥ span
    if nring <= MAX_RING:
        _buckets(padded, sources_a, cum, pred, state, lo * (1.0 - 1e-9), nring, stop)
    else:
        _heap(padded, sources_a, cum, pred, state, stop)
    return _unpad(cum, pred, h, w)


def trace(pred: I32, cell: tuple[int, int]) -> list[tuple[int, int]]:
    """The cells (row, col) from the source to ``cell`` along ``pred`` (:func:`dijkstra`'s)."""
    h, w = pred.shape
    flat = pred.ravel()
    k = int(cell[0]) * w + int(cell[1])
    out = []
    for _ in range(h * w):
        out.append(divmod(k, w))
        k = int(flat[k])
        if k < 0:
            break
    return out[::-1]
