"""The env's physics, sensing, episode ends, bad input and rendering on small known worlds."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import corobot_env  # noqa: F401
from corobot_env.envs import EnvError
from corobot_env.envs.rewards import TERMS, RewardWeights, total_reward
from corobot_env.fusion.cloud import PointCloud
from corobot_env.fusion.types import Trajectory


def corridor_cloud(path: Path, right_m: float = 1.025, left_m: float = 3.025) -> Path:
    """A CLOUD.npz of a North-South corridor seen from 9 scans along its axis.

    Walls at E = +right_m and E = −left_m (N ±6 m), on 5 cm cell centres, so their cells'
    faces are at E = +1.0 and −3.0 m.
    """
    wall_n = np.arange(-6.0, 6.0, 0.02)
    walls = np.concatenate(
        [np.stack([wall_n, np.full_like(wall_n, e)], -1) for e in (right_m, -left_m)]
    )
    origins = np.stack([np.arange(-4.0, 5.0), np.zeros(9), np.zeros(9)], -1)
    pts = np.concatenate([np.column_stack([walls, np.zeros(len(walls))])] * 9)
    idx = np.repeat(np.arange(9), len(walls))
    traj = Trajectory(np.arange(9, dtype=np.int64), origins, np.zeros((9, 3)), (48.0, 7.8, 0.0))
    cloud = PointCloud(
        points=pts,
        scan_index=idx,
        t_ns=idx.astype(np.int64),
        scan_t_ns=np.arange(9, dtype=np.int64),
        scan_origin=origins,
        scan_rpy=np.zeros((9, 3)),
        no_return=np.zeros((9, 1), bool),
        beam_angles=np.zeros(1),
        trajectory=traj,
        source="unit corridor",
    )
    return cloud.save(path)


@pytest.fixture(scope="module")
def corridor(tmp_path_factory: pytest.TempPathFactory) -> str:
    return str(corridor_cloud(tmp_path_factory.mktemp("corridor") / "corridor.npz"))


def quiet(world: str, **kw: object) -> gym.Env:
    """An env without sensor noise: exact LIDAR, no GPS, near-perfect encoders and INS."""
    lidar = {"sigma_near_m": 0.0, "sigma_far_m": 0.0}
    return gym.make("Corobot-RHC-v0", world=world, lidar=lidar, gps={"enabled": False}, **kw)


def test_a_wall_on_the_right_appears_on_the_right_of_the_scan(corridor: str) -> None:
    env = quiet(corridor)
    obs, _ = env.reset(seed=0, options={"start": [0.0, 0.0, 0.0], "goal": [3.0, 0.0]})
    scan, valid = obs["scan"], obs["scan_valid"]
    right, left = 180, 900  # ROS −90° (right) and +90° (left)
    assert valid[right] == 1 and scan[right] == pytest.approx(1.0, abs=0.03)
    assert valid[left] == 1 and scan[left] == pytest.approx(3.0, abs=0.03)
    assert scan[:540].mean() < scan[541:].mean()  # the near wall fills the low indices
    # Turned to face South, the near wall is on the left.
    obs, _ = env.reset(seed=0, options={"start": [0.0, 0.0, math.pi], "goal": [-3.0, 0.0]})
    assert obs["scan"][left] == pytest.approx(1.0, abs=0.03)


def test_driving_into_the_wall_is_a_collision(corridor: str) -> None:
    env = quiet(corridor)
    env.reset(seed=0, options={"start": [0.0, 0.0, math.pi / 2], "goal": [3.0, 0.0]})
    for k in range(100):  # noqa: B007  (k is checked below)
        _, _, terminated, truncated, info = env.step([1.0, 1.0])
        if terminated:
            break
    assert info["collision"] and not info["is_success"] and not truncated
    assert info["contact_point"][1] == pytest.approx(1.0, abs=0.06)
    assert info["reward_terms"]["collision"] == 1.0
    # The footprint (0.30 m long) touched the wall 1 m away: the centre is ~0.85 m East.
    assert info["pose_true"][1] == pytest.approx(0.85, abs=0.05) and k < 60


def test_reaching_the_goal_terminates_with_success(corridor: str) -> None:
    env = quiet(corridor)
    obs, _ = env.reset(seed=0, options={"start": [0.0, 0.0, 0.0], "goal": [1.5, 0.0]})
    assert obs["goal"][0] == pytest.approx(1.5, abs=0.2) and abs(obs["goal"][1]) < 0.1
    total = 0.0
    for _ in range(100):
        obs, reward, terminated, _, info = env.step([1.0, 1.0])
        total += reward
        if terminated:
            break
    assert info["is_success"] and info["distance_to_goal_m"] <= 0.3
    assert info["reward_terms"]["goal"] == 1.0 and total > 10.0


def test_leaving_observed_free_space_ends_the_episode(corridor: str) -> None:
    env = quiet(corridor)
    env.reset(seed=0, options={"start": [4.0, -1.0, 0.0], "goal": [0.0, -1.0]})
    for _ in range(200):
        _, _, terminated, _, info = env.step([1.0, 1.0])
        if terminated:
            break
    assert info["left_map"] and not info["collision"] and info["pose_true"][0] > 4.5
    world = env.unwrapped.world
    assert not world.in_free_space(info["pose_true"][:2])


def test_goal_bearing_is_positive_to_the_right(corridor: str) -> None:
    env = quiet(corridor)
    obs, _ = env.reset(seed=0, options={"start": [0.0, -1.0, 0.0], "goal": [0.0, 0.0]})
    assert obs["goal"][1] == pytest.approx(math.pi / 2, abs=0.05)


def test_fused_state_is_not_the_truth_but_close() -> None:
    env = gym.make("Corobot-RHC-v0", world="small-test")
    obs, info = env.reset(seed=4)
    for _ in range(30):
        obs, *_, info = env.step([0.6, 0.5])
    err = np.hypot(*(obs["pose"][:2] - info["pose_true"][:2]))
    assert 0.0 < err < 3.0  # the GPS error is ~2 m; the EKF keeps the estimate near the truth
    assert info["pose_cov"].shape == (3, 3) and np.all(np.linalg.eigvalsh(info["pose_cov"]) > 0)


def test_reward_is_the_weighted_sum_of_its_terms() -> None:
    weights = {"progress": 2.0, "time": -1.0}
    env = gym.make("Corobot-RHC-v0", world="small-test", reward=weights)
    env.reset(seed=1)
    for _ in range(10):
        _, reward, *_, info = env.step([0.3, 0.8])
        assert sorted(info["reward_terms"]) == sorted(TERMS)
        w = RewardWeights(**weights)
        assert reward == pytest.approx(total_reward(info["reward_terms"], w))


def test_time_limit_truncates() -> None:
    env = gym.make("Corobot-RHC-v0", world="small-test", max_episode_steps=3)
    env.reset(seed=0)
    ends = [env.step([0.0, 0.0])[3] for _ in range(3)]
    assert ends == [False, False, True]


def test_lidar_runs_at_its_own_rate() -> None:
    env = gym.make("Corobot-RHC-v0", world="small-test", control_period_s=0.01)
    env.reset(seed=0)
    scans = [env.step([1.0, -1.0])[0]["scan"].copy() for _ in range(10)]
    changed = [not np.array_equal(a, b) for a, b in itertools.pairwise(scans)]
    assert sum(changed) == 4  # 40 Hz: a new scan every 25 ms, i.e. after 2–3 steps of 10 ms


def test_out_of_range_actions_are_clipped() -> None:
    a, b = (gym.make("Corobot-RHC-v0", world="small-test") for _ in range(2))
    a.reset(seed=0)
    b.reset(seed=0)
    assert np.array_equal(a.step([5.0, -7.0])[0]["scan"], b.step([1.0, -1.0])[0]["scan"])


@pytest.mark.parametrize("bad", [[math.nan, 0.0], [0.0, math.inf], [1.0], "fast"])
def test_bad_actions_raise(bad: object) -> None:
    env = gym.make("Corobot-RHC-v0", world="small-test")
    env.reset(seed=0)
    with pytest.raises(EnvError, match="action"):
        env.step(bad)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"worl": "small-test"}, "unknown arguments"),
        ({"control_period_s": 5.0}, "control_period_s"),
        ({"goal_tolerance_m": -1.0}, "goal_tolerance_m"),
        ({"drive": {"track": 0.2}}, "drive"),
        ({"lidar": {"n_beams": 0}}, "lidar"),
        ({"gps": "off"}, "gps must be"),
        ({"world": "atlantis"}, "atlantis"),
        ({"suite": "no-such-suite"}, "suite"),
        ({"suite": "campus-easy"}, "hash"),
    ],
)
def test_bad_make_arguments_raise(kwargs: dict, match: str) -> None:
    kw = {"world": "small-test", **kwargs}
    with pytest.raises(EnvError, match=match):
        gym.make("Corobot-RHC-v0", **kw)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"start": [3.02, 1.03, 0.0]}, "inside an obstacle"),
        ({"start": [500.0, 0.0, 0.0]}, "off the map"),
        ({"start": [0.0, 0.9, 0.0]}, "footprint needs"),
        ({"start": [6.5, -1.0, 0.0]}, "outside the observed free space"),
        ({"goal": [0.0, 1.03]}, "goal .* inside an obstacle"),
        ({"start": [math.nan, 0.0, 0.0]}, "finite"),
        ({"scenario": 12}, "scenario must be"),
        ({"colour": "red"}, "unknown options"),
    ],
)
def test_bad_reset_options_raise(corridor: str, options: dict, match: str) -> None:
    env = quiet(corridor)
    if "start" in options:
        options = {"goal": [0.0, -1.0], **options}
    with pytest.raises(EnvError, match=match):
        env.reset(seed=0, options=options)


def test_random_starts_and_goals_are_reachable_and_seeded() -> None:
    from corobot_env.worlds.generate import prove

    env = gym.make("Corobot-RHC-v0", world="small-test")
    base = env.unwrapped
    for seed in range(5):
        _, info = env.reset(seed=seed)
        start, goal = info["pose_true"], info["goal_ne"]
        assert 3.0 <= np.hypot(*(goal - start[:2])) <= 15.0
        assert prove(base.world, base.config.inflation_m, start[:2], goal) is not None
    _, again = env.reset(seed=4)
    assert np.array_equal(again["goal_ne"], info["goal_ne"])


def test_start_or_goal_alone_gets_a_drawn_partner(corridor: str) -> None:
    env = quiet(corridor, goal_distance_m=(1.0, 4.0))
    _, info = env.reset(seed=0, options={"start": [0.0, -1.0]})
    assert np.array_equal(info["pose_true"][:2], [0.0, -1.0])
    assert 1.0 <= np.hypot(*(info["goal_ne"] - [0.0, -1.0])) <= 4.0
    _, info = env.reset(seed=0, options={"goal": [2.0, -1.0]})
    assert np.array_equal(info["goal_ne"], [2.0, -1.0])


def test_scenarios_from_a_dict_and_a_suite_file(tmp_path: Path) -> None:
    from corobot_env.worlds import load_world
    from corobot_env.worlds.generate import campus_scenarios, make_suite

    world = load_world("small-test")
    scen = campus_scenarios(world, np.random.default_rng(0), "easy", 2, 1)
    path = make_suite(world, "mine", scen, {}).save(tmp_path / "mine.json")
    env = gym.make("Corobot-RHC-v0", world="small-test", suite=str(path), split="test")
    _, info = env.reset(seed=0)
    assert np.allclose(info["goal_ne"], scen[2].goal)
    _, info = env.reset(seed=0, options={"scenario": f"{path}:{scen[0].id}"})
    assert np.allclose(info["pose_true"], scen[0].start)
    d = {**scen[1].__dict__, "start": list(scen[1].start), "goal": list(scen[1].goal)}
    _, info = env.reset(seed=0, options={"scenario": d})
    assert np.allclose(info["goal_ne"], scen[1].goal)
    with pytest.raises(EnvError, match="hash"):
        env.reset(seed=0, options={"scenario": "campus-easy:easy-test-030"})


def test_switching_worlds_at_reset(corridor: str) -> None:
    env = gym.make("Corobot-RHC-v0", world="small-test")
    env.reset(seed=0)
    env.reset(seed=0, options={"world": corridor, "start": [0.0, -1.0, 0.0], "goal": [2.0, -1.0]})
    assert env.unwrapped.world.meta.name == "corridor"


def test_rgb_array_frame_shows_map_robot_and_rays() -> None:
    env = gym.make("Corobot-RHC-v0", world="small-test", render_mode="rgb_array", render_px=256)
    env.reset(seed=0)
    env.unwrapped.set_overlay([[0.0, 0.0], [1.0, 1.0]])
    frame = env.render()
    assert frame.shape == (256, 256, 3) and frame.dtype == np.uint8
    colours = {tuple(c) for c in frame.reshape(-1, 3)}
    from corobot_env.envs import rendering as r

    for c in (r.FREE, r.RAY, r.GOAL, r.ROBOT):
        assert c in colours, c


def test_human_mode_works_without_a_display() -> None:
    env = gym.make("Corobot-RHC-v0", world="small-test", render_mode="human", render_px=128)
    env.reset(seed=0)
    env.step([0.1, 0.1])
    env.close()


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    actions=st.lists(
        st.tuples(st.floats(-3, 3, allow_nan=False), st.floats(-3, 3, allow_nan=False)),
        min_size=1,
        max_size=25,
    ),
)
def test_observations_are_always_finite_and_in_bounds(seed: int, actions: list) -> None:
    env = _property_env()
    obs, _ = env.reset(seed=seed)
    assert env.observation_space.contains(obs)
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        assert env.observation_space.contains(obs) and math.isfinite(reward)
        assert all(np.isfinite(v).all() for v in obs.values())
        if terminated or truncated:
            obs, _ = env.reset()


_ENV: list[gym.Env] = []


def _property_env() -> gym.Env:
    if not _ENV:
        _ENV.append(gym.make("Corobot-RHC-v0", world="small-test"))
    return _ENV[0]
