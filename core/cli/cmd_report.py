"""`llmscaffold report`: coming (its issue has not landed yet)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `report` command."""
    p = sub.add_parser("report", help="(coming)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Not built yet."""
    print("llmscaffold report: coming")
    return 0
