"""The suites a bench can name: curated ids, generated ids (current and retired) and files, one
loader for all of them, and their listing (`llmscaffold bench --list`)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

from llmscaffold.core.base.types import UserError
from llmscaffold.evals.suites.format import CURATED_IDS, Suite, parse_suite, read_gz


def curated_path(suite_id: str) -> Path:
    """Path of a curated suite's file inside the package (it may not exist yet)."""
    return Path(str(resources.files("llmscaffold.evals.suites").joinpath(f"{suite_id}.jsonl")))


def load_suite(ref: str | Path) -> Suite:
    """Load a suite by curated id (e.g. 'sphere-top-v1') or by path to a JSONL file."""
    text_ref = str(ref)
    path = Path(text_ref)
    if text_ref.startswith("gen-") and not path.exists():
        from llmscaffold.evals.suites.generated import load_generated, loadable_ids

        if text_ref in loadable_ids():
            return load_generated(text_ref)
    if text_ref.endswith(".gz") and path.is_file():
        return read_gz(path, path.name.removesuffix(".gz").removesuffix(".jsonl"))
    if text_ref in CURATED_IDS and not path.exists():
        path = curated_path(text_ref)
        if not path.exists():
            raise UserError(
                f"curated suite {text_ref!r} is missing from the package; "
                "regenerate it with `python -m llmscaffold.evals.suites.curated`"
            )
    elif not path.exists():
        raise UserError(
            f"no suite {text_ref!r}: give a path to a JSONL file or one of: {', '.join(CURATED_IDS)} "
            "(or a generated suite: see `llmscaffold bench --list`)"
        )
    if path.is_dir():
        raise UserError(f"{path} is a directory; give a suite JSONL file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"cannot read suite {path}: {exc}") from None
    name = text_ref if text_ref in CURATED_IDS else path.stem
    return parse_suite(text.splitlines(), name=name, source=str(path))


def listing() -> list[dict[str, Any]]:
    """Every suite a bench can name: id, kind, category, items, hash (read from the files)."""
    from llmscaffold.evals.suites.generated import RETIRED, file_info, generated_ids, suite_path

    out = []
    for sid in CURATED_IDS:
        suite = load_suite(sid)
        out.append({"id": sid, "kind": "curated", "category": sid.rsplit("-v", 1)[0], "items": len(suite),
                    "hash": suite.hash, "disagreements": 0})
    for sid, cat in generated_ids().items():
        if not suite_path(sid).exists():
            out.append({"id": sid, "kind": "generated", "category": cat, "items": 0, "hash": "(not generated)",
                        "disagreements": 0})
            continue
        out.append({"id": sid, "kind": "generated", "category": cat, **file_info(suite_path(sid))})
    for sid, (cat, _, _) in RETIRED.items():  # still loadable by id, not in the `generated` group
        if suite_path(sid).exists():
            out.append({"id": sid, "kind": "retired", "category": cat, **file_info(suite_path(sid))})
    return out
