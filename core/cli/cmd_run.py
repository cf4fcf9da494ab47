"""`llmscaffold run`: coming (its issue has not landed yet)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `run` command."""
    p = sub.add_parser("run", help="(coming)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Not built yet."""
    print("llmscaffold run: coming")
    return 0
