"""Benchmark rendering: milliseconds per snapshot frame (800x600, shadows), main and side views.

Run: python bench/render.py [--quick] [--json PATH] [--floor NAME=VALUE] [--repeats 5] [--frames 10]
[--width 800] [--height 600].

Figures, each the median and range over repeats (a repeat is the mean of --frames frames):
- main view and side view of a 4 cubes + 1 sphere scene with a 3-tower, the arm loaded;
- a recorded state rebuilt and rendered (what a replay or the viewer pays per picture).
"""

from __future__ import annotations

import argparse
import sys
import time

from gate import Gate
from llmscaffold.core.types import Action, WorldConfig, make_objects

# On the shared 2-core development machine a frame takes ~0.3 s; the floor leaves room for load.
FRAME_FLOOR_MS = 800.0
REBUILD_FLOOR_MS = 1200.0


def main(argv: list[str] | None = None) -> int:
    """Measure and gate."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "3 repeats of 3 frames")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--width", type=int, default=800)
    ap.add_argument("--height", type=int, default=600)
    args = ap.parse_args(argv)
    gate = Gate("render", args)
    repeats, frames = (3, 3) if args.quick else (args.repeats, args.frames)

    from llmscaffold.evals.snapshots import Renderer
    from llmscaffold.physics import World

    world = World(WorldConfig(objects=make_objects(["cube"] * 4 + ["sphere"])))
    world.reset(3)
    for src in (0, 2):
        world.execute(Action(source=src, target=1, position="top"), "kinematic")
    state = world.state()
    world.close()
    size = f"{args.width}x{args.height}"
    with Renderer(width=args.width, height=args.height) as r:
        r.world(state)
        for view in ("main", "side"):
            vals = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                for _ in range(frames):
                    r.frame(view)
                vals.append((time.perf_counter() - t0) * 1000 / frames)
            gate.figure(f"{view}_ms_per_frame", f"{view} view, {size}, shadows", vals, f"repeats of {frames} frames",
                        FRAME_FLOOR_MS, "<=", "ms")
        vals = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(frames):
                r.world(state)
                r.frame("main")
            vals.append((time.perf_counter() - t0) * 1000 / frames)
        gate.figure("rebuild_ms_per_frame", f"state rebuilt + main view, {size}", vals,
                    f"repeats of {frames} frames", REBUILD_FLOOR_MS, "<=", "ms")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
