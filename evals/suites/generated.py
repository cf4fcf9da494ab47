"""Generated, physics-labelled suites: the registry, generation, files, and the generator CLI.

A generated suite is fixed by (category, its version, size, seed): item i is drafted from a
Generator seeded by (seed, i, attempt) and labelled in PyBullet (gen_labels) with the version's
physics constants. A category whose meaning changed gets a new version (gen-sphere-top-v2), and so
does every suite whose labels change: the old one is retired, out of the `generated` group, still
loadable by id and regenerated with the rest (with the physics it was labelled in), so a result
recorded on an id keeps its meaning. Issue 24's authors' constants made v2 of every category (v3
of sphere-top) where a label moved, the same drafts and release seeds as the version before,
labelled anew (RELABELS); cone-apex's labels all stayed, so gen-cone-apex-v1 stays current. The
suites ship in the package as gzipped JSONL (evals/suites/<id>.jsonl.gz), so every machine
reads the same items and the same hash; `python -m llmscaffold.evals.suites.generated` regenerates
them byte for byte and prints each hash and the generation rate.
"""

from __future__ import annotations

import argparse
import gzip
import sys
import time
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from llmscaffold.core.base.types import DEFAULT_PHYSICS, UserError
from llmscaffold.evals.suites import shapes  # noqa: F401  (registers the shape categories)
from llmscaffold.evals.suites.categories import CATEGORIES, RETIRED_BUILDERS
from llmscaffold.evals.suites.format import Suite, SuiteItem, read_gz
from llmscaffold.evals.suites.labels import LABEL_MODE, default_workers, labelling_pool, run_chunks
from llmscaffold.evals.suites.scenes import Draft

GENERATOR_VERSION = 1  # every category's first version
# category -> its current version, where its meaning has changed since: v2 (sphere-top v3) are the
# labels in the authors' physics constants (issue 24; every cone-apex label stayed the same)
VERSIONS = {"sphere-top": 3, "sphere-base": 2, "offset-topple": 2, "tower-continue-distractors": 2,
            "order-bias-permutations": 2, "lying-cylinder": 2, "plank-bridge": 2}
RELABELS = {("sphere-top", 3): 2, **{(c, 2): 1 for c in VERSIONS if c != "sphere-top"}}
"""(category, version) -> the earlier version whose drafts and release seeds it labels again
(new physics constants): item for item the same scenes and candidates, so what moved is the physics."""
LEGACY_PHYSICS = "tuned-0.6"  # the constants every suite labelled before issue 24 was made with
SIZE = 250
MAX_ATTEMPTS = 6  # redraws of an item whose scene does not stand in the physics
SEEDS = {  # category -> seed of its suite (one per category, fixed with the version)
    "sphere-top": 7101, "sphere-base": 7102, "offset-topple": 7103, "tower-continue-distractors": 7104,
    "order-bias-permutations": 7105, "cone-apex": 7106, "lying-cylinder": 7107, "plank-bridge": 7108,
}
SEEDS["sphere-top"] = 7109  # v2: a fresh draw, not v1's scenes relabelled
RETIRED = {"gen-sphere-top-v1": ("sphere-top", 1, 7101), "gen-sphere-top-v2": ("sphere-top", 2, 7109),
           **{f"gen-{c}-v1": (c, 1, SEEDS[c]) for c in VERSIONS if c != "sphere-top"}}
"""Retired suite id -> (category, version, seed): loadable and regenerated, not in the `generated` group."""
LABEL_PHYSICS = dict.fromkeys(RETIRED, LEGACY_PHYSICS)
"""Suite id -> the physics constants its labels come from, where not DEFAULT_PHYSICS (the authors')."""


def version(category: str) -> int:
    """The current version of a category's generator."""
    return VERSIONS.get(category, GENERATOR_VERSION)


def suite_id(category: str) -> str:
    """The versioned id of a category's current generated suite ('gen-sphere-top-v2')."""
    return f"gen-{category}-v{version(category)}"


def generated_ids() -> dict[str, str]:
    """suite id -> category, the current suite of every category whose shapes exist (the `generated` group)."""
    return {suite_id(c): c for c in CATEGORIES}


def loadable_ids() -> dict[str, str]:
    """suite id -> category, the current suites and the retired ones (every id load_generated takes)."""
    return {**generated_ids(), **{sid: cat for sid, (cat, _, _) in RETIRED.items()}}


def _spec(sid: str) -> tuple[str, int, int]:
    """(category, version, seed) of a loadable suite id."""
    if sid in RETIRED:
        return RETIRED[sid]
    cat = generated_ids()[sid]
    return cat, version(cat), SEEDS[cat]


def suite_path(sid: str) -> Path:
    """The shipped file of a generated suite (it may not exist yet)."""
    return Path(str(resources.files("llmscaffold.evals.suites").joinpath(f"{sid}.jsonl.gz")))


def _draft(category: str, seed: int, index: int, attempt: int, ver: int) -> Draft:
    # versions that differ in their labels only (RELABELS) share the current builder; one whose
    # drafts differ registers its own (RETIRED_BUILDERS)
    build = CATEGORIES[category] if ver == version(category) else RETIRED_BUILDERS.get((category, ver),
                                                                                      CATEGORIES[category])
    return build(np.random.default_rng([seed, index, attempt]), index)


def _draws(category: str, ver: int) -> int:
    """The version whose drafts and release seeds version ver uses (itself, unless it relabels one)."""
    while (category, ver) in RELABELS:
        ver = RELABELS[category, ver]
    return ver


def _key(category: str, seed: int, index: int, attempt: int, ver: int | None = None) -> str:
    """The item's key (its candidates' release seeds derive from it); ver: the category's current one."""
    return f"{_draws(category, version(category) if ver is None else ver)}:{category}:{seed}:{index}:{attempt}"


def physics_of(sid: str) -> str:
    """The physics constants a loadable suite's labels come from."""
    return LABEL_PHYSICS.get(sid, DEFAULT_PHYSICS)


def _item(category: str, seed: int, index: int, attempt: int, ver: int, draft: Draft,
          labels: list[dict[str, Any]], physics: str = DEFAULT_PHYSICS) -> SuiteItem:
    from llmscaffold.evals.scoring import label_utility
    from llmscaffold.symbolic import tower_height

    before = tower_height(draft.state)
    utilities = [label_utility(before, lab) for lab in labels]
    top = max(utilities)
    disagreeing = [k + 1 for k, lab in enumerate(labels) if not lab["agrees"]]
    meta = {k: v for k, v in draft.meta.items() if k != "check_at_rest"}
    meta.update(
        category=category, difficulty=draft.difficulty, height_before=before,
        generator={"version": ver, "seed": seed, "index": index, "attempt": attempt},
        label_mode=LABEL_MODE, labels=labels, best=[k + 1 for k, u in enumerate(utilities) if u == top],
        intended_best=draft.intended, traps=draft.traps,
        disagreement=bool(disagreeing), disagreeing=disagreeing,
    )
    if (category, ver) in RELABELS:  # a relabelled version says in what (the others' bytes stay as they were)
        meta["physics"] = physics
    tags = (category, *draft.tags) + (("disagreement",) if disagreeing else ())
    return SuiteItem(id=f"{category}-{index:04d}", state=draft.state, history=draft.history,
                     candidates=draft.candidates, tags=tags, meta=meta)


def make_item(category: str, seed: int, index: int, attempt: int, ver: int | None = None,
              physics: str = DEFAULT_PHYSICS) -> SuiteItem | None:
    """Draft item `index` (draw `attempt`, the category's version ver, default its current one) and
    label it with those physics constants; None if its scene does not stand in the physics."""
    from llmscaffold.evals.suites.labels import at_rest, label_item

    ver = version(category) if ver is None else ver
    draft = _draft(category, seed, index, attempt, ver)
    if draft.meta.get("check_at_rest") and not at_rest(draft.state, physics):
        return None
    labels = label_item(draft.state, draft.candidates, _key(category, seed, index, attempt, ver), physics)
    return _item(category, seed, index, attempt, ver, draft, labels, physics)


def make_chunk(jobs: list[tuple[str, int, int, int, int, str]]) -> list[SuiteItem | None]:
    """Worker entry: make_item for each (category, seed, index, attempt, version, physics)."""
    return [make_item(*job) for job in jobs]


def generate(category: str, n: int = SIZE, seed: int | None = None, workers: int | None = None,
             pool: Any = None) -> tuple[list[SuiteItem], dict[str, Any]]:
    """The first n items of a category's suite, labelled; and stats (wall_s, items_per_s, ...).

    Items are drafted, labelled and built in worker processes (each item depends on its own
    seeds only); pool: a gen_labels.labelling_pool several calls share; None: workers."""
    seeds = None if seed is None else {category: int(seed)}
    return generate_many([category], n, seeds, workers, pool)[category]


def generate_many(categories: list[str], n: int = SIZE, seeds: dict[str, int] | None = None,
                  workers: int | None = None, pool: Any = None) -> dict[str, tuple[list[SuiteItem], dict[str, Any]]]:
    """Several categories' first n items (their current versions), as generate gives each, made as one
    stream of jobs (no worker waits for another's last chunk of a category); stats' wall_s and
    items_per_s are the run's."""
    unknown = [c for c in categories if c not in CATEGORIES]
    if unknown:
        raise UserError(f"unknown category {unknown[0]!r}; known: {', '.join(CATEGORIES)}")
    return _generate({c: (c, version(c), int((seeds or {}).get(c, SEEDS[c])), DEFAULT_PHYSICS) for c in categories},
                     n, workers, pool)


def generate_suites(sids: list[str], n: int = SIZE, workers: int | None = None,
                    pool: Any = None) -> dict[str, tuple[list[SuiteItem], dict[str, Any]]]:
    """suite id -> (first n items, stats) for current and retired suite ids, as one stream of jobs."""
    known = loadable_ids()
    unknown = [s for s in sids if s not in known]
    if unknown:
        raise UserError(f"unknown generated suite {unknown[0]!r}; known: {', '.join(known)}")
    return _generate({sid: (*_spec(sid), physics_of(sid)) for sid in sids}, n, workers, pool)


def _generate(specs: dict[str, tuple[str, int, int, str]], n: int, workers: int | None,
              pool: Any) -> dict[str, tuple[list[SuiteItem], dict[str, Any]]]:
    """name -> (items, stats) for each name's (category, version, seed, physics)."""
    workers = default_workers() if workers is None else workers
    t0 = time.perf_counter()
    pending = {(name, i): 0 for name in specs for i in range(n)}
    done: dict[tuple[str, int], SuiteItem] = {}
    redraws = dict.fromkeys(specs, 0)
    while pending:
        keys = list(pending)
        jobs = [(specs[k][0], specs[k][2], i, pending[k, i], specs[k][1], specs[k][3]) for k, i in keys]
        retry = {}
        for (k, i), (_, _, _, a, _, _), item in zip(keys, jobs, run_chunks(make_chunk, jobs, workers, pool=pool)):
            if item is not None:
                done[k, i] = item
            elif a + 1 < MAX_ATTEMPTS:
                retry[k, i] = a + 1
                redraws[k] += 1
            else:
                raise RuntimeError(f"{k} item {i}: no standing scene in {MAX_ATTEMPTS} draws")
        pending = retry
    wall = time.perf_counter() - t0
    out = {}
    for k in specs:
        items = [done[k, i] for i in range(n)]
        out[k] = items, {"wall_s": wall, "items_per_s": n * len(specs) / wall if wall else float("inf"),
                         "workers": workers, "redraws": redraws[k],
                         "disagreements": sum(bool(it.meta["disagreement"]) for it in items),
                         "candidates": sum(len(it.candidates) for it in items)}
    return out


def to_suite(sid: str, items: list[SuiteItem]) -> Suite:
    """Items as a named Suite (its hash is the one the file gets)."""
    return Suite(name=sid, items=tuple(items), source="generated")


def write_gz(items: list[SuiteItem], path: str | Path) -> Path:
    """Write items as gzipped JSONL, byte-identical for the same items (no time stamp)."""
    from llmscaffold.core.store.outputs import atomic_output

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    blob = "".join(i.to_json() + "\n" for i in items).encode("utf-8")
    with atomic_output(out, what="suite file") as tmp:
        with open(tmp, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0, filename="") as fh:
            fh.write(blob)
    return out


def load_generated(sid: str) -> Suite:
    """A shipped generated suite by id (current or retired)."""
    path = suite_path(sid)
    if not path.exists():
        raise UserError(f"generated suite {sid!r} is missing from the package; "
                        "regenerate it with `python -m llmscaffold.evals.suites.generated`")
    return read_gz(path, sid)


def _nothing() -> Any:
    import contextlib

    return contextlib.nullcontext()


def main(argv: list[str] | None = None) -> int:
    """Regenerate the shipped suites (or some); one line per suite with its hash and rate."""
    ap = argparse.ArgumentParser(prog="python -m llmscaffold.evals.suites.generated", description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder to write into (default: the package's suites folder)")
    ap.add_argument("--only", help="comma-separated categories (their current suites) or suite ids")
    ap.add_argument("-n", type=int, default=SIZE, help=f"items per suite (default {SIZE})")
    ap.add_argument("--workers", type=int, default=None, help="labelling processes (default: the CPUs)")
    args = ap.parse_args(argv)
    names = [c.strip() for c in args.only.split(",")] if args.only else list(loadable_ids())
    sids = [suite_id(c) if c in CATEGORIES else c for c in names]
    workers = default_workers() if args.workers is None else args.workers
    pool = labelling_pool(workers)
    with pool if pool is not None else _nothing():
        made = generate_suites(sids, args.n, workers=workers, pool=pool)
    total, wall = 0, 0.0
    for sid, (items, stats) in made.items():
        path = write_gz(items, Path(args.out) / f"{sid}.jsonl.gz" if args.out else suite_path(sid))
        total, wall = total + len(items), stats["wall_s"]
        print(f"{sid}\t{len(items)} items\t{to_suite(sid, items).hash}\t{stats['disagreements']} disagreements"
              f"\t{path}", flush=True)
    print(f"{total} items in {wall:.1f} s: {total / wall:.1f} items/s with physics labels ({LABEL_MODE}, "
          f"{workers} worker{'s' if workers != 1 else ''})")
    return 0


def file_info(path: Path) -> dict[str, Any]:
    """items, hash and disagreements of a gzipped suite file, checking every line's content hash
    without building the items (what --list needs: the hash of the content, in a blink)."""
    import hashlib
    import json

    from llmscaffold.evals.suites.format import HASH_LEN, content_hash

    hashes, disagreements = [], 0
    with gzip.open(path, "rt", encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, start=1):
            if not line.strip():
                continue
            raw = json.loads(line)
            given = raw.pop("hash", None)
            got = content_hash(raw)
            if given is not None and given != got:
                raise UserError(f"{path}:{lineno}: content hash mismatch (file says {given}, content gives {got}); "
                                "regenerate it with `python -m llmscaffold.evals.suites.generated`")
            hashes.append(got)
            disagreements += bool(raw.get("meta", {}).get("disagreement"))
    return {"items": len(hashes), "hash": hashlib.sha256("".join(hashes).encode()).hexdigest()[:HASH_LEN],
            "disagreements": disagreements}


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
