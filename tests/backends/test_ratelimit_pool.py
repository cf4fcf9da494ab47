"""One rate limit across local pool workers, as a loopback server counts it; a 429 slows every worker."""

from __future__ import annotations

from llmscaffold.backends import LoopbackServer
from llmscaffold.backends.ratelimit import RateLimit
from llmscaffold.core.config import make_config
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.store import RunStore


def _config(url: str, sessions: int, steps: int, retries: int = 0):
    return make_config(None, policy="llm", model="openai/loopback", sessions=sessions, steps=steps, mode="symbolic",
                       seed=2, candidates=4,
                       policy_options={"client_options": {"api_base": url, "retries": retries, "backoff_s": 0.0}})


def busiest(times: list[float], window: float) -> int:
    """The most requests any sliding window of `window` seconds (starting at an arrival) holds."""
    return max(sum(1 for u in times if t <= u < t + window) for t in times)


def test_pool_workers_share_one_window_at_the_server(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    with LoopbackServer() as server, RunStore("r.db") as store:
        # 6 requests per 1.5-second window stands in for --rpm 60 per minute: the same check, scaled
        run_experiment(_config(server.url, sessions=2, steps=5), store, workers=2, progress=False,
                       rate_limit=RateLimit(rpm=6, window_s=1.5))
    times = server.arrivals
    assert len(times) == 10
    assert busiest(times, 1.5) <= 6
    assert times[-1] - times[0] >= 1.5  # 10 requests at 6 a window needed a second window


def test_a_429_pauses_every_worker_and_is_recorded(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test")
    with LoopbackServer(fail_first=1, fail_status=429) as server, RunStore("r.db") as store:
        run_id = run_experiment(_config(server.url, sessions=2, steps=3, retries=2), store, workers=2,
                                progress=False, rate_limit=RateLimit(rpm=600))
        calls = [c for r in store.steps(run_id) for c in r.decision.calls]
    retried = [c for c in calls if c.retry_errors]
    assert len(retried) == 1 and "rate limited" in retried[0].retry_errors[0]  # recorded with its call
    times = server.arrivals  # the 429 first, then 6 answered requests
    assert len(times) == 7
    # The 429 paused the shared limit for a second once its worker saw it: no worker sent anything
    # then (a request granted to the other one just before may still arrive). Without the pause
    # the 7 requests (no latency, no backoff) all go within a fraction of a second.
    gap = max(b - a for a, b in zip(times, times[1:]))
    assert gap >= 0.9, [round(t - times[0], 3) for t in times]
