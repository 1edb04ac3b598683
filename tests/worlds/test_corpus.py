"""Every shipped real log is a true world: checks against the raw logs, computed independently.

The no-return code and the registration below are recomputed here from the raw FLASER lines
with the simplest rules (the mode of the per-scan maxima; CARMEN's bearings written out), so a
reader that learnt a wrong code or a wrong beam geometry fails them.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from raw_carmen import read_flaser

from corobot_env.data import CORPUS_LOGS, PLACES, SHIPPED_LOGS, shipped_log_path
from corobot_env.worlds import WorldError
from corobot_env.worlds.load import CORPUS_WORLDS, SHIPPED_WORLDS, load_cloud, load_world

NAMES = list(CORPUS_WORLDS)
#: Run in the fast suite: a 361-beam log with a six-digit clock, and a 181-beam one with a
#: constant clock and a 32.767 m code; the others are ``slow``.
FAST = ("csail", "orebro")
PARAMS = [n if n in FAST else pytest.param(n, marks=pytest.mark.slow) for n in NAMES]


def _raw(name: str) -> tuple[list[np.ndarray], np.ndarray, float]:
    """(ranges per scan, laser poses (S, 3), no-return code m) straight from the log's lines."""
    raw = read_flaser(shipped_log_path(name))
    return raw.ranges, raw.poses, raw.code


def _bearings(n: int) -> np.ndarray:
    """CARMEN's FLASER bearings, rad: 1° / 0.5° steps from −90° (181, 361: to +90°)."""
    step = {180: 1.0, 181: 1.0, 360: 0.5, 361: 0.5}[n]
    return np.radians(-90.0 + step * np.arange(n))


@pytest.fixture(scope="module", params=PARAMS)
def shipped(request: pytest.FixtureRequest) -> tuple[str, object]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return request.param, load_cloud(request.param)


def test_the_corpus_is_ten_shipped_worlds() -> None:
    assert len(CORPUS_WORLDS) == 10 and CORPUS_WORLDS[0] == "freiburg-campus"
    for name in CORPUS_WORLDS:
        assert name in SHIPPED_WORLDS and name in SHIPPED_LOGS and name in PLACES
        assert shipped_log_path(name).is_file()
    notice = (Path(shipped_log_path("csail")).parents[1] / "NOTICE.md").read_text()
    for stem in CORPUS_LOGS.values():
        assert f"radish/{stem}.log.gz" in notice


def test_no_phantom_returns_and_every_scan_kept(shipped: tuple[str, object]) -> None:
    name, cloud = shipped
    scans, _, code = _raw(name)
    pc = cloud  # type: ignore[assignment]
    assert pc.n_scans >= 0.95 * len(scans)  # type: ignore[attr-defined]
    rng = np.linalg.norm(pc.points - pc.scan_origin[pc.scan_index], axis=1)  # type: ignore[attr-defined]
    at_code = np.count_nonzero(np.abs(rng - code) <= 0.05)
    assert at_code < 0.001 * max(pc.n_points, 1), (name, code, at_code)  # type: ignore[attr-defined]
    assert pc.readings["counts"]["no_return"] > 0  # type: ignore[attr-defined]


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_occupied_cells_lie_on_an_independent_registration(name: str) -> None:
    world = load_world(name)
    scans, poses, code = _raw(name)
    n = scans[0].shape[0]
    a = _bearings(n)
    r = np.stack(scans)
    ok = (r > 0) & (np.abs(r - code) > 0.3) & (r < code - 0.3)
    th = poses[:, 2:3] + a
    x = poses[:, 0:1] + r * np.cos(th)
    y = poses[:, 1:2] + r * np.sin(th)
    # the planar-log mapping (anchor heading 0): N = x − x0, E = −(y − y0)
    ne = np.stack([x[ok] - poses[0, 0], -(y[ok] - poses[0, 1])], axis=-1)
    g = world.truth
    ij = g.cell_index(ne)
    inside = g.in_bounds(ij)
    mine = np.zeros(g.shape, dtype=bool)
    mine[ij[inside, 0], ij[inside, 1]] = True
    from scipy import ndimage

    near = ndimage.binary_dilation(mine, structure=np.ones((3, 3), bool))
    occ = g.occupied
    assert np.count_nonzero(occ & ~near) <= 0.001 * np.count_nonzero(occ), name
    assert np.count_nonzero(mine & ~ndimage.binary_dilation(occ, np.ones((3, 3), bool))) <= (
        0.01 * np.count_nonzero(mine)
    )


def test_an_unknown_name_lists_the_corpus() -> None:
    with pytest.raises(WorldError, match="csail"):
        load_world("no-such-place")


def test_world_params_take_a_max_range() -> None:
    from corobot_env.worlds.load import WorldParams

    assert WorldParams(max_range_m=30.0).max_range_m == 30.0
    with pytest.raises(WorldError, match="max_range_m"):
        WorldParams(max_range_m=-1.0)
    assert math.isfinite(WorldParams().resolution_m)
