"""Why a suite is hard for map-based planners: is each scenario reachable *on the prior map*?

A suite proves every scenario reachable on the **truth** inflated by its ``inflation_m``; a
planner on the prior map sees the prior's surface instead (the implicit terrain's isosurface,
``isolevel`` from the returns) and keeps its own margin from it. :func:`prior_reachability`
runs the 8-connected grid search of the worlds package on the prior map
(:class:`corobot_env.worlds.prior_reach.PriorGrid`: 0.1 m cells whose prior distance is at
least ``margin_m``, inside observed free space, over the whole world), so a benchmark report
can tell "the planner failed" from "no path exists at that margin on that map". Suites with
``map_access="prior"`` are generated so that every scenario passes at their ``prior_margin_m``
(footprint + d_s + the grid's discretisation slack).

Run ``python -m corobot_env.evaluation.diagnose campus-easy 0.31 0.41`` for a table.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING

from corobot_env.worlds.prior_reach import PRIOR_RES_M, PriorGrid

if TYPE_CHECKING:
    from corobot_env.worlds.scenarios import Suite
    from corobot_env.worlds.world import World


@dataclass(frozen=True)
class Reachability:
    """One scenario: shortest path on the prior map at a margin (inf: unreachable), m."""

    scenario: str
    margin_m: float
    prior_shortest_m: float
    truth_shortest_m: float


def prior_reachability(
    world: World, suite: Suite, margin_m: float, *, res_m: float = PRIOR_RES_M
) -> list[Reachability]:
    """Per scenario, the grid shortest path (m) on cells with prior distance ≥ ``margin_m`` (m)."""
    grid = PriorGrid.of(world, res_m)
    return [
        Reachability(
            sc.id, margin_m, grid.shortest_m(sc.start[:2], sc.goal, margin_m), sc.shortest_m
        )
        for sc in suite.scenarios
    ]


def main(argv: list[str]) -> int:
    """``diagnose SUITE MARGIN [MARGIN …]``: print reachable counts per margin."""
    from corobot_env.worlds import load_suite, load_world

    if len(argv) < 2:
        print("usage: python -m corobot_env.evaluation.diagnose SUITE MARGIN [MARGIN ...]")
        return 2
    suite = load_suite(argv[0])
    world = load_world(suite.world)
    print(
        f"{suite.name}: proved at inflation {suite.inflation_m} m (truth), prior margin "
        f"{suite.prior_margin_m} m (prior map)"
    )
    for margin in (float(m) for m in argv[1:]):
        rows = prior_reachability(world, suite, margin)
        ok = [r for r in rows if math.isfinite(r.prior_shortest_m)]
        test = [r for r, s in zip(rows, suite.scenarios, strict=True) if s.split == "test"]
        n_test = sum(math.isfinite(r.prior_shortest_m) for r in test)
        print(
            f"{suite.name}: margin {margin:.2f} m on the prior map: {len(ok)}/{len(rows)} "
            f"reachable ({n_test}/{len(test)} of the test split)"
        )
        for r in rows:
            print(
                f"  {r.scenario}: prior {r.prior_shortest_m:.1f} m, truth {r.truth_shortest_m:.1f}"
            )
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(sys.argv[1:]))
