"""bench/symbolic_jitter.py: the jitter ceiling bounds the prediction's expected agreement, and the
session's disagreements are all classified."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))

import symbolic  # noqa: E402
import symbolic_jitter  # noqa: E402


def test_the_ceiling_bounds_the_expected_agreement_and_every_disagreement_has_a_class():
    # real kinematic physics: bench/symbolic.py's first lying-cylinder session, 3 draws per action
    r = symbolic_jitter.run("lying_cylinder", 12, 7, 3)
    assert r["total"] == 12
    assert 0.0 <= r["expected"] <= r["ceiling"] <= 1.0  # the best outcome's share is at least any one's
    assert r["ceiling"] >= 1 / 3
    assert 0.0 <= r["agree"] <= 1.0
    assert round(r["agree"] * 12) + sum(r["kinds"].values()) == 12


def test_the_draws_leave_the_session_alone_and_the_stable_actions_are_a_subset():
    # bench/symbolic.py's gated per-shape figure: the same sessions with and without re-runs
    cfg = (("planks", symbolic.SHAPE_CONFIGS["plank"]),)
    plain = symbolic.agreement("kinematic", 12, 7, cfg)
    drawn = symbolic.agreement("kinematic", 12, 7, cfg, draws=2)
    assert (drawn["agree"], drawn["total"], drawn["kinds"]) == (plain["agree"], plain["total"], plain["kinds"])
    assert plain["stable"] == 0 and 0 < drawn["stable"] <= 12
    assert drawn["stable_agree"] <= min(drawn["stable"], drawn["agree"])
    # a disagreement on a stable action is a model error; every disagreement has a class
    assert sum(drawn["jitter_kinds"].values()) == 12 - drawn["agree"]
    assert drawn["jitter_kinds"]["every draw the same, prediction differs (a model error)"] == (
        drawn["stable"] - drawn["stable_agree"])


def test_an_unknown_shape_is_one_line_and_exit_2():
    p = subprocess.run([sys.executable, "bench/symbolic_jitter.py", "--shapes", "pyramid"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    last = p.stderr.strip().splitlines()[-1]
    assert "pyramid" in last and "lying_cylinder" in last and "plank" in last


def test_no_draws_is_one_line_and_exit_2():
    p = subprocess.run([sys.executable, "bench/symbolic.py", "--draws", "0"], cwd=ROOT, capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 2 and "Traceback" not in p.stderr and "--draws" in p.stderr.strip().splitlines()[-1]
