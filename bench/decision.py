"""Benchmark the decision layer: answer-parsing accuracy on answers written elsewhere, policy overhead.

Run: python bench/decision.py [--quick] [--json PATH] [--floor NAME=VALUE]. Figures:
- parse accuracy on answers no template of ours wrote, each labelled with the candidate it
  selects or "none" (bench/data/README.md): free-text answers of the embedded model (SmolLM2)
  on real prompts of every preset, recorded once by bench/record_answers.py and labelled by
  hand (median and range over the presets), and the two answers the paper prints; against the
  released code's rule (first digit 1..k after the last 'selected action is'); and the share
  of misreads (an action read where the answer selects another or none);
- parse throughput on those answers (answers per second, over repeats);
- LLM-policy overhead per decision with an instant scripted model (relations, candidates,
  prompt, parse), against one arm pick-and-place of the authors (reported, 1 to 1.7 s).
A reading counts as right when it selects the labelled candidate or one with the same action
(the paper's candidates are drawn with replacement), or nothing when the label is "none".
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from gate import Gate, measured, reported
from llmscaffold.core.base.types import Pose, SceneState, make_objects
from llmscaffold.core.parsing import ParseError, parse_choice

DATA = Path(__file__).resolve().parent / "data"
AUTHORS_S = (1.0, 1.7)  # REFERENCE.md: one pick-and-place of the released implementation
K = 10
# The recorded answers are fixed data, so these figures do not vary: floors sit just below what
# the parser reads today (56 of 63 right, 4 misread), to catch a regression.
ACCURACY_FLOOR = 0.85
THROUGHPUT_FLOOR = 3_000.0  # answers/s on the recorded answers (long, rambling): 5,700 the slowest seen under load
MISREAD_FLOOR = 0.08  # a misread executes a step the model did not choose; an unread answer is re-asked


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


def ours(text: str, candidates: list[str] | None) -> int | None:
    """The project parser, as the LLM policy calls it (with the candidates' sentences)."""
    try:
        return parse_choice(text, len(candidates) if candidates else K, candidates).index
    except ParseError:
        return None


def load_answers(name: str) -> list[dict]:
    """Rows of bench/data/<name>; SystemExit if one has no label yet."""
    path = DATA / name
    rows = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    unlabelled = [r["id"] for r in rows if r.get("expected") is None]
    if unlabelled:
        raise SystemExit(f"{path}: {len(unlabelled)} answers have no label yet ({', '.join(unlabelled[:5])}, ...); "
                         "label them by hand (an int or \"none\")")
    return rows


def right(row: dict, index: int | None) -> bool:
    """Whether a reading matches the label (an identical action at another number counts)."""
    expected = row["expected"]
    if expected == "none":
        return index is None
    if index is None:
        return False
    cands = row.get("candidates")
    if cands and 1 <= index <= len(cands):
        return cands[index - 1] == cands[int(expected) - 1]
    return index == int(expected)


def misread(row: dict, index: int | None) -> bool:
    """Whether a reading selects an action the answer did not select (a wrong step, not a re-ask)."""
    return index is not None and not right(row, index)


def by_group(rows: list[dict], key: str, reader, score) -> dict[str, float]:
    """{group: share of its rows where score(row, reader(row)) holds}."""
    hits: dict[str, list[bool]] = defaultdict(list)
    for r in rows:
        hits[r.get(key, "all")].append(score(r, reader(r)))
    return {g: sum(v) / len(v) for g, v in hits.items()}


def accuracy_figures(gate: Gate) -> list[dict]:
    """The accuracy and misread figures; returns every answer (for the throughput figure)."""
    parser = lambda r: ours(r["text"], r.get("candidates"))  # noqa: E731
    rule = lambda r: released_rule(r["text"], len(r["candidates"]) if r.get("candidates") else K)  # noqa: E731
    smol = load_answers("answers_smollm2.jsonl")
    kinds = Counter(r.get("kind", "?") for r in smol)
    gate.figure("parse_accuracy_smollm2", f"parse accuracy, SmolLM2 free-text answers ({len(smol)}: "
                + ", ".join(f"{n} {k}" for k, n in kinds.most_common()) + ")",
                [sum(right(r, parser(r)) for r in smol) / len(smol)], "pooled sets", floor=ACCURACY_FLOOR,
                fmt=".3f", baseline=measured("the released code's rule on the same answers",
                                             [sum(right(r, rule(r)) for r in smol) / len(smol)]))
    gate.figure("parse_misreads_smollm2", "share of those answers read as an action they do not select",
                [sum(misread(r, parser(r)) for r in smol) / len(smol)], "pooled sets", floor=MISREAD_FLOOR,
                op="<=", fmt=".3f",
                baseline=measured("the released code's rule", [sum(misread(r, rule(r)) for r in smol) / len(smol)]))
    gate.figure("parse_accuracy_smollm2_by_preset", "the same accuracy, preset by preset",
                by_group(smol, "preset", parser, right).values(), "presets", fmt=".3f")
    for name, reader in (("parser", parser), ("released rule", rule)):
        parts = []
        for kind in kinds:
            sub = [r for r in smol if r.get("kind") == kind]
            ok, bad = sum(right(r, reader(r)) for r in sub), sum(misread(r, reader(r)) for r in sub)
            parts.append(f"{kind} {ok}/{len(sub)} right, {bad} misread")
        gate.note(f"{name}, pooled by kind of answer: " + "; ".join(parts))
    wrong = [r["id"] for r in smol if not right(r, parser(r))]
    gate.note(f"parser wrong on: {', '.join(wrong) or 'none'}")
    paper = load_answers("answers_paper.jsonl")
    gate.figure("parse_accuracy_paper", f"parse accuracy, the answers the paper prints ({len(paper)}, reasoning "
                "only: none selects a number)", by_group(paper, "all", parser, right).values(), f"set of {len(paper)}",
                floor=1.0, fmt=".3f", baseline=measured("the released code's rule on the same answers",
                                                         by_group(paper, "all", rule, right).values()))
    return smol + paper


def throughput(rows: list[dict], repeats: int, loops: int) -> list[float]:
    """Answers parsed per second, one value per repeat."""
    items = [(r["text"], r.get("candidates")) for r in rows] * loops
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for text, cands in items:
            ours(text, cands)
        rates.append(len(items) / (time.perf_counter() - t0))
    return rates


def policy_overhead(n: int, seed: int) -> float:
    """Mean seconds per LLM-policy decision with an instant scripted model, 5 cubes."""
    from llmscaffold.backends import LLMClient, ScriptedBackend
    from llmscaffold.core.base.records import Observation
    from llmscaffold.core.runtime.policies import make_policy

    backend = ScriptedBackend(["<reasoning> r </reasoning>\n\nSelected action is : 3"], cycle=True)
    policy = make_policy("llm", client=LLMClient("scripted", backend=backend))
    rng = np.random.default_rng(seed)
    objs = make_objects(["cube"] * 5)
    states = []
    for _ in range(n):
        xs = rng.permutation(5) * 0.12 + 0.5
        states.append(SceneState(objects=objs, poses=tuple(
            Pose(position=(float(x), float(rng.uniform(-0.4, 0.4)), 0.425)) for x in xs)))
    policy.choose(Observation(state=states[0], step=0, seed=0))  # first-use imports are not the figure
    t0 = time.perf_counter()
    for i, st in enumerate(states):
        policy.choose(Observation(state=st, step=0, seed=i))
    return (time.perf_counter() - t0) / n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "fewer repeats and decisions (seconds)")
    args = ap.parse_args(argv)
    gate = Gate("decision", args)
    rows = accuracy_figures(gate)
    repeats = 3 if args.quick else 7
    gate.figure("parse_throughput", "parse throughput on those answers", throughput(rows, repeats, 5 if args.quick else 20),
                "repeats", floor=THROUGHPUT_FLOOR, fmt=",.0f", unit="answers/s")
    per = [policy_overhead(30 if args.quick else 200, seed) for seed in range(repeats)]
    gate.figure("policy_overhead_ms", "LLM-policy overhead per decision (instant scripted model, 5 cubes)",
                [p * 1000 for p in per], "seeds", floor=50.0, op="<=", fmt=".2f", unit="ms",
                baseline=reported("one arm pick-and-place of the authors' implementation (REFERENCE.md)",
                                  AUTHORS_S[0] * 1000, AUTHORS_S[1] * 1000))
    gate.note(f"mean over seeds {statistics.mean(per) * 1000:.2f} ms")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
