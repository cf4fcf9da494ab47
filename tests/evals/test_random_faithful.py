"""The random baseline is faithful: its reach of the tallest tower matches the exact symbolic value.

Runs the real session runner (random policy, symbolic mode) from one fixed initial scene, so the
exact probability from `symbolic.reach_probability` applies to every session.
"""

from __future__ import annotations

from llmscaffold.core.candidates import ActionSampler
from llmscaffold.core.config import make_config
from llmscaffold.core.presets import PRESETS
from llmscaffold.core.runtime.experiment import run_experiment
from llmscaffold.core.store import RunStore
from llmscaffold.evals.experiments.faithful import check_faithful, exact_curve, initial_states, sampler_for
from llmscaffold.evals.experiments.metrics import compute_metrics
from llmscaffold.evals.stats import binomial_agreement

STEPS, SESSIONS = 10, 300


class FixedStart:
    """A symbolic-mode world that starts every session from the same scene (the runner reuses it)."""

    def __init__(self, config, state, start):
        self.config, self.start = config.world_config(), start
        self.world = self._build(state or start)

    def _build(self, state):
        from llmscaffold.physics import World

        return World.from_state(state, self.config)

    def reset(self, seed):
        self.world.close()
        self.world = self._build(self.start)
        return self.world.state()

    def execute(self, action, mode="symbolic"):
        return self.world.execute(action, mode=mode)

    def close(self):
        self.world.close()


def test_random_exploration_matches_exact_reach_probability(tmp_path):
    from llmscaffold.physics import World

    cfg = make_config(PRESETS["exp1"].config, policy="random", mode="symbolic", steps=STEPS, sessions=SESSIONS, seed=11)
    with World(cfg.world_config()) as w:
        start = w.reset(5)
    with RunStore(tmp_path / "f.db") as store:
        run_id = run_experiment(cfg, store, progress=False,
                                world_factory=lambda c, s: FixedStart(c, s, start))
        m = compute_metrics(store.steps(run_id), run_id=run_id, label="exp1 random", tallest_possible=4)
        res = check_faithful(m, initial_states(store, run_id), sampler_for(cfg), mode="symbolic",
                             alpha=0.01, displacement=cfg.displacement)
    assert res.sessions == SESSIONS and res.initial_states == 1
    assert len(res.exact) == STEPS and res.exact[0] == 0.0 and res.exact[-1] > 0.03
    assert res.agreement.agrees, res.agreement
    # every step's share agrees too (a 99.9% band per step)
    for t in range(STEPS):
        k = round(res.empirical[t] * SESSIONS)
        assert binomial_agreement(k, SESSIONS, res.exact[t], alpha=0.001).agrees, (t, res.empirical, res.exact)

    # The check has power: the exact value under a sampler that draws top less often is rejected.
    wrong = exact_curve(start, ActionSampler(("top", "next"), {"top": 1.0, "next": 1.0}), STEPS, cfg.displacement)
    k = round(res.empirical[-1] * SESSIONS)
    assert wrong[-1] < res.exact[-1] / 1.5
    assert not binomial_agreement(k, SESSIONS, wrong[-1], alpha=0.01).agrees
