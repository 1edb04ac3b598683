"""Render every corpus world: its truth beside its prior map (docs/img/worlds/NAME.png).

    PYTHONPATH=. python scripts/render_worlds.py [NAME ...] [--out docs/img/worlds]

Left: the truth (occupied cells black, observed free space white, unobserved grey). Right: the
prior map the planners get, as its clearance from the returns (distance of each 0.1 m cell centre,
m; black where it is below footprint + d_s, i.e. where a planner's robot centre may not go).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from corobot_env.core.errors import CorobotError
from corobot_env.core.figures import new_figure
from corobot_env.worlds.generate import inflation_m
from corobot_env.worlds.load import CORPUS_WORLDS, load_world
from corobot_env.worlds.prior_reach import PriorGrid


def render(name: str, out_dir: Path) -> Path:
    world = load_world(name)
    g = world.truth
    (n0, n1), (e0, e1) = g.extent_ne
    img = np.full(g.shape, 0.6)
    img[world.free] = 1.0
    img[g.occupied] = 0.0
    prior = PriorGrid.of(world)
    clear = np.where(np.isfinite(prior.distance_m), prior.distance_m, np.nan)
    fig = new_figure(CorobotError, figsize=(12, 6 * max(0.4, (n1 - n0) / (e1 - e0))))
    axes = fig.subplots(1, 2)
    ext = (e0, e1, n0, n1)
    axes[0].imshow(img, origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1)
    axes[0].set_title(f"{name}: truth ({g.shape[0]}×{g.shape[1]} cells of {g.resolution_m} m)")
    pe = prior.origin_ne[1], prior.origin_ne[1] + clear.shape[1] * prior.resolution_m
    pn = prior.origin_ne[0], prior.origin_ne[0] + clear.shape[0] * prior.resolution_m
    shown = np.where(clear >= inflation_m(), clear, 0.0)
    im = axes[1].imshow(shown, origin="lower", extent=(*pe, *pn), cmap="magma", vmin=0, vmax=2)
    axes[1].set_title(f"prior map clearance (m); black: < {inflation_m():.2f} m or unobserved")
    fig.colorbar(im, ax=axes[1], shrink=0.7)
    for ax in axes:
        ax.set_xlabel("East (m)")
        ax.set_ylabel("North (m)")
    fig.tight_layout()
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.png"
    fig.savefig(path, dpi=80)
    return path


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", default=list(CORPUS_WORLDS))
    parser.add_argument("--out", type=Path, default=Path("docs/img/worlds"))
    args = parser.parse_args(argv)
    for name in args.names:
        print(f"wrote {render(name, args.out)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
