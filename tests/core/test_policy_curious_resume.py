"""Every curious policy in every mode: killed with SIGKILL mid-run, resumed, gives the uninterrupted run's records."""

import json
import subprocess
import sys

import pytest

pytest.importorskip("sklearn")

from llmscaffold.core.config import make_config  # noqa: E402
from llmscaffold.core.runtime.experiment import run_experiment  # noqa: E402
from llmscaffold.core.runtime.policies import CURIOUS_POLICIES  # noqa: E402
from llmscaffold.core.store import RunStore  # noqa: E402

MODES = ("symbolic", "kinematic", "arm")
# 3 sessions x 5 steps, killed at step 13 (session 2, step 2): after uncertainty's warm-up of 10
# and its first refit, so the killed process had a fitted learner that the resumed one must rebuild.
BASE = make_config(objects="4 cubes + 1 sphere", positions=("top", "next", "front"), policy="novelty",
                   sessions=3, steps=5, seed=5)
KILL_AT = 13

# One process imports everything once, then forks a child per run, all at once: a killed child
# kills itself hard (SIGKILL, as on a power cut or an OOM kill) while choosing step KILL_AT, a
# clean child runs the same config uninterrupted into its own store.
_KILLER = """
import json, os, signal, sys
import pybullet, sklearn.ensemble  # imported once, before the forks
from llmscaffold.core.config import ExperimentConfig
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.runtime.stepping import default_policy
from llmscaffold.core.store import RunStore

class Killer:
    def __init__(self, inner, at):
        self.inner, self.at, self.calls = inner, at, 0
    def __getattr__(self, name):  # learns_from_run and the rest: the inner policy's
        return getattr(self.inner, name)
    def choose(self, obs):
        self.calls += 1
        if self.calls == self.at:
            os.kill(os.getpid(), signal.SIGKILL)
        return self.inner.choose(obs)

pids = {}
for db, cfg_json in json.loads(sys.argv[1]).items():
    for kill in (True, False):
        cfg = ExperimentConfig.model_validate_json(cfg_json)
        pid = os.fork()
        if pid == 0:
            at = int(sys.argv[2]) if kill else 0
            run_experiment(cfg, RunStore(db if kill else "clean-" + db), progress=False,
                           policy_factory=lambda c, s: Killer(default_policy(c, s), at))
            os._exit(0)
        pids[pid] = (db, kill)
codes = {}
for pid, (db, kill) in pids.items():
    codes[("killed " if kill else "clean ") + db] = os.waitpid(pid, 0)[1]
print(json.dumps(codes))
"""


def _records(store, run_id):
    return [(r.session_index, r.step, r.state_before, r.decision.action, r.decision.candidates, r.status,
             r.state_after, r.relations_after, r.height_after) for r in store.steps(run_id)]


def test_kill_9_then_resume_repeats_the_uninterrupted_run_for_every_policy_and_mode():
    configs = {f"{p}-{m}.db": BASE.model_copy(update={"policy": p, "mode": m})
               for p in CURIOUS_POLICIES for m in MODES}
    r = subprocess.run([sys.executable, "-c", _KILLER, json.dumps({db: c.model_dump_json() for db, c in configs.items()}),
                        str(KILL_AT)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    codes = json.loads(r.stdout.strip().splitlines()[-1])
    # every killed child died of SIGKILL (wait status: signal 9), every clean one exited 0
    assert {k: v for k, v in codes.items() if k.startswith("killed")} == {f"killed {db}": 9 for db in configs}
    assert {k: v for k, v in codes.items() if k.startswith("clean")} == {f"clean {db}": 0 for db in configs}
    for db, cfg in configs.items():
        store = RunStore(db)
        (run,) = store.runs()
        assert run.status == "running"
        assert [(s.status, s.n_steps) for s in store.sessions(run.run_id)] == [("done", 5), ("done", 5),
                                                                              ("running", 2)], db
        assert run_experiment(cfg, store, resume=True, progress=False) == run.run_id
        clean = RunStore(f"clean-{db}")
        (ref,) = clean.runs()
        assert ref.status == "done"
        resumed, reference = _records(store, run.run_id), _records(clean, ref.run_id)
        assert len(resumed) == 15 and resumed == reference, db
        if cfg.policy == "uncertainty":  # the learner was in use on both sides of the kill
            assert "learner fit on 10" in store.last_step(run.run_id, 2).decision.raw_response
