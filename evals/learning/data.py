"""Learning data: transitions from the store's export rows or exported files, and training prefixes."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from llmscaffold.core.base.types import Action, SceneState, UserError

from llmscaffold.symbolic.learned.features import Transition


def _rels(items: Iterable[dict[str, Any]]) -> tuple[tuple[str, int, int], ...]:
    return tuple(sorted((str(r["kind"]), int(r["subject"]), int(r["object"])) for r in items))


def from_row(row: dict[str, Any]) -> Transition:
    """A transition from one exported row (core.store.export's format); raises UserError."""
    try:
        st, nxt, act, eff = row["state"], row["next_state"], row["action"], row["effect"]
        return Transition(
            state=SceneState.from_minimal(st), relations=_rels(st["relations"]),
            action=Action(source=int(act["source"]), target=int(act["target"]), position=act["position"]),
            status=str(eff["status"]), fell=bool(eff["fell"]), height_after=int(eff["height_after"]),
            relations_after=frozenset(_rels(nxt["relations"])), state_id=str(st.get("state_id") or ""),
        )
    except UserError:
        raise
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(f"not an exported (state, action, effect, next state) row: {exc}") from None


def read_rows(path: str | Path) -> list[Transition]:
    """Transitions from an exported .jsonl or .parquet file; raises UserError."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"--test {path} does not exist; give an exported .jsonl or .parquet file")
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        try:
            rows = pq.read_table(str(path)).to_pylist()
        except Exception as exc:  # pyarrow raises many kinds for a damaged file
            raise UserError(f"--test {path}: cannot read it as Parquet: {exc}") from None
    elif path.suffix == ".jsonl":
        rows = []
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise UserError(f"--test {path} is not a text file (byte {exc.start} is not UTF-8); give an exported "
                            ".jsonl or .parquet file") from None
        for k, line in enumerate(text.split("\n"), 1):  # not splitlines: U+2028 may sit in a string
            if line.strip():
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError as exc:
                    raise UserError(f"--test {path}: line {k} is not JSON: {exc}") from None
    else:
        raise UserError(f"--test {path}: the file name must end in .jsonl or .parquet")
    if not rows:
        raise UserError(f"--test {path} holds no rows")
    out = []
    for k, row in enumerate(rows, 1):
        try:
            out.append(from_row(row))
        except UserError as exc:
            raise UserError(f"--test {path}: row {k}: {exc}") from None
    return out


@dataclass
class RunData:
    """One run's transitions, grouped by session in step order."""

    run_id: str
    label: str
    """The policy as a legend shows it (random, oracle, llm MODEL VARIANT, scripted)."""
    config: dict[str, Any]
    sessions: list[list[Transition]]

    @property
    def n(self) -> int:
        """Transitions in the run."""
        return sum(len(s) for s in self.sessions)

    def first(self, n: int, seed: int) -> list[Transition]:
        """The first n transitions of its sessions, the session order drawn from seed (0: as recorded)."""
        # whole sessions in step order, the last one cut at n: what a robot had seen after n actions
        order = list(range(len(self.sessions)))
        if seed:
            order = [int(i) for i in np.random.default_rng(seed).permutation(len(order))]
        out: list[Transition] = []
        for i in order:
            out.extend(self.sessions[i][: n - len(out)])
            if len(out) >= n:
                break
        return out


def policy_label(config: dict[str, Any]) -> str:
    """random, oracle, scripted, or 'llm MODEL VARIANT' for the LLM policy."""
    policy = str(config.get("policy", "?"))
    if policy == "llm":
        return f"llm {config.get('model', '?')} {config.get('variant', '?')}"
    return policy


def world_key(config: dict[str, Any]) -> tuple:
    """What must match for runs to share a test set: object kinds, positions, displacement."""
    objects = tuple(sorted((o.get("shape"), round(float(o.get("size", 0.05)), 6)) for o in config.get("objects", ())))
    return objects, tuple(sorted(config.get("positions", ()))), round(float(config.get("displacement", 0.15)), 6)


def load_runs(store: Any, run_ids: Sequence[str]) -> list[RunData]:
    """Each run's transitions, read through the store's export rows (steps without an action skipped)."""
    from llmscaffold.core.store.export import rows

    out, seen = [], {}
    for run_id in run_ids:
        info = store.run(run_id)
        sessions: dict[int, list[Transition]] = {}
        for row in rows(store, run_id):
            sessions.setdefault(int(row["session_index"]), []).append(from_row(row))
        label = policy_label(info.config)
        seen[label] = seen.get(label, 0) + 1
        if seen[label] > 1:
            label = f"{label} ({run_id})"
        out.append(RunData(run_id, label, info.config, [sessions[k] for k in sorted(sessions)]))
    return out
