"""Benchmark --executor ray against the local pool: wall time, killed workers, one shared rate limit.

Run: python bench/ray_cluster.py [--quick] [--json PATH] [--floor NAME=VALUE]. Figures (issue 15's
floors), all on a local 2-CPU cluster started first (its start is not timed):
- arm-mode exp3 (random policy, 40 sessions x 10 steps), Ray with 2 workers over the local pool
  with 2 workers, wall time, both measured in one run, median over repeats (order alternating);
- a Ray worker killed mid-session (by the loopback server, while its request waits): share of
  runs whose records equal an uninterrupted run's, apart from ids and timings (>= 1); the same
  for a bench on Ray (rows equal a local bench's);
- --rpm 60 against a loopback server, 2 workers, 80 requests: the most requests any sliding
  60-second window carried at the server, for the local pool and for Ray (<= 60). --quick scales
  the window to 6 s (60 requests per 6 s: the same check) and runs smaller.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import sys
import tempfile
import threading
import time

from gate import Gate

from llmscaffold.backends import LoopbackServer
from llmscaffold.backends.ratelimit import RateLimit
from llmscaffold.core.config import make_config
from llmscaffold.core.presets import get_preset
from llmscaffold.core.runtime.executors import LocalExecutor
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.runtime.ray_executor import RayExecutor
from llmscaffold.core.store import RunStore
from llmscaffold.evals.bench.ray_bench import RayBench
from llmscaffold.evals.bench.runner import BenchConfig, make_clients, run_bench

WALL_FLOOR = 1.25
IDENTICAL_FLOOR = 1.0
RPM = 60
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


def timed(config, path: str, executor, **kw) -> tuple[float, str]:
    with RunStore(path) as store:
        t0 = time.perf_counter()
        run_id = run_experiment(config, store, executor=executor, progress=False, **kw)
        return time.perf_counter() - t0, run_id


def llm_config(url: str, sessions: int, steps: int):
    return make_config(None, policy="llm", model="openai/loopback", sessions=sessions, steps=steps, mode="symbolic",
                       seed=1, candidates=4, policy_options={"client_options": {"api_base": url, "retries": 0}})


class Killer:
    """Loopback replies; at request kill_at it kills one worker that runs a session or shard now."""

    def __init__(self, reply: str | None = None) -> None:
        self.reply_text, self.kill_at, self.running, self.killed = reply, 0, None, 0
        self.count = 0
        self._lock = threading.Lock()

    def reply(self, messages) -> str:
        with self._lock:
            self.count += 1
            n = self.count
        if n == self.kill_at and self.running is not None:
            time.sleep(0.5)  # the driver has every running task's process id by now
            pids = sorted(set(self.running.values()))
            if pids:
                os.kill(pids[0], signal.SIGKILL)
                self.killed += 1
        if self.reply_text is not None:
            return self.reply_text
        last = messages[-1]["content"]
        return "no idea" if len(last) % 3 == 0 else "Selected action is : 2"


def killed_run(tmp: str, rep: int) -> float:
    """1.0 if a run whose worker is killed mid-session records what an uninterrupted run does."""
    killer = Killer(reply="Selected action is : 2")
    with LoopbackServer(reply=killer.reply) as server:
        config = llm_config(server.url, sessions=3, steps=4)
        _, plain_id = timed(config, os.path.join(tmp, f"plain{rep}.db"), LocalExecutor(1))
        ex = RayExecutor(workers=2)
        killer.count, killer.kill_at, killer.running = 0, 3, ex.running
        _, killed_id = timed(config, os.path.join(tmp, f"killed{rep}.db"), ex)
    same = records(os.path.join(tmp, f"plain{rep}.db"), plain_id) == records(os.path.join(tmp, f"killed{rep}.db"),
                                                                             killed_id)
    return 1.0 if same and killer.killed == 1 and ex.retried >= 1 else 0.0


def killed_bench(tmp: str, rep: int) -> float:
    """1.0 if a bench on Ray with a worker killed mid-shard stores the rows a local bench does."""
    killer = Killer()
    config = BenchConfig(suite="sphere-top-v1", models=["openai/loopback"], chunk=16)

    def bench(path: str, executor) -> list:
        with RunStore(path) as store:
            clients = make_clients(config.models, cache=store.response_cache(), api_base=server.url)
            result = run_bench(config, store, clients=clients, executor=executor)
            return [{k: v for k, v in r.items() if k != "created"} for r in store.bench_results(result.bench_id)]

    with LoopbackServer(reply=killer.reply) as server:
        local = bench(os.path.join(tmp, f"blocal{rep}.db"), None)
        with RayBench(workers=2, api_base=server.url) as rb:
            killer.count, killer.kill_at, killer.running = 0, 6, rb.running
            on_ray = bench(os.path.join(tmp, f"bray{rep}.db"), rb)
    return 1.0 if on_ray == local and len(local) == 24 and killer.killed == 1 and rb.retried >= 1 else 0.0


def busiest_window(tmp: str, name: str, executor, window_s: float, requests: int) -> tuple[int, float]:
    """(most requests in any sliding window at the server, seconds) for 2 workers under --rpm 60."""
    with LoopbackServer() as server:
        config = llm_config(server.url, sessions=2, steps=requests // 2)
        wall, _ = timed(config, os.path.join(tmp, f"rpm-{name}.db"), executor,
                        rate_limit=RateLimit(rpm=RPM, window_s=window_s))
        t = server.arrivals
    assert len(t) == requests, f"{len(t)} requests reached the server, not {requests}"
    return max(sum(1 for u in t if a <= u < a + window_s) for a in t), wall


def _spread(values: list[float]) -> str:
    return f"{statistics.median(values):.1f} s [{min(values):.1f} – {max(values):.1f}]"


def main(argv: list[str] | None = None) -> int:
    import ray

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "8 arm-mode sessions instead of exp3's 40, one repeat; the rate window scaled to 6 s")
    ap.add_argument("--repeats", type=int, default=None, help="repeats of the wall-time pair (default 3; --quick 1)")
    args = ap.parse_args(argv)
    gate = Gate("ray_cluster", args)
    t0 = time.perf_counter()
    # the workers' environment is the cluster's: the loopback server takes any key
    os.environ.setdefault("OPENAI_API_KEY", "sk-loopback-dummy")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    gate.note(f"local Ray {ray.__version__} cluster (2 CPUs) started in {time.perf_counter() - t0:.1f} s "
              "(not in the times)")
    sessions, repeats = (8, 1) if args.quick else (40, 3)
    repeats = args.repeats or repeats
    exp3 = make_config(get_preset("exp3").config, policy="random", mode="arm", sessions=sessions)
    with tempfile.TemporaryDirectory() as tmp:
        pool_s, ray_s, equal = [], [], []
        for rep in range(repeats):  # alternate the order: neither always runs on a warmer machine
            runs = [("pool", LocalExecutor(2)), ("ray", RayExecutor(workers=2))]
            got = {}
            for name, ex in runs if rep % 2 == 0 else runs[::-1]:
                got[name] = timed(exp3, os.path.join(tmp, f"{name}{rep}.db"), ex)
            pool_s.append(got["pool"][0])
            ray_s.append(got["ray"][0])
            equal.append(records(os.path.join(tmp, f"pool{rep}.db"), got["pool"][1])
                         == records(os.path.join(tmp, f"ray{rep}.db"), got["ray"][1]))
        gate.figure("wall_ray_over_pool", f"arm-mode exp3 ({sessions} sessions x {exp3.steps} steps, random), "
                    "Ray 2 workers over the local pool's 2, wall time", [r / p for r, p in zip(ray_s, pool_s)],
                    "repeats", floor=WALL_FLOOR, op="<=", fmt=".2f")
        gate.note(f"Ray {_spread(ray_s)}, local pool {_spread(pool_s)} (median [min – max]); the first Ray run "
                  f"includes its workers' first imports; records equal in every repeat: {all(equal)}")
        kills = 1 if args.quick else 2
        gate.figure("killed_worker_identical", "runs with a Ray worker killed mid-session whose records equal an "
                    "uninterrupted run's", [killed_run(tmp, r) for r in range(kills)], "runs",
                    floor=IDENTICAL_FLOOR, fmt=".0%")
        gate.figure("killed_bench_identical", "benches on Ray (sphere-top-v1, 2 workers) with a worker killed "
                    "mid-shard whose rows equal a local bench's", [killed_bench(tmp, r) for r in range(kills)],
                    "bench runs", floor=IDENTICAL_FLOOR, fmt=".0%")
        window = 6.0 if args.quick else 60.0
        for name, ex in (("pool", LocalExecutor(2)), ("ray", RayExecutor(workers=2))):
            most, wall = busiest_window(tmp, name, ex, window, 80)
            gate.figure(f"rpm60_busiest_window_{name}", f"--rpm 60 per {window:g} s, 2 {name} workers, 80 requests "
                        f"to a loopback server: most requests in any sliding {window:g}-second window at the server",
                        [most], "runs", floor=RPM, op="<=", fmt=".0f")
            gate.note(f"{name}: the 80 requests took {wall:.1f} s")
    ray.shutdown()
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
