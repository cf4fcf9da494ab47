"""The `llmscaffold` entry point: one argparse tree, one module per command group.

Command modules import only argparse at load time; the heavy parts (pybullet, litellm,
llama_cpp, matplotlib) are imported inside their `run` functions, so `--help` is fast.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sqlite3
import sys

# name -> module under llmscaffold.core.cli (cmd_<name>, '-' as '_'); each has add_parser(subparsers)
# and run(args) -> int.
COMMANDS = ("run", "experiments", "describe", "bench", "report", "export", "demo", "learn", "replay", "reproduce", "view",
            "compare-exploration")


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser, with every command's subparser."""
    parser = argparse.ArgumentParser(
        prog="llmscaffold",
        description="LLM-scaffolded robot exploration and affordance benchmarks.",
    )
    parser.add_argument("--version", action=_Version, nargs=0,
                        help="print the version and those of the parts that decide results, then exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"llmscaffold.core.cli.cmd_{name.replace('-', '_')}")
        module.add_parser(sub)
    return parser


def versions() -> str:
    """'llmscaffold X' and the versions of pybullet, litellm, llama-cpp-python and the suites' generator."""
    from importlib.metadata import PackageNotFoundError, version

    def of(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "not installed"

    from llmscaffold.evals.suites.generated import GENERATOR_VERSION, VERSIONS

    parts = [f"{n} {of(n)}" for n in ("pybullet", "litellm", "llama-cpp-python")]
    bumped = "".join(f", {c} v{v}" for c, v in sorted(VERSIONS.items()))
    return f"llmscaffold {of('llmscaffold')} ({', '.join(parts)}; suite generators v{GENERATOR_VERSION}{bumped})"


class _Version(argparse.Action):
    """--version, computed only when asked (it reads installed package metadata)."""

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: ANN001 (argparse's protocol)
        print(versions())
        parser.exit(0)


def main(argv: list[str] | None = None) -> int:
    """Parse arguments, run the command, map user errors to one line and exit code 2."""
    os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    from llmscaffold.core.base.types import UserError

    code = 2
    new_store = _new_store(args)
    try:
        _check_common(args)
        code = int(args.func(args) or 0)
        return code
    except UserError as exc:
        _error(args.command, str(exc))
        return 2
    except RecursionError:
        # json and tomllib recurse per nesting level: input nested thousands deep ends here
        _error(args.command, "the input is nested too deeply to read (JSON or TOML nested thousands of "
                             "levels deep); give a flat file")
        return 2
    except sqlite3.DatabaseError as exc:
        # the store's own methods say this better; this catches a fault outside them (e.g. the
        # response cache writing the same file), never as a traceback, never "damaged" for a full disk
        from llmscaffold.core.store.errors import describe

        _error(args.command, describe(exc, getattr(args, "db", None) or "the store"))
        return 2
    except KeyboardInterrupt:
        print(f"llmscaffold {args.command}: interrupted; recorded steps are kept (use --resume)", file=sys.stderr)
        return 130
    except BrokenPipeError:
        code = 0
        return 0
    except OSError as exc:
        # a path the checks could not foresee (permissions, a file turned folder meanwhile): one line
        where = f"{exc.filename}: " if exc.filename else ""
        _error(args.command, f"{where}{exc.strerror or exc}; check the path and its folder, then try again")
        return 2
    finally:
        if code != 0 and new_store is not None:  # a refused command leaves no empty store behind
            from llmscaffold.core.store.presence import remove_if_unused

            remove_if_unused(new_store)


def _new_store(args: argparse.Namespace) -> str | None:
    """The command's --db path when no file is there yet (so the command would create it), else None."""
    if not hasattr(args, "db"):
        return None
    from llmscaffold.core.store.store import DEFAULT_DB

    path = args.db or DEFAULT_DB
    return None if os.path.lexists(path) else path


def _check_common(args: argparse.Namespace) -> None:
    """Checks of options several commands share, before a command runs."""
    from llmscaffold.core.cli.paths import check_paths

    check_paths(args)  # a path no file can have: one line, before anything is opened or made
    if getattr(args, "api_base", None) is not None:
        # an empty --api-base (an unset variable in a script) would send the key to the
        # provider's public address: refused here, for every command that takes it
        from llmscaffold.backends.scrub import check_api_base

        check_api_base(args.api_base)
    if getattr(args, "timeout", None) is not None:
        from llmscaffold.backends.litellm_backend import check_deadline
        from llmscaffold.core.base.types import UserError

        try:
            check_deadline(args.timeout, "any")
        except UserError:
            raise UserError(f"--timeout must be a number of seconds > 0, got {args.timeout:g}") from None


def _error(command: str, message: str) -> None:
    from llmscaffold.backends.scrub import scrub

    # one line, whatever the message holds, and never a credential of the environment
    line = " ".join(scrub(message).split())
    print(f"llmscaffold {command}: error: {line}", file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
