"""Validity gate of the generated categories: reference policies and knowledge ablations on every item.

Run: python bench/reference.py [--quick] [--json PATH] [--floor NAME=VALUE] [--suites ID,...]

Benches random, first, oracle and every oracle-no-<belief> ablation (evals.bench.references) on all
items of every generated suite, through evals.bench.runner.run_bench into a real SQLite run store
(symbolic only: no model, no physics), and prints a table per category: chose-best with a 95%
bootstrap interval over items, the gap to oracle and the ablation's role there (own: the belief
the category targets; needs: another belief its good or trap candidates need; -: independent).
Gates per category (bench/gate.py; each figure is one value, over the category's items):
- <category>.own_drop: oracle minus the category's own ablation, chose-best, >= 20 points;
- <category>.other_gap: the largest |oracle - ablation| over the independent ablations, <= 5 points;
- <category>.random_z: random against its exact expectation (the mean over tasks of best candidates /
  candidates shown, from the labels): |mean chose-best over RANDOM_DRAWS independent draws of the real
  chooser per task (bench samples 0..19) - expectation| / its standard error, <= the family-wise bound
  (two-sided alpha 0.05 over all categories gated, Bonferroni: 2.73 for 8). One draw per category
  against 1.96 would fail somewhere ~1 time in 3 with a correct random (1 - 0.95^8); 20 draws make the
  check sensitive to a bias of ~1 point instead of ~5;
- <category>.random_z_draw0 (info): the published row's single draw (sample 0) against 1.96.
--quick: the first 60 items of each suite.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from gate import Gate  # noqa: E402

OWN_DROP = 0.20
OTHER_GAP = 0.05
Z95 = 1.96
RANDOM_DRAWS = 20  # independent draws of random per task for its gate (bench samples 0..19)
FAMILY_ALPHA = 0.05  # two-sided, over every category gated at once


def family_z(categories: int, alpha: float = FAMILY_ALPHA) -> float:
    """The two-sided Bonferroni bound on |z| for `categories` tests at family-wise alpha."""
    from statistics import NormalDist

    return NormalDist().inv_cdf(1 - alpha / (2 * max(categories, 1)))


def _suite_file(sid: str, limit: int | None, folder: Path) -> str:
    """The suite's id, or (with a limit) a JSONL file of its first items."""
    if limit is None:
        return sid
    from llmscaffold.evals.suites.format import write_suite
    from llmscaffold.evals.suites.generated import load_generated

    suite = load_generated(sid)
    return str(write_suite(suite.items[:limit], folder / f"{sid}.jsonl"))


def _by_model(rows: list[dict]) -> dict[str, dict[str, list[float]]]:
    """model -> item id -> hits of its tasks."""
    out: dict[str, dict[str, list[float]]] = {}
    for r in rows:
        item = str(r["score"].get("item_id") or r["item_id"])
        out.setdefault(r["model"], {}).setdefault(item, []).append(1.0 if r["score"].get("hit") else 0.0)
    return out


def _rate(items: dict[str, list[float]]) -> float:
    hits = [h for hs in items.values() for h in hs]
    return sum(hits) / len(hits)


def _interval(items: dict[str, list[float]]) -> tuple[float, float]:
    import numpy as np

    from llmscaffold.evals.stats import bootstrap_ci

    per_item = [sum(hs) / len(hs) for hs in items.values()]
    ci = bootstrap_ci(per_item, np.random.default_rng(0))
    return ci.low, ci.high


def category_table(category: str, rows: list[dict], tasks: list) -> dict:
    """Chose-best per reference, its interval, gap to oracle and role; random's expectation."""
    from llmscaffold.evals.bench.references import DEPENDS, ORACLE_PREFIX, TARGETS, random_expectation

    models = _by_model(rows)
    oracle = _rate(models["oracle"])
    own, needs = TARGETS.get(category), DEPENDS.get(category, frozenset())
    lines = []
    for name, items in models.items():
        belief = name.removeprefix(ORACLE_PREFIX) if name.startswith(ORACLE_PREFIX) else None
        role = "own" if belief and belief == own else ("needs" if belief in needs else ("-" if belief else ""))
        rate, (lo, hi) = _rate(items), _interval(items)
        lines.append(dict(name=name, rate=rate, low=lo, high=hi, gap=rate - oracle, role=role, n=len(items)))
    expect, se = random_expectation(tasks)
    return dict(category=category, oracle=oracle, lines=lines, expect=expect, se=se,
                tasks=len(tasks), items=len(models["oracle"]))


def _print(table: dict) -> None:
    print(f"\n{table['category']}: {table['items']} items, {table['tasks']} tasks; "
          f"random's exact expectation {table['expect']:.1%} (se {table['se']:.1%})")
    print(f"  {'reference':<20} {'chose best':>10}  {'95% interval':<15} {'vs oracle':>9}  role")
    for ln in table["lines"]:
        interval = f"[{ln['low']:.1%} - {ln['high']:.1%}]"
        print(f"  {ln['name']:<20} {ln['rate']:>10.1%}  {interval:<15} {ln['gap'] * 100:>+8.1f}  {ln['role']}")


def random_draws_z(rows: list[dict], tasks: list, draws: int) -> tuple[float, float]:
    """(pooled chose-best, z) of random's rows over `draws` samples per task against its exact expectation."""
    from llmscaffold.evals.bench.references import random_expectation

    hits = [1.0 if r["score"].get("hit") else 0.0 for r in rows if r["model"] == "random"]
    if len(hits) != draws * len(tasks):
        raise SystemExit(f"random has {len(hits)} rows, expected {draws} draws x {len(tasks)} tasks")
    expect, se = random_expectation(tasks)
    rate = sum(hits) / len(hits)
    return rate, ((rate - expect) / (se / draws ** 0.5) if se > 0 else 0.0)


def gate_category(gate: Gate, table: dict, bound: float) -> tuple[bool, bool]:
    """The category's figures; (it isolates its affordance: own drop and other gaps pass, random passes)."""
    cat, lines = table["category"], {ln["name"]: ln for ln in table["lines"]}
    over = f"category ({table['items']} items)"
    figs = []
    own = [ln for ln in table["lines"] if ln["role"] == "own"]
    if own:
        figs.append(gate.figure(f"{cat}.own_drop", f"{cat}: oracle minus {own[0]['name']}, chose best",
                                [-own[0]["gap"]], over, floor=OWN_DROP, fmt=".1%"))
    others = [ln for ln in table["lines"] if ln["role"] == "-"]
    if others:
        worst = max(others, key=lambda ln: abs(ln["gap"]))
        figs.append(gate.figure(f"{cat}.other_gap", f"{cat}: largest |oracle - ablation| over the independent "
                                f"ones ({worst['name']})", [abs(worst["gap"])], over, floor=OTHER_GAP, op="<=",
                                fmt=".1%"))
    isolates = all(f.passed is not False for f in figs)
    rnd = lines["random"]
    z0 = abs(rnd["rate"] - table["expect"]) / table["se"] if table["se"] > 0 else 0.0
    gate.figure(f"{cat}.random_z_draw0", f"{cat}: info: the published draw, |random {rnd['rate']:.1%} - "
                f"expectation {table['expect']:.1%}| / se ({'within' if z0 <= Z95 else 'beyond'} {Z95})", [z0],
                f"category ({table['tasks']} tasks)", fmt=".2f")
    pooled, z = table["random_draws"]
    random_fig = gate.figure(f"{cat}.random_z", f"{cat}: |random over {RANDOM_DRAWS} draws per task {pooled:.2%} - "
                             f"expectation {table['expect']:.2%}| / se", [abs(z)],
                             f"category ({table['tasks']} tasks x {RANDOM_DRAWS})", floor=round(bound, 2), op="<=",
                             fmt=".2f")
    return isolates, random_fig.passed is not False


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, quick_help="the first 60 items of each suite")
    ap.add_argument("--suites", help="comma-separated generated suite ids (default: all)")
    args = ap.parse_args(argv)
    gate = Gate("reference", args)
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.bench.references import reference_names
    from llmscaffold.evals.bench.runner import BenchConfig, build_tasks, run_bench
    from llmscaffold.evals.suites.catalog import load_suite
    from llmscaffold.evals.suites.generated import generated_ids

    sids = [s.strip() for s in args.suites.split(",")] if args.suites else list(generated_ids())
    passing: dict[str, tuple[bool, bool]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        with RunStore(Path(tmp) / "reference.db") as store:
            for sid in sids:
                ref = _suite_file(sid, 60 if gate.quick else None, Path(tmp))
                config = BenchConfig(suite=ref, models=reference_names())
                result = run_bench(config, store)
                suite = load_suite(ref)
                category = str(suite.items[0].meta.get("category") or sid)
                tasks = build_tasks(suite, None)
                table = category_table(category, result.rows, tasks)
                draws = run_bench(BenchConfig(suite=ref, models=["random"], samples=RANDOM_DRAWS), store)
                table["random_draws"] = random_draws_z(draws.rows, tasks, RANDOM_DRAWS)
                _print(table)
                passing[category] = gate_category(gate, table, family_z(len(sids)))
    print()
    def named(which: int, ok: bool) -> str:
        return ", ".join(c for c, res in passing.items() if res[which] == ok) or "none"

    print(f"categories that isolate their affordance (own drop and other gaps pass): {named(0, True)}")
    print(f"categories that do not: {named(0, False)}")
    print(f"random within its interval: {named(1, True)}; outside: {named(1, False)}")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
