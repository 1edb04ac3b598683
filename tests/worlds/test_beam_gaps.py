"""Unknown slivers between diverging beams become free; doors, walls and shadows do not."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from corobot_env.worlds.truth import Raster, beam_spacing_rad, fill_beam_gaps

RES = 0.05
ONE_DEG = math.radians(1.0)


def _hall(n: int = 200) -> tuple[Raster, np.ndarray, np.ndarray]:
    """A 10 m square hall: walls (returns) on the border ring, the inside observed free."""
    occupied = np.zeros((n, n), dtype=bool)
    occupied[[0, -1], :] = True
    occupied[:, [0, -1]] = True
    free = ~occupied
    return Raster((0.0, 0.0), RES, (n, n)), free, occupied


def test_a_sliver_between_beams_far_from_returns_is_filled() -> None:
    raster, free, occupied = _hall()
    free[180:183, 60:140] = False  # 3 cells (0.15 m) wide, 4 m long, ~8.5 m from the scanner
    origin = np.array([[0.5, 5.0]])
    out = fill_beam_gaps(free, occupied, origin, raster, ONE_DEG)
    assert out[180:183, 60:140].all()  # 8.5 m × 1° = 0.148 m spacing, + one cell ≥ 0.15 m
    near = free.copy()
    near[20:23, 60:140] = False  # the same sliver 0.5–2 m from the scanner: wider than 1°
    assert not fill_beam_gaps(near, occupied, origin, raster, ONE_DEG)[20:23, 60:140].all()
    assert np.array_equal(out & occupied, np.zeros_like(occupied))  # returns untouched


def test_a_hole_wider_than_the_beam_spacing_stays_unknown() -> None:
    raster, free, occupied = _hall()
    free[90:110, 90:110] = False  # 1 m square: no two adjacent 1° beams at 5 m miss it
    origin = np.array([[0.5, 5.0]])
    out = fill_beam_gaps(free, occupied, origin, raster, ONE_DEG)
    assert not out[90:110, 90:110].any()


def test_a_hole_near_a_return_stays_unknown() -> None:
    raster, free, occupied = _hall()
    occupied[100, 100] = True  # a post: its shadow is no beam gap
    free[100, 100] = False
    free[100, 101:104] = False
    origin = np.array([[0.5, 5.0]])
    out = fill_beam_gaps(free, occupied, origin, raster, ONE_DEG)
    assert not out[100, 101:104].any()


def test_a_closed_door_keeps_the_room_behind_it_unknown() -> None:
    raster, free, occupied = _hall()
    occupied[:, 120] = True  # a wall at E = 6 m whose door (rows 95–115) is closed: returns
    free[:, 120:199] = False  # the room behind was never seen
    origin = np.array([[5.0, 2.0]])
    before = free.copy()
    out = fill_beam_gaps(free, occupied, origin, raster, ONE_DEG)
    assert np.array_equal(out, before)


def test_filling_never_joins_two_free_components() -> None:
    rng = np.random.default_rng(0)
    raster, free, occupied = _hall()
    free &= rng.random(free.shape) > 0.05  # speckle of unknown cells
    occupied[:, 100] = True  # a wall splitting the hall in two
    free[:, 100] = False
    out = fill_beam_gaps(free, occupied, np.array([[5.0, 2.0], [5.0, 8.0]]), raster, ONE_DEG)
    eight = np.ones((3, 3), dtype=bool)
    after, n_after = ndimage.label(out, structure=eight)
    before, _ = ndimage.label(free, structure=eight)
    assert out.sum() > free.sum()  # the speckle far from the walls was filled
    for k in range(1, n_after + 1):  # each component after holds exactly one from before
        assert np.unique(before[(after == k) & free]).size == 1


def test_beam_spacing_is_the_median_step() -> None:
    assert beam_spacing_rad(np.radians(np.arange(-90.0, 90.5, 1.0))) == pytest.approx(ONE_DEG)
    assert beam_spacing_rad(np.zeros(1)) == 0.0


@pytest.mark.slow
def test_the_real_doors_of_a_corpus_world_stay_as_they_were() -> None:
    from corobot_env.worlds import build_world, load_suite, load_world
    from corobot_env.worlds.generate import prove
    from corobot_env.worlds.load import WorldParams, load_cloud
    from corobot_env.worlds.passages import NARROW_GAP_M, narrowest_gap_m

    filled = load_world("orebro")
    assert filled.meta.beam_spacing_rad == pytest.approx(ONE_DEG)  # 181 beams
    plain = build_world(load_cloud("orebro"), WorldParams(), "orebro", beam_spacing_rad=None)
    assert np.array_equal(filled.truth.occupied, plain.truth.occupied)
    new = filled.free & ~plain.free
    assert new.any() and not (new & plain.truth.occupied).any()
    eight = np.ones((3, 3), dtype=bool)
    after, n_after = ndimage.label(filled.free, structure=eight)
    before, _ = ndimage.label(plain.free, structure=eight)
    joined = ndimage.labeled_comprehension(
        before, after, np.arange(1, n_after + 1), lambda v: np.unique(v[v > 0]).size, int, 0
    )
    assert np.all(joined == 1)  # no free component was joined to another: no door opened
    from corobot_env.terrain import FREE
    from corobot_env.worlds.load import load_prior

    prior = load_prior(filled)
    ij = np.argwhere(new)
    centres = (ij + 0.5) * filled.truth.resolution_m + np.asarray(filled.truth.origin_ne)
    assert np.any(prior.occupancy_state_2d(centres) == FREE)  # the prior's slivers closed too
    suite = load_suite("orebro-hard", check_world=True)
    for s in suite.scenarios:  # each passes a door or a narrow corridor: the same gap in both
        gaps = []
        for world in (filled, plain):
            proof = prove(world, suite.inflation_m, s.start[:2], s.goal)
            assert proof is not None
            gaps.append(narrowest_gap_m(world, proof.cells, s.start[:2], s.goal))
        assert gaps[0] < NARROW_GAP_M and gaps[0] == pytest.approx(gaps[1], abs=0.05)


def test_the_fill_is_a_world_parameter() -> None:
    from corobot_env.worlds import WorldError
    from corobot_env.worlds.load import WorldParams
    from corobot_env.worlds.sources import source_defaults

    assert WorldParams().beam_gap_fill
    assert source_defaults("freiburg-campus") == {"beam_gap_fill": False}
    with pytest.raises(WorldError, match="beam_gap_fill must be true or false"):
        WorldParams(beam_gap_fill="yes")  # type: ignore[arg-type]
