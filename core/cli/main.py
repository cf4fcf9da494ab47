"""The `llmscaffold` entry point: one argparse tree, one module per command group.

Command modules import only argparse at load time; the heavy parts (pybullet, litellm,
llama_cpp, matplotlib) are imported inside their `run` functions, so `--help` is fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

# name -> module under llmscaffold.core.cli; each has add_parser(subparsers) and run(args) -> int.
COMMANDS = ("run", "experiments", "describe", "bench", "report", "export", "demo")


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser, with every command's subparser."""
    parser = argparse.ArgumentParser(
        prog="llmscaffold",
        description="LLM-scaffolded robot exploration and affordance benchmarks.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"llmscaffold.core.cli.cmd_{name}")
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse arguments, run the command, map user errors to one line and exit code 2."""
    os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    from llmscaffold.core.types import UserError

    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"llmscaffold {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"llmscaffold {args.command}: interrupted; recorded steps are kept (use --resume)", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
