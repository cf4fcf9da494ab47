"""Is the random baseline faithful? Empirical reach of the tallest tower vs the exact symbolic value.

For a session the probability of having built the tallest possible tower by step t, under the
run's action sampler, comes from evals/experiments/reach_curves.py on its initial scene: exact (the column
chain of symbolic/reach_columns.py) where it applies, else a Monte Carlo estimate with its
standard error, named as such. The expected share is the mean over the sessions' scenes (or
over the first few of them). The observed count at every step is tested against it with an
exact binomial test at the mean probability (conservative: a sum of unequal Bernoullis varies
less than a binomial).
"""

from __future__ import annotations

import json
from typing import Any, Iterable

from pydantic import BaseModel, ConfigDict, Field

from llmscaffold.core.base.types import SceneState
from llmscaffold.evals.experiments.metrics import RunMetrics
from llmscaffold.evals.experiments.reach_curves import reach_curve
from llmscaffold.evals.stats import Agreement, binomial_agreement


class Faithfulness(BaseModel):
    """Empirical vs exact reach of the tallest tower, per step, for one random run."""

    model_config = ConfigDict(extra="forbid")

    run_id: str
    """Run id."""
    label: str
    """Run label."""
    mode: str
    """Execution mode of the run."""
    sessions: int
    """Sessions compared."""
    exact: list[float]
    """exact[t-1]: mean over sessions of P(tallest tower by step t)."""
    empirical: list[float]
    """empirical[t-1]: share of sessions that had built it by step t."""
    test_step: int
    """The step the binomial test is made at (the last)."""
    agreement: Agreement
    """The binomial test at test_step."""
    initial_states: int
    """Distinct initial scenes the exact value was computed on."""
    method: str = "exact"
    """'exact', or 'monte carlo' where the exact computation does not apply (see why)."""
    exact_se: list[float] = Field(default_factory=list)
    """Standard error of each exact[t-1] (0 where exact; a Monte Carlo estimate's otherwise)."""
    mc_sessions: int = 0
    """Monte Carlo sessions behind exact (0 when exact)."""
    why: str = ""
    """Why the exact computation did not apply (empty when exact)."""
    step_p: list[float] = Field(default_factory=list)
    """step_p[t-1]: the binomial p-value of the observed count by step t against exact[t-1]."""
    seconds: float = 0.0
    """Wall seconds the exact (or Monte Carlo) curve took (0 when cached)."""

    def method_label(self) -> str:
        """'exact' or 'Monte Carlo (N sessions)'."""
        return "exact" if self.method == "exact" else f"Monte Carlo ({self.mc_sessions} sessions)"

    @property
    def max_abs_diff(self) -> float:
        """Largest |empirical - exact| over steps."""
        return max((abs(a - b) for a, b in zip(self.empirical, self.exact)), default=0.0)


def sampler_for(config: Any):
    """The ActionSampler a run's random policy drew from (its positions and weights)."""
    from llmscaffold.core.candidates import ActionSampler

    return ActionSampler(positions=tuple(config.positions), weights=config.weights())


def exact_curve(state: SceneState, sampler: Any, steps: int, displacement: float | None = None) -> list[float]:
    """P(tallest possible tower standing at some step <= t), t = 1..steps, from one scene."""
    from llmscaffold.symbolic import reach_probability

    kwargs = {} if displacement is None else {"displacement": displacement}
    action_probs = sampler.probabilities(len(state.objects))
    probs = [float(p) for p in reach_probability(state, action_probs, steps, **kwargs)]
    # Accept a curve that starts with t = 0 (the scene itself) as well as one that starts at t = 1.
    if len(probs) == steps + 1:
        probs = probs[1:]
    if len(probs) != steps:
        raise ValueError(f"reach_probability returned {len(probs)} values for {steps} steps")
    return probs


def mean_exact_curve(
    states: Iterable[SceneState], sampler: Any, steps: int, displacement: float | None = None
) -> tuple[list[float], int, int]:
    """(mean exact curve over the given initial scenes, scenes, distinct scenes); cached by state id."""
    cache: dict[str, list[float]] = {}
    total = [0.0] * steps
    n = 0
    for s in states:
        curve = cache.get(s.state_id)
        if curve is None:
            curve = cache[s.state_id] = exact_curve(s, sampler, steps, displacement)
        total = [a + b for a, b in zip(total, curve)]
        n += 1
    return ([t / n for t in total] if n else [0.0] * steps), n, len(cache)


def initial_states(store: Any, run_id: str) -> Iterable[tuple[int, SceneState]]:
    """(session index, scene before step 0) per session, streamed from the store."""
    cur = store.execute(
        "SELECT session_index, record FROM steps WHERE run_id = ? AND step = 0 ORDER BY session_index", (run_id,)
    )
    for session_index, blob in cur:
        yield int(session_index), SceneState.model_validate(json.loads(blob)["state_before"])


def check_faithful(
    metrics: RunMetrics, states: Iterable[tuple[int, SceneState]], sampler: Any, mode: str = "",
    alpha: float = 0.01, steps: int | None = None, displacement: float | None = None, exact_states: int | None = None,
) -> Faithfulness:
    """Compare a random run's reach of the tallest tower with the exact value on its initial scenes.

    Only sessions with `steps` steps (default: all of the run's) and a recorded initial scene
    are compared. The exact computation costs seconds per scene (evals/experiments/reach_curves.py), so
    `exact_states` (None: all) limits it to the first sessions' scenes: randomly spawned scenes
    differ little in their reach probability, and the report says how many were used.
    """
    n_steps = steps or metrics.n_steps
    firsts = dict(zip(metrics.session_ids, metrics.first_reach()))
    full = {s for s, h in zip(metrics.session_ids, metrics.heights) if len(h) >= n_steps and None not in h[:n_steps]}
    used: list[int] = []
    exact_on: list[SceneState] = []
    for s, state in states:
        if s in full:
            used.append(s)
            if exact_states is None or len(exact_on) < exact_states:
                exact_on.append(state)
    if not used:
        raise ValueError(f"run {metrics.run_id} has no complete session of {n_steps} steps")
    curve = reach_curve(exact_on, sampler, n_steps, displacement)
    exact = curve.values
    reached = [sum(1 for s in used if firsts[s] is not None and firsts[s] <= t) for t in range(1, n_steps + 1)]
    empirical = [r / len(used) for r in reached]
    agree = binomial_agreement(reached[-1], len(used), exact[-1], alpha=alpha)
    step_p = [binomial_agreement(k, len(used), e, alpha=alpha).p_value for k, e in zip(reached, exact)]
    return Faithfulness(
        run_id=metrics.run_id, label=metrics.label, mode=mode, sessions=len(used), exact=exact,
        empirical=empirical, test_step=n_steps, agreement=agree, initial_states=curve.distinct,
        method=curve.method, exact_se=curve.se, mc_sessions=curve.sessions, why=curve.why, step_p=step_p,
        seconds=curve.seconds,
    )
