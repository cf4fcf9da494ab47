"""`llmscaffold bench --probe knowing|plan`: the knowing-vs-doing and free-plan probes."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

PROBES = ("knowing", "plan")


def run_probes(probes: list[str], store: Any, clients: dict[str, Any], bench_rows: list[dict[str, Any]],
               out: str) -> None:
    """Ask the probes of every model (answers cached in the store's response cache), write
    knowing.md / plan.md (and their JSON) under out, and print the tables."""
    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.store.outputs import write_text_atomic

    unknown = [p for p in probes if p not in PROBES]
    if unknown:
        raise UserError(f"unknown probe {unknown[0]!r}; use one of: {', '.join(PROBES)}")
    Path(out).mkdir(parents=True, exist_ok=True)
    if "knowing" in probes:
        from llmscaffold.evals.bench import probe_knowing

        rows = bench_rows or _stored_generated_rows(store)
        answers = probe_knowing.ask(clients)
        table = probe_knowing.knowing_vs_doing(answers, rows)
        text = probe_knowing.markdown(table)
        write_text_atomic(Path(out) / "knowing.md", text, what="--out")
        write_text_atomic(Path(out) / "knowing.json", json.dumps({"answers": answers, "table": table}, indent=1) + "\n",
                          what="--out")
        sys.stdout.write(text)
    if "plan" in probes:
        from llmscaffold.evals.bench import probe_plan

        rows = probe_plan.run(clients)
        text = probe_plan.markdown(rows)
        write_text_atomic(Path(out) / "plan.md", text, what="--out")
        write_text_atomic(Path(out) / "plan.json", json.dumps({"rows": rows, "summary": probe_plan.summary(rows)},
                                                              indent=1) + "\n", what="--out")
        sys.stdout.write(text)
    print(f"probes written to {out}/")


def _stored_generated_rows(store: Any) -> list[dict[str, Any]]:
    """Every bench answer recorded on a generated suite (the 'doing' side when no suite is benched now)."""
    from llmscaffold.evals.suites.generated import generated_ids

    return [r for sid in generated_ids() for r in store.bench_results(suite=sid)]
