"""Benchmark rendering: milliseconds per snapshot frame (800x600, shadows), main and side views.

Run: python bench/render.py [--quick] [--json PATH] [--floor NAME=VALUE] [--repeats 5] [--frames 10]
[--width 800] [--height 600].

Figures, each the median and range over repeats (a repeat is the mean of --frames frames):
- main view and side view of a 4 cubes + 1 sphere scene with a 3-tower, the arm loaded;
- a recorded state rebuilt and rendered (what a replay or the viewer pays per picture);
- the issue's floor: a replay of a 10-step arm-mode session (4 cubes + 1 sphere, random policy) with
  `llmscaffold replay`'s defaults (640x480, the arm's motion, 2 rendering processes), seconds per replay.
"""

from __future__ import annotations

import argparse
import sys
import time

from gate import Gate
from llmscaffold.core.base.types import Action, WorldConfig, make_objects

# On the shared 2-core development machine a frame takes ~0.3 s; the floor leaves room for load.
FRAME_FLOOR_MS = 800.0
REBUILD_FLOOR_MS = 1200.0
REPLAY_FLOOR_S = 30.0  # issue 13: a 10-step arm-mode session renders in 30 s or less on this machine


def main(argv: list[str] | None = None) -> int:
    """Measure and gate."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "3 repeats of 3 frames")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--width", type=int, default=800)
    ap.add_argument("--height", type=int, default=600)
    ap.add_argument("--replays", type=int, default=3, help="replays of the 10-step arm session timed (default 3)")
    args = ap.parse_args(argv)
    gate = Gate("render", args)
    repeats, frames = (3, 3) if args.quick else (args.repeats, args.frames)

    from llmscaffold.evals.report.snapshots import Renderer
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
    _replay(gate, 1 if args.quick else args.replays)
    return gate.finish()


def _replay(gate: Gate, repeats: int) -> None:
    """Record a 10-step arm-mode session once, then time its replay with the CLI's defaults."""
    import tempfile
    from pathlib import Path

    from llmscaffold.core.config import make_config
    from llmscaffold.core.runtime.experiment import run_experiment
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.report.replay import replay
    from llmscaffold.evals.report.replay_frames import workers_for

    with tempfile.TemporaryDirectory() as d:
        with RunStore(Path(d) / "arm.db") as store:
            cfg = make_config(None, objects="4 cubes + 1 sphere", policy="random", mode="arm", sessions=1,
                              steps=10, seed=3)
            run_id = run_experiment(cfg, store, progress=False)
            vals, done = [], None
            for k in range(repeats):
                done = replay(store, run_id, 0, Path(d) / f"r{k}.gif")
                vals.append(done.seconds)
    assert done is not None
    gate.figure("replay_arm_10_steps_s", f"replay of a 10-step arm session, 640x480, motion, "
                f"{done.pictures} pictures on {done.workers} processes", vals, "replays", REPLAY_FLOOR_S, "<=", "s")
    gate.note(f"replay: {done.frames} frames shown, {done.pictures} distinct pictures rendered "
              f"(default workers for that many: {workers_for(done.pictures, None)})")


if __name__ == "__main__":
    sys.exit(main())
