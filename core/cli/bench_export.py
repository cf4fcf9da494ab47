"""`llmscaffold bench --export-suite SUITE --format hf --out DIR`: a suite as a Hugging Face dataset."""

from __future__ import annotations

import argparse

from llmscaffold.core.cli.flags import Console


def export(args: argparse.Namespace, db: str) -> int:
    """--export-suite: the suite as a Hugging Face dataset (parquet and its card) in --out."""
    from pathlib import Path

    from llmscaffold.core.base.types import UserError
    from llmscaffold.evals.suites.catalog import load_suite
    from llmscaffold.evals.suites.hf import export_hf

    if args.suite:
        raise UserError(f"--export-suite names the suite to write; leave out the suite {args.suite!r} (or --export-suite)")
    if not args.out:
        raise UserError("--export-suite writes a folder: give it with --out DIR")
    if len(args.variants) != 1:
        raise UserError(f"the dataset holds the prompt under one variant; give one --variants, not {len(args.variants)}")
    suite = load_suite(args.export_suite)
    inputs = [args.export_suite] if Path(args.export_suite).is_file() else []
    paths = export_hf(suite, args.out, args.variants[0], inputs=inputs, stores=[db])
    console = Console(args)
    console.result(f"wrote {len(suite.items)} items of {suite.name} (suite hash {suite.hash}) to {args.out}: "
                   f"{paths['data'].relative_to(paths['card'].parent)}, {paths['card'].name}")
    console.emit({"export": {"suite": suite.name, "suite_hash": suite.hash, "items": len(suite.items),
                             "format": args.format, "data": paths["data"], "card": paths["card"]}})
    return 0
