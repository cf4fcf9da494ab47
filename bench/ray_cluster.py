"""Benchmark --executor ray against the local pool: wall time, a killed worker, one shared rate limit.

Run: python bench/ray_cluster.py [--quick] [--json PATH] [--floor NAME=VALUE]. Figures (issue 15's floors):
- arm-mode exp3 (random policy), Ray with 2 workers over the local pool with 2 workers, wall
  time, both measured here in one run on a local cluster started first (<= 1.25);
- a Ray worker killed mid-run: share of runs whose records equal an uninterrupted run's, apart
  from ids and timings (>= 1);
- --rpm 60 against a loopback server with 2 Ray workers: the most requests any 60-second window
  carried (<= 60). --quick scales the window to 6 s (60 requests per 6 s: the same check).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import tempfile
import threading
import time

from gate import Gate

# This file is named ray.py: with its folder first on sys.path, `import ray` (here, and in the
# workers, which get the driver's sys.path) would import it instead of Ray.
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

from llmscaffold.backends import LoopbackServer
from llmscaffold.backends.ratelimit import RateLimit
from llmscaffold.core.config import make_config
from llmscaffold.core.executors import LocalExecutor
from llmscaffold.core.presets import get_preset
from llmscaffold.core.ray_executor import RayExecutor
from llmscaffold.core.session import run_experiment
from llmscaffold.core.store import RunStore  # noqa: E402

WALL_FLOOR = 1.25
IDENTICAL_FLOOR = 1.0
TIMINGS = {"run_id", "policy_s", "exec_s", "latency_s", "wall_s"}


def _strip(value):
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in TIMINGS}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def records(path: str, run_id: str) -> list:
    with RunStore(path) as store:
        return [_strip(r.model_dump(mode="json")) for r in store.steps(run_id)]


def timed(config, path: str, executor) -> tuple[float, str]:
    with RunStore(path) as store:
        t0 = time.perf_counter()
        run_id = run_experiment(config, store, executor=executor, progress=False)
        return time.perf_counter() - t0, run_id


def llm_config(url: str, sessions: int, steps: int):
    return make_config(None, policy="llm", model="openai/loopback", sessions=sessions, steps=steps, mode="symbolic",
                       seed=1, candidates=4, policy_options={"client_options": {"api_base": url, "retries": 0}})


def killed_run(tmp: str, rep: int) -> float:
    """1.0 if a run whose worker is killed mid-session records what an uninterrupted run does."""
    with LoopbackServer(reply="Selected action is : 2", latency_s=0.05) as server:
        config = llm_config(server.url, sessions=3, steps=4)
        _, plain_id = timed(config, os.path.join(tmp, f"plain{rep}.db"), LocalExecutor(1))
        ex = RayExecutor(workers=2)
        ex.on_commit = lambda n: os.kill(sorted(ex.pids)[0], signal.SIGKILL) if n == 3 else None
        _, killed_id = timed(config, os.path.join(tmp, f"killed{rep}.db"), ex)
    same = records(os.path.join(tmp, f"plain{rep}.db"), plain_id) == records(os.path.join(tmp, f"killed{rep}.db"),
                                                                             killed_id)
    return 1.0 if same and len(ex.pids) > 2 else 0.0


def busiest_window(tmp: str, window_s: float, requests: int) -> tuple[int, float]:
    """(most requests in any window, seconds) for 2 Ray workers under --rpm 60 per window_s."""
    arrivals: list[float] = []
    lock = threading.Lock()

    def reply(messages) -> str:
        with lock:
            arrivals.append(time.monotonic())
        return "Selected action is : 1"

    with LoopbackServer(reply=reply) as server:
        config = llm_config(server.url, sessions=2, steps=requests // 2)
        with RunStore(os.path.join(tmp, "rpm.db")) as store:
            t0 = time.perf_counter()
            run_experiment(config, store, executor=RayExecutor(workers=2), progress=False,
                           rate_limit=RateLimit(rpm=60, window_s=window_s))
            wall = time.perf_counter() - t0
    return max(sum(1 for u in arrivals if t <= u < t + window_s) for t in arrivals), wall


def main(argv: list[str] | None = None) -> int:
    import ray

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "8 arm-mode sessions instead of exp3's 40; the rate window scaled to 6 s")
    args = ap.parse_args(argv)
    gate = Gate("ray_cluster", args)
    t0 = time.perf_counter()
    os.environ.setdefault("OPENAI_API_KEY", "sk-loopback-dummy")  # the loopback server takes any key
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    gate.note(f"local Ray {ray.__version__} cluster started in {time.perf_counter() - t0:.1f} s (not in the times)")
    sessions = 8 if args.quick else 40
    exp3 = make_config(get_preset("exp3").config, policy="random", mode="arm", sessions=sessions)
    with tempfile.TemporaryDirectory() as tmp:
        pool_s, pool_id = timed(exp3, os.path.join(tmp, "pool.db"), LocalExecutor(2))
        ray_s, ray_id = timed(exp3, os.path.join(tmp, "ray.db"), RayExecutor(workers=2))
        gate.figure("wall_ray_over_pool", f"arm-mode exp3 ({sessions} sessions x {exp3.steps} steps, random), "
                    "Ray 2 workers over the local pool's 2, wall time", [ray_s / pool_s], "runs",
                    floor=WALL_FLOOR, op="<=", fmt=".2f")
        gate.note(f"Ray {ray_s:.1f} s, local pool {pool_s:.1f} s; records equal: "
                  f"{records(os.path.join(tmp, 'pool.db'), pool_id) == records(os.path.join(tmp, 'ray.db'), ray_id)}")
        gate.figure("killed_worker_identical", "runs with a Ray worker killed mid-session whose records equal an "
                    "uninterrupted run's", [killed_run(tmp, 0)], "runs", floor=IDENTICAL_FLOOR, fmt=".0%")
        window = 6.0 if args.quick else 60.0
        most, wall = busiest_window(tmp, window, 80)
        gate.figure("rpm60_busiest_window", f"--rpm 60 per {window:g} s, 2 Ray workers, 80 requests to a loopback "
                    f"server: most requests in any {window:g}-second window", [most], "runs", floor=60, op="<=",
                    fmt=".0f")
        gate.note(f"the 80 requests took {wall:.1f} s")
    ray.shutdown()
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
