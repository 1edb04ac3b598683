"""The RHC tree search: tree shape, selection, and plans checked against the raw points."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial import cKDTree

from corobot_env.baselines.errors import BaselineError
from corobot_env.baselines.maps import PointClearanceMap
from corobot_env.baselines.rhc import PlanStatus, RHCPlanner
from corobot_env.baselines.rhc_params import RHCParams
from corobot_env.baselines.rhc_tree import build_tree, path_costs

TOL = 0.01  # the independent check allows 1 cm


def segment_clearance(tree, a, b, step=0.002):
    """Exact-enough clearance of segment a→b to the raw points (a 2 mm sampled cKDTree query
    refined by exact point-to-segment distances of the nearby points)."""
    n = max(2, math.ceil(np.linalg.norm(b - a) / step) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    d_sampled = tree.query(a + t * (b - a))[0].min()
    near = tree.query_ball_point(0.5 * (a + b), 0.5 * np.linalg.norm(b - a) + d_sampled + 1e-6)
    if not near:
        return d_sampled
    p = tree.data[np.asarray(near)]
    ab = b - a
    s = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-300), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + s[:, None] * ab), axis=1).min())


def check_plan_against_points(plan, points, params):
    """The independent check of the issue: every returned plan clears the raw points by
    d_s + footprint − 1 cm. From a start already within margin + h/2 of the points the
    first segment may not come closer than the start's clearance − h (− 1 cm)."""
    tree = cKDTree(points)
    margin = params.safety_margin_m + params.footprint_radius_m
    h = params.densify_step_m
    d0 = tree.query(plan.start)[0]
    poly = plan.polyline
    for k in range(len(poly) - 1):
        c = segment_clearance(tree, poly[k], poly[k + 1])
        need = margin - TOL
        if k == 0 and d0 <= margin + h / 2:
            need = min(need, d0 - h - TOL)
        assert c >= need, (plan.status, k, c, need)
    assert tree.query(plan.points)[0].min() >= margin - TOL


@st.composite
def worlds(draw):
    """Random obstacle rings and scattered points around a random start pose."""
    centres = draw(hnp.arrays(np.float64, (draw(st.integers(0, 25)), 2), elements=st.floats(-6, 6)))
    radii = draw(hnp.arrays(np.float64, (len(centres),), elements=st.floats(0.0, 0.8)))
    ang = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
    rings = centres[:, None, :] + radii[:, None, None] * np.stack(
        [np.cos(ang), np.sin(ang)], axis=-1
    )
    loose = draw(hnp.arrays(np.float64, (draw(st.integers(0, 30)), 2), elements=st.floats(-6, 6)))
    pts2 = np.concatenate([rings.reshape(-1, 2), loose, [[50.0, 50.0]]])
    points = np.column_stack([pts2, np.zeros(len(pts2))])
    start = np.array([draw(st.floats(-3, 3)), draw(st.floats(-3, 3)), 0.0])
    heading = draw(st.floats(-math.pi, math.pi))
    goal = np.array([draw(st.floats(-8, 8)), draw(st.floats(-8, 8)), 0.0])
    return points, start, heading, goal


@given(worlds(), st.sampled_from(["densify", "map"]))
def test_every_plan_clears_the_raw_points(world, segment_check):
    points, start, heading, goal = world
    params = RHCParams(segment_check=segment_check)
    plan = RHCPlanner(params).plan(PointClearanceMap(points), start, heading, goal)
    if plan.status.moves:
        check_plan_against_points(plan, points, params)
        assert plan.points.shape[1] == 3 and 1 <= plan.n_execute <= len(plan.points)
    else:
        assert plan.points.shape == (0, 3) and plan.n_execute == 0
    assert plan.candidates == 343 and 0 <= plan.feasible <= 343 and plan.plan_ms > 0.0


@given(worlds())
def test_chosen_path_is_the_cheapest_that_passes(world):
    """Oracle: brute-force the same checks over all 343 paths, take the cheapest."""
    points, start, heading, goal = world
    params = RHCParams(goal_tolerance_m=1e-3, goal_search_m=0.0)  # B as drawn (see below)
    planner = RHCPlanner(params)
    if np.linalg.norm((goal - start)[:2]) <= params.n_layers * params.step_m:
        goal = start + 10.0 * (goal - start) / max(np.linalg.norm(goal - start), 1e-9)
        goal[2] = 0.0
    cmap = PointClearanceMap(points)
    plan = planner.plan(cmap, start, heading, goal)
    margin = params.margin_m()
    if plan.status is not PlanStatus.OK or plan.start_clearance_m <= margin + 0.025:
        return
    tree = planner.tree
    nodes = tree.place(start, heading)
    raw = cKDTree(points)
    node_ok = raw.query(nodes)[0] > margin
    t = np.linspace(0.0, 1.0, 21)
    a = tree.segment_starts(nodes, start, np.arange(tree.n_nodes))
    samples = a[:, None, :] + t[None, :, None] * (nodes - a)[:, None, :]
    seg_ok = (raw.query(samples)[0] > margin + 0.025).all(axis=1)
    path_ok = (node_ok & seg_ok)[tree.paths].all(axis=1)
    assert path_ok.any()
    costs = path_costs(params, tree, nodes, goal, np.flatnonzero(path_ok), None)
    assert plan.cost == pytest.approx(costs.min(), rel=1e-12, abs=1e-12)


def test_tree_matches_a_recursive_enumeration():
    params = RHCParams(n_p=4, n_c=1, cone_deg=30.0, resolution_deg=15.0, step_m=2.0)
    tree = build_tree(params)
    psi0, start = 0.7, np.array([1.0, -2.0, 0.0])
    nodes = tree.place(start, psi0)
    got = {tuple(np.round(nodes[p].ravel(), 9)) for p in tree.paths}
    want = set()
    for turns in itertools.product(np.radians([-15.0, 0.0, 15.0]), repeat=3):
        pts, pos, psi = [], start.copy(), psi0
        for dpsi in turns:  # heading relative to the incoming segment
            psi += dpsi
            pos = pos + 2.0 * np.array([math.cos(psi), math.sin(psi), 0.0])
            pts.append(pos)
        want.add(tuple(np.round(np.ravel(pts), 9)))
    assert got == want and len(got) == 27
    np.testing.assert_allclose(np.sort(tree.turn_rad)[[0, -1]], np.radians([0.0, 45.0]))


def test_thesis_tree_counts_and_reach():
    tree = build_tree(RHCParams())
    assert tree.n_nodes == 7 + 49 + 343 and tree.paths.shape == (343, 3)
    # The widest path turns 45° three times: its last point is at 45°+90°+135° of heading.
    reach = np.linalg.norm(tree.rel[tree.paths[:, -1]][:, :2], axis=1)
    assert reach.max() == pytest.approx(3.0) and np.all(np.diff(tree.layer) >= 0)


def test_vertical_cone_climbs_over_a_low_wall():
    # A wall 2 m ahead spanning E −10…10, from D = +0.5 (below) up to D = −0.3 (above).
    e, d = np.meshgrid(np.arange(-10, 10, 0.05), np.arange(-0.3, 0.5, 0.05))
    wall = np.column_stack([np.full(e.size, 2.0), e.ravel(), d.ravel()])
    params = RHCParams(
        n_p=3,
        n_c=1,
        vertical_cone_deg=60.0,
        vertical_resolution_deg=30.0,
        safety_margin_m=0.1,
        footprint_radius_m=0.1,
        use_occupancy=False,
    )
    assert params.branches == 21 and params.n_paths == 441 and not params.planar
    plan = RHCPlanner(params).plan(PointClearanceMap(wall), [0, 0, 0], 0.0, [6.0, 0.0, 0.0])
    assert plan.status is PlanStatus.OK
    assert plan.points[:, 2].min() <= -0.49  # it went up (Down negative)
    check_plan_against_points(plan, wall, params)


def test_no_feasible_path_waits_then_reports_stuck():
    ang = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    ring = np.column_stack([0.9 * np.cos(ang), 0.9 * np.sin(ang), np.zeros(ang.size)])
    planner = RHCPlanner(RHCParams(max_fallback_tries=3))
    cmap = PointClearanceMap(ring)
    statuses = [planner.plan(cmap, [0, 0, 0], 0.3, [-10, -10, 0]).status for _ in range(5)]
    assert statuses == [PlanStatus.WAIT] * 3 + [PlanStatus.STUCK] * 2
    planner.reset()
    assert planner.plan(cmap, [0, 0, 0], 0.3, [-10, -10, 0]).status is PlanStatus.WAIT


@given(
    st.floats(0.6, 1.35),
    st.floats(-0.05, 0.05),
    st.floats(-0.05, 0.05),
    st.floats(-math.pi, math.pi),
    st.floats(-20, 20),
    st.floats(-20, 20),
)
def test_enclosed_start_never_returns_a_moving_plan(radius, dn, de, heading, gn, ge):
    """Property: walled in (every node within the margin), only the fallback comes back."""
    ang = np.linspace(0, 2 * np.pi, int(2 * np.pi * radius / 0.01), endpoint=False)
    ring = np.column_stack([radius * np.cos(ang), radius * np.sin(ang), np.zeros(ang.size)])
    goal = [gn, ge, 0.0] if math.hypot(gn - dn, ge - de) > 3.5 else [20.0, 20.0, 0.0]
    plan = RHCPlanner().plan(PointClearanceMap(ring), [dn, de, 0.0], heading, goal)
    assert plan.status is PlanStatus.WAIT and plan.points.shape == (0, 3)


def test_turn_fallback_faces_away_from_a_wall_and_clears_it():
    wall_pts = np.array([[0.8, e, 0.0] for e in np.arange(-5, 5, 0.05)])
    params = RHCParams()
    plan = RHCPlanner(params).plan(PointClearanceMap(wall_pts), [0, 0, 0], 0.0, [5.0, 0.0, 0.0])
    assert plan.status is PlanStatus.TURN
    assert abs(math.remainder(plan.heading_rad, 2 * math.pi)) >= math.radians(45.0)
    assert plan.points[0, 0] < 0.8 - 0.45 + 1e-9  # never towards the wall
    check_plan_against_points(plan, wall_pts, params)


class InsideMap:
    """A two-sided distance field (far from any surface everywhere) whose occupancy says that
    E > 1 m is the inside of a building: the planner must believe the occupancy."""

    def distance(self, points):
        return np.full(np.shape(points)[:-1], 10.0)

    def is_free(self, points, margin):
        return self.distance(points) > margin

    def segment_is_free(self, a, b, margin):
        return np.ones(np.shape(a)[:-1], dtype=bool)

    def occupancy_state(self, points):
        e = np.asarray(points)[..., 1]
        return np.where(e > 1.0, 1, np.where(e < -1.0, -1, 0)).astype(np.int8)  # OCC/UNK/FREE

    def insert(self, cloud):
        raise NotImplementedError


def test_occupancy_rejects_the_inside_and_optionally_the_unknown():
    goal = [0.0, 10.0, 0.0]  # due East, through the "building"
    plan = RHCPlanner().plan(InsideMap(), [0, 0, 0], 0.0, goal)
    assert plan.status is PlanStatus.OK and np.all(plan.points[:, 1] <= 1.0)
    blind = RHCPlanner(RHCParams(use_occupancy=False)).plan(InsideMap(), [0, 0, 0], 0.0, goal)
    assert blind.points[:, 1].max() > 1.0  # without it, it would drive inside
    cautious = RHCPlanner(RHCParams(unknown_blocked=True))
    west = cautious.plan(InsideMap(), [0, 0, 0], 0.0, [0.0, -10.0, 0.0])
    assert np.all(np.abs(west.points[:, 1]) <= 1.0)  # neither inside nor into the unknown
    # A point map cannot tell free from unknown: a cautious planner finds nothing to drive on.
    points_only = PointClearanceMap([[30.0, 30.0, 0.0]])
    assert cautious.plan(points_only, [0, 0, 0], 0.0, [5, 0, 0]).status is PlanStatus.WAIT


class Only2D(InsideMap):
    """The 3-D queries fail; the 2-D ones answer: a planar tree must use the latter."""

    def distance(self, points):
        raise AssertionError("3-D query used")

    is_free = segment_is_free = occupancy_state = distance

    def distance_2d(self, xy):
        return np.full(np.shape(xy)[:-1], 10.0)

    def is_free_2d(self, xy, margin):
        return self.distance_2d(xy) > margin

    def segment_is_free_2d(self, a, b, margin):
        return np.ones(np.shape(a)[:-1], dtype=bool)

    def occupancy_state_2d(self, xy):
        return InsideMap.occupancy_state(self, np.concatenate([xy, xy[..., :1]], axis=-1))


def test_planar_tree_uses_the_maps_fast_2d_queries():
    plan = RHCPlanner().plan(Only2D(), [0, 0, 0], 0.0, [0.0, 10.0, 0.0])
    assert plan.status is PlanStatus.OK and np.all(plan.points[:, 1] <= 1.0)
    assert RHCPlanner().is_clear(Only2D(), [0, 0, 0], plan.points)


def test_plans_on_the_implicit_terrain_clear_the_raw_points():
    from corobot_env.terrain import terrain

    rng = np.random.default_rng(0)
    pts = np.concatenate(
        [
            np.column_stack([np.full(200, 4.0), np.linspace(-5, 5, 200), np.zeros(200)]),
            np.column_stack([rng.uniform(-6, 6, (40, 2)), np.zeros(40)]),
        ]
    )
    tmap = terrain.ImplicitTerrain.build(pts)
    # Its surface lies ``isolevel`` from the points: the plans clear them by that much more.
    params = RHCParams()
    as_raw = RHCParams(safety_margin_m=params.safety_margin_m + tmap.isolevel)
    exact = PointClearanceMap(pts, isolevel=tmap.isolevel)
    planner = RHCPlanner(params)
    moved = agree = 0
    for _ in range(40):
        start = np.array([*rng.uniform(-3, 3, 2), 0.0])
        heading = rng.uniform(-np.pi, np.pi)
        plan = planner.plan(tmap, start, heading, [8.0, 0.0, 0.0])
        agree += plan.status is planner.plan(exact, start, heading, [8.0, 0.0, 0.0]).status
        if plan.status.moves:
            moved += 1
            check_plan_against_points(plan, pts, as_raw)
    assert moved >= 10 and agree >= 36


def test_goal_in_line_of_sight_goes_straight():
    cmap = PointClearanceMap([[10.0, 10.0, 0.0]])
    plan = RHCPlanner().plan(cmap, [0, 0, 0], 2.0, [1.5, 1.5, 0.0])
    assert plan.status is PlanStatus.GOAL and plan.n_execute == len(plan.points) == 3
    np.testing.assert_allclose(plan.points[-1], [1.5, 1.5, 0.0])
    assert RHCPlanner().plan(cmap, [0, 0, 0], 2.0, [0.1, 0.1]).status is PlanStatus.AT_GOAL


def test_goal_inside_the_margin_is_replaced_by_the_nearest_reachable_point():
    """B 0.3 m from a post (margin 0.409 m): the thesis-cost plan ends at the nearest lattice
    point that clears margin + h/2, on the far side of B from the post; B when it is clear;
    the guided cost (cost-to-go given) and goal_search_m=0 keep B."""
    post = np.array([[3.3, 0.0, 0.0]])
    cmap = PointClearanceMap(post)
    params = RHCParams()
    need = params.margin_m() + 0.5 * params.densify_step_m
    plan = RHCPlanner(params).plan(cmap, [0, 0, 0], 0.0, [3.0, 0.0, 0.0])
    assert plan.status is PlanStatus.GOAL
    g = plan.goal
    assert need <= np.hypot(*(g - post[0])[:2]) <= need + 0.02  # nearest: just clear
    assert np.hypot(*(g[:2] - [3.0, 0.0])) <= need - 0.3 + 0.02 and g[0] < 3.0  # away from it
    np.testing.assert_allclose(plan.points[-1], g)
    off = RHCParams(goal_search_m=0.0)
    assert RHCPlanner(off).plan(cmap, [0, 0, 0], 0.0, [3.0, 0, 0]).status is not PlanStatus.GOAL
    np.testing.assert_allclose(
        RHCPlanner(off).plan(cmap, [0, 0, 0], 0.0, [3.0, 0, 0]).goal, [3, 0, 0]
    )
    clear = RHCPlanner(params).plan(cmap, [0, 0, 0], 0.0, [2.0, 0.0, 0.0])
    np.testing.assert_allclose(clear.goal, [2.0, 0.0, 0.0])
    guided = RHCPlanner(params).plan(
        cmap, [0, 0, 0], 0.0, [3.0, 0, 0], cost_to_go=lambda q: np.hypot(q[..., 0] - 3.0, q[..., 1])
    )
    np.testing.assert_allclose(guided.goal, [3.0, 0.0, 0.0])
    walled = PointClearanceMap(
        [
            [3.0 + r * math.cos(a), r * math.sin(a), 0.0]
            for r in (0.3, 0.6, 0.9)
            for a in np.linspace(0, 2 * np.pi, 90)
        ]
    )
    np.testing.assert_allclose(
        RHCPlanner(params).plan(walled, [0, 0, 0], 0.0, [3, 0, 0]).goal, [3, 0, 0]
    )  # nothing within 0.5 m clears: B as given


def test_start_inside_margin_escapes_without_getting_closer():
    wall_pts = np.array([[n, 0.3, 0.0] for n in np.arange(-5, 5, 0.05)])  # 0.3 m to the right
    params = RHCParams()
    plan = RHCPlanner(params).plan(PointClearanceMap(wall_pts), [0, 0, 0], 0.0, [8.0, 0.0, 0.0])
    assert plan.status is PlanStatus.ESCAPE and plan.start_clearance_m == pytest.approx(0.3)
    check_plan_against_points(plan, wall_pts, params)
    strict = RHCPlanner(RHCParams(escape=False))
    assert (
        strict.plan(PointClearanceMap(wall_pts), [0, 0, 0], 0.0, [8, 0, 0]).status.value == "wait"
    )


def test_margin_grows_with_position_sigma():
    wall_pts = np.array([[n, 1.2, 0.0] for n in np.arange(-5, 10, 0.05)])
    planner = RHCPlanner(RHCParams(k_sigma=2.0))
    ok = planner.plan(PointClearanceMap(wall_pts), [0, 0, 0], 0.0, [8, 0, 0])
    tight = planner.plan(
        PointClearanceMap(wall_pts), [0, 0, 0], 0.0, [8, 0, 0], position_sigma_m=0.4
    )
    base = 0.2 + planner.params.footprint_radius_m
    assert ok.margin_m == pytest.approx(base) and tight.margin_m == pytest.approx(base + 0.8)
    assert ok.status is PlanStatus.OK and tight.status is PlanStatus.ESCAPE


def test_cost_terms_change_the_choice():
    open_map = PointClearanceMap([[30.0, 30.0, 0.0]])
    goal = [0.0, 10.0, 0.0]  # due East while facing North: the goal term turns hard right
    greedy = RHCPlanner().plan(open_map, [0, 0, 0], 0.0, goal)
    smooth = RHCPlanner(RHCParams(w_heading=100.0)).plan(open_map, [0, 0, 0], 0.0, goal)
    assert greedy.points[0, 1] > 0.5  # first point already 45° to the right
    np.testing.assert_allclose(smooth.points[:, 1], 0.0, atol=1e-12)  # no turning at all
    wall_pts = np.array([[n, 0.8, 0.0] for n in np.arange(-5, 10, 0.05)])
    shy = RHCPlanner(RHCParams(w_clearance=1e3)).plan(
        PointClearanceMap(wall_pts), [0, 0, 0], 0.0, [8, 0, 0]
    )
    assert np.all(shy.points[:, 1] <= 1e-9)  # keeps away from the wall on the right


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"cone_deg": 90.0, "resolution_deg": 20.0}, "not a multiple of resolution_deg=20"),
        ({"n_p": 1}, "n_p=1 must be an integer ≥ 2"),
        ({"n_c": 4}, "n_c=4 must be an integer in 1…n_p − 1 = 3"),
        ({"step_m": 0.0}, "step_m=0.0 must be finite and > 0"),
        ({"step_m": -1.0}, "step_m"),
        ({"resolution_deg": 0.0}, "resolution_deg=0 must be > 0"),
        ({"cone_deg": 400.0}, r"cone_deg=400 must be in \[0, 360\)"),
        ({"safety_margin_m": float("nan")}, "safety_margin_m"),
        ({"densify_step_m": 2.0}, "must not exceed step_m"),
        ({"vertical_cone_deg": 50.0, "vertical_resolution_deg": 15.0}, "vertical_cone_deg=50"),
        ({"n_p": 9, "resolution_deg": 5.0}, "paths exceed"),
        ({"segment_check": "exact"}, "segment_check"),
        ({"w_goal": -1.0}, "w_goal"),
        ({"fallback_turn_deg": 0.0}, "fallback_turn_deg"),
    ],
)
def test_params_validation_says_how_to_fix(kwargs, match):
    with pytest.raises(BaselineError, match=match):
        RHCParams(**kwargs)


def test_params_from_dict_rejects_unknown_keys():
    assert RHCParams.from_dict({"n_p": 5}).n_paths == 7**4
    with pytest.raises(BaselineError, match="unknown keys \\['Np'\\]"):
        RHCParams.from_dict({"Np": 5})


def test_bad_inputs_raise():
    planner, cmap = RHCPlanner(), PointClearanceMap()
    with pytest.raises(BaselineError, match="position"):
        planner.plan(cmap, [0, 0], 0.0, [1, 1, 0])
    with pytest.raises(BaselineError, match="goal"):
        planner.plan(cmap, [0, 0, 0], 0.0, [np.nan, 1])
    with pytest.raises(BaselineError, match="heading"):
        planner.plan(cmap, [0, 0, 0], float("inf"), [5, 1])
