"""A stratified sample of a suite's items (`bench --items N --seed S`), the same on every machine.

The sample is drawn from the items headline scores count: those whose physics and symbolic labels
agree (a generated item records `meta.disagreement` otherwise), so N asked items are N scored ones.
Items are grouped by the difficulty cell they record (`meta.difficulty`, e.g. tower height and
object count; one cell for a suite that records none). Each cell gets its share of N by largest
remainder, and its items are drawn without replacement by a Generator seeded from (seed, suite
name), so the sample depends on nothing but the suite, N and the seed.
"""

from __future__ import annotations

import hashlib
import json
from collections import defaultdict
from typing import Any

import numpy as np


def cell_of(meta: dict[str, Any]) -> str:
    """The difficulty cell of an item, as canonical JSON ('{}' when it records none)."""
    return json.dumps(meta.get("difficulty") or {}, sort_keys=True, separators=(",", ":"))


def _seed(suite_name: str, seed: int) -> int:
    digest = hashlib.sha256(f"{suite_name}\0{int(seed)}".encode()).digest()
    return int.from_bytes(digest[:8], "little")


def allocate(sizes: dict[str, int], n: int) -> dict[str, int]:
    """Items per cell: proportional to the cells' sizes, by largest remainder, never above a size."""
    total = sum(sizes.values())
    if n >= total:
        return dict(sizes)
    exact = {c: n * s / total for c, s in sizes.items()}
    share = {c: int(v) for c, v in exact.items()}
    # ties in the remainder go to the cell named first in sorted order: no dependence on dict order
    for c in sorted(sizes, key=lambda c: (-(exact[c] - share[c]), c))[: n - sum(share.values())]:
        share[c] += 1
    return share


def counted(items: Any) -> list[Any]:
    """The items headline scores count: all but those whose physics and symbolic labels disagree."""
    return [item for item in items if not item.meta.get("disagreement")]


def sample_ids(items: Any, n: int, seed: int, suite_name: str) -> list[str]:
    """The ids of a stratified sample of n counted items (all of them when n >= their number), in suite order."""
    if n < 1:
        raise ValueError(f"a sample needs at least 1 item, got {n}")
    items = counted(items)
    cells: dict[str, list[int]] = defaultdict(list)
    for i, item in enumerate(items):
        cells[cell_of(item.meta)].append(i)
    share = allocate({c: len(ix) for c, ix in cells.items()}, n)
    rng = np.random.default_rng(_seed(suite_name, seed))
    chosen: list[int] = []
    for cell in sorted(cells):
        members = cells[cell]
        if share[cell]:
            chosen += [members[j] for j in rng.choice(len(members), size=share[cell], replace=False)]
    return [items[i].id for i in sorted(chosen)]


def describe(n_sampled: int, n_items: int, seed: int, n_counted: int | None = None) -> str:
    """How a sample is named in reports: 'stratified sample of 100 of 250 items (seed 0)', or, where
    some items' labels disagree, 'stratified sample of 100 of the 210 items whose labels agree (250 in all; seed 0)'."""
    if n_sampled >= n_items:
        return f"all {n_items} items"
    if n_counted is not None and n_counted < n_items:
        return (f"stratified sample of {n_sampled} of the {n_counted} items whose labels agree "
                f"({n_items} in all; seed {seed})")
    return f"stratified sample of {n_sampled} of {n_items} items (seed {seed})"
