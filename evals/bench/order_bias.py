"""Order-bias probe: the same state with object and candidate orders permuted, and its stats.

Permutation j rotates both the object description and the candidate list by j places (j = 0
is the item as written), so over k permutations every candidate is shown once at each
position; beyond k, orders are shuffled by a Generator seeded from the item hash. A model
that reads content picks the same action every time; one that follows list position does not.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from typing import Any, Iterable

import numpy as np
from pydantic import BaseModel, ConfigDict

from llmscaffold.core.base.types import Action
from llmscaffold.evals.suites.format import SuiteItem


class Presentation(BaseModel):
    """How one item is shown: the object order and the candidate order (a permutation)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    task_id: str
    """Item id, plus '#p<j>' for permutation j."""
    item_id: str
    """The base item's id."""
    permutation: int = 0
    """j; 0 = as written."""
    object_order: tuple[int, ...] | None = None
    """Objects in description order (None = canonical)."""
    candidate_order: tuple[int, ...]
    """candidate_order[p] = 0-based index (in the item) of the candidate shown at position p+1."""

    def shown(self, item: SuiteItem) -> list[Action]:
        """The candidates in display order."""
        return [item.candidates[i] for i in self.candidate_order]

    def original(self, shown_index: int) -> int:
        """The item's 1-based candidate number behind a 1-based displayed number."""
        return self.candidate_order[shown_index - 1] + 1


def _rotation(n: int, j: int) -> tuple[int, ...]:
    return tuple((i + j) % n for i in range(n))


def presentations(item: SuiteItem, permutations: int = 0) -> list[Presentation]:
    """The item as written (permutations <= 1) or its j = 0..P-1 permuted presentations."""
    k, n = len(item.candidates), len(item.state.objects)
    if permutations <= 1:
        return [Presentation(task_id=item.id, item_id=item.id, candidate_order=tuple(range(k)))]
    rng = np.random.default_rng([int(item.hash, 16) % (2**63), permutations])
    out = []
    for j in range(permutations):
        if j < k:
            cands, objs = _rotation(k, j), _rotation(n, j)
        else:
            cands = tuple(int(i) for i in rng.permutation(k))
            objs = tuple(int(i) for i in rng.permutation(n))
        out.append(Presentation(
            task_id=f"{item.id}#p{j}", item_id=item.id, permutation=j,
            object_order=None if j == 0 else objs, candidate_order=cands,
        ))
    return out


def _chisquare(observed: np.ndarray, expected: np.ndarray) -> tuple[float, float]:
    """Pearson's goodness-of-fit statistic and p-value (df = positions - 1)."""
    from scipy.special import chdtrc  # scipy.stats would cost seconds of import for one formula

    mask = expected > 0
    if observed.sum() == 0 or mask.sum() < 2:
        return float("nan"), float("nan")
    obs, exp = observed[mask], expected[mask]
    exp = exp * obs.sum() / exp.sum()
    stat = float(((obs - exp) ** 2 / exp).sum())
    return stat, float(chdtrc(mask.sum() - 1, stat))


def order_stats(rows: Iterable[dict[str, Any]]) -> dict[str, Any]:
    """Consistency across permutations and position-following, from parsed probe rows.

    Each row needs score fields: parse_ok, item_id, permutation, shown_index, n_candidates,
    candidate (item's 1-based number), first_object_involved, first_object_share; and the
    row's sample_index. Returns JSON-ready numbers (NaN where nothing was parsed).
    """
    rows = [r for r in rows if r["score"].get("parse_ok") and "shown_index" in r["score"]]
    nan = float("nan")
    if not rows:
        return {"n": 0, "consistency": nan, "all_same": nan, "first_position_rate": nan,
                "first_position_chance": nan, "chi2": nan, "chi2_p": nan,
                "first_object_rate": nan, "first_object_chance": nan, "position_counts": []}
    groups: dict[tuple[str, int], list[int]] = defaultdict(list)
    for r in rows:
        groups[(r["score"]["item_id"], r["sample_index"])].append(r["score"]["candidate"])
    modal = [Counter(v).most_common(1)[0][1] / len(v) for v in groups.values() if len(v) > 1]
    same = [len(set(v)) == 1 for v in groups.values() if len(v) > 1]
    k_max = max(r["score"]["n_candidates"] for r in rows)
    observed = np.zeros(k_max)
    expected = np.zeros(k_max)
    for r in rows:
        s = r["score"]
        observed[s["shown_index"] - 1] += 1
        expected[: s["n_candidates"]] += 1.0 / s["n_candidates"]
    chi2, p = _chisquare(observed, expected)
    return {
        "n": len(rows),
        "consistency": float(np.mean(modal)) if modal else nan,
        "all_same": float(np.mean(same)) if same else nan,
        "first_position_rate": float(observed[0] / len(rows)),
        "first_position_chance": float(expected[0] / len(rows)),
        "chi2": chi2,
        "chi2_p": p,
        "first_object_rate": float(np.mean([r["score"]["first_object_involved"] for r in rows])),
        "first_object_chance": float(np.mean([r["score"]["first_object_share"] for r in rows])),
        "position_counts": [int(c) for c in observed],
    }


def presentation_fields(item: SuiteItem, pres: Presentation, shown_index: int | None) -> dict[str, Any]:
    """Score fields describing the presentation and where the chosen candidate was shown."""
    order = pres.object_order or tuple(range(len(item.state.objects)))
    first = order[0]
    shown = pres.shown(item)
    out: dict[str, Any] = {
        "item_id": item.id,
        "permutation": pres.permutation,
        "n_candidates": len(shown),
        "first_object": first,
        "first_object_share": sum(first in (a.source, a.target) for a in shown) / len(shown),
    }
    if shown_index is not None and 1 <= shown_index <= len(shown):
        action = shown[shown_index - 1]
        out.update(
            shown_index=shown_index,
            candidate=pres.original(shown_index),
            first_object_involved=first in (action.source, action.target),
        )
    return out
