"""Benchmark the backends: LiteLLM fan-out, cache hits, and the embedded model per step.

    python bench/backends.py [--latency 0.1] [--local-steps 3] [--skip-local]

1. Calls per second through LiteLLM against the loopback OpenAI-compatible server with a
   fixed artificial latency, at concurrency 1, 4 and 16. Floor: >= 12x at 16 over 1.
2. Cache hits per second through LLMClient.complete (MemoryCache and SQLiteCache) on
   paper-sized prompts. Floor: >= 5,000 hits/s.
3. Seconds per step of the embedded model (local/smollm2) on a paper-style prompt with
   JSON-schema output. Baseline named: one arm pick-and-place, 1 to 1.7 s (REFERENCE.md).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from llmscaffold.backends import LLMClient, MemoryCache, SQLiteCache  # noqa: E402
from llmscaffold.backends.loopback import LoopbackProcess  # noqa: E402

SPEEDUP_FLOOR = 12.0
HITS_FLOOR = 5_000.0
PICK_PLACE_S = (1.0, 1.7)

COLORS = ["red", "green", "blue", "purple", "black"]
SYSTEM = (
    "There are some objects on the table. Which manipulation alternative on them yields an "
    "interesting outcome? Choose one and explain.\n"
    "Your output should be a JSON object with two fields: \"reasoning\" (some sentences) and "
    "\"selected_action\" (the number of the selected action)."
    "\n Note: Do not put colors into consideration when making your choice."
)
PHRASE = {"top": "on top of", "next": "next to"}


def paper_messages(rng: np.random.Generator, history_len: int = 3, k: int = 10) -> list[dict[str, str]]:
    """[system, user] as in the paper: 5 cubes, a few relations, history, k numbered candidates."""
    names = [f"{c} cube" for c in COLORS]

    def action() -> str:
        s, t = rng.choice(5, size=2, replace=False)
        pos = "top" if rng.random() < 2 / 3 else "next"  # the released sampler's weights
        return f"Put the {names[s]} {PHRASE[pos]} the {names[t]}"

    lines = ["There is a red cube, a green cube, a blue cube, a purple cube and a black cube in the current scene."]
    lines += ["the green cube is stacked on the red cube.", "the blue cube is next to the purple cube."]
    lines.append("Previously executed actions:")
    lines += [action() for _ in range(history_len)]
    lines.append("Possible actions:")
    lines += [f"{i} ) {action()}" for i in range(1, k + 1)]
    return [{"role": "system", "content": SYSTEM}, {"role": "user", "content": "\n\n".join(lines)}]


def choice_schema(k: int = 10) -> dict:
    """{"reasoning": str, "selected_action": 1..k}."""
    return {
        "type": "object",
        "properties": {"reasoning": {"type": "string"},
                       "selected_action": {"type": "integer", "minimum": 1, "maximum": k}},
        "required": ["reasoning", "selected_action"],
        "additionalProperties": False,
    }


def bench_fanout(latency: float, rounds: int, repeats: int = 3) -> float:
    """Calls/s at concurrency 1, 4, 16; returns the 16-over-1 ratio."""
    print(f"[1] LiteLLM -> loopback server process (openai/<name> + api_base), "
          f"{latency * 1000:.0f} ms artificial latency")
    rates: dict[int, float] = {}
    with LoopbackProcess(reply="<reasoning>a tower</reasoning>\n\nSelected action is : 3", latency_s=latency) as srv:
        for conc in (1, 4, 16):
            client = LLMClient("openai/loopback", api_base=srv.url, api_key="sk-loopback", max_concurrency=conc,
                               retries=0)
            warm = [{"messages": [{"role": "user", "content": f"warm {conc} {i}"}]} for i in range(conc)]
            client.complete_many(warm)
            n = conc * rounds
            trials = []
            for rep in range(repeats):  # best of a few: the machine is shared, noise only slows
                reqs = [{"messages": [{"role": "user", "content": f"call {conc} {rep} {i}"}]} for i in range(n)]
                t0 = time.perf_counter()
                out = client.complete_many(reqs)
                trials.append(n / (time.perf_counter() - t0))
                assert all(c.text.endswith(": 3") for c in out)
            rates[conc] = max(trials)
            print(f"    concurrency {conc:2d}: {rates[conc]:7.1f} calls/s  (best of {repeats} x {n} calls, median "
                  f"{statistics.median(trials):.1f}; ideal {conc / latency:.0f}/s; peak in flight "
                  f"{client.peak_concurrency})")
    ratio = rates[16] / rates[1]
    verdict = "meets" if ratio >= SPEEDUP_FLOOR else "BELOW"
    print(f"    speed-up at 16 over 1: {ratio:.1f}x  (floor >= {SPEEDUP_FLOOR:.0f}x: {verdict} the floor; "
          f"ratio to floor {ratio / SPEEDUP_FLOOR:.2f})")
    return ratio


def bench_cache(n_prompts: int, n_hits: int) -> dict[str, float]:
    """Hits/s from MemoryCache and SQLiteCache through LLMClient.complete."""
    print(f"[2] cache hits through LLMClient.complete, paper-sized prompts ({n_prompts} distinct, {n_hits} hits)")
    rng = np.random.default_rng(0)
    prompts = [paper_messages(rng) for _ in range(n_prompts)]
    rates = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, cache in (("memory", MemoryCache()), ("sqlite", SQLiteCache(Path(tmp) / "store.sqlite"))):
            client = LLMClient("echo", cache=cache)
            for m in prompts:
                client.complete(m)
            t0 = time.perf_counter()
            for i in range(n_hits):
                c = client.complete(prompts[i % n_prompts])
                if not c.cached:
                    raise SystemExit(f"cache miss on a stored prompt ({name}): benchmark is broken")
            rates[name] = n_hits / (time.perf_counter() - t0)
            verdict = "meets" if rates[name] >= HITS_FLOOR else "BELOW"
            print(f"    {name:6s}: {rates[name]:9.0f} hits/s  (floor >= {HITS_FLOOR:.0f}: {verdict}; "
                  f"ratio to floor {rates[name] / HITS_FLOOR:.1f}x)")
            if isinstance(cache, SQLiteCache):
                cache.close()
    return rates


def bench_local(steps: int, max_tokens: int) -> None:
    """Seconds per step of local/smollm2 on paper-style prompts with JSON-schema output."""
    from llmscaffold.backends.local import LocalLlamaBackend, llama_available

    print(f"[3] embedded model local/smollm2, paper-style prompt (5 cubes, 10 candidates), JSON schema, "
          f"max_tokens={max_tokens}")
    if not llama_available():
        print("    skipped: llama-cpp-python is not installed (pip install 'llmscaffold[local]')")
        return
    backend = LocalLlamaBackend("local/smollm2")
    client = LLMClient("local/smollm2", backend=backend)
    rng = np.random.default_rng(1)
    t0 = time.perf_counter()
    client.complete([{"role": "user", "content": "hi"}], max_tokens=1)  # load the model once
    print(f"    load + first token: {time.perf_counter() - t0:.2f} s  (n_threads={backend.n_threads})")
    times, parsed, ptok, ctok = [], 0, [], []
    for _ in range(steps):
        out = client.complete(paper_messages(rng), max_tokens=max_tokens, json_schema=choice_schema())
        times.append(out.latency_s)
        ptok.append(out.prompt_tokens)
        ctok.append(out.completion_tokens)
        try:
            parsed += int(1 <= int(json.loads(out.text)["selected_action"]) <= 10)
        except (ValueError, KeyError, TypeError):
            pass
    mean = statistics.mean(times)
    print(f"    seconds per step: mean {mean:.2f}, min {min(times):.2f}, max {max(times):.2f} over {steps} steps")
    print(f"    tokens per step: prompt {statistics.mean(ptok):.0f}, completion {statistics.mean(ctok):.0f}; "
          f"answers parsed: {parsed}/{steps}")
    lo, hi = PICK_PLACE_S
    print(f"    ratio to one arm pick-and-place ({lo}-{hi} s, REFERENCE.md): {mean / hi:.1f}x-{mean / lo:.1f}x")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--latency", type=float, default=0.1, help="artificial server latency, seconds")
    ap.add_argument("--rounds", type=int, default=8, help="calls per worker at each concurrency")
    ap.add_argument("--repeats", type=int, default=3, help="trials per concurrency (best is reported)")
    ap.add_argument("--hits", type=int, default=20_000, help="cache hits to time")
    ap.add_argument("--local-steps", type=int, default=3, help="embedded-model steps to time")
    ap.add_argument("--max-tokens", type=int, default=256, help="max_tokens for the embedded model")
    ap.add_argument("--skip-local", action="store_true", help="do not run the embedded model")
    args = ap.parse_args(argv)
    print(f"bench/backends.py on {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (shared machine)")
    bench_fanout(args.latency, args.rounds, args.repeats)
    bench_cache(200, args.hits)
    if not args.skip_local:
        bench_local(args.local_steps, args.max_tokens)
    return 0


if __name__ == "__main__":
    sys.exit(main())
