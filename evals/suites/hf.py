"""A suite as a Hugging Face dataset: one parquet row per item, and back to the same item and hash.

Each row holds the item itself (id, objects, poses, history, candidates, tags, and its meta as
canonical JSON, enough to rebuild the item with the same content hash), what scores it (per
candidate: the physics label where the suite has them, the symbolic effect model's prediction, the
affordance broken, the bench's utility; the best candidates) and the prompt under the default variant
as the bench renders it. `llmscaffold bench --export-suite SUITE --format hf --out DIR` writes
DIR/data/test-00000-of-00001.parquet and the dataset card DIR/README.md (evals.suites.card).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from llmscaffold.core.base.types import UserError
from llmscaffold.evals.suites.card import DATA_FILE, card
from llmscaffold.evals.suites.format import Suite, SuiteItem

DEFAULT_VARIANT = "interesting"


def schema() -> Any:
    """The rows' pyarrow schema (the dataset card's features are written from it)."""
    import pyarrow as pa

    action = pa.struct([("source", pa.int64()), ("target", pa.int64()), ("position", pa.string())])
    outcome = pa.struct([
        ("status", pa.string()), ("height_after", pa.int64()), ("fell", pa.bool_()),
        ("displaced", pa.list_(pa.int64())), ("on", pa.list_(pa.list_(pa.int64()))), ("noop", pa.bool_()),
        ("error", pa.string()),
    ])
    obj = pa.struct([("shape", pa.string()), ("color", pa.string()), ("size", pa.float64()), ("mass", pa.float64())])
    return pa.schema([
        ("id", pa.string()), ("hash", pa.string()), ("suite", pa.string()),
        ("objects", pa.list_(obj)), ("poses", pa.list_(pa.list_(pa.float64()))),
        ("history", pa.list_(action)), ("candidates", pa.list_(action)),
        ("candidate_sentences", pa.list_(pa.string())), ("tags", pa.list_(pa.string())),
        ("category", pa.string()), ("height_before", pa.int64()),
        ("best", pa.list_(pa.int64())), ("utility", pa.list_(pa.float64())),
        ("affordance", pa.list_(pa.string())), ("physics", pa.list_(outcome)), ("symbolic", pa.list_(outcome)),
        ("agrees", pa.list_(pa.bool_())), ("disagreement", pa.bool_()),
        ("variant", pa.string()), ("system_prompt", pa.string()), ("user_prompt", pa.string()),
        ("meta_json", pa.string()),
    ])


def _outcome(label: dict[str, Any]) -> dict[str, Any]:
    """A label in the schema's outcome struct (the keys it lacks are null)."""
    return {k: label.get(k) for k in ("status", "height_after", "fell", "displaced", "on", "noop", "error")}


def _symbolic(item: SuiteItem, model: Any) -> list[dict[str, Any]]:
    """The effect model's prediction of every candidate, as gen_labels labels it (items without labels)."""
    from llmscaffold.evals.suites.labels import symbolic_label

    out = []
    for action in item.candidates:
        try:
            out.append(_outcome(symbolic_label(item.state, action, model)))
        except UserError as exc:  # a scene the model cannot read after the action: say so, lose nothing
            out.append(_outcome({"status": "error", "error": str(exc)[:300]}))
    return out


def rows(suite: Suite, variant: str = DEFAULT_VARIANT) -> list[dict[str, Any]]:
    """One row per item, in suite order."""
    from llmscaffold.evals.bench.runner import build_tasks, render_messages
    from llmscaffold.symbolic import EffectModel

    model = EffectModel()
    out = []
    for task in build_tasks(suite, 1):  # each item as written: the candidates in their own order
        item, meta = task.item, task.item.meta
        labels = meta.get("labels") if meta.get("labels") and len(meta["labels"]) == len(item.candidates) else None
        system, user = render_messages(task, variant, [], structured=False)
        minimal = item.state.to_minimal()
        out.append({
            "id": item.id, "hash": item.hash, "suite": suite.name,
            "objects": minimal["objects"], "poses": minimal["poses"],
            "history": [a.model_dump() for a in item.history], "candidates": [a.model_dump() for a in item.candidates],
            "candidate_sentences": task.sentences, "tags": list(item.tags),
            "category": meta.get("category"), "height_before": task.scorer.consequences[0]["height_before"],
            "best": list(task.scorer.best), "utility": [float(c["utility"]) for c in task.scorer.consequences],
            "affordance": [c["affordance"] for c in task.scorer.consequences],
            "physics": [_outcome(lab["physics"]) for lab in labels] if labels else None,
            "symbolic": [_outcome(lab["symbolic"]) for lab in labels] if labels else _symbolic(item, model),
            "agrees": [bool(lab["agrees"]) for lab in labels] if labels else None,
            "disagreement": bool(meta.get("disagreement")),
            "variant": variant, "system_prompt": system["content"], "user_prompt": user["content"],
            "meta_json": json.dumps(meta, sort_keys=True, separators=(",", ":")),
        })
    return out


def item_from_row(row: dict[str, Any]) -> SuiteItem:
    """The suite item a row holds (its hash is the row's 'hash' when nothing was changed)."""
    from llmscaffold.evals.suites.format import parse_suite

    payload = {
        "id": row["id"],
        "state": {"objects": list(row["objects"]), "poses": [list(p) for p in row["poses"]]},
        "history": list(row["history"]), "candidates": list(row["candidates"]), "tags": list(row["tags"]),
        "meta": json.loads(row["meta_json"]),
        "hash": row["hash"],  # checked on parse: an edited row is caught here, as an edited JSONL line is
    }
    [item] = parse_suite([json.dumps(payload)], name=str(row.get("suite") or "dataset"), source=f"row {row['id']}").items
    return item


def read_parquet(path: str | Path) -> Suite:
    """A suite back from an exported parquet file (every item's hash checked)."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    items = [item_from_row(r) for r in table.to_pylist()]
    if not items:
        raise UserError(f"{path} holds no items")
    return Suite(name=str(table.column("suite")[0]), items=tuple(items), source=str(path))


def export_hf(suite: Suite, out: str | Path, variant: str = DEFAULT_VARIANT, inputs: list[str] = (),
              stores: list[str] = ()) -> dict[str, Path]:
    """Write DIR/data/*.parquet and DIR/README.md (the dataset card); returns their paths."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from llmscaffold.core.prompts import system_prompt
    from llmscaffold.core.store.outputs import atomic_output, check_output_dir, write_text_atomic

    system_prompt(variant)  # an unknown variant: one line, before anything is written
    folder = check_output_dir(out, [DATA_FILE, "README.md"], inputs, what="--out", stores=stores)
    table = pa.Table.from_pylist(rows(suite, variant), schema=schema())
    data = folder / DATA_FILE
    data.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(data, inputs, what="--out") as tmp:  # whole or not at all
        pq.write_table(table, tmp)
    readme = write_text_atomic(folder / "README.md", card(suite, table, variant), inputs, what="--out")
    return {"data": data, "card": readme}


def same_hash(suite: Suite, other: Suite) -> bool:
    """Whether two suites hold the same items in the same order (item and suite hashes)."""
    return [i.hash for i in suite.items] == [i.hash for i in other.items] and suite.hash == other.hash

