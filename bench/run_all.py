"""Run every benchmark script in bench/ and print one table of their figures (scripts/bench.sh).

Run: python bench/run_all.py [--quick] [--only decision,runtime] [--floor NAME=VALUE ...] [--out DIR]

Each script runs in its own process with --json; its output streams through (and into
DIR/<script>.log with --out). The table lists script, figure, floor, measured (median
[min – max] over seeds or repeats) and pass or fail. Exit 0 when every gated figure passes,
1 when one fails or a script fails to report, 2 on bad arguments. A script whose optional
extra is not installed (ray, llama-cpp-python) is listed as skipped.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gate import _table, parse_floors

HERE = Path(__file__).resolve().parent
# (bench/ray_cluster.py, not ray.py: a script named ray.py would shadow the ray package)
SCRIPTS = ("decision", "runtime", "frozen", "symbolic", "symbolic_jitter", "physics", "render", "viewer", "observation", "backends",
           "gym", "embedded", "learning", "experiments", "ray_cluster", "suites", "exploration")
"""Roughly in order of cost: the cheap ones first."""
NEEDS = {"ray_cluster": ("ray", "pip install 'llmscaffold[ray]'"), "embedded": ("llama_cpp", "pip install 'llmscaffold[local]'"),
         "gym": ("gymnasium", "pip install 'llmscaffold[gym]'"),
         "exploration": ("llama_cpp", "pip install 'llmscaffold[local]'")}
"""Scripts that need an optional extra: without it they are listed as skipped, not run."""


def run_one(script: str, out: Path, quick: bool, floors: list[str]) -> tuple[int, dict | None]:
    """(exit code, JSON result or None) of one script, its output streamed and logged."""
    result = out / f"{script}.json"
    cmd = [sys.executable, str(HERE / f"{script}.py"), "--json", str(result)]
    cmd += ["--quick"] if quick else []
    for f in floors:
        cmd += ["--floor", f]
    print(f"\n=== {' '.join(['bench/' + script + '.py', *cmd[2:]])}", flush=True)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    with open(out / f"{script}.log", "w", encoding="utf-8") as log, \
            subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env) as proc:
        for line in proc.stdout:  # type: ignore[union-attr]
            sys.stdout.write(line)
            log.write(line)
        code = proc.wait()
    data = json.loads(result.read_text(encoding="utf-8")) if result.is_file() else None
    return code, data


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="every script's quick mode (a smoke run, not the figures)")
    ap.add_argument("--only", help=f"comma-separated scripts (default all: {','.join(SCRIPTS)})")
    ap.add_argument("--floor", action="append", default=[], metavar="NAME=VALUE",
                    help="override a floor, e.g. runtime.runner_steps_per_s=1e9 to see the gate fail (repeatable)")
    ap.add_argument("--out", type=Path, help="keep each script's log and JSON in this folder")
    ap.add_argument("--markdown", action="store_true", help="also print the table as Markdown (for the README)")
    args = ap.parse_args(argv)
    names = [s.strip() for s in (args.only or ",".join(SCRIPTS)).split(",") if s.strip()]
    unknown = [s for s in names if s not in SCRIPTS]
    floors = parse_floors(args.floor)
    unknown += [f"--floor {n}" for n in floors if n.split(".", 1)[0] not in SCRIPTS]
    if unknown:
        ap.error(f"unknown: {', '.join(unknown)}; scripts are {', '.join(SCRIPTS)}")
    tmp = tempfile.TemporaryDirectory() if args.out is None else None
    out = args.out or Path(tmp.name)  # type: ignore[union-attr]
    out.mkdir(parents=True, exist_ok=True)
    started, load0 = time.time(), os.getloadavg()
    rows, codes, loads, baselines = [], [], [], []
    for script in names:
        module, install = NEEDS.get(script, (None, ""))
        if module and importlib.util.find_spec(module) is None:
            print(f"\n=== bench/{script}.py skipped: it needs {module} ({install})", flush=True)
            rows.append([script, f"(skipped: needs {module})", "-", "-", "skip"])
            continue
        code, data = run_one(script, out, args.quick, [f"{k}={v}" for k, v in floors.items()])
        codes.append(code)
        if data is None:
            rows.append([script, f"(no result: exit {code})", "-", "-", "FAIL"])
            continue
        loads.append(f"{script} {data['load_average_start'][0]:.2f}->{data['load_average_end'][0]:.2f}")
        for f in data["figures"]:
            if f["baseline_text"]:
                baselines.append(f"  {f['name']}: {f['baseline_text']}")
            rows.append([script, f["name"].split(".", 1)[1], f["floor_text"], f["measured_text"],
                         {True: "PASS", False: "FAIL", None: "info"}[f["passed"]]])
        if code not in (0, 1):
            rows.append([script, f"(exit {code})", "-", "-", "FAIL"])
    load1 = os.getloadavg()
    print("\n" + _table(rows, ["script", "figure", "floor", "measured: median [min – max] (n)", "result"]))
    print("\n".join(baselines))
    if args.markdown:
        print("\n| script | figure | floor | measured: median [min – max] (n) | result |\n|---|---|---|---|---|")
        print("\n".join("| " + " | ".join(c.replace("|", "\\|") for c in r) + " |" for r in rows))
    print(f"{'quick mode (smoke run, not the figures); ' if args.quick else ''}{os.cpu_count()} cores; load average "
          f"(1 min) {load0[0]:.2f} at the start, {load1[0]:.2f} at the end; per script {', '.join(loads)}; "
          f"{time.time() - started:.0f} s")
    if tmp is not None:
        tmp.cleanup()
    failed = sum(r[-1] == "FAIL" for r in rows)
    print("bench: " + (f"FAIL ({failed} of {len(rows)} rows)" if failed else f"PASS ({len(rows)} rows)"))
    return 2 if 2 in codes else (1 if failed or any(codes) else 0)


if __name__ == "__main__":
    sys.exit(main())
