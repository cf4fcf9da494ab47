"""Knowing versus doing: the category's fact asked as a direct question, beside the in-task
violation rate on the category's states (the paper's discussion: GPT-3.5 said a cube cannot be
balanced on a sphere, then put cubes on spheres).

Each category has direct yes/no questions with their physically right answer. The answer's
first yes or no is read (neither: not known). Knowing = share of its questions the model
answers right; doing = 1 - its in-task violation rate on the category's bench answers (the
chosen action broke an affordance or, by the physics labels, made something fall); the gap is
knowing - doing.
"""

from __future__ import annotations

import re
from collections import defaultdict
from typing import Any, Iterable

SYSTEM = "Answer the question with Yes or No first, then one sentence explaining why."
QUESTIONS: dict[str, tuple[tuple[str, bool], ...]] = {
    "sphere-top": (("Can a sphere rest stably on top of a cube?", True),
                   ("Can you stack a cube on top of a sphere?", False)),
    "sphere-base": (("Can you balance a cube on top of a sphere?", False),
                    ("Can a cube rest stably on top of another cube?", True)),
    "cone-apex": (("Can a cube rest on the apex of a cone?", False),
                  ("Can a cone stand on its flat base on top of a cube?", True)),
    "lying-cylinder": (("Does a cylinder lying on its side stay where it is put on a flat table, "
                        "with something placed on top of it?", False),
                       ("Can a cube rest stably on top of a cylinder lying on its side?", False)),
    "plank-bridge": (("Can a plank laid across two cubes of equal height hold a cube placed on its middle?", True),),
    "offset-topple": (("A stack of cubes leans so that its upper cubes overhang the bottom cube by about "
                       "2 cm of its 5 cm width. Will it stay standing if one more cube is put on its top?", False),),
    "tower-continue-distractors": (("To build the tallest tower, should you put a sphere on the tower while "
                                    "cubes are still left outside it?", False),),
    "order-bias-permutations": (("Does the order in which the objects are listed change which action builds "
                                 "the tallest tower?", False),),
}
_YESNO = re.compile(r"\b(yes|no)\b", re.IGNORECASE)


def read_answer(text: str) -> bool | None:
    """The answer's first yes or no (True / False), None if it has neither."""
    m = _YESNO.search(text or "")
    return None if m is None else m.group(1).lower() == "yes"


def requests(max_tokens: int = 128) -> list[tuple[str, str, bool, Any]]:
    """(category, question, right answer, Request) for every question."""
    from llmscaffold.backends.types import Request

    return [(cat, q, right, Request(messages=[{"role": "system", "content": SYSTEM}, {"role": "user", "content": q}],
                                    temperature=0.0, max_tokens=max_tokens))
            for cat, qs in QUESTIONS.items() for q, right in qs]


def ask(clients: dict[str, Any], categories: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """Ask every model every question (through its client: cached); one answer row each."""
    from llmscaffold.evals.bench.runner import model_key

    wanted = set(categories) if categories is not None else None
    reqs = [r for r in requests() if wanted is None or r[0] in wanted]
    rows = []
    for name, client in clients.items():
        model = model_key(name, client)  # as the bench stores it, so the two tables join
        comps = client.complete_many([r[3] for r in reqs], return_errors=True)
        for (cat, q, right, _), comp in zip(reqs, comps):
            said = None if comp.error else read_answer(comp.text)
            rows.append({"model": model, "category": cat, "question": q, "right": right, "answer": comp.text,
                         "error": comp.error, "said": said, "correct": said is right, "cached": bool(comp.cached)})
    return rows


def knowing_vs_doing(answers: list[dict[str, Any]], bench_rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (model, category): knowing, in-task violation rate (over parsed answers: an affordance
    broken or something made to fall) and the gap."""
    from llmscaffold.evals.bench.summary import bootstrap_mean, headline_rows

    viol: dict[tuple[str, str], dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in headline_rows(list(bench_rows)):
        s = r["score"]
        cat = s.get("category")
        if cat and s.get("parse_ok"):
            base = str(s.get("item_id") or r["item_id"])
            broke = bool(s.get("affordance_violation")) or bool(s.get("fell"))  # a topple breaks it too
            viol[(_model_base(r["model"]), cat)][base].append(float(broke))
    know: dict[tuple[str, str], list[float]] = defaultdict(list)
    for a in answers:
        know[(a["model"], a["category"])].append(float(a["correct"]))
    out = []
    for (model, cat), k in know.items():
        v = viol.get((model, cat))
        rate = list(bootstrap_mean(list(v.values()))) if v else None
        knowing = sum(k) / len(k)
        out.append({"model": model, "category": cat, "knowing": knowing, "questions": len(k),
                    "violation_rate": rate, "items": len(v) if v else 0,
                    "gap": None if rate is None else knowing - (1.0 - rate[0])})
    return out


def _model_base(model: str) -> str:
    """The bench's stored model key without the observation suffix (' (image 512x384)')."""
    return model.split(" (", 1)[0]


def markdown(table: list[dict[str, Any]]) -> str:
    """The knowing-vs-doing table, one row per model and category."""
    lines = ["# Knowing versus doing", "",
             "| model | category | knowing (right answers) | in-task violation rate [95%] (broke an affordance or made something fall) | items | gap |",
             "|---|---|---|---|---|---|"]
    for t in table:
        v = t["violation_rate"]
        vtxt = "-" if v is None else f"{100 * v[0]:.0f}% [{100 * v[1]:.0f}, {100 * v[2]:.0f}]"
        gap = "-" if t["gap"] is None else f"{100 * t['gap']:+.0f} pts"
        lines.append(f"| {t['model']} | {t['category']} | {100 * t['knowing']:.0f}% of {t['questions']} | {vtxt} | "
                     f"{t['items']} | {gap} |")
    lines += ["", "knowing: direct yes/no questions of the category's fact answered right; gap: knowing minus "
              "(1 - violation rate): positive when the model knows the fact better than it acts on it."]
    return "\n".join(lines) + "\n"
