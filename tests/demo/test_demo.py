"""`corobot demo`: configuration, the recording wrapper, outputs on the small-test world."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from corobot_env.baselines import RHCPolicy
from corobot_env.baselines.rhc_policy import RHCPolicyParams
from corobot_env.cli import main
from corobot_env.demo import DemoError
from corobot_env.demo.config import THESIS_TREE, DemoConfig
from corobot_env.demo.run import _jsonable, resolve
from corobot_env.demo.trace import TracingPolicy

SUMMARY_KEYS = {
    "success",
    "collisions",
    "time_s",
    "path_length_m",
    "min_clearance_m",
    "replans",
    "replan_ms_median",
    "replan_ms_p95",
    "map_insert_ms_median",
    "plan_goal_offset_m",
}
FIGURES = ("closed_loop_panels.png", "closed_loop.png")


# ------------------------------------------------------------------ configuration
def test_the_default_is_the_thesis_closed_loop() -> None:
    cfg = DemoConfig()
    p = cfg.rhc_params()
    assert (p.n_p, p.n_c, p.step_m, p.cone_deg, p.resolution_deg) == (4, 2, 1.0, 90.0, 15.0)
    assert p.n_paths == 7**3 and p.branches == 7
    assert THESIS_TREE == {
        "n_p": 4,
        "n_c": 2,
        "step_m": 1.0,
        "cone_deg": 90.0,
        "resolution_deg": 15.0,
    }
    setup = resolve(cfg)
    assert setup.world == "freiburg-campus" and setup.map_access == "prior"
    assert setup.scenario.id == "thesis-A-B"
    # B = A + (−10, −10) m, the thesis's goal relative to its start (the suite snaps to cells).
    a, b = np.array(setup.scenario.start[:2]), np.array(setup.scenario.goal)
    assert np.allclose(b - a, [-10.0, -10.0], atol=0.5)


def test_any_suite_entry_resolves_and_unknown_ones_say_what_exists() -> None:
    setup = resolve(DemoConfig(scenario="thesis:thesis-train-003", map_access="online"))
    assert setup.scenario.id == "thesis-train-003" and setup.map_access == "online"
    assert resolve(DemoConfig(suite="campus-easy")).scenario.split == "test"
    with pytest.raises(DemoError, match="no scenario 'nope'"):
        resolve(DemoConfig(scenario="nope"))
    with pytest.raises(DemoError, match="neither a shipped suite"):
        resolve(DemoConfig(suite="no-such-suite"))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"map_access": "offline"}, "map_access='offline'"),
        ({"prior_map": "truth"}, "prior_map='truth'"),
        ({"online_map": "octomap"}, "online_map='octomap'"),
        ({"seed": -1}, "seed=-1"),
        ({"max_steps": 0}, "max_steps=0"),
        ({"safety_margin_m": math.nan}, "safety_margin_m=nan"),
        ({"goal_tolerance_m": 0.0}, "goal_tolerance_m=0.0"),
        ({"panels": (0.5, 1.5)}, "panels="),
        ({"start": (0.0, 0.0, 0.0)}, "start/goal need world"),
        ({"world": "small-test", "start": (0.0, 0.0, 0.0)}, "give both start and goal"),
        ({"world": "small-test", "start": (0.0, math.inf, 0.0), "goal": (1.0, 1.0)}, "start="),
    ],
)
def test_bad_options_raise_a_clear_demo_error(changes: dict, message: str) -> None:
    with pytest.raises(DemoError, match=message.replace("(", r"\(").replace(")", r"\)")):
        DemoConfig(**changes)


def test_the_summary_is_strict_json() -> None:
    data = _jsonable({"a": math.nan, "b": [np.float64(1.5), math.inf], "c": np.int64(3)})
    assert data == {"a": None, "b": [1.5, None], "c": 3}
    json.dumps(data, allow_nan=False)


# ------------------------------------------------------------------ recording wrapper
def _obs(goal_range: float, bearing: float) -> dict[str, np.ndarray]:
    scan = np.full(1081, 30.0, np.float32)
    scan[500:580] = 2.0  # a wall 2 m ahead
    valid = (scan < 30.0).astype(np.float32)
    return {
        "scan": scan,
        "scan_valid": valid,
        "pose": np.array([0.0, 0.0, 0.3], np.float32),
        "velocity": np.zeros(2, np.float32),
        "goal": np.array([goal_range, bearing], np.float32),
    }


def test_the_tracing_wrapper_changes_nothing_the_policy_does() -> None:
    plain, traced = RHCPolicy(), TracingPolicy(RHCPolicy())
    plain.reset()
    traced.reset()
    steps = []
    traced.on_step = steps.append
    for k in range(12):
        obs = _obs(6.0 - 0.1 * k, 0.2)
        np.testing.assert_array_equal(plain.act(obs), traced.act(obs))
    assert steps == list(range(12))
    assert traced.fused.shape == (12, 3) and np.allclose(traced.fused[:, 2], 0.3)
    assert len(traced.plan_steps) == len(traced.policy.plans) == plain.stats.replans
    assert traced.plan_steps[0] == 0 and traced.plan_steps == sorted(traced.plan_steps)
    np.testing.assert_array_equal(traced.overlay().planned, plain.overlay().planned)


# ------------------------------------------------------------------ outputs (small world)
@pytest.fixture(scope="module")
def small_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path]:
    out = tmp_path_factory.mktemp("demo-small")
    argv = [
        "demo",
        "--world",
        "small-test",
        "--seed",
        "0",
        "--out",
        str(out),
        "--quiet",
        "--max-steps",
        "400",
        "--panels",
        "0.5,1",
        "--no-animation",
    ]
    return main(argv), out


def test_the_demo_writes_the_summary_and_figures(small_run: tuple[int, Path]) -> None:
    rc, out = small_run
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) >= SUMMARY_KEYS
    assert rc == (0 if summary["success"] else 1)
    assert summary["success"] and summary["collisions"] == 0
    assert summary["map_access"] == "prior" and summary["map_insert_ms_median"] is None
    assert summary["replans"] >= 1 and 0.0 < summary["replan_ms_median"] < 1000.0
    assert summary["replan_ms_p95"] >= summary["replan_ms_median"]
    assert summary["min_clearance_m"] > 0.0 and summary["path_length_m"] > 1.0
    assert 0.0 <= summary["plan_goal_offset_m"] <= summary["planner"]["goal_search_m"] == 0.5
    assert summary["figures"] == list(FIGURES)
    for name in FIGURES:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_the_trace_matches_the_summary(small_run: tuple[int, Path]) -> None:
    _, out = small_run
    summary = json.loads((out / "summary.json").read_text())
    with np.load(out / "trace.npz") as z:
        true, fused = z["true_pose"], z["fused_pose"]
        steps, counts, status = z["plan_step"], z["plan_n_points"], z["plan_status"]
        goals, dt = z["plan_goal_ne"], float(z["dt_s"])
    assert true.shape == (summary["steps"] + 1, 3) and fused.shape == (summary["steps"], 3)
    assert math.isclose(summary["time_s"], summary["steps"] * dt, abs_tol=1e-6)
    length = float(np.sum(np.hypot(*np.diff(true[:, :2], axis=0).T)))
    assert math.isclose(length, summary["path_length_m"], abs_tol=2e-3)
    assert len(steps) == len(counts) == len(status) == summary["replans"]
    assert goals.shape == (summary["replans"], 2)
    assert math.isclose(
        float(np.hypot(*(goals[-1] - summary["goal"]))), summary["plan_goal_offset_m"], abs_tol=1e-4
    )
    assert np.linalg.norm(true[-1, :2] - summary["goal"]) <= 0.3 + 1e-9  # success radius


def test_the_cli_reports_bad_input_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--scenario", "nope", "--quiet", "--out", "unused"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no scenario 'nope'" in err[0]


def test_the_animation_is_a_gif(tmp_path: Path) -> None:
    from corobot_env.demo.run import run_demo

    cfg = DemoConfig(
        world="small-test", seed=0, max_steps=60, progress=False, animation_frames=3, panels=(1.0,)
    )
    result = run_demo(cfg, tmp_path)
    gif = tmp_path / "closed_loop.gif"
    assert gif in result.files and gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    assert result.summary["timeout"] and not result.summary["success"]  # 6 s is too short


# ------------------------------------------------------------------ scan-to-map localization
def _structure(rng: np.random.Generator) -> np.ndarray:
    """Walls of a room with posts: points every 2 cm, NED (z = 0)."""
    t = np.arange(0.0, 1.0, 0.002)[:, None]
    walls = [np.hstack([-6 + 12 * t, np.full_like(t, e)]) for e in (-5.0, 5.0)]
    walls += [np.hstack([np.full_like(t, n), -5 + 10 * t]) for n in (-6.0, 6.0)]
    posts = [
        c + 0.1 * np.hstack([np.cos(7 * t), np.sin(7 * t)]) for c in rng.uniform(-4, 4, (6, 2))
    ]
    pts = np.concatenate(walls + posts)
    return np.column_stack([pts, np.zeros(len(pts))])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_scan_match_recovers_an_offset_pose(seed: int) -> None:
    from corobot_env.baselines.localize import ScanMatcher, compose, inverse
    from corobot_env.baselines.maps import PointClearanceMap

    rng = np.random.default_rng(seed)
    pts = _structure(rng)
    truth = np.array([rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-np.pi, np.pi)])
    seen = pts[rng.choice(len(pts), 400, replace=False), :2]
    body = np.column_stack([seen, np.zeros(len(seen))])
    inv = inverse(truth)
    body = np.array([compose(inv, np.array([p[0], p[1], 0.0]))[:2] for p in body])
    body += rng.normal(0.0, 0.01, body.shape)  # 1 cm range noise
    guess = truth + np.array([0.25, -0.2, np.radians(4.0)])
    found = ScanMatcher().match(PointClearanceMap(pts, planar=True), body, guess)
    assert found.ok and found.rms_m < 0.03
    assert np.hypot(*(found.pose[:2] - truth[:2])) < 0.02
    assert abs(np.angle(np.exp(1j * (found.pose[2] - truth[2])))) < np.radians(0.5)


def test_a_scan_far_from_the_map_is_not_matched() -> None:
    from corobot_env.baselines.localize import ScanMatcher
    from corobot_env.baselines.maps import PointClearanceMap

    m = PointClearanceMap(_structure(np.random.default_rng(0)), planar=True)
    body = np.column_stack([np.linspace(20, 30, 100), np.full(100, 20.0)])  # nothing there
    found = ScanMatcher().match(m, body, np.zeros(3))
    assert not found.ok


def test_se2_compose_and_inverse_round_trip() -> None:
    from corobot_env.baselines.localize import compose, inverse

    a, b = np.array([1.0, -2.0, 0.7]), np.array([0.3, 0.4, -2.9])
    np.testing.assert_allclose(compose(inverse(a), compose(a, b)), b, atol=1e-12)
    np.testing.assert_allclose(compose(a, inverse(a)), np.zeros(3), atol=1e-12)


def test_localization_is_on_by_default_and_validated() -> None:
    assert DemoConfig().localize == "scan" and DemoConfig(localize="none").localize == "none"
    with pytest.raises(DemoError, match="localize='gps'"):
        DemoConfig(localize="gps")


def test_the_online_map_option_reaches_the_policy() -> None:
    import argparse

    from corobot_env.baselines.rhc_policy import RHCPolicyParams
    from corobot_env.cli.demo import _config, add_arguments

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    config = _config(parser.parse_args(["--map", "online", "--online-map", "terrain"]))
    assert isinstance(config, DemoConfig) and config.online_map == "terrain"
    assert config.policy_settings().online_map == "terrain"
    assert DemoConfig().policy_settings().online_map == RHCPolicyParams().online_map == "points"
    with pytest.raises(SystemExit):
        parser.parse_args(["--online-map", "octomap"])


def test_the_small_run_planned_on_a_localized_pose(small_run: tuple[int, Path]) -> None:
    _, out = small_run
    s = json.loads((out / "summary.json").read_text())
    every = RHCPolicyParams().localizer.every  # the policy matches every k-th scan
    assert s["localize"] == "scan" and s["localizer_matches"][0] >= 0.9 * s["steps"] / every
    assert s["planner_pose_error_m_max"] < 0.05
    with np.load(out / "trace.npz") as z:
        used, true = z["used_pose"], z["true_pose"]
    err = np.hypot(*(used[:, :2] - true[: len(used), :2]).T)
    assert np.isclose(err.max(), s["planner_pose_error_m_max"], atol=1e-4)


def test_a_start_off_the_world_is_a_demo_error() -> None:
    from corobot_env.demo.run import run_demo

    cfg = DemoConfig(world="small-test", start=(500.0, 500.0, 0.0), goal=(1.0, 1.0), progress=False)
    with pytest.raises(DemoError, match=r"start \(500\.000, 500\.000\) m NED is off the map"):
        run_demo(cfg)
