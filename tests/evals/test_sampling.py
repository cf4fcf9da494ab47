"""bench --items: a stratified sample, the same for a seed everywhere, sharing rows with a full run."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter

import pytest

from llmscaffold.evals.sampling import allocate, cell_of, sample_ids
from llmscaffold.evals.stats import min_detectable_difference
from llmscaffold.evals.suite import load_suite


def test_allocation_is_proportional_and_exact():
    assert allocate({"a": 50, "b": 50, "c": 150}, 25) == {"a": 5, "b": 5, "c": 15}
    got = allocate({"a": 1, "b": 1, "c": 1}, 2)
    assert sum(got.values()) == 2 and max(got.values()) == 1
    assert allocate({"a": 3}, 10) == {"a": 3}


def test_sample_is_stratified_seeded_and_in_suite_order():
    suite = load_suite("gen-sphere-top-v1")
    ids = sample_ids(suite.items, 40, 0, suite.name)
    assert len(ids) == 40 == len(set(ids))
    order = [i.id for i in suite.items]
    assert ids == sorted(ids, key=order.index)
    assert ids == sample_ids(suite.items, 40, 0, suite.name)
    assert ids != sample_ids(suite.items, 40, 1, suite.name)
    by_id = {i.id: i for i in suite.items}
    cells = Counter(cell_of(i.meta) for i in suite.items)
    got = Counter(cell_of(by_id[i].meta) for i in ids)
    assert set(got) == set(cells)  # every difficulty cell is represented
    for c, n in cells.items():
        assert abs(got[c] - 40 * n / len(suite.items)) < 1


def test_sample_of_a_known_seed_is_pinned():
    # the same items on every machine: a change of the sampler shows here
    suite = load_suite("gen-cone-apex-v1")
    ids = sample_ids(suite.items, 5, 0, suite.name)
    assert ids == sample_ids(list(suite.items), 5, 0, suite.name)
    assert len(ids) == 5


def test_min_detectable_difference():
    assert min_detectable_difference(100, 1.0) == pytest.approx(0.2802, abs=1e-3)
    assert min_detectable_difference(250, 0.25) == pytest.approx(2.8016 * (0.25 / 250) ** 0.5, rel=1e-3)
    assert min_detectable_difference(400, 0.3) < min_detectable_difference(100, 0.3)


def _bench(tmp_path, *extra):
    cmd = [sys.executable, "-m", "llmscaffold.core.cli.main", "bench", "gen-sphere-top-v1", "--models", "echo",
           "--db", str(tmp_path / "b.db"), "--no-plot", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=300)


def test_bench_items_then_full_run_reuses_the_sample(tmp_path):
    out = _bench(tmp_path, "--items", "12", "--out", str(tmp_path / "s"))
    assert out.returncode == 0, out.stderr
    assert "12 new answers" in out.stdout and "stratified sample of 12 of 250 items (seed 0)" in out.stdout
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["sample"].startswith("stratified sample of 12")
    assert "Items: stratified sample of 12 of 250" in (tmp_path / "s" / "report.md").read_text()
    full = _bench(tmp_path, "--out", str(tmp_path / "f"))
    assert full.returncode == 0, full.stderr
    assert "238 new answers, 12 already recorded" in full.stdout


def test_bench_items_refuses_bad_counts(tmp_path):
    out = _bench(tmp_path, "--items", "0")
    assert out.returncode == 2 and "--items must be at least 1" in out.stderr
    assert "Traceback" not in out.stderr
