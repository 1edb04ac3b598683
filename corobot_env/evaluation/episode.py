"""The one evaluation loop: a policy drives one scenario of an env, measured from the truth.

:func:`run_episode` resets the env on the scenario with the seed, hands the policy its
:class:`~corobot_env.baselines.policy.PolicyContext` (the prior map only when the suite's
``map_access`` is ``"prior"``, the same for every policy), steps until the env terminates or
truncates, and returns one :class:`EpisodeResult`. Positions for the metrics are the env's
**truth** pose (``info["pose_true"]``), never the fused one the policy sees; clearances are
from the truth occupancy (:mod:`.clearance`). ``plan_ms_*`` time every ``policy.act`` call
(wall clock, so the one non-reproducible column).
"""

from __future__ import annotations

import math
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from corobot_env.baselines.policy import Policy, PolicyContext
from corobot_env.core.margins import SAFETY_DISTANCE_M
from corobot_env.envs.kinematics import DiffDriveParams
from corobot_env.evaluation import metrics
from corobot_env.evaluation.clearance import TruthClearance
from corobot_env.evaluation.errors import EvaluationError

if TYPE_CHECKING:
    from corobot_env.worlds.scenarios import Scenario


_TRUTH_CACHE: weakref.WeakKeyDictionary[Any, TruthClearance] = weakref.WeakKeyDictionary()
#: Per-step hook ``on_step(step, obs, action, info)``: ``step`` counts env steps from 1,
#: ``obs``/``info`` are what that ``env.step(action)`` returned.
StepHook = Callable[[int, Any, Any, dict[str, Any]], None]
#: Fields of :class:`EpisodeResult` that are arrays, not CSV columns.
TRACE_FIELDS = ("trajectory", "fused_trajectory")


@dataclass(frozen=True)
class EpisodeResult:
    """One episode's outcome and metrics (SI units; booleans are written as 0/1).

    Attributes:
        policy: registry name of the policy.
        scenario: scenario id; seed: the env/policy seed; split: ``train`` or ``test``.
        suite: suite name; map_access: ``prior`` or ``online``.
        success, collision, timeout, left_map: how it ended (timeout = truncated otherwise).
        steps: control periods run; time_s: simulated time, s.
        path_length_m: true distance driven, m; shortest_m: the suite's proved shortest path, m.
        path_ratio: path_length_m / shortest_m; spl: SPL; barn_score: BARN score.
        min_clearance_m, mean_clearance_m: true footprint-to-truth clearance, m.
        unsafe_time_frac: share of time with clearance below ``safety_distance_m``.
        mean_abs_accel: mean |dv/dt| of the true motion, m/s²; mean_abs_ang_accel: rad/s².
        plan_ms_mean, plan_ms_p95: wall time of ``policy.act``, ms.
        final_goal_m: true distance to the goal at the end, m.
        safety_distance_m: the threshold of ``unsafe_time_frac``, m.
        trajectory: (T + 1, 3) true poses [N m, E m, yaw rad] from the reset on (not in CSV).
        fused_trajectory: (T + 1, 3) the fused (EKF) poses the policy saw, same samples
            (``info["pose_fused"]``, else the observation's ``pose``; not in CSV).
    """

    policy: str
    scenario: str
    seed: int
    split: str
    success: bool
    collision: bool
    timeout: bool
    time_s: float
    path_length_m: float
    shortest_m: float
    path_ratio: float
    spl: float
    barn_score: float
    min_clearance_m: float
    mean_clearance_m: float
    unsafe_time_frac: float
    mean_abs_accel: float
    mean_abs_ang_accel: float
    plan_ms_mean: float
    plan_ms_p95: float
    suite: str = ""
    map_access: str = ""
    left_map: bool = False
    steps: int = 0
    final_goal_m: float = math.nan
    safety_distance_m: float = SAFETY_DISTANCE_M
    trajectory: npt.NDArray[np.float64] = field(
        default_factory=lambda: np.empty((0, 3)), compare=False, repr=False
    )
    fused_trajectory: npt.NDArray[np.float64] = field(
        default_factory=lambda: np.empty((0, 3)), compare=False, repr=False
    )

    @classmethod
    def columns(cls) -> list[str]:
        """CSV column names, in order (every field but the pose traces)."""
        return [f.name for f in fields(cls) if f.name not in TRACE_FIELDS]

    def fused_error_m(self) -> npt.NDArray[np.float64]:
        """(T + 1,) horizontal distance between the fused and the true pose, m."""
        n = min(len(self.trajectory), len(self.fused_trajectory))
        d = self.fused_trajectory[:n, :2] - self.trajectory[:n, :2]
        return np.asarray(np.hypot(d[:, 0], d[:, 1]), dtype=np.float64)

    def row(self) -> dict[str, Any]:
        """The CSV row: booleans as 0/1, floats as they are."""
        out: dict[str, Any] = {}
        for name in self.columns():
            value = getattr(self, name)
            out[name] = int(value) if isinstance(value, bool) else value
        return out


def policy_context(env: Any, scenario: Scenario, map_access: str) -> PolicyContext:
    """What a policy may know about ``env`` and ``scenario`` (same for every policy).

    The env's own ``policy_context(map_access=…)`` when it has one; else the context is
    assembled from the env's drive and LIDAR parameters, control period, the scenario's goal
    and, for ``map_access="prior"``, the world's prior map.
    """
    if map_access not in ("prior", "online"):
        raise EvaluationError(f"map_access={map_access!r} must be 'prior' or 'online'")
    base = getattr(env, "unwrapped", env)
    make = getattr(base, "policy_context", None)
    if callable(make):
        ctx = make(map_access=map_access)
        if isinstance(ctx, PolicyContext):
            return ctx
    drive = _drive(base)
    period = _attr(base, "control_period_s", 0.1)
    goal = tuple(float(x) for x in scenario.goal) if scenario is not None else None
    kwargs: dict[str, Any] = {
        "v_max_mps": drive.max_wheel_speed_mps,
        "track_m": drive.effective_track_m,
        "omega_max_rps": drive.max_yaw_rate_rps,
        "footprint_radius_m": drive.footprint_radius_m,
        "control_period_s": float(period),
        "map_access": map_access,
    }
    kwargs.update(_profile_context(base))
    beams = _attr(base, "beam_angles_rad", None)
    beams = _attr(base, "beam_angles", None) if beams is None else beams
    if beams is not None:
        kwargs["beam_angles_rad"] = np.asarray(beams, dtype=np.float64)
    if goal is not None:
        kwargs["goal_ned"] = goal
    if map_access == "prior":
        kwargs["prior_map"] = base.world.prior()
    return PolicyContext(**kwargs)


def _profile_context(base: Any) -> dict[str, Any]:
    """Context fields from the env's robot profile and LIDAR (empty for an env without them)."""
    out: dict[str, Any] = {}
    lidar = _attr(base, "lidar", None)
    if lidar is not None and hasattr(lidar, "mount_x_m"):
        out["lidar_mount"] = (lidar.mount_x_m, lidar.mount_y_m, lidar.mount_yaw_rad)
        out["range_min_m"] = float(lidar.range_min_m)
        out["range_max_m"] = float(lidar.range_max_m)
    robot = _attr(base, "robot", None)
    if isinstance(robot, str) and robot != "corobot":
        from corobot_env.envs.robots import robot_profile

        profile = robot_profile(robot)
        out["robot"] = robot
        out["footprint_radius_m"] = profile.planner_radius_m
        out["safety_margin_m"] = profile.safety_margin_m
        out["cruise_speed_mps"] = profile.cruise_speed_mps
        out["max_wheel_accel_mps2"] = _drive(base).max_wheel_accel_mps2
    return out


def _attr(base: Any, name: str, default: Any) -> Any:
    """``base.name``, else ``base.config.name``, else the default."""
    value = getattr(base, name, None)
    if value is None:
        value = getattr(getattr(base, "config", None), name, None)
    return default if value is None else value


def _drive(base: Any) -> DiffDriveParams:
    for name in ("drive", "drive_params", "vehicle"):
        value = _attr(base, name, None)
        if isinstance(value, DiffDriveParams):
            return value
    return DiffDriveParams()


def truth_clearance(env: Any) -> TruthClearance:
    """The footprint-to-truth clearance of the env's world (cached per world object)."""
    base = getattr(env, "unwrapped", env)
    world = getattr(base, "world", None)
    grid = getattr(world, "truth", None)
    if grid is None:
        raise EvaluationError(
            f"{type(base).__name__} exposes no world.truth grid: clearances need the truth"
        )
    cached = _TRUTH_CACHE.get(world)
    if cached is None:
        drive = _drive(base)
        cached = TruthClearance(grid, drive.length_m, drive.width_m)
        _TRUTH_CACHE[world] = cached
    return cached


def _truth_pose(info: dict[str, Any], base: Any) -> npt.NDArray[np.float64]:
    for key in ("pose_true", "truth_pose", "true_pose"):
        if key in info:
            return np.asarray(info[key], dtype=np.float64).reshape(-1)[:3]
    truth = info.get("truth")
    if isinstance(truth, dict) and "pose" in truth:
        return np.asarray(truth["pose"], dtype=np.float64).reshape(-1)[:3]
    raise EvaluationError(
        f"the env's info has no truth pose (keys: {sorted(info)}); metrics need info['pose_true']"
    )


def _fused_pose(obs: Any, info: dict[str, Any]) -> npt.NDArray[np.float64]:
    """The fused pose the policy saw: ``info["pose_fused"]``, else the observation's ``pose``."""
    pose = info.get("pose_fused")
    if pose is None and isinstance(obs, dict):
        pose = obs.get("pose")
    if pose is None:
        return np.full(3, np.nan)
    return np.asarray(pose, dtype=np.float64).reshape(-1)[:3]


def run_episode(
    env: Any,
    policy: Policy,
    scenario: Scenario,
    seed: int,
    *,
    map_access: str = "prior",
    policy_name: str = "",
    suite: str = "",
    safety_distance_m: float = SAFETY_DISTANCE_M,
    context: PolicyContext | None = None,
    on_step: StepHook | None = None,
) -> EpisodeResult:
    """Run ``policy`` on ``scenario`` (a suite entry) in ``env`` with ``seed``; measure it.

    Args:
        env: a ``Corobot-RHC-v0`` env (or one with its observation and ``info`` keys).
        policy: anything with the :class:`~corobot_env.baselines.policy.Policy` protocol.
        scenario: a :class:`~corobot_env.worlds.scenarios.Scenario` (id, split, start, goal,
            shortest_m).
        seed: seeds ``env.reset`` and ``policy.reset``.
        map_access: the suite's ``"prior"`` or ``"online"``.
        policy_name: recorded in the result (default: the policy's class name).
        suite: recorded in the result.
        safety_distance_m: threshold of ``unsafe_time_frac``, m.
        context: overrides :func:`policy_context`.
        on_step: called after every ``env.step`` as ``on_step(step, obs, action, info)``
            (``step`` from 1; e.g. a demo's overlay or progress). Outside the ``act`` timing;
            it must not change the env or the policy if the result is to stay reproducible.
    """
    options: dict[str, Any] = {"scenario": scenario}
    if getattr(scenario, "world", ""):  # a scenario on its own world (e.g. a BARN suite's)
        options["world"] = scenario.world
    obs, info = env.reset(seed=int(seed), options=options)
    base = getattr(env, "unwrapped", env)
    _check_scenario_world(base, scenario)
    ctx = context if context is not None else policy_context(env, scenario, map_access)
    policy.reset(seed=int(seed), context=ctx)
    poses, fused = [_truth_pose(info, base)], [_fused_pose(obs, info)]
    act_ms: list[float] = []
    terminated = truncated = collision = left = success = False
    while not (terminated or truncated):
        t0 = time.perf_counter()
        action = policy.act(obs)
        act_ms.append(1e3 * (time.perf_counter() - t0))
        obs, _, terminated, truncated, info = env.step(action)
        poses.append(_truth_pose(info, base))
        fused.append(_fused_pose(obs, info))
        collision = collision or bool(info.get("collision", False))
        left = left or bool(info.get("left_map", False))
        success = bool(info.get("is_success", False))
        if on_step is not None:
            on_step(len(act_ms), obs, action, info)
    names = (policy_name or type(policy).__name__, suite, map_access, int(seed))
    outcome = (success and not collision, collision, left, act_ms)
    truth = truth_clearance(env)
    result = _result(np.array(poses), ctx, scenario, truth, outcome, names, safety_distance_m)
    return replace(result, fused_trajectory=np.array(fused))


def _check_scenario_world(base: Any, scenario: Any) -> None:
    """Raise when a scenario names its world's hash and the env's world is another."""
    want = getattr(scenario, "world_hash", "")
    world = getattr(base, "world", None)
    have = getattr(getattr(world, "meta", None), "world_hash", None)
    if want and have is not None and have != want:
        raise EvaluationError(
            f"scenario {scenario.id!r}: world {scenario.world!r} has hash {have}, but the "
            f"scenario was made on {want}; regenerate the suite"
        )


def _result(
    traj: npt.NDArray[np.float64],
    ctx: PolicyContext,
    scenario: Scenario,
    truth: TruthClearance,
    outcome: tuple[bool, bool, bool, list[float]],
    names: tuple[str, str, str, int],
    safety_distance_m: float,
) -> EpisodeResult:
    success, collision, left, act_ms = outcome
    dt = ctx.control_period_s
    steps = traj.shape[0] - 1
    time_s = steps * dt
    length = metrics.path_length_m(traj)
    shortest = float(scenario.shortest_m)
    clear = truth.footprint_clearance(traj)
    acc, ang = metrics.mean_abs_accelerations(traj, dt)
    goal = np.asarray(scenario.goal, dtype=np.float64)[:2]
    return EpisodeResult(
        policy=names[0],
        scenario=str(scenario.id),
        seed=names[3],
        split=str(getattr(scenario, "split", "")),
        success=success,
        collision=collision,
        timeout=not (success or collision or left),
        time_s=time_s,
        path_length_m=length,
        shortest_m=shortest,
        path_ratio=metrics.path_ratio(length, shortest),
        spl=metrics.spl(success, shortest, length),
        barn_score=metrics.barn_score(success, shortest, time_s, ctx.v_max_mps),
        min_clearance_m=float(clear.min()),
        mean_clearance_m=float(clear.mean()),
        unsafe_time_frac=metrics.unsafe_time_frac(clear, safety_distance_m),
        mean_abs_accel=acc,
        mean_abs_ang_accel=ang,
        plan_ms_mean=float(np.mean(act_ms)) if act_ms else math.nan,
        plan_ms_p95=metrics.percentile(act_ms, 95.0),
        suite=names[1],
        map_access=names[2],
        left_map=left,
        steps=steps,
        final_goal_m=float(np.hypot(*(goal - traj[-1, :2]))),
        safety_distance_m=safety_distance_m,
        trajectory=traj,
    )
