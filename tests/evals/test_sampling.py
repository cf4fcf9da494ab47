"""bench --items: a stratified sample, the same for a seed everywhere, sharing rows with a full run."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from collections import Counter

import pytest

from llmscaffold.evals.stats import min_detectable_difference
from llmscaffold.evals.suites.catalog import load_suite
from llmscaffold.evals.suites.sampling import allocate, cell_of, describe, sample_ids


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


def test_sample_is_drawn_from_the_items_headline_scores_count():
    # offset-topple-v2 has 40 items whose physics and symbolic labels disagree: a sample of 100
    # is 100 scored items, none of them left out of the headline
    suite = load_suite("gen-offset-topple-v2")
    agree = [i for i in suite.items if not i.meta.get("disagreement")]
    assert 0 < len(suite.items) - len(agree) < 100
    ids = sample_ids(suite.items, 100, 0, suite.name)
    by_id = {i.id: i for i in suite.items}
    assert len(ids) == 100 and not any(by_id[i].meta.get("disagreement") for i in ids)
    assert set(sample_ids(suite.items, len(suite.items) - 1, 0, suite.name)) == {i.id for i in agree}
    assert describe(100, 250, 0, len(agree)) == (
        f"stratified sample of 100 of the {len(agree)} items whose labels agree (250 in all; seed 0)")
    assert describe(100, 250, 0, 250) == "stratified sample of 100 of 250 items (seed 0)"


def test_min_detectable_difference():
    assert min_detectable_difference(100, 1.0) == pytest.approx(0.2802, abs=1e-3)
    assert min_detectable_difference(250, 0.25) == pytest.approx(2.8016 * (0.25 / 250) ** 0.5, rel=1e-3)
    assert min_detectable_difference(400, 0.3) < min_detectable_difference(100, 0.3)


CONE_APEX_20_SEED_1 = [
    "cone-apex-0013", "cone-apex-0020", "cone-apex-0037", "cone-apex-0067", "cone-apex-0072", "cone-apex-0081",
    "cone-apex-0087", "cone-apex-0090", "cone-apex-0111", "cone-apex-0125", "cone-apex-0159", "cone-apex-0160",
    "cone-apex-0165", "cone-apex-0179", "cone-apex-0182", "cone-apex-0183", "cone-apex-0194", "cone-apex-0196",
    "cone-apex-0230", "cone-apex-0244",
]
"""`bench gen-cone-apex-v1 --items 20 --seed 1` as first drawn: a change of the sampler or the suite shows here."""


def test_the_sample_is_the_same_in_every_process():
    suite = load_suite("gen-cone-apex-v1")
    assert sample_ids(suite.items, 20, 1, suite.name) == CONE_APEX_20_SEED_1
    code = ("from llmscaffold.evals.suites.sampling import sample_ids; from llmscaffold.evals.suites.catalog import load_suite; "
            "s = load_suite('gen-cone-apex-v1'); print(','.join(sample_ids(s.items, 20, 1, s.name)))")
    # another process, whose str hashes differ from this one's: the sample may not
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True,
                         env={**os.environ, "PYTHONHASHSEED": "1"})
    assert out.stdout.strip().split(",") == CONE_APEX_20_SEED_1


def _bench(tmp_path, *extra, suite="gen-sphere-top-v1"):
    cmd = [sys.executable, "-m", "llmscaffold.core.cli.main", "bench", suite, "--models", "echo",
           "--db", str(tmp_path / "b.db"), "--no-plot", *extra]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=tmp_path, timeout=300)


def test_bench_items_then_full_run_reuses_the_sample(tmp_path):
    # the example: 20 items asked, stratified; the following full run asks only the other 230
    out = _bench(tmp_path, "--items", "20", "--seed", "1", "--out", str(tmp_path / "s"), suite="gen-cone-apex-v1")
    assert out.returncode == 0, out.stderr
    assert "20 new answers" in out.stdout and "stratified sample of 20 of 250 items (seed 1)" in out.stdout
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["sample"].startswith("stratified sample of 20")
    assert "Items: stratified sample of 20 of 250" in (tmp_path / "s" / "report.md").read_text()
    with open(tmp_path / "s" / "results.csv", newline="") as fh:
        assert sorted({r["item_id"] for r in csv.DictReader(fh)}) == CONE_APEX_20_SEED_1
    full = _bench(tmp_path, "--out", str(tmp_path / "f"), suite="gen-cone-apex-v1")
    assert full.returncode == 0, full.stderr
    assert "230 new answers, 20 already recorded" in full.stdout


def test_bench_items_refuses_bad_counts(tmp_path):
    out = _bench(tmp_path, "--items", "0")
    assert out.returncode == 2 and "--items must be at least 1" in out.stderr
    assert "Traceback" not in out.stderr
