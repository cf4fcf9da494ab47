"""Variant files pinned into a run's config: their text and sha256, so a resume never rereads them.

A run whose system prompt comes from a file records the text it used (`policy_options.variants`,
name -> text) and each file's sha256 (`policy_options.variant_files`, path -> hash). `--run ID`
resumes with the recorded text whatever the file holds now; `--resume` (which finds the run by
its config) refuses when the file changed since, naming the run to continue with `--run`.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from llmscaffold.core.base.types import UserError
from llmscaffold.core.store.resume import resume_command
from llmscaffold.core.store.store import RunStore, config_hash


def _sha256(path: str) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise UserError(f"variant file {path!r} cannot be read: {exc.strerror or exc}") from None


def _is_file_variant(variant: str) -> bool:
    from llmscaffold.core.prompts import VARIANT_SUFFIXES, builtin_variants

    return variant not in builtin_variants() and variant.lower().endswith(VARIANT_SUFFIXES)


def pin_variant_files(config: Any) -> Any:
    """The config with the text of every variant file it names pinned in its policy options."""
    from llmscaffold.core.config import ExperimentConfig
    from llmscaffold.core.prompts import load_variants, resolve_task

    options = dict(config.policy_options)
    if config.policy != "llm":
        return config
    texts, hashes = dict(options.get("variants") or {}), dict(options.get("variant_files") or {})
    variants_file = options.pop("variants_file", None)
    if variants_file:
        hashes[str(variants_file)] = _sha256(variants_file)
        texts = {**load_variants(variants_file), **texts}
    if _is_file_variant(config.variant) and config.variant not in texts:
        hashes[config.variant] = _sha256(config.variant)
        texts[config.variant] = resolve_task(config.variant)
    if not hashes:
        return config
    options.update(variants=texts, variant_files=hashes)
    return ExperimentConfig.model_validate({**config.model_dump(mode="json"), "policy_options": options})


def _unpinned(cfg: dict[str, Any]) -> dict[str, Any]:
    options = dict(cfg.get("policy_options") or {})
    files = options.pop("variant_files", None) or {}
    options.pop("variants", None)
    for path in files:
        if path != cfg.get("variant"):
            options["variants_file"] = path
    return {**cfg, "policy_options": options}


def check_variants_unchanged(store: RunStore, config: Any) -> None:
    """UserError if --resume would miss a run only because a variant file changed since it started."""
    cfg = config.model_dump(mode="json")
    files = (cfg.get("policy_options") or {}).get("variant_files")
    if not files or store.latest_run(config) is not None:
        return
    want = config_hash(_unpinned(cfg))
    for info in reversed(store.runs(config.name)):
        if config_hash(_unpinned(info.config)) != want:
            continue
        then = (info.config.get("policy_options") or {}).get("variant_files") or {}
        path = next((p for p in files if then.get(p) != files[p]), next(iter(files)))
        was = f"sha256 {then[path][:12]} then, {files[path][:12]} now" if path in then else "its text was not recorded"
        raise UserError(f"variant file {path} changed since run {info.run_id} started ({was}); restore it, "
                        f"or continue with the recorded text: {resume_command(info.run_id, store.path)}")
