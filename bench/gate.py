"""Gates for the benchmark scripts: each figure's floor, its median and range, pass or fail.

A script makes a Gate from its parsed arguments (Gate.add_arguments adds --quick, --json and
--floor), reports each figure with Gate.figure (all measured values: one per seed, repeat or
item, never only the best), and ends with `return gate.finish()`: that prints the table,
writes the JSON result (--json PATH) and returns 1 when a gated figure misses its floor.

Figures are named `<script>.<figure>`. A floor is raised (or lowered) from the command line
with `--floor NAME=VALUE` or `$LLMSCAFFOLD_BENCH_FLOORS="NAME=VALUE,..."`, to check that the
gate fails; names of other scripts are ignored, so scripts/bench.sh passes them to all.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Iterable

ENV_FLOORS = "LLMSCAFFOLD_BENCH_FLOORS"


@dataclass
class Baseline:
    """What a figure is compared with: measured here (values) or only reported (a cited range)."""

    label: str
    """What the baseline is, with its source for a reported one."""
    kind: str
    """'measured' (run by this script) or 'reported' (a cited figure, not run here)."""
    low: float
    """The median when measured; the low end of the cited range when reported."""
    high: float
    """The same as low when measured; the high end of the cited range when reported."""
    values: list[float] = field(default_factory=list)
    """The measured values (empty when reported)."""


def measured(label: str, values: Iterable[float]) -> Baseline:
    """A baseline this script measured (its median is compared)."""
    vals = [float(v) for v in values]
    med = statistics.median(vals)
    return Baseline(label=label, kind="measured", low=med, high=med, values=vals)


def reported(label: str, low: float, high: float | None = None) -> Baseline:
    """A baseline that is only a cited figure (say where it is cited in the label)."""
    return Baseline(label=label, kind="reported", low=float(low), high=float(low if high is None else high))


@dataclass
class Figure:
    """One benchmark figure: its values, its floor and whether the median meets it."""

    name: str
    """<script>.<figure>, the name --floor takes."""
    label: str
    """What is measured, in words."""
    values: list[float]
    """Every measured value (one per seed, repeat or item)."""
    over: str
    """What the values are taken over ('5 seeds', '60 actions', ...)."""
    floor: float | None
    """The floor the median must meet; None for a figure shown without a gate."""
    op: str
    """'>=' (higher is better) or '<=' (lower is better)."""
    unit: str = ""
    """Unit printed after numbers ('' for ratios and shares)."""
    fmt: str = ",.3g"
    """Python format spec of the numbers ('.1%' prints shares as percentages)."""
    baseline: Baseline | None = None
    """What the figure is compared with, if anything."""

    @property
    def median(self) -> float:
        return statistics.median(self.values)

    @property
    def passed(self) -> bool | None:
        if self.floor is None:
            return None
        return self.median >= self.floor if self.op == ">=" else self.median <= self.floor

    def num(self, v: float, unit: bool = True) -> str:
        text = format(v, self.fmt)
        return f"{text} {self.unit}" if unit and self.unit and not self.fmt.endswith("%") else text

    def measured_text(self) -> str:
        """'median [min – max] unit (n over)'."""
        lo, hi = min(self.values), max(self.values)
        spread = "" if len(self.values) == 1 else f" [{self.num(lo, False)} – {self.num(hi, False)}]"
        unit = f" {self.unit}" if self.unit and not self.fmt.endswith("%") else ""
        over = self.over[:-1] if len(self.values) == 1 and self.over.endswith("s") else self.over
        return f"{self.num(self.median, False)}{spread}{unit} ({len(self.values)} {over})"

    def floor_text(self) -> str:
        return "-" if self.floor is None else f"{self.op} {self.num(self.floor)}"

    def result_text(self) -> str:
        return {True: "PASS", False: "FAIL", None: "info"}[self.passed]

    def baseline_text(self) -> str:
        b = self.baseline
        if b is None:
            return ""
        vals = (b.low, b.high) if b.kind == "reported" else (b.low,)
        # a ratio > 1 always means better than the baseline
        ratios = [self.median / v if self.op == ">=" else v / self.median for v in vals if v and self.median]
        shown = " – ".join(self.num(v) for v in dict.fromkeys(vals))
        ratio = " – ".join(f"{r:.2f}x" for r in ratios) or "n/a (a zero)"
        return f"baseline ({b.kind}): {b.label}: {shown}; ratio {ratio} (> 1: better)"


def parse_floors(items: Iterable[str]) -> dict[str, float]:
    """NAME=VALUE strings (commas also separate) into {name: value}; SystemExit(2) on a bad one."""
    out: dict[str, float] = {}
    for item in items:
        for part in item.split(","):
            if not part.strip():
                continue
            name, sep, value = part.partition("=")
            try:
                if not sep or "." not in name:
                    raise ValueError
                out[name.strip()] = float(value)
            except ValueError:
                print(f"--floor: cannot read {part!r}; write SCRIPT.FIGURE=NUMBER, e.g. "
                      "decision.parse_accuracy_smollm2=1.01", file=sys.stderr)
                raise SystemExit(2) from None
    return out


def _table(rows: list[list[str]], head: list[str]) -> str:
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip()  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in widths]), *map(line, rows)])


TABLE_HEAD = ["figure", "floor", "measured: median [min – max] (n)", "result"]


class Gate:
    """Collects one script's figures; finish() prints them, writes JSON and gives the exit code."""

    def __init__(self, script: str, args: argparse.Namespace) -> None:
        self.script = script
        self.quick = bool(getattr(args, "quick", False))
        self.json_path = getattr(args, "json", None)
        self.floors = parse_floors([os.environ.get(ENV_FLOORS, ""), *(getattr(args, "floor", None) or [])])
        self.figures: list[Figure] = []
        self.started = time.time()
        self.load_start = os.getloadavg()
        print(f"bench/{script}.py{' --quick' if self.quick else ''} on {os.cpu_count()} cores, "
              f"load average {self.load_start[0]:.2f} / {self.load_start[1]:.2f} / {self.load_start[2]:.2f} "
              "(1 / 5 / 15 min)", flush=True)

    @staticmethod
    def add_arguments(ap: argparse.ArgumentParser, quick_help: str = "a smaller, faster run") -> None:
        """--quick, --json PATH and --floor NAME=VALUE (repeatable)."""
        ap.add_argument("--quick", action="store_true", help=quick_help)
        ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON to PATH")
        ap.add_argument("--floor", action="append", metavar="NAME=VALUE",
                        help="override a figure's floor, e.g. to check that the gate fails (repeatable)")

    def figure(self, name: str, label: str, values: Iterable[float], over: str, floor: float | None = None,
               op: str = ">=", unit: str = "", fmt: str = ",.3g", baseline: Baseline | None = None) -> Figure:
        """Record a figure (all its values) and print its line at once."""
        full = f"{self.script}.{name}"
        vals = [float(v) for v in values]
        if not vals:
            raise ValueError(f"figure {full} has no values")
        if floor is not None and full in self.floors:
            floor = self.floors[full]
        fig = Figure(name=full, label=label, values=vals, over=over, floor=floor, op=op, unit=unit, fmt=fmt,
                     baseline=baseline)
        self.figures.append(fig)
        print(f"{full}: {label}: {fig.measured_text()}  floor {fig.floor_text()}  {fig.result_text()}", flush=True)
        if baseline is not None:
            print(f"    {fig.baseline_text()}", flush=True)
        return fig

    def note(self, text: str) -> None:
        """An extra line of context (not a figure)."""
        print(f"    {text}", flush=True)

    def finish(self) -> int:
        """Print the table, write the JSON result; 0 if every gated figure passes, 1 if not, 2 on a bad --floor."""
        load_end = os.getloadavg()
        own = {n for n in self.floors if n.split(".", 1)[0] == self.script}
        unknown = sorted(own - {f.name for f in self.figures if f.floor is not None})
        failed = [f.name for f in self.figures if f.passed is False]
        code = 2 if unknown else (1 if failed else 0)
        print()
        print(_table([[f.name, f.floor_text(), f.measured_text(), f.result_text()] for f in self.figures], TABLE_HEAD))
        for f in self.figures:
            if f.baseline is not None:
                print(f"  {f.name}: {f.baseline_text()}")
        print(f"load average at the end {load_end[0]:.2f} / {load_end[1]:.2f} / {load_end[2]:.2f}; "
              f"{time.time() - self.started:.0f} s")
        if unknown:
            print(f"--floor names no gated figure of {self.script}: {', '.join(unknown)}; its figures: "
                  f"{', '.join(f.name for f in self.figures if f.floor is not None)}", file=sys.stderr)
        print(f"{self.script}: {'FAIL: ' + ', '.join(failed) if failed else ('BAD --floor' if unknown else 'PASS')}")
        if self.json_path:
            result = {
                "script": self.script, "quick": self.quick, "exit": code, "failed": failed, "unknown_floors": unknown,
                "seconds": time.time() - self.started, "cpu_count": os.cpu_count(),
                "load_average_start": list(self.load_start), "load_average_end": list(load_end),
                "python": platform.python_version(), "machine": platform.machine(),
                "figures": [dict(asdict(f), median=f.median, min=min(f.values), max=max(f.values), passed=f.passed,
                                 floor_text=f.floor_text(), measured_text=f.measured_text(),
                                 baseline_text=f.baseline_text()) for f in self.figures],
            }
            Path(self.json_path).write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
        return code
