"""Bench report: bootstrap intervals, per-cell summaries, the best model, strict JSON files."""

import json
import math

from llmscaffold.evals.bench.report import markdown, write_report
from llmscaffold.evals.bench.summary import best, bootstrap_mean, summarize


def _row(model, item, hit, parse_ok=True, gain=1, variant="tower", k=0):
    score = {"parse_ok": parse_ok, "item_id": item}
    if parse_ok:
        score.update(hit=hit, height_gain=gain, affordance_violation=not hit, noop=False, stable=True,
                     candidate=1, shown_index=1, n_candidates=5, first_object_involved=False,
                     first_object_share=0.2, permutation=0)
    return {"item_id": item, "model": model, "variant": variant, "sample_index": k,
            "choice_index": 1 if parse_ok else None, "parse_error": None if parse_ok else "no number",
            "raw_response": "", "score": score}


def test_bootstrap_interval_brackets_the_mean_and_narrows():
    few = [[1.0], [0.0], [1.0], [0.0]]
    m, lo, hi = bootstrap_mean(few)
    assert m == 0.5 and lo < m < hi
    many = few * 25
    m2, lo2, hi2 = bootstrap_mean(many)
    assert m2 == 0.5 and (hi2 - lo2) < (hi - lo)
    assert bootstrap_mean(few, seed=3) == bootstrap_mean(few, seed=3)
    assert bootstrap_mean([[1.0]]) == (1.0, 1.0, 1.0)
    assert all(math.isnan(v) for v in bootstrap_mean([]))


def test_samples_of_one_item_resample_together():
    # item a: 3 samples all hits; item b: one miss. Item-level mean is 0.5, not 0.75.
    rows = [_row("m", "a", True, k=k) for k in range(3)] + [_row("m", "b", False)]
    (cell,) = summarize(rows)
    assert cell["hit"][0] == 0.5 and cell["items"] == 2 and cell["n"] == 4


def test_unparsed_answers_miss_and_do_not_enter_consequence_means():
    rows = [_row("m", "a", True, gain=1), _row("m", "b", None, parse_ok=False)]
    (cell,) = summarize(rows)
    assert cell["hit"][0] == 0.5 and cell["parse_ok"][0] == 0.5
    assert cell["height_gain"][0] == 1.0  # over the parsed answer only
    only_bad = summarize([_row("x", "a", None, parse_ok=False)])[0]
    assert "height_gain" not in only_bad and only_bad["hit"][0] == 0.0


def test_best_and_markdown_name_the_winner(tmp_path):
    rows = ([_row("good", i, True) for i in "abcd"] + [_row("bad", i, i == "a") for i in "abcd"]
            + [_row("good", i, False, variant="interesting") for i in "abcd"])
    summary = summarize(rows)
    top = best(summary)
    assert (top["model"], top["variant"]) == ("good", "tower")
    text = markdown("sphere-top-v1", "b1", summary)
    assert "Best model on sphere-top-v1: **good** (variant tower" in text
    paths = write_report("sphere-top-v1", "b1", rows + [_row("nan", "a", None, parse_ok=False)], tmp_path,
                         plot=False)
    doc = json.loads(paths["summary_json"].read_text())  # strict JSON: no NaN
    assert doc["best"] == {"model": "good", "variant": "tower"}
    assert len(paths["results_csv"].read_text().splitlines()) == 1 + 13
    assert best([]) is None


def test_chance_rate_from_best_sets():
    from llmscaffold.evals.bench.summary import chance_hit_rate

    rows = [_row("m", "a", True), _row("m", "b", True)]
    rows[0]["score"].update(best=[1, 2], n_candidates=4)
    rows[1]["score"].update(best=[1], n_candidates=4)
    assert chance_hit_rate(rows) == (0.5 + 0.25) / 2
    assert "random choice hits 38%" in markdown("s", "b", summarize(rows), chance_hit_rate(rows))


def test_no_best_model_when_nobody_hits():
    rows = [_row("a", "x", False), _row("b", "x", None, parse_ok=False)]
    assert "Best model on s: none" in markdown("s", "b", summarize(rows))
