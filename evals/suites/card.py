"""The dataset card (README.md with the Hub's YAML header) of a suite exported as a Hugging Face dataset."""

from __future__ import annotations

import json
import re
from typing import Any

from llmscaffold.evals.suites.format import Suite

DATA_FILE = "data/test-00000-of-00001.parquet"
"""Where the rows go (the Hub's split naming: one 'test' split, one shard); the card's configs name it."""
LICENSE = "mit"  # the project's licence; the suites are its own output
TASK_CATEGORIES = ("multiple-choice", "robotics")
_PLAIN = re.compile(r"[A-Za-z][A-Za-z0-9_\-./]*")
_YAML_WORDS = {"on", "off", "yes", "no", "y", "n", "true", "false", "null", "none"}  # YAML 1.1 would read these


def size_category(n: int) -> str:
    """The Hub's size_categories bucket of n rows."""
    for limit, name in ((1_000, "n<1K"), (10_000, "1K<n<10K"), (100_000, "10K<n<100K"), (1_000_000, "100K<n<1M")):
        if n < limit:
            return name
    return "n>1M"


def features(arrow_schema: Any) -> list[dict[str, Any]]:
    """dataset_info.features of a pyarrow schema, in the form `datasets` writes (tests compare them)."""
    return [{"name": f.name, **_feature(f.type)} for f in arrow_schema]


def _feature(t: Any) -> dict[str, Any]:
    import pyarrow as pa

    if pa.types.is_list(t):
        inner = _feature(t.value_type)
        return {"list": inner["dtype"] if "dtype" in inner else inner.get("struct", inner)}
    if pa.types.is_struct(t):
        return {"struct": [{"name": t.field(i).name, **_feature(t.field(i).type)} for i in range(t.num_fields)]}
    names = {pa.int64(): "int64", pa.float64(): "float64", pa.string(): "string", pa.bool_(): "bool"}
    if t not in names:
        raise ValueError(f"no dataset feature for arrow type {t}")
    return {"dtype": names[t]}


def _scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return json.dumps(v)
    text = str(v)
    return text if _PLAIN.fullmatch(text) and text.lower() not in _YAML_WORDS else json.dumps(text)


def to_yaml(value: Any, indent: int = 0) -> str:
    """Block YAML of nested dicts, lists and scalars (strings quoted where YAML would misread them)."""
    pad = " " * indent
    if isinstance(value, dict):
        lines = []
        for k, v in value.items():
            if isinstance(v, (dict, list)) and v:
                lines.append(f"{pad}{_scalar(k)}:\n{to_yaml(v, indent + 2)}")
            else:
                lines.append(f"{pad}{_scalar(k)}: {_scalar(v) if not isinstance(v, (dict, list)) else json.dumps(v)}")
        return "\n".join(lines)
    if isinstance(value, list):
        lines = []
        for v in value:
            if isinstance(v, (dict, list)) and v:
                body = to_yaml(v, indent + 2)
                lines.append(f"{pad}- {body[indent + 2:]}")  # the first key on the dash's line
            else:
                lines.append(f"{pad}- {_scalar(v)}")
        return "\n".join(lines)
    return pad + _scalar(value)


def header(suite: Suite, table: Any) -> dict[str, Any]:
    """The card's YAML metadata: licence, task categories, size, the data files and their features."""
    return {
        "license": LICENSE,
        "task_categories": list(TASK_CATEGORIES),
        "language": ["en"],
        "tags": ["affordances", "llm-evaluation", "robotics", "pybullet", "tabletop"],
        "pretty_name": f"llmscaffold {suite.name}",
        "size_categories": [size_category(table.num_rows)],
        "configs": [{"config_name": "default", "data_files": [{"split": "test", "path": DATA_FILE}]}],
        "dataset_info": {
            "features": features(table.schema),
            "splits": [{"name": "test", "num_examples": table.num_rows}],
        },
    }


def _provenance(suite: Suite) -> str:
    """How the suite's items were made and labelled."""
    meta = suite.items[0].meta
    if meta.get("labels") is not None and "generator" in meta:
        gen = meta["generator"]
        return (
            f"Generated: category `{meta.get('category')}`, generator version {gen.get('version')}, seed "
            f"{gen.get('seed')}; item i is drafted from a NumPy generator seeded by (seed, i, attempt) "
            "(`llmscaffold.evals.suites.generated`; `python -m llmscaffold.evals.suites.generated` regenerates the suites "
            "byte for byte). Every candidate is labelled in PyBullet (kinematic mode: the object is set at "
            "its release pose and physics settles it, with a release seed derived from the item and the "
            "candidate), and the symbolic effect model's prediction is kept beside it (`symbolic`); "
            "`agrees` says whether the two give the same tower height and fall. `disagreement` marks items "
            "where they differ on some candidate: `llmscaffold bench` leaves those out of its headline "
            "scores unless `--include-disagreements`. A candidate's `utility` is its height gain, with "
            "penalties for a broken affordance and for a no-op; `best` are the candidates of top utility."
        )
    return (
        "Curated: hand-built scenes (`llmscaffold.evals.suites.curated`), shipped with the package. Items carry no "
        "physics labels (`physics` and `agrees` are null); each candidate is scored by the symbolic effect "
        "model (`symbolic`, `affordance`, `utility`), as `llmscaffold bench` scores them, and `best` are "
        "the candidates of top utility."
    )


def card(suite: Suite, table: Any, variant: str) -> str:
    """The whole README.md: YAML header, then what the dataset is and how to use it."""
    n = table.num_rows
    disagreements = sum(bool(i.meta.get("disagreement")) for i in suite.items)
    body = f"""
# llmscaffold suite `{suite.name}`

Frozen tabletop decisions from llmscaffold, a reproduction of *Developmental Scaffolding with Large
Language Models* (Celik, Ahmetoglu, Ugur, Oztop, 2023). Each row is one decision: a scene of cubes,
spheres and other shapes on a table (object specs and poses), the session's earlier actions, and
numbered candidate actions `(source, target, position)` with their sentences. A model is shown the
paper's prompt and picks one candidate; the labels say what each candidate does.

- items: {n}; suite hash `{suite.hash}` (sha256 over the item hashes in order, first 16 hex digits)
- items where physics and the symbolic model disagree: {disagreements}
- prompt columns: variant `{variant}`, rendered as `llmscaffold bench` asks it

## How the items were made and labelled

{_provenance(suite)}

## Columns

`id`, `hash` (the item's content hash), `objects` (shape, colour, size m, mass kg), `poses` (x, y, z,
qx, qy, qz, qw), `history` and `candidates` (source and target index into `objects`, position
top/next/front), `candidate_sentences`, `tags`, `category`, `height_before`; per candidate `physics` and
`symbolic` (status, height_after, fell, displaced, on: [upper, lower] pairs, noop), `agrees`,
`affordance` (the affordance broken, or null), `utility`; `best` (1-based); `system_prompt` and
`user_prompt`; `meta_json` (the item's meta, canonical JSON: with the other item columns it rebuilds
the item, and its hash is `hash`).

## Use

```python
from datasets import load_dataset
ds = load_dataset("path/to/this/folder", split="test")  # or the Hub repo's id
```

`llmscaffold.evals.suites.hf.item_from_row(row)` rebuilds an item and checks its hash;
`llmscaffold bench {suite.name} --models MODEL` scores a model on the same items.
"""
    return f"---\n{to_yaml(header(suite, table))}\n---\n{body}"
