"""The global plan as an observation: the prior map's cost-to-go field, read in the robot frame.

A learned local planner that must find detours from a scan alone learns little in the env steps
this machine affords; the planners that solve the hard suites (guided RHC, MPPI) follow the
global planner's cost-to-go field over the **prior map** and use the LIDAR for local avoidance.
With ``[plan] enabled = true`` the policy gets the same information the guided RHC gets: at the
episode's first observation the field to the goal is built once on the prior map
(:class:`~corobot_env.baselines.global_plan.GlobalPlanner`, the world's policy rule), and every
step adds the key ``plan`` (float32, :data:`PLAN_DIM`) to the observation:

| index | value |
| --- | --- |
| 0 | 1 when the robot's cell (or a cell within 1 m) is on the field, else 0 |
| 1 | cost-to-go (m, inflation-weighted) ``min(c, ctg_clip_m) / ctg_clip_m`` |
| 2 | detour ratio ``(c / straight − 1) / 2`` clipped to 0..1 (0: the straight way is the plan) |
| 3, 4 | sin, cos of the body-frame bearing (right +) of the point ``lookahead_m[0]`` down field |
| 5, 6 | the same for ``lookahead_m[1]`` |

Off the field (cut off, or outside its box) the flag is 0, the cost-to-go 1 and both bearings
the goal's. The goal (N-E m) and the start come from the first observation (fused pose, goal
range and bearing: :func:`~corobot_env.baselines.policy.goal_ned`), so the training wrapper and
the deployed policy (:class:`~.sb3_policy.SB3Policy`, which reads ``context.prior_map``) compute
the key from the same inputs with the same code (:class:`PlanTracker`).

Reward shaping (``shaping = true``): the env's ``progress`` term rewards the reduction of the
straight-line distance, which points into dead ends; the wrapper adds
``w_progress · (Δ cost-to-go − Δ goal range)`` (both from the fused pose; the reduction of the
cost-to-go replaces that of the straight distance up to the fused-vs-true difference), clipped
to ±``shaping_clip_m`` per step (a jump onto or off the field). The terms are in
``info["plan_reward_terms"]`` (``plan_progress``, ``goal_range_progress``, m). The env's own
named terms stay as they are (the batched adapter does not forward ``info["reward_terms"]``).

Reverse penalty (``reverse_weight`` > 0): the UTM-30LX sees 270° forward, so driving backwards
along the field is driving blind; the wrapper subtracts ``reverse_weight · reverse`` per step,
``reverse = max(0, −(left + right) / 2)`` of the step's normalised wheel command (0..1), in
``info["plan_reward_terms"]["reverse"]``.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Any

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.grid_dijkstra import njit
from corobot_env.baselines.rl.config import PlanParams
from corobot_env.baselines.rl.errors import RLError

try:
    from stable_baselines3.common.vec_env import VecEnvWrapper
except ImportError:  # pragma: no cover - the rl extra is not installed
    VecEnvWrapper = object  # type: ignore[assignment,misc]

PLAN_DIM = 7
PLAN_KEY = "plan"
F64 = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]


def plan_space() -> Any:
    """The ``plan`` key's Box space (all features in −1..1)."""
    from gymnasium import spaces

    return spaces.Box(-1.0, 1.0, shape=(PLAN_DIM,), dtype=np.float32)


def with_plan(observation_space: Any) -> Any:
    """The env's ``Dict`` space plus the ``plan`` key (unchanged when it has one)."""
    from gymnasium import spaces

    subs = dict(observation_space.spaces)
    subs.setdefault(PLAN_KEY, plan_space())
    return spaces.Dict(subs)


_NB = np.array([[-1, -1], [-1, 0], [-1, 1], [0, -1], [0, 1], [1, -1], [1, 0], [1, 1]])
_STEP = np.hypot(_NB[:, 0], _NB[:, 1]).astype(np.float64)


@njit(cache=True, nogil=True)
def _on_field(ctg: F64, i: int, j: int, near_cells: int) -> tuple[int, int]:  # pragma: no cover
    """Cell (i, j) when its cost-to-go is finite, else the nearest such within ``near_cells``.

    (-1, -1) when there is none.
    """
    h, w = ctg.shape
    if 0 <= i < h and 0 <= j < w and np.isfinite(ctg[i, j]):
        return i, j
    best, si, sj = 1 << 30, -1, -1
    for a in range(max(0, i - near_cells), min(h, i + near_cells + 1)):
        for b in range(max(0, j - near_cells), min(w, j + near_cells + 1)):
            d = (a - i) ** 2 + (b - j) ** 2
            if d < best and np.isfinite(ctg[a, b]):
                best, si, sj = d, a, b
    return si, sj


@njit(cache=True, nogil=True)
def _descend(
    ctg: F64, si: int, sj: int, l1_cells: float, l2_cells: float
) -> tuple[int, int, int, int]:  # pragma: no cover - numba
    """The first cells ≥ ``l1_cells`` and ≥ ``l2_cells`` (cell units) from (si, sj) down the field.

    Steepest descent over the 8 neighbours (the largest drop per metre, as
    :func:`~corobot_env.baselines.rhc_guided.descend`); the goal's cell when it comes first.
    """
    h, w = ctg.shape
    ci, cj, i1, j1 = si, sj, -1, -1
    for _ in range(4 * int(l2_cells) + 8):
        bi, bj, bd = -1, -1, 0.0
        for k in range(8):
            a, b = ci + _NB[k, 0], cj + _NB[k, 1]
            if 0 <= a < h and 0 <= b < w and (ctg[ci, cj] - ctg[a, b]) / _STEP[k] > bd:
                bi, bj, bd = a, b, (ctg[ci, cj] - ctg[a, b]) / _STEP[k]
        if bi < 0:
            break  # the goal's cell
        ci, cj = bi, bj
        r2 = (ci - si) ** 2 + (cj - sj) ** 2
        if i1 < 0 and r2 >= l1_cells * l1_cells:
            i1, j1 = ci, cj
        if r2 >= l2_cells * l2_cells:
            break
    if i1 < 0:
        i1, j1 = ci, cj
    return i1, j1, ci, cj


class PlanTracker:
    """One robot's field for the current episode and the ``plan`` features it gives.

    Args:
        params: the ``[plan]`` settings.
        cache: shared LRU of fields (key: prior map, start and goal rounded), or None.
    """

    def __init__(self, params: PlanParams, cache: FieldCache | None = None) -> None:
        self.params = params
        self.cache = cache if cache is not None else FieldCache(params.cache_size)
        self.field: Any = None
        self.goal = np.zeros(2)
        self.last_ctg = math.nan
        self.last_range = math.nan

    def start(self, prior_map: Any, observation: Any) -> None:
        """Build (or fetch) the field of the episode that ``observation`` starts."""
        from corobot_env.baselines.policy import goal_ned

        if prior_map is None:
            raise RLError(
                "a policy trained with the plan observation needs the prior map "
                "(map_access 'prior': the suite's, or PolicyContext(prior_map=...)); on a "
                "suite without one use a scan-only policy, e.g. --policy ppo:ppo-campus-easy"
            )
        pose = np.asarray(observation["pose"], dtype=np.float64)
        self.goal = goal_ned(observation)
        self.field = self.cache.get(prior_map, pose[:2], self.goal)
        self.last_ctg = math.nan
        self.last_range = math.nan

    def features(self, observation: Any) -> tuple[F32, float]:
        """(``plan`` features (:data:`PLAN_DIM`,), cost-to-go m or inf) at the observation."""
        p = self.params
        pose = np.asarray(observation["pose"], dtype=np.float64)
        goal_b = float(np.asarray(observation["goal"], dtype=np.float64)[1])
        out = np.zeros(PLAN_DIM, dtype=np.float32)
        f = self.field
        if f is None:
            raise RLError("PlanTracker.features before start()")
        g = f.grid
        res = float(g.resolution_m)
        cell = np.floor((pose[:2] - g.origin_ne) / res).astype(np.int64)
        si, sj = _on_field(f.ctg_m, int(cell[0]), int(cell[1]), max(1, round(p.near_m / res)))
        if si < 0:
            out[1] = 1.0
            out[3], out[4] = math.sin(goal_b), math.cos(goal_b)
            out[5], out[6] = out[3], out[4]
            return out, math.inf
        i1, j1, i2, j2 = _descend(f.ctg_m, si, sj, p.lookahead_m[0] / res, p.lookahead_m[1] / res)
        c = float(f.ctg_m[si, sj])
        straight = max(float(np.hypot(*(self.goal - pose[:2]))), 0.5)
        out[0] = 1.0
        out[1] = min(c, p.ctg_clip_m) / p.ctg_clip_m
        out[2] = min(max((c / straight - 1.0) / 2.0, 0.0), 1.0)
        for k, (a, b) in enumerate(((i1, j1), (i2, j2))):
            centre = g.origin_ne + (np.array([a, b], dtype=np.float64) + 0.5) * res
            d = centre - pose[:2]
            near = float(np.hypot(*d)) < 1e-6
            bearing = goal_b if near else math.atan2(d[1], d[0]) - pose[2]
            out[3 + 2 * k], out[4 + 2 * k] = math.sin(bearing), math.cos(bearing)
        return out, float(c)

    def shaping(self, ctg: float, goal_range: float) -> tuple[float, float]:
        """(plan progress m, goal-range progress m) since the last call of this episode."""
        prev_c, prev_r = self.last_ctg, self.last_range
        self.last_ctg, self.last_range = ctg, goal_range
        if not (math.isfinite(prev_c) and math.isfinite(ctg)):
            return 0.0, 0.0
        clip = self.params.shaping_clip_m
        return max(-clip, min(clip, prev_c - ctg)), max(-clip, min(clip, prev_r - goal_range))


class FieldCache:
    """LRU of cost-to-go fields: (prior map, start rounded to 2 m, goal to 0.25 m) → field."""

    def __init__(self, size: int = 256) -> None:
        self.size = max(1, int(size))
        self._fields: OrderedDict[tuple[int, int, int, int, int], Any] = OrderedDict()
        self.builds = 0

    def get(self, prior_map: Any, start_ne: F64, goal_ne: F64) -> Any:
        """The field to ``goal_ne`` over a box holding ``start_ne`` (built on a miss)."""
        key = (
            id(prior_map),
            round(float(start_ne[0]) / 2.0),
            round(float(start_ne[1]) / 2.0),
            round(float(goal_ne[0]) * 4.0),
            round(float(goal_ne[1]) * 4.0),
        )
        hit = self._fields.get(key)
        if hit is not None:
            self._fields.move_to_end(key)
            return hit[1]
        from corobot_env.baselines.global_plan import GlobalPlanner
        from corobot_env.worlds.generate import prior_margin_m

        field = GlobalPlanner().field(prior_map, start_ne, goal_ne, margin_m=prior_margin_m())
        self.builds += 1
        self._fields[key] = (prior_map, field)  # the map is kept so its id stays unique
        if len(self._fields) > self.size:
            self._fields.popitem(last=False)
        return field


def world_getter(venv: Any) -> Any:
    """``i → world`` of robot ``i`` of a Dummy or batched VecEnv (RLError otherwise)."""
    from corobot_env.baselines.rl.batched import BatchedVecEnv

    if isinstance(venv, BatchedVecEnv):
        base = getattr(venv.venv, "unwrapped", venv.venv)
        return lambda i: base.worlds[i]
    envs = getattr(venv, "envs", None)
    if envs is not None:
        return lambda i: envs[i].unwrapped.world
    raise RLError(
        "the plan observation needs vec_env 'batched' or 'dummy' (the prior map of each robot "
        "is read in this process)"
    )


class PlanObservation(VecEnvWrapper):
    """Adds the ``plan`` key to every observation and (optionally) the cost-to-go shaping.

    Args:
        venv: a Dummy or batched VecEnv of ``Corobot-RHC-v0`` (under any randomiser).
        params: the ``[plan]`` settings.
        progress_weight: the reward's ``progress`` weight (the shaping's scale).
    """

    def __init__(self, venv: Any, params: PlanParams, progress_weight: float = 1.0) -> None:
        super().__init__(venv, observation_space=with_plan(venv.observation_space))
        self.params, self.weight = params, float(progress_weight)
        self.world_of = world_getter(venv)
        self.cache = FieldCache(params.cache_size)
        self.trackers = [PlanTracker(params, self.cache) for _ in range(self.num_envs)]
        self.reverse = np.zeros(self.num_envs)

    def step_async(self, actions: np.ndarray) -> None:
        """Keep each robot's reverse command (the penalty's term), then step."""
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1)
        self.reverse = np.maximum(0.0, -a.mean(axis=1))
        self.venv.step_async(actions)

    def _row(self, obs: dict[str, np.ndarray], i: int) -> dict[str, np.ndarray]:
        return {k: v[i] for k, v in obs.items()}

    def _start(self, obs: dict[str, np.ndarray], i: int) -> None:
        row = self._row(obs, i)
        self.trackers[i].start(self.world_of(i).prior(), row)

    def _features(self, obs: dict[str, Any]) -> tuple[F32, F64]:
        n = self.num_envs
        feats = np.zeros((n, PLAN_DIM), dtype=np.float32)
        ctg = np.full(n, np.inf)
        for i in range(n):
            feats[i], ctg[i] = self.trackers[i].features(self._row(obs, i))
        return feats, ctg

    def reset(self) -> Any:
        """Reset; every robot's field built for its first observation."""
        obs: Any = self.venv.reset()
        for i in range(self.num_envs):
            self._start(obs, i)
        feats, ctg = self._features(obs)
        for i in range(self.num_envs):
            self.trackers[i].shaping(ctg[i], float(obs["goal"][i, 0]))
        obs[PLAN_KEY] = feats
        return obs

    def step_wait(self) -> Any:
        """Step; the ended episodes' last views get their plan, then the new fields are built."""
        obs: Any
        obs, rew, dones, infos = self.venv.step_wait()
        rew = np.array(rew, dtype=np.float32, copy=True)
        feats = np.zeros((self.num_envs, PLAN_DIM), dtype=np.float32)
        for i in range(self.num_envs):
            tr = self.trackers[i]
            last = infos[i].get("terminal_observation") if dones[i] else None
            view = last if isinstance(last, dict) else self._row(obs, i)
            f, c = tr.features(view)
            dc, dr = tr.shaping(c, float(np.asarray(view["goal"])[0]))
            if self.params.shaping:
                rew[i] += self.weight * (dc - dr)
            rew[i] -= self.params.reverse_weight * self.reverse[i]
            infos[i]["plan_reward_terms"] = {
                "plan_progress": dc,
                "goal_range_progress": dr,
                "reverse": float(self.reverse[i]),
            }
            if isinstance(last, dict):
                last[PLAN_KEY] = f
                self._start(obs, i)
                f2, c2 = tr.features(self._row(obs, i))
                tr.shaping(c2, float(obs["goal"][i, 0]))
                f = f2
            feats[i] = f
        obs[PLAN_KEY] = feats
        return obs, rew, dones, infos
