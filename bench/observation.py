"""Benchmark image observation: render cost per frame, and a text+image bench that re-runs from the cache.

Run: python bench/observation.py [--quick] [--json PATH] [--floor NAME=VALUE] [--suite sphere-top-v1]
[--frames 10]

Figures, each the median and range over what it says:
1. Milliseconds per frame of the picture a model is sent (core.observation.SceneImager: the state
   rebuilt, the arm loaded, the main view rendered with shadows, PNG encoded) at the default
   512x384, over distinct suite items; 800x600 (the snapshots' size) beside it, not gated.
2. The floor: `llmscaffold bench SUITE --models openai/vlm,echo --observation text,text+image` through
   the loopback server (LiteLLM, openai/<name> + api_base), each pass a fresh CLI process. Pass 1
   asks; pass 2 (answers recorded) and pass 3 (recorded answers deleted, so every picture is rendered
   again in a new process and every question looked up by its image hash) must reach the server 0
   times, with every pass-3 answer from the cache.
3. Frames rendered by a text-only bench of the same suite (must be 0: text runs pay nothing).

The loopback server is a stand-in, not a vision model: it answers 1 to text and 2 to a picture, so
the comparison table (printed) shows the machinery, not how well a model sees.
"""

from __future__ import annotations

import argparse
import os
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from gate import Gate  # noqa: E402

# A 512x384 frame (rebuild included) reads ~0.25 s on the quiet 2-core machine, ~0.6 s at load 7.
FRAME_FLOOR_MS = 1000.0


def bench_render(gate: Gate, suite: str, frames: int) -> None:
    """ms per frame at 512x384 (gated) and 800x600, each frame a distinct item's state."""
    from llmscaffold.core.observation import IMAGE_SIZE, SceneImager
    from llmscaffold.evals.suites.catalog import load_suite

    items = load_suite(suite).items
    states = [items[i % len(items)].state for i in range(frames)]
    for size in (IMAGE_SIZE, (800, 600)):
        with SceneImager(size, keep=0) as imager:  # keeps nothing: every frame is rendered
            imager.image(items[-1].state)  # the world and the arm are built once per imager: not the figure
            times, nbytes = [], []
            for state in states:
                t0 = time.perf_counter()
                nbytes.append(len(imager.image(state).png))
                times.append((time.perf_counter() - t0) * 1000)
        label = f"{size[0]}x{size[1]}"
        default = size == IMAGE_SIZE
        gate.figure(f"frame_ms_{label}", f"{'model picture (default size)' if default else 'snapshot size'} "
                    f"{label}: state rebuilt + main view with shadows + PNG", times, "frames",
                    FRAME_FLOOR_MS if default else None, "<=", "ms", fmt=",.0f")
        gate.note(f"PNG bytes at {label}: median {sorted(nbytes)[len(nbytes) // 2]:,}")


def _bench_cli(args: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "llmscaffold.core.cli.main", "bench", *args],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"llmscaffold bench failed (exit {proc.returncode}):\n{proc.stderr[-2000:]}")
    return time.perf_counter() - t0, proc.stdout


def _reply(messages: list[dict]) -> str:
    from llmscaffold.backends.images import has_images

    return "<reasoning>stand-in</reasoning> Selected action is : " + ("2" if has_images(messages) else "1")


def bench_cache_rerun(gate: Gate, suite: str, quick: bool) -> None:
    """The floor: a text+image bench through the loopback server re-runs with no new calls."""
    from llmscaffold.backends import LoopbackServer
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.suites.catalog import load_suite
    from llmscaffold.evals.suites.format import write_suite

    with tempfile.TemporaryDirectory() as tmp, LoopbackServer(reply=_reply) as server:
        path = suite
        if quick:
            path = str(write_suite(load_suite(suite).items[:6], Path(tmp) / "quick.jsonl"))
        n_items = len(load_suite(path).items)
        db, out = str(Path(tmp) / "bench.db"), str(Path(tmp) / "out")
        argv = [path, "--models", "openai/vlm,echo", "--api-base", server.url, "--observation", "text,text+image",
                "--db", db, "--out", out, "--no-plot"]
        walls, asked = [], []
        for step in ("ask", "recorded", "forgotten"):
            if step == "forgotten":
                with sqlite3.connect(db) as con:
                    con.execute("DELETE FROM bench_results")
            before = len(server.requests)
            wall, _ = _bench_cli(argv)
            walls.append(wall)
            asked.append(len(server.requests) - before)
        with RunStore(db) as store:
            rows = [r for r in store.bench_results() if not r["model"].startswith("echo")]
        pictures = sum(1 for imgs in server.images if imgs)
        gate.note(f"{n_items} items x 2 models x (text, text+image); pass walls {', '.join(f'{w:.1f} s' for w in walls)}"
                  f"; pass 1 asked the server {asked[0]} times ({pictures} with a picture)")
        if asked[0] != 2 * n_items or pictures != n_items:
            raise SystemExit(f"pass 1 asked {asked[0]} times ({pictures} pictures), not {2 * n_items} "
                             f"({n_items}): benchmark is broken")
        gate.figure("rerun_new_calls", "requests reaching the server on re-runs (answers recorded; answers "
                    "deleted, pictures re-rendered in a new process)", asked[1:], "re-runs", 0.0, "<=", fmt=",.0f")
        gate.figure("rerun_from_cache", "share of the re-asked answers served by the response cache",
                    [float(all(r["score"]["cached"] for r in rows))], "bench", 1.0, ">=", fmt=".0%")
        report = (Path(out) / "report.md").read_text(encoding="utf-8")
        section = report[report.find("## Text against picture"):]
        print("\n" + section.strip() + "\n", flush=True)


def bench_text_renders_nothing(gate: Gate, suite: str) -> None:
    """Frames rendered by a text-only bench (echo): 0, the observation code costs text runs nothing."""
    from llmscaffold.core import observation
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.bench.runner import BenchConfig, run_bench

    frames = []
    original = observation.SceneImager.image

    def counted(self, state):
        frames.append(state.state_id)
        return original(self, state)

    observation.SceneImager.image = counted  # type: ignore[method-assign]
    try:
        with tempfile.TemporaryDirectory() as tmp, RunStore(Path(tmp) / "t.db") as store:
            t0 = time.perf_counter()
            result = run_bench(BenchConfig(suite=suite, models=["echo"]), store)
            wall = time.perf_counter() - t0
    finally:
        observation.SceneImager.image = original  # type: ignore[method-assign]
    gate.figure("text_bench_frames", f"frames rendered by a text-only bench ({len(result.rows)} answers, "
                f"{wall:.2f} s)", [len(frames)], "bench", 0.0, "<=", fmt=",.0f")


def main(argv: list[str] | None = None) -> int:
    """Measure and gate."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "6 items and 4 frames")
    ap.add_argument("--suite", default="sphere-top-v1", help="curated suite id or JSONL path")
    ap.add_argument("--frames", type=int, default=10, help="frames timed per size")
    args = ap.parse_args(argv)
    gate = Gate("observation", args)
    bench_render(gate, args.suite, 4 if args.quick else args.frames)
    bench_cache_rerun(gate, args.suite, args.quick)
    bench_text_renders_nothing(gate, args.suite)
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
