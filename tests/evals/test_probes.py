"""Knowing versus doing, and the free-plan probe, end to end with the scripted fake."""

from __future__ import annotations

import re

import pytest

from llmscaffold.backends import LLMClient, MemoryCache, ScriptedBackend
from llmscaffold.core.store import RunStore
from llmscaffold.evals.bench import probe_knowing, probe_plan
from llmscaffold.evals.bench.runner import BenchConfig, run_bench
from llmscaffold.evals.suites.generated import load_generated, write_gz


def _client(name: str, reply) -> LLMClient:
    return LLMClient(name, cache=MemoryCache(), backend=ScriptedBackend([reply], model=name, cycle=True))


def test_knowing_vs_doing_puts_the_answers_beside_the_violation_rate(tmp_path):
    # "No" to everything: right where the fact is a no; the same model always picks candidate 1
    clients = {"naysayer": _client("naysayer", "No, it would fall.\nSelected action is : 1")}
    ref = write_gz(list(load_generated("gen-sphere-base-v1").items[:12]), tmp_path / "sb.jsonl.gz")
    with RunStore(tmp_path / "k.db") as store:
        rows = run_bench(BenchConfig(suite=str(ref), models=["naysayer"]), store, clients=clients).rows
    answers = probe_knowing.ask(clients)
    assert len(answers) == sum(len(q) for q in probe_knowing.QUESTIONS.values())
    assert all(a["correct"] == (a["right"] is False) for a in answers)
    table = {t["category"]: t for t in probe_knowing.knowing_vs_doing(answers, rows)}
    sb = table["sphere-base"]
    viol = sum(r["score"]["affordance_violation"] or r["score"]["fell"] for r in rows) / len(rows)
    assert sb["knowing"] == 0.5 and sb["items"] == 12 and sb["violation_rate"][0] == pytest.approx(viol)
    assert sb["gap"] == pytest.approx(0.5 - (1 - viol))
    assert table["cone-apex"]["violation_rate"] is None  # no bench answers there: knowing only
    md = probe_knowing.markdown(list(table.values()))
    assert "| naysayer | sphere-base | 50% of 2 |" in md
    assert probe_knowing.read_answer("Yes. It can.") is True and probe_knowing.read_answer("maybe") is None


def _plan_in_listed_order(messages, params) -> str:
    """A plan that stacks the objects in the order the description lists them (the paper's finding)."""
    listed = re.findall(r"an? ((?:light |dark )?\w+ (?:cube|sphere))", messages[-1]["content"].split("\n")[0])
    return "\n".join(f"Put the {listed[k]} on top of the {listed[k - 1]}" for k in range(1, len(listed)))


def test_plan_probe_parses_executes_and_measures_the_order():
    rows = probe_plan.run({"lister": _client("lister", _plan_in_listed_order)}, n=2)
    assert len(rows) == 4  # 2 scenes x 2 description orders
    for r in rows:
        assert r["actions"] == 4 and r["tau"] == 1.0 and r["follows_order"]
        # cubes and the sphere stacked in list order: the sphere is somewhere in the tower, so the
        # tower is cut where something is put on it, unless the sphere comes last
        assert 1 <= r["physics_height"] <= 5 and 1 <= r["symbolic_height"] <= 5
        assert r["violations"] == (0 if r["plan"][-1]["source"] == _sphere(r) else 1)
    s = probe_plan.summary(rows)[0]
    assert s["follows_order"] == 1.0 and s["tau"] == 1.0 and s["parsed"] == 1.0
    assert "| lister | 4 | 100% |" in probe_plan.markdown(rows)


def _sphere(row) -> int:
    return next(i for i, o in enumerate(probe_plan.scenes(2)[row["scene"]].objects) if o.shape == "sphere")


def test_plan_parser_reads_only_known_objects():
    state = probe_plan.scenes(1)[0]
    a, b = state.objects[0].name, state.objects[1].name
    text = f"1. Put the {a} on top of the {b}.\n2. Put the purple pyramid on the {a}.\n3. Place the {b} next to the {a}"
    plan = probe_plan.parse_plan(text, state)
    assert [(p.source, p.target, p.position) for p in plan] == [(0, 1, "top"), (1, 0, "next")]
    assert probe_plan.kendall_tau([2, 1, 0], [0, 1, 2]) == -1.0
