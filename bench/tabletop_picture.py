"""The README's picture: a 4 cubes + 1 sphere scene with a 3-cube tower, the main view, 800x600.

Run: python bench/tabletop_picture.py [--out docs/images/tabletop.png]. The same bytes every run
(the scene is built from a seed and two kinematic actions; TinyRenderer is exact).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from llmscaffold.core.base.types import Action, WorldConfig, make_objects

SEED = 1  # the tower in the middle, the arm behind it, the purple cube and the sphere apart
TOWER = ((0, 1), (2, 1))  # the red cube on the green, then the blue on top


def main(argv: list[str] | None = None) -> int:
    """Build the scene, render it, write the PNG."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/images/tabletop.png"))
    args = ap.parse_args(argv)
    from llmscaffold.evals.report.snapshots import Renderer
    from llmscaffold.physics import World

    world = World(WorldConfig(objects=make_objects(["cube"] * 4 + ["sphere"])))
    world.reset(SEED)
    for src, dst in TOWER:
        world.execute(Action(source=src, target=dst, position="top"), "kinematic")
    state = world.state()
    world.close()
    t0 = time.perf_counter()
    with Renderer() as r:
        png = r.png(state)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_bytes(png)
    print(f"{args.out}: {len(png) // 1024} KiB, rendered in {time.perf_counter() - t0:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
