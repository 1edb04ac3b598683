"""The candidate tree of the RHC planner, built once per parameter set by broadcasting.

The tree does not depend on the pose: it is built in the frame of the incoming heading
(x forward, y right, z down) and placed by one rotation and translation per replan.

>>> from corobot_env.baselines.rhc_params import RHCParams
>>> tree = build_tree(RHCParams())
>>> tree.n_nodes, tree.paths.shape          # 7 + 49 + 343 nodes, 343 paths of 3 points
(399, (343, 3))
>>> world = tree.place([0.0, 0.0, 0.0], np.pi / 2)   # facing East
>>> np.round(world[tree.paths[171]], 6).tolist()     # the straight-ahead path (all 0° turns)
[[0.0, 1.0, 0.0], [0.0, 2.0, 0.0], [0.0, 3.0, 0.0]]
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.rhc_params import RHCParams
from corobot_env.core.rotations import wrap_angle

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class CandidateTree:
    """All nodes of the tree, in the frame of the start heading.

    Attributes:
        rel: (n_nodes, 3) node offsets from the start, m: x forward, y right, z down.
        parent: (n_nodes,) index of the node each segment starts from; −1 for the start.
        layer: (n_nodes,) 0-based layer of each node.
        paths: (n_paths, n_layers) node indices, root to leaf; path i's last node is leaf i.
        turn_rad: (n_paths,) summed absolute heading (and climb) changes of each path, rad.
        step_m: layer spacing d, m.
    """

    rel: FloatArray
    parent: IntArray
    layer: IntArray
    paths: IntArray
    turn_rad: FloatArray
    step_m: float

    @property
    def n_nodes(self) -> int:
        """Number of nodes (all layers)."""
        return int(self.rel.shape[0])

    def place(self, start: npt.ArrayLike, heading_rad: float) -> FloatArray:
        """Node positions in NED, m, for a start point (3,) NED and a heading (rad, from North)."""
        c, s = np.cos(heading_rad), np.sin(heading_rad)
        out = np.empty_like(self.rel)
        x, y = self.rel[:, 0], self.rel[:, 1]
        p0 = np.asarray(start, dtype=np.float64)
        out[:, 0] = p0[0] + c * x - s * y
        out[:, 1] = p0[1] + s * x + c * y
        out[:, 2] = p0[2] + self.rel[:, 2]
        return out

    def segment_starts(self, nodes: FloatArray, start: FloatArray, idx: IntArray) -> FloatArray:
        """(k, 3) NED start points of the segments ending at nodes ``idx``."""
        par = self.parent[idx]
        return np.where((par >= 0)[:, None], nodes[np.maximum(par, 0)], start[None, :])


def build_tree(params: RHCParams) -> CandidateTree:
    """Every node of the b-ary tree of ``params``, by broadcasting one layer at a time.

    Headings are relative to the segment reaching each point (the vehicle heading for the
    first layer); in 3-D the flight-path angle accumulates the same way (up positive).
    """
    grid_h, grid_v = np.meshgrid(
        params.heading_offsets_rad, params.climb_offsets_rad, indexing="ij"
    )
    dh, dv = grid_h.ravel(), grid_v.ravel()
    b, d = dh.size, params.step_m
    heading, climb = np.zeros(1), np.zeros(1)
    pos, turn = np.zeros((1, 3)), np.zeros(1)
    rel, parent, layer, turns = [], [], [], []
    first = -1  # global index of the first node of the previous layer (−1: the start)
    for k in range(params.n_layers):
        n_prev = heading.size
        heading = (heading[:, None] + dh[None, :]).ravel()
        climb = (climb[:, None] + dv[None, :]).ravel()
        step = np.stack(
            [np.cos(climb) * np.cos(heading), np.cos(climb) * np.sin(heading), -np.sin(climb)],
            axis=1,
        )
        pos = np.repeat(pos, b, axis=0) + d * step
        turn = (turn[:, None] + (np.abs(dh) + np.abs(dv))[None, :]).ravel()
        rel.append(pos)
        par = np.repeat(np.arange(n_prev) + first, b) if k else np.full(b, -1)
        parent.append(par)
        layer.append(np.full(heading.size, k))
        turns.append(turn)
        first = sum(r.shape[0] for r in rel[:-1])
    offsets = np.cumsum([0] + [r.shape[0] for r in rel])
    leaves = np.arange(b**params.n_layers)
    paths = np.stack(
        [offsets[k] + leaves // b ** (params.n_layers - 1 - k) for k in range(params.n_layers)],
        axis=1,
    )
    return CandidateTree(
        rel=np.concatenate(rel),
        parent=np.concatenate(parent).astype(np.int64),
        layer=np.concatenate(layer).astype(np.int64),
        paths=paths.astype(np.int64),
        turn_rad=turns[-1],
        step_m=d,
    )


def path_costs(
    params: RHCParams,
    tree: CandidateTree,
    nodes: FloatArray,
    goal: FloatArray,
    which: IntArray,
    clearance: FloatArray | None,
) -> FloatArray:
    """Cost J (see :class:`RHCParams`) of the paths ``which`` for placed NED ``nodes``.

    Args:
        params: weights and planarity.
        tree: the template the nodes came from.
        nodes: (n_nodes, 3) NED m.
        goal: (3,) NED m (Down ignored when planar).
        which: (k,) path indices.
        clearance: (n_nodes,) distance of each node to the surface minus the margin, m, or
            None when ``w_clearance`` is 0.
    """
    dims = 2 if params.planar else 3
    pts = nodes[tree.paths[which]][..., :dims]  # (k, L, dims)
    to_goal = np.linalg.norm(pts - goal[:dims], axis=-1)  # (k, L)
    cost = params.w_goal * to_goal[:, -1] ** 2
    if params.w_length:
        k_star = np.argmin(to_goal, axis=1)
        cost = cost + params.w_length * ((k_star + 1) * tree.step_m + to_goal.min(axis=1))
    return _with_shape_terms(params, tree, which, clearance, cost)


def _with_shape_terms(
    params: RHCParams,
    tree: CandidateTree,
    which: IntArray,
    clearance: FloatArray | None,
    cost: FloatArray,
) -> FloatArray:
    """``cost`` plus the terms both costs share: ``w_heading·Σ|Δψ| + w_clearance·Σ shortfall²``."""
    if params.w_heading:
        cost = cost + params.w_heading * tree.turn_rad[which]
    if params.w_clearance and clearance is not None:
        short = np.maximum(0.0, params.clearance_soft_m - clearance[tree.paths[which]])
        cost = cost + params.w_clearance * (short**2).sum(axis=1)
    return np.asarray(cost)


def guided_costs(
    params: RHCParams,
    tree: CandidateTree,
    nodes: FloatArray,
    which: IntArray,
    cost_to_go: Callable[[FloatArray], FloatArray],
    clearance: FloatArray | None,
) -> FloatArray:
    """Guided cost of the paths ``which``: the travel to the goal *through the map*, m.

    ``J = min_k ((k + 1)·d + ctg(P_k)) + w_heading·Σ|Δψ| + w_clearance·Σ shortfall²``, with
    ``ctg`` the cost-to-go on the policy's map (N-E points (…, 2) → m, inf where cut off): the
    thesis's length term with the straight line to B replaced by the way round the obstacles.
    A path none of whose points reaches the goal's component costs inf.
    """
    pts = nodes[tree.paths[which]][..., :2]  # (k, L, 2)
    ctg = np.asarray(cost_to_go(pts), dtype=np.float64)
    along = (np.arange(pts.shape[1]) + 1.0) * tree.step_m
    cost = (ctg + along[None, :]).min(axis=1)
    return _with_shape_terms(params, tree, which, clearance, cost)


def look_headings(
    psi: float, p0: npt.ArrayLike, goal: npt.ArrayLike, turn_deg: float
) -> list[float]:
    """Turn-to-look headings (rad): ψ ± k·``turn_deg`` up to 180°, the goal's side first.

    ``p0`` and ``goal`` are NED points (m); the side is that of the goal's bearing from ψ.
    """
    step = np.radians(turn_deg)
    p, g = np.asarray(p0, dtype=np.float64), np.asarray(goal, dtype=np.float64)
    bearing = float(np.arctan2(g[1] - p[1], g[0] - p[0]))
    side = 1.0 if float(wrap_angle(bearing - psi)) >= 0.0 else -1.0
    out: list[float] = []
    for k in range(1, int(np.floor(np.pi / step + 1e-9)) + 1):
        for s in (side, -side):
            if k * step >= np.pi - 1e-9 and s != side:
                continue  # +180° and −180° are the same heading
            out.append(float(wrap_angle(psi + s * k * step)))
    return out
