"""The random baseline's reach of the tallest tower per step: exact where it can be, else Monte Carlo with its SE.

Exact: symbolic.reach_columns, the random policy's Markov chain over column states (identical
cubes in columns: every 4- and 5-cube preset), stepped in arrays by symbolic.reach_vector, to
step 10 in seconds. Other scenes (a sphere, a
cube left resting off centre, a state budget exceeded) get a Monte Carlo estimate: sessions of
the real random draw (core.candidates.ActionSampler.sample, among the objects on the table, as
RandomPolicy draws) through the real symbolic EffectModel, from the same initial scenes in turn;
its standard error is reported beside it and the method is named wherever the value is shown.
Curves are cached per (scene, sampler, steps, displacement), so the scenes of a run, and runs
of one preset, share them.
"""

from __future__ import annotations

import math
import time
from typing import Any, Literal, Sequence

from pydantic import BaseModel, ConfigDict

from llmscaffold.core.base.types import DEFAULT_DISPLACEMENT, SceneState

MC_SESSIONS = 4000
"""Monte Carlo sessions when the exact computation does not apply (SE <= 0.008 on any share)."""
MAX_STATES = 60_000
"""Column states the exact computation expects at its next step, while none can be dropped yet (they grow
as in the last step), before it gives way to Monte Carlo; it holds at most three times as many at any
step. 5 cubes with top and next peak near 45,000 (after step 6, when the too-low begin to be dropped);
with front too they pass 9,000 by step 3, growing 8x a step."""
MAX_FALLBACKS = 100_000
"""Moves the exact computation may ask of the effect model (releases near a column, cubes off centre)
before it gives way to Monte Carlo: a count, not a time, so the same scene always gets the same method."""


class ReachCurve(BaseModel):
    """P(the tallest possible tower has stood by step t) under the random policy, t = 1..steps."""

    model_config = ConfigDict(extra="forbid")

    values: list[float]
    """values[t-1]: mean over the scenes of P(tallest tower by step t)."""
    se: list[float]
    """Standard error of each value (0 where exact)."""
    method: Literal["exact", "monte carlo"]
    """How the values were obtained."""
    scenes: int
    """Initial scenes averaged over."""
    distinct: int
    """Distinct initial scenes among them."""
    sessions: int = 0
    """Monte Carlo sessions simulated (0 when exact)."""
    seconds: float = 0.0
    """Wall seconds spent computing it (0 when every scene's curve was cached)."""
    why: str = ""
    """Why the exact computation did not apply (empty when exact)."""

    def label(self) -> str:
        """'exact' or 'Monte Carlo (4000 sessions)'."""
        return "exact" if self.method == "exact" else f"Monte Carlo ({self.sessions} sessions)"


_CACHE: dict[tuple, list[float]] = {}
_CACHE_MAX = 256


def _probs_key(sampler: Any) -> tuple:
    return tuple(sorted(sampler.position_probs().items()))


def exact_scene_curve(state: SceneState, sampler: Any, steps: int, displacement: float = DEFAULT_DISPLACEMENT,
                      max_states: int = MAX_STATES) -> list[float]:
    """The exact curve of one scene (cached); symbolic.reach_columns.NotColumnar where it does not apply."""
    from llmscaffold.symbolic.reach_columns import ColumnChain
    from llmscaffold.symbolic.reach_vector import chain_reach, vector_reach

    key = (state.state_id, _probs_key(sampler), steps, float(displacement))
    got = _CACHE.get(key)
    if got is None:
        chain = ColumnChain(state, sampler.position_probs(), displacement)
        if chain.n <= 5:  # the array steps' int64 keys hold 5 columns
            got = vector_reach(chain, steps, max_states, MAX_FALLBACKS)
        else:
            got = chain_reach(chain, steps, max_states)
        if len(_CACHE) >= _CACHE_MAX:
            del _CACHE[next(iter(_CACHE))]
        _CACHE[key] = got
    return list(got)


def monte_carlo_curve(states: Sequence[SceneState], sampler: Any, steps: int,
                      displacement: float = DEFAULT_DISPLACEMENT, sessions: int = MC_SESSIONS,
                      seed: int = 0) -> tuple[list[float], list[float]]:
    """(shares, standard errors) of simulated random sessions reaching the tallest tower by each step;
    session i starts from states[i % len(states)]."""
    import numpy as np

    from llmscaffold.core.candidates import on_table
    from llmscaffold.symbolic import EffectModel, tallest_possible, tower_height

    model = EffectModel(displacement)
    rng = np.random.default_rng(seed)
    firsts = [0] * (steps + 1)  # firsts[t]: sessions that first had it after step t (0: from the start)
    goals = {}
    for i in range(sessions):
        state = states[i % len(states)]
        goal = goals.get(state.state_id)
        if goal is None:
            goal = goals[state.state_id] = tallest_possible(state.objects)
        if tower_height(state) >= goal:
            firsts[0] += 1
            continue
        n = len(state.objects)
        for t in range(1, steps + 1):
            pred = model.predict(state, sampler.sample(rng, n, on_table(state)))
            state = pred.state_after
            if pred.tower_height >= goal:
                firsts[t] += 1
                break
    shares, ses, total = [], [], firsts[0]
    for t in range(1, steps + 1):
        total += firsts[t]
        p = total / sessions
        shares.append(p)
        ses.append(math.sqrt(p * (1 - p) / sessions))
    return shares, ses


def reach_curve(states: Sequence[SceneState], sampler: Any, steps: int, displacement: float | None = None,
                mc_sessions: int = MC_SESSIONS, seed: int = 0, max_states: int = MAX_STATES) -> ReachCurve:
    """The mean reach curve over initial scenes: exact if every scene allows it, else Monte Carlo."""
    from llmscaffold.symbolic.reach_columns import NotColumnar

    d = DEFAULT_DISPLACEMENT if displacement is None else float(displacement)
    states = list(states)
    if not states:
        raise ValueError("no initial scenes to compute the reach curve on")
    distinct = len({s.state_id for s in states})
    t0 = time.perf_counter()
    try:
        curves = [exact_scene_curve(s, sampler, steps, d, max_states) for s in states]
    except NotColumnar as exc:
        values, se = monte_carlo_curve(states, sampler, steps, d, mc_sessions, seed)
        return ReachCurve(values=values, se=se, method="monte carlo", scenes=len(states), distinct=distinct,
                          sessions=mc_sessions, seconds=time.perf_counter() - t0,
                          why=f"exact column computation does not apply: {exc}")
    values = [sum(c[t] for c in curves) / len(curves) for t in range(steps)]
    return ReachCurve(values=values, se=[0.0] * steps, method="exact", scenes=len(states), distinct=distinct,
                      seconds=time.perf_counter() - t0)


__all__ = ["MAX_FALLBACKS", "MAX_STATES", "MC_SESSIONS", "ReachCurve", "exact_scene_curve", "monte_carlo_curve", "reach_curve"]
