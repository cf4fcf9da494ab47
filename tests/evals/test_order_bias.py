"""Order-bias probe: permuted presentations and the consistency / position statistics."""

import re

from llmscaffold.backends import LLMClient, MemoryCache, ScriptedBackend
from llmscaffold.core.store import RunStore
from llmscaffold.evals.bench.order_bias import order_stats, presentations
from llmscaffold.evals.bench.runner import BenchConfig, run_bench
from llmscaffold.evals.suites.catalog import load_suite

_LINE = re.compile(r"^(\d+) \) (.*)$", re.MULTILINE)


def _user(messages):
    return next(m["content"] for m in messages if m["role"] == "user")


def content_follower(messages, params):
    """Picks by content only: the candidate whose sentence sorts first."""
    lines = _LINE.findall(_user(messages))
    number = min(lines, key=lambda nl: nl[1])[0]
    return f"<reasoning>alphabetical</reasoning>\n\nSelected action is : {number}"


def first_object_follower(messages, params):
    """Picks the first candidate that mentions the first object named in the description."""
    text = _user(messages)
    first = re.match(r"There is an? (\w+(?: \w+)?) (cube|sphere)", text)
    name = f"{first.group(1)} {first.group(2)}"
    for number, sentence in _LINE.findall(text):
        if f"the {name}" in sentence:
            return f"Selected action is : {number}"
    return "Selected action is : 1"


def _bench(model_fn, name, permutations=None):
    backend = ScriptedBackend([model_fn], model=name, cycle=True)
    client = LLMClient(name, cache=MemoryCache(), backend=backend)
    cfg = BenchConfig(suite="order-bias-v1", models=[name], permutations=permutations)
    with RunStore("bench.db") as store:
        return run_bench(cfg, store, clients={name: client}), backend


def test_presentations_rotate_every_candidate_through_every_position():
    item = load_suite("order-bias-v1").items[0]
    k = len(item.candidates)
    pres = presentations(item, k)
    assert [p.task_id for p in pres] == [f"{item.id}#p{j}" for j in range(k)]
    assert pres[0].object_order is None and pres[0].candidate_order == tuple(range(k))
    for position in range(k):
        assert sorted(p.candidate_order[position] for p in pres) == list(range(k))
    firsts = {p.object_order[0] if p.object_order else 0 for p in pres}
    assert len(firsts) == min(k, len(item.state.objects))  # the first-described object varies
    for p in pres:
        for shown in range(1, k + 1):
            assert p.shown(item)[shown - 1] == item.candidates[p.original(shown) - 1]
    extra = presentations(item, k + 3)
    assert len(extra) == k + 3 and extra[:k] == pres
    assert presentations(item, k + 3) == extra  # deterministic beyond the rotations too
    assert len(presentations(item, 0)) == 1 and presentations(item, 1)[0].task_id == item.id


def test_position_follower_is_caught():
    result, backend = _bench(lambda m, p: "Selected action is : 1", "pos")
    stats = order_stats(result.rows)
    assert stats["n"] == 20 * 6
    assert stats["first_position_rate"] == 1.0
    assert abs(stats["first_position_chance"] - 0.2) < 1e-9
    assert stats["chi2_p"] < 1e-10
    assert stats["consistency"] < 0.5 and stats["all_same"] == 0.0


def test_content_follower_is_consistent_and_unbiased():
    result, _ = _bench(content_follower, "content")
    stats = order_stats(result.rows)
    assert stats["consistency"] == 1.0 and stats["all_same"] == 1.0
    assert stats["chi2_p"] > 0.01
    assert 0.05 < stats["first_position_rate"] < 0.4


def test_first_object_follower_shows_above_chance():
    result, _ = _bench(first_object_follower, "firstobj")
    stats = order_stats(result.rows)
    offered = [r["score"]["first_object_share"] > 0 for r in result.rows]
    assert stats["first_object_rate"] == sum(offered) / len(offered)  # always, when it can
    assert stats["first_object_rate"] > stats["first_object_chance"] + 0.3


def test_permutations_option_overrides_the_suite():
    result, backend = _bench(content_follower, "content", permutations=2)
    assert len(result.rows) == 20 * 2 == len(backend.calls)
    assert {r["item_id"].rsplit("#", 1)[1] for r in result.rows} == {"p0", "p1"}


def test_stats_without_parsed_rows_are_nan():
    stats = order_stats([{"score": {"parse_ok": False}, "sample_index": 0}])
    assert stats["n"] == 0 and stats["consistency"] != stats["consistency"]
