"""The flags every command shares (--db, --out, --json, --no-progress, --quiet, --seed), defined once,
what they do to a command's output, and the example lines that end each command's help."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

SHARED: dict[str, dict[str, Any]] = {
    "db": {"flags": ("--db",), "default": "llmscaffold.db", "metavar": "FILE",
           "help": "run store file (default: %(default)s)"},
    "out": {"flags": ("--out",), "metavar": "DIR",
            "help": "where the results go (what is written there, and any default: see the description above)"},
    "json": {"flags": ("--json",), "action": "store_true",
             "help": "print the result as one JSON document on stdout; human text goes to stderr"},
    "no_progress": {"flags": ("--no-progress",), "action": "store_true",
                    "help": "no progress bars (they are shown on a terminal's stderr only)"},
    "quiet": {"flags": ("-q", "--quiet"), "action": "store_true",
              "help": "print only errors and the result: no notes, no progress bars"},
    "seed": {"flags": ("--seed",), "type": int, "default": 0, "metavar": "S",
             "help": "seed of what the command draws at random (the description says what; default 0): "
                     "the same seed gives the same result on every machine"},
}
"""argparse destination -> its flag strings and add_argument keywords; the help is the same everywhere."""

OVERRIDABLE = ("default", "metavar", "required")
"""What a command may set for itself (its default, what its output is, whether it is required): never the help."""


def add_shared(parser: argparse.ArgumentParser, *names: str, **overrides: dict[str, Any]) -> None:
    """Add the shared flags named (destinations, e.g. "db", "no_progress"), each with its one help text.

    overrides: name -> {default, metavar, required}, e.g. out={"default": "report"}.
    """
    unknown = [n for n in [*names, *overrides] if n not in SHARED]
    if unknown:
        raise ValueError(f"not a shared flag: {unknown[0]!r} (known: {', '.join(SHARED)})")
    for name in names:
        spec = dict(SHARED[name])
        own = overrides.get(name, {})
        bad = [k for k in own if k not in OVERRIDABLE]
        if bad:
            raise ValueError(f"--{name}: a command may set only {', '.join(OVERRIDABLE)}, not {bad[0]!r}")
        spec.update(own)
        flags = spec.pop("flags")
        parser.add_argument(*flags, dest=name, **spec)


class ExamplesFormatter(argparse.HelpFormatter):
    """argparse's formatter, but the epilog of example lines keeps its lines (descriptions still wrap)."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith("examples:\n"):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def add_examples(parser: argparse.ArgumentParser, *lines: str) -> None:
    """End the command's help with these example command lines."""
    parser.epilog = "examples:\n" + "\n".join(f"  {line}" for line in lines)
    parser.formatter_class = ExamplesFormatter


def progress_on(args: argparse.Namespace) -> bool:
    """Whether the command may show progress bars (not with --no-progress or --quiet)."""
    return not (getattr(args, "no_progress", False) or getattr(args, "quiet", False))


class Console:
    """Where a command's text goes: human notes and its result, as --json and --quiet ask."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.json = bool(getattr(args, "json", False))
        self.quiet = bool(getattr(args, "quiet", False))

    def note(self, text: str) -> None:
        """Human text that is not the result: stdout (stderr under --json), nothing under --quiet."""
        if not self.quiet:
            print(text, file=sys.stderr if self.json else sys.stdout, flush=True)

    def warn(self, text: str) -> None:
        """A warning that is no error (stderr), nothing under --quiet."""
        if not self.quiet:
            print(text, file=sys.stderr, flush=True)

    def result(self, text: str) -> None:
        """The human form of the result: stdout; under --json it goes to stderr (nothing with --quiet too)."""
        if not self.json:
            sys.stdout.write(text if text.endswith("\n") else text + "\n")
        elif not self.quiet:
            sys.stderr.write(text if text.endswith("\n") else text + "\n")

    def human(self) -> Any:
        """A context in which print() goes where note() would send it (for code that prints itself)."""
        import contextlib
        import io

        if self.quiet:
            return contextlib.redirect_stdout(io.StringIO())
        return contextlib.redirect_stdout(sys.stderr) if self.json else contextlib.nullcontext()

    def emit(self, doc: Any) -> None:
        """With --json: the one JSON document on stdout (strict JSON: NaN as null)."""
        if self.json:
            json.dump(strict(doc), sys.stdout, indent=2, allow_nan=False)
            sys.stdout.write("\n")


def strict(value: Any) -> Any:
    """value with NaN and infinities as null, paths as text, so that it is strict JSON."""
    import math
    from pathlib import PurePath

    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict(v) for v in value]
    if isinstance(value, PurePath):
        return str(value)
    return value
