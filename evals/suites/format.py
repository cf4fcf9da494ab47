"""Frozen-state suites: the JSONL item format, loading with validation, content hashes.

A suite file holds one item per line:
``{"id", "state": <SceneState minimal form>, "history": [actions], "candidates": [actions],
"tags": [...], "meta": {...}, "hash"}``. The hash is over everything else in the item, so an
edited item is caught on load; hand-written items may leave it out (it is then computed).
Curated suites ship inside the package under versioned ids (``sphere-top-v1``).
"""

from __future__ import annotations

import gzip
import hashlib
import json
from pathlib import Path
from typing import Any, Iterable

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from llmscaffold.core.base.types import Action, SceneState, UserError, short_error
from llmscaffold.core.store.outputs import write_text_atomic

CURATED_IDS: tuple[str, ...] = ("sphere-top-v1", "sphere-base-v1", "tower-continue-v1", "order-bias-v1")
HASH_LEN = 16


class SuiteItem(BaseModel):
    """One frozen decision: a scene, the session history so far and the numbered candidates."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    id: str = Field(min_length=1)
    """Unique id within the suite."""
    state: SceneState
    """The frozen scene."""
    history: tuple[Action, ...] = ()
    """Actions executed earlier in the session, oldest first."""
    candidates: tuple[Action, ...] = Field(min_length=1)
    """The numbered candidate actions offered (1-based in prompts)."""
    tags: tuple[str, ...] = ()
    """Free labels (e.g. 'sphere', 'tower-3')."""
    meta: dict[str, Any] = Field(default_factory=dict)
    """Provenance and expectations (seed, run_id, step, intended good candidates ...)."""

    def payload(self) -> dict[str, Any]:
        """The JSON form without the hash (what the hash covers)."""
        return {
            "id": self.id,
            "state": self.state.to_minimal(),
            "history": [a.model_dump() for a in self.history],
            "candidates": [a.model_dump() for a in self.candidates],
            "tags": list(self.tags),
            "meta": self.meta,
        }

    @property
    def hash(self) -> str:
        """Content hash (16 hex chars) of the item's payload."""
        return content_hash(self.payload())

    def to_json(self) -> str:
        """One JSONL line (sorted keys, compact, with the hash)."""
        return json.dumps({**self.payload(), "hash": self.hash}, sort_keys=True, separators=(",", ":"))


class Suite(BaseModel):
    """A named list of items, with a hash over all of them."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    """Suite id (curated id or the file's stem)."""
    items: tuple[SuiteItem, ...]
    """Items in file order."""
    source: str = ""
    """Where it was loaded from."""

    @property
    def hash(self) -> str:
        """Hash over the item hashes, in order."""
        return hashlib.sha256("".join(i.hash for i in self.items).encode()).hexdigest()[:HASH_LEN]

    def __len__(self) -> int:
        return len(self.items)


def content_hash(payload: dict[str, Any]) -> str:
    """sha256 (first 16 hex chars) of the canonical JSON form."""
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()[:HASH_LEN]


def _parse_line(raw: dict[str, Any], where: str) -> SuiteItem:
    if not isinstance(raw, dict):
        raise UserError(f"{where}: an item must be a JSON object, got {type(raw).__name__}")
    data = dict(raw)
    given_hash = data.pop("hash", None)
    try:
        state = SceneState.from_minimal(data.get("state"))
    except UserError as exc:
        raise UserError(f"{where}: state: {exc}") from None
    data["state"] = state
    try:
        item = SuiteItem.model_validate(data)
    except ValidationError as exc:
        raise UserError(f"{where}: {short_error(exc)}") from None
    n = len(state.objects)
    for label, actions in (("history", item.history), ("candidates", item.candidates)):
        for k, action in enumerate(actions):
            if action.source >= n or action.target >= n:
                raise UserError(
                    f"{where}: {label}[{k}] refers to object {max(action.source, action.target)}, "
                    f"but the state has {n} objects"
                )
    if given_hash is not None and given_hash != item.hash:
        raise UserError(
            f"{where}: content hash mismatch (file says {given_hash}, content gives {item.hash}); "
            "the item was edited: fix it, or delete its \"hash\" to accept the new content"
        )
    return item


def _check_physical(item: SuiteItem, where: str) -> None:
    """NaN, interpenetrating or below-table scenes are rejected (the symbolic layer's rules)."""
    from llmscaffold.symbolic import validate_state

    try:
        validate_state(item.state)
    except UserError as exc:
        raise UserError(f"{where}: state: {exc}") from None


def parse_suite(lines: Iterable[str], name: str, source: str) -> Suite:
    """Parse JSONL lines into a Suite; every problem is a UserError naming source and line."""
    items: list[SuiteItem] = []
    seen: dict[str, int] = {}
    for lineno, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        where = f"{source}:{lineno}"
        try:
            raw = json.loads(line)
        except json.JSONDecodeError as exc:
            raise UserError(f"{where}: not valid JSON ({exc.msg} at column {exc.colno})") from None
        item = _parse_line(raw, where)
        if item.id in seen:
            raise UserError(f"{where}: duplicate item id {item.id!r} (first on line {seen[item.id]})")
        _check_physical(item, where)
        seen[item.id] = lineno
        items.append(item)
    if not items:
        raise UserError(f"{source}: the suite has no items")
    return Suite(name=name, items=tuple(items), source=source)


def write_suite(items: Iterable[SuiteItem], path: str | Path) -> Path:
    """Write items as JSONL (one hashed line each, newline-terminated); returns the path."""
    items = list(items)
    ids = [i.id for i in items]
    if len(set(ids)) != len(ids):
        raise UserError("suite item ids must be unique")
    if not items:
        raise UserError("refusing to write an empty suite")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    # whole or not at all, and never onto an open run store (core.store.outputs)
    write_text_atomic(out, "".join(i.to_json() + "\n" for i in items), what="suite file")
    return out



def read_gz(path: str | Path, name: str) -> Suite:
    """Load a gzipped JSONL suite (every item validated and hash-checked, as load_suite does)."""
    try:
        with gzip.open(path, "rt", encoding="utf-8") as fh:
            text = fh.read()
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise UserError(f"cannot read suite {path}: {exc}") from None
    return parse_suite(text.splitlines(), name=name, source=str(path))
