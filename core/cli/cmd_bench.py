"""`llmscaffold bench`: coming (its issue has not landed yet)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `bench` command."""
    p = sub.add_parser("bench", help="(coming)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Not built yet."""
    print("llmscaffold bench: coming")
    return 0
