"""Benchmark the decision layer: answer-parsing accuracy and the LLM policy's own overhead.

Run: python bench/decision.py [--quick]. Prints each figure with its floor and the ratio to
the baseline it names:
- parse accuracy on a seeded corpus of answers in the styles models write (the paper's exact
  format, markdown, bold, 'Action 3', numbers >= 10, several mentions, refusals, out-of-range),
  against the released code's rule (first digit after the last 'selected action is');
- parse throughput (answers per second);
- LLM-policy overhead per decision with an instant scripted model (relations, candidates,
  prompt, parse), against the floor of 1 pick-and-place in arm mode (1 s): the policy must
  cost a small fraction of one action.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from llmscaffold.core.parsing import ParseError, parse_choice
from llmscaffold.core.types import Pose, SceneState, make_objects

K = 10


def released_rule(text: str, k: int) -> int | None:
    """The released code's reading (re-expressed from its description): in the last line that
    contains 'selected action is', the first character c after it with 1 <= c <= k as a digit."""
    index = None
    for line in text.split("\n"):
        low = line.lower()
        if "selected action is" not in low:
            continue
        index = None
        for c in low.split("selected action is")[-1]:
            if c == ":":
                continue
            n = ord(c) - ord("1")
            if 0 <= n < k:
                index = n + 1
                break
    return index


def corpus(rng: np.random.Generator, n: int) -> list[tuple[str, int | None]]:
    """(answer, true 1-based index or None for answers that select nothing valid)."""
    why = ["Stacking makes a taller structure.", "This creates a new spatial relation.",
           "Placing it next to another object is novel.", "Action 4 would undo the previous step."]
    styles = [
        lambda i, r: f"<reasoning> {r} </reasoning>\n\nSelected action is : {i}",
        lambda i, r: f"<reasoning>{r}</reasoning>\nSelected action is: {i}",
        lambda i, r: f"{r}\n\n**Selected action is: {i}**",
        lambda i, r: f"### Reasoning\n{r}\n\n### Selected action is : `{i}`",
        lambda i, r: f"<reasoning> {r} </reasoning>\n\nSelected action is : Action {i}",
        lambda i, r: f"{r} Selected action is : {i}) Put the red cube on top of the blue cube",
        lambda i, r: f"Selected action is : {(i % K) + 1}\nWait, {r.lower()}\nSelected action is : {i}",
        lambda i, r: f"I choose action {i}. {r}",
        lambda i, r: f"<reasoning> {r} </reasoning>\nSelected action is :\n{i}",
    ]
    bad = [
        lambda r: f"<reasoning> {r} </reasoning>\n\nSelected action is : {K + 1 + int(rng.integers(20))}",
        lambda r: "I'm sorry, but none of these actions seems interesting.",
        lambda r: f"<reasoning> {r} </reasoning>\n\nSelected action is : none",
        lambda r: f"{r} Action 2 or action 5 would both work.",
    ]
    out: list[tuple[str, int | None]] = []
    for _ in range(n):
        r = why[int(rng.integers(len(why)))]
        if rng.random() < 0.15:
            out.append((bad[int(rng.integers(len(bad)))](r), None))
        else:
            i = int(rng.integers(1, K + 1))
            out.append((styles[int(rng.integers(len(styles)))](i, r), i))
    return out


def ours(text: str) -> int | None:
    try:
        return parse_choice(text, K).index
    except ParseError:
        return None


def accuracy(items: list[tuple[str, int | None]], reader) -> float:
    return sum(1 for text, truth in items if reader(text) == truth) / len(items)


def policy_overhead(n: int) -> float:
    """Mean seconds per LLM-policy decision with an instant scripted model, 5 cubes."""
    from llmscaffold.backends import LLMClient, ScriptedBackend
    from llmscaffold.core.policies import make_policy
    from llmscaffold.core.records import Observation

    backend = ScriptedBackend(["<reasoning> r </reasoning>\n\nSelected action is : 3"], cycle=True)
    policy = make_policy("llm", client=LLMClient("scripted", backend=backend))
    rng = np.random.default_rng(5)
    objs = make_objects(["cube"] * 5)
    states = []
    for _ in range(n):
        xs = rng.permutation(5) * 0.12 + 0.5
        states.append(SceneState(objects=objs, poses=tuple(
            Pose(position=(float(x), float(rng.uniform(-0.4, 0.4)), 0.425)) for x in xs)))
    t0 = time.perf_counter()
    for i, st in enumerate(states):
        policy.choose(Observation(state=st, step=0, seed=i))
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller corpus and fewer decisions")
    args = ap.parse_args()
    n = 500 if args.quick else 3000
    items = corpus(np.random.default_rng(2023), n)
    acc, base = accuracy(items, ours), accuracy(items, lambda t: released_rule(t, K))
    print(f"parse accuracy: {acc:.3f} on {n} answers (floor 0.99); released rule {base:.3f}; "
          f"ratio {acc / base:.2f}x")
    t0 = time.perf_counter()
    for text, _ in items:
        ours(text)
    rate = n / (time.perf_counter() - t0)
    print(f"parse throughput: {rate:,.0f} answers/s (floor 5,000/s)")
    per = policy_overhead(50 if args.quick else 300)
    print(f"llm policy overhead: {per * 1000:.2f} ms/decision (floor < 50 ms); "
          f"{per / 1.0:.4f} of one arm pick-and-place (1 s, baseline)")


if __name__ == "__main__":
    main()
