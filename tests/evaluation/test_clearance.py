"""Footprint-to-truth clearance: closed forms and a brute-force oracle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from corobot_env.evaluation.clearance import TruthClearance
from corobot_env.worlds.grid import OccupancyGrid2D

RES = 0.05


def one_cell_grid(n, e):
    return OccupancyGrid2D.from_points(np.array([[n, e]]), resolution_m=RES, margin_m=2.0)


@pytest.mark.parametrize(
    ("yaw", "expected"),
    [
        (0.0, 1.025 - 0.15),  # the point is ahead: half the length
        (math.pi / 2, 1.025 - 0.145),  # to the left (yaw East): half the width
        (math.pi, 1.025 - 0.15),
    ],
)
def test_point_ahead_at_three_headings(yaw, expected):
    tc = TruthClearance(one_cell_grid(1.01, 0.01), length_m=0.30, width_m=0.29)
    # the occupied cell's centre is (1.025, 0.025); lateral offset 0.025 is inside the width
    got = tc.footprint_clearance([[0.0, 0.025, yaw]])[0]
    assert got == pytest.approx(expected - 0.5 * RES, abs=1e-9)


def test_diagonal_point_is_measured_to_the_corner():
    tc = TruthClearance(one_cell_grid(1.01, 1.01), length_m=0.30, width_m=0.29)
    got = tc.footprint_clearance([[0.0, 0.0, 0.0]])[0]
    assert got == pytest.approx(math.hypot(1.025 - 0.15, 1.025 - 0.145) - 0.5 * RES)


def test_overlap_floors_at_zero_and_empty_grid_is_infinite():
    tc = TruthClearance(one_cell_grid(0.01, 0.01), length_m=0.30, width_m=0.29)
    assert tc.footprint_clearance([[0.0, 0.0, 0.3]])[0] == 0.0
    empty = OccupancyGrid2D(np.zeros(2), RES, np.zeros((4, 4), dtype=bool))
    assert np.isinf(TruthClearance(empty, 0.3, 0.29).footprint_clearance([[0.0, 0.0, 0.0]])).all()


def brute_force(centres, pose, half):
    rel = centres - pose[:2]
    c, s = math.cos(pose[2]), math.sin(pose[2])
    x, y = c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]
    d = np.hypot(np.maximum(np.abs(x) - half[0], 0), np.maximum(np.abs(y) - half[1], 0))
    return max(float(d.min()) - 0.5 * RES, 0.0)


@given(
    seed=st.integers(0, 10_000),
    yaw=st.floats(-math.pi, math.pi),
    n=st.floats(-1.5, 1.5),
    e=st.floats(-1.5, 1.5),
)
def test_matches_brute_force_over_every_occupied_cell(seed, yaw, n, e):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-2.0, 2.0, size=(int(rng.integers(1, 40)), 2))
    grid = OccupancyGrid2D.from_points(pts, resolution_m=RES, margin_m=0.5)
    tc = TruthClearance(grid, length_m=0.30, width_m=0.29)
    pose = np.array([n, e, yaw])
    expected = brute_force(tc.centres, pose, tc.half)
    assert tc.footprint_clearance(pose[None, :])[0] == pytest.approx(expected, abs=1e-9)
