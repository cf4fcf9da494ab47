"""Benchmark the backends: LiteLLM fan-out, cache hits, and the embedded model per step.

    python bench/backends.py [--quick] [--json PATH] [--floor NAME=VALUE] [--latency 0.1]
        [--repeats 5] [--local-steps 5] [--skip-local]

Each figure is the median and range over repeats (or steps), with its floor:
1. Calls per second through LiteLLM against the loopback OpenAI-compatible server with a
   fixed artificial latency, at concurrency 1, 4 and 16; the speed-up at 16 over 1.
2. LLMClient.complete on paper-sized prompts with MemoryCache and SQLiteCache: cold calls
   (misses, answered by the echo backend and stored) and warm calls (hits) side by side.
3. Seconds per step of the embedded model (local/smollm2) on a paper-style prompt with
   JSON-schema output. Baseline: one arm pick-and-place of the authors, 1 to 1.7 s (reported,
   REFERENCE.md). One function, bench_local: the place for cold/warm per-step figures.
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

from gate import Gate, reported  # noqa: E402
from llmscaffold.backends import LLMClient, MemoryCache, SQLiteCache  # noqa: E402
from llmscaffold.backends.loopback import LoopbackProcess  # noqa: E402

# Floors from the spread measured on the shared 2-core development machine (README, Benchmarks)
SPEEDUP_FLOOR = 9.0  # repeats read 9.8-12.3x at loads up to 7
HITS_FLOOR = 5_000.0
LOCAL_FLOOR_S = 10.0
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


def bench_fanout(gate: Gate, latency: float, rounds: int, repeats: int) -> None:
    """Calls/s at concurrency 1, 4, 16 (each repeat runs all three); the 16-over-1 ratio per repeat."""
    gate.note(f"LiteLLM -> loopback server process (openai/<name> + api_base), {latency * 1000:.0f} ms latency")
    rates: dict[int, list[float]] = {1: [], 4: [], 16: []}
    with LoopbackProcess(reply="<reasoning>a tower</reasoning>\n\nSelected action is : 3", latency_s=latency) as srv:
        clients = {conc: LLMClient("openai/loopback", api_base=srv.url, api_key="sk-loopback", max_concurrency=conc,
                                   retries=0) for conc in rates}
        for conc, client in clients.items():  # connections and imports are not the figure
            client.complete_many([{"messages": [{"role": "user", "content": f"warm {conc} {i}"}]} for i in range(conc)])
        for rep in range(repeats):  # concurrencies interleaved, so a busy moment hits all of them alike
            for conc, client in clients.items():
                n = conc * rounds
                reqs = [{"messages": [{"role": "user", "content": f"call {conc} {rep} {i}"}]} for i in range(n)]
                t0 = time.perf_counter()
                out = client.complete_many(reqs)
                rates[conc].append(n / (time.perf_counter() - t0))
                assert all(c.text.endswith(": 3") for c in out)
    for conc, values in rates.items():
        gate.figure(f"calls_per_s_c{conc}", f"calls/s at concurrency {conc} ({conc * rounds} calls; ideal "
                    f"{conc / latency:.0f}/s; peak in flight {clients[conc].peak_concurrency})", values, "repeats",
                    fmt=",.1f", unit="calls/s")
    gate.figure("fanout_16_over_1", "speed-up at concurrency 16 over 1, same repeat",
                [r16 / r1 for r16, r1 in zip(rates[16], rates[1])], "repeats", floor=SPEEDUP_FLOOR, fmt=".1f")


def bench_cache(gate: Gate, n_prompts: int, n_hits: int, repeats: int) -> None:
    """Through LLMClient.complete on paper-sized prompts: cold calls (a miss: the echo backend answers and
    the cache stores it) and warm calls (hits), per cache, side by side."""
    rng = np.random.default_rng(0)
    prompts = [paper_messages(rng) for _ in range(n_prompts)]
    rates: dict[str, dict[str, list[float]]] = {"memory": {"cold": [], "warm": []}, "sqlite": {"cold": [], "warm": []}}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(repeats):
            for name in rates:
                cache = MemoryCache() if name == "memory" else SQLiteCache(Path(tmp) / f"store{rep}.sqlite")
                client = LLMClient("echo", cache=cache)
                t0 = time.perf_counter()
                for m in prompts:
                    client.complete(m)
                rates[name]["cold"].append(n_prompts / (time.perf_counter() - t0))
                t0 = time.perf_counter()
                for i in range(n_hits):
                    if not client.complete(prompts[i % n_prompts]).cached:
                        raise SystemExit(f"cache miss on a stored prompt ({name}): benchmark is broken")
                rates[name]["warm"].append(n_hits / (time.perf_counter() - t0))
                if isinstance(cache, SQLiteCache):
                    cache.close()
    for name, by in rates.items():
        gate.figure(f"cache_{name}_cold_per_s", f"{name} cache, cold: calls/s that miss ({n_prompts} distinct "
                    "prompts, echo backend, stored)", by["cold"], "repeats", fmt=",.0f", unit="calls/s")
        gate.figure(f"cache_{name}_warm_per_s", f"{name} cache, warm: hits/s ({n_hits} hits)", by["warm"], "repeats",
                    floor=HITS_FLOOR, fmt=",.0f", unit="hits/s")


def bench_local(gate: Gate, steps: int, max_tokens: int) -> None:
    """Seconds per step of local/smollm2 on paper-style prompts with JSON-schema output."""
    from llmscaffold.backends.local import LocalLlamaBackend, llama_available

    if not llama_available():
        gate.note("embedded model skipped: llama-cpp-python is not installed (pip install 'llmscaffold[local]')")
        return
    backend = LocalLlamaBackend("local/smollm2")
    client = LLMClient("local/smollm2", backend=backend)
    rng = np.random.default_rng(1)
    t0 = time.perf_counter()
    client.complete([{"role": "user", "content": "hi"}], max_tokens=1)  # load the model once
    gate.note(f"embedded model: load + first token {time.perf_counter() - t0:.2f} s (n_threads={backend.n_threads})")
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
    gate.figure("local_s_per_step", f"embedded model local/smollm2, seconds per step (paper-style prompt, 10 "
                f"candidates, JSON schema, max_tokens={max_tokens}, distinct prompts)", times, "steps",
                floor=LOCAL_FLOOR_S, op="<=", fmt=".2f", unit="s",
                baseline=reported("one arm pick-and-place of the authors' implementation (REFERENCE.md)",
                                  *PICK_PLACE_S))
    gate.note(f"tokens per step: prompt {statistics.median(ptok):.0f}, completion {statistics.median(ctok):.0f} "
              f"(medians); answers parsed {parsed}/{steps}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "fewer repeats, hits and model steps")
    ap.add_argument("--latency", type=float, default=0.1, help="artificial server latency, seconds")
    ap.add_argument("--rounds", type=int, default=8, help="calls per worker at each concurrency")
    ap.add_argument("--repeats", type=int, default=None, help="repeats of the fan-out and cache runs (5)")
    ap.add_argument("--hits", type=int, default=None, help="cache hits to time per repeat (20,000)")
    ap.add_argument("--local-steps", type=int, default=None, help="embedded-model steps to time (5)")
    ap.add_argument("--max-tokens", type=int, default=256, help="max_tokens for the embedded model")
    ap.add_argument("--skip-local", action="store_true", help="do not run the embedded model")
    args = ap.parse_args(argv)
    repeats = args.repeats or (2 if args.quick else 5)
    gate = Gate("backends", args)
    bench_fanout(gate, args.latency, args.rounds, repeats)
    bench_cache(gate, 200, args.hits or (2_000 if args.quick else 20_000), repeats)
    if not args.skip_local:
        bench_local(gate, args.local_steps or (2 if args.quick else 5), args.max_tokens)
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
