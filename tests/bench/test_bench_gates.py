"""The benchmark gates: a floor raised past the measured value fails; scripts/bench.sh prints one table."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))

from gate import Figure, measured, parse_floors, reported  # noqa: E402

ROW = re.compile(r"^(?P<script>\S+)\s+(?P<figure>\S+)\s+(?P<floor>-|[<>]= \S+(?: \S+)?)\s+"
                 r"(?P<measured>\S+(?: \[\S+ – \S+\])?(?: \S+)? \(\d+ [^)]+\))\s+(?P<result>PASS|FAIL|info)$")


def _run(*args: str) -> subprocess.CompletedProcess:
    # scripts/bench.sh runs $PYTHON: the interpreter of this test, where the package is installed
    env = dict(os.environ, PYTHON=sys.executable)
    return subprocess.run(list(args), cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)


def test_the_median_meets_the_floor_in_the_figures_direction():
    up = Figure(name="x.rate", label="rate", values=[3.0, 1.0, 2.0], over="seeds", floor=2.0, op=">=", fmt=".1f")
    down = Figure(name="x.secs", label="s", values=[3.0, 1.0, 2.0], over="seeds", floor=1.5, op="<=", fmt=".1f",
                  unit="s")
    assert up.passed is True and down.passed is False
    assert down.measured_text() == "2.0 [1.0 – 3.0] s (3 seeds)"
    assert Figure(name="x.i", label="i", values=[1.0], over="seeds", floor=None, op=">=").passed is None


def test_a_reported_baseline_is_labelled_reported_and_a_measured_one_measured():
    fig = Figure(name="x.s", label="s", values=[0.1], over="actions", floor=0.15, op="<=", fmt=".2f", unit="s",
                 baseline=reported("the authors' arm (REFERENCE.md)", 1.0, 1.7))
    assert "baseline (reported)" in fig.baseline_text() and "10.00x – 17.00x" in fig.baseline_text()
    fig.baseline = measured("bare loop", [0.2, 0.3, 0.4])
    assert "baseline (measured)" in fig.baseline_text() and "3.00x" in fig.baseline_text()


def test_floors_are_read_from_name_value_pairs():
    assert parse_floors(["a.b=1.5,c.d=2", "e.f=1e9"]) == {"a.b": 1.5, "c.d": 2.0, "e.f": 1e9}


# every floor of bench/decision.py set so it passes whatever the parser and the load: the run
# below then fails only by the one floor the test raises
RELAXED = ["decision.parse_accuracy_smollm2=0", "decision.parse_misreads_smollm2=1",
           "decision.parse_accuracy_paper=0", "decision.parse_throughput=0", "decision.policy_overhead_ms=1e9"]


def _decision(tmp_path: Path, *floors: str) -> tuple[subprocess.CompletedProcess, dict]:
    out = tmp_path / "decision.json"
    args = [a for f in floors for a in ("--floor", f)]
    p = _run(sys.executable, "bench/decision.py", "--quick", "--json", str(out), *args)
    return p, json.loads(out.read_text())


def test_a_script_exits_non_zero_when_a_floor_is_raised_past_the_measured_value(tmp_path):
    p, data = _decision(tmp_path, *RELAXED)
    assert p.returncode == 0 and data["failed"] == [], p.stdout + p.stderr
    # an accuracy above 1 is past any measured value
    p, data = _decision(tmp_path, *RELAXED, "decision.parse_accuracy_paper=1.01")
    assert p.returncode == 1, p.stdout + p.stderr
    assert data["failed"] == ["decision.parse_accuracy_paper"]
    fig = next(f for f in data["figures"] if f["name"] == "decision.parse_accuracy_paper")
    assert fig["floor"] == 1.01 and fig["passed"] is False and fig["median"] <= 1.0
    assert fig["baseline"]["kind"] == "measured"
    assert "decision: FAIL: decision.parse_accuracy_paper" in p.stdout


def test_a_floor_from_the_environment_counts_too(tmp_path, monkeypatch):
    monkeypatch.setenv("LLMSCAFFOLD_BENCH_FLOORS", "decision.policy_overhead_ms=0")
    p, data = _decision(tmp_path, *RELAXED[:4])
    assert p.returncode == 1 and data["failed"] == ["decision.policy_overhead_ms"], p.stdout + p.stderr


def test_bench_sh_prints_one_table_and_its_exit_code_follows_the_rows():
    p = _run("bash", "scripts/bench.sh", "--quick", "--only", "decision")
    assert p.returncode in (0, 1), p.stdout + p.stderr
    lines = p.stdout.splitlines()
    head = max(i for i, line in enumerate(lines) if line.startswith("script") and "measured: median [min – max]" in line)
    assert re.fullmatch(r"script\s+figure\s+floor\s+measured: median \[min – max\] \(n\)\s+result", lines[head])
    rows = []
    for line in lines[head + 2:]:
        if not line.startswith("decision"):
            break
        rows.append(ROW.match(line))
    assert rows and all(rows), lines[head:head + 8]
    assert {m["figure"] for m in rows} >= {"parse_accuracy_smollm2", "parse_accuracy_paper", "parse_throughput",
                                          "policy_overhead_ms"}
    failed = [m["figure"] for m in rows if m["result"] == "FAIL"]
    assert all(m["result"] in ("PASS", "FAIL") for m in rows if m["floor"] != "-")
    assert "load average" in p.stdout
    assert (p.returncode, lines[-1].split()[1]) == ((1, "FAIL") if failed else (0, "PASS"))


def test_bench_sh_refuses_a_floor_for_no_script_before_running_anything():
    p = _run("bash", "scripts/bench.sh", "--floor", "nosuch.figure=1")
    assert p.returncode == 2 and "nosuch" in p.stderr
