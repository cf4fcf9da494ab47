"""Curious policies (intrinsic motivation): novelty, uncertainty and progress, choosing among the llm's candidates.

Each sees the candidates the llm policy would be shown (same sampler, same seed, same draws) and
what the robot has seen so far in its run (Observation.seen: every earlier transition, the earlier
sessions' first), never the symbolic model's answers about what an action would do. A choice is a
function of the observation alone, so a resumed run repeats an uninterrupted one; they learn from
the whole run (`learns_from_run`), so a run's sessions go in order in one process.
"""

from __future__ import annotations

import time
from collections import Counter, defaultdict
from typing import Any, Sequence

import numpy as np

from llmscaffold.core.base.records import Decision, Observation, Seen
from llmscaffold.core.base.types import Action, UserError
from llmscaffold.core.candidates import CANDIDATE_OPTIONS

def _triples(rels: Sequence[Any]) -> tuple[tuple[str, int, int], ...]:
    return tuple(sorted((r.kind, r.subject, r.object) for r in rels))


def transition_of(s: Seen) -> Any:
    """The learner's Transition for one seen step."""
    from llmscaffold.symbolic.learned.features import Transition

    return Transition(state=s.state_before, relations=_triples(s.relations_before), action=s.action,
                      status=s.status.value, fell=s.fell, height_after=s.height_after,
                      relations_after=frozenset(_triples(s.relations_after)), state_id=s.state_before.state_id)


def _now_relations(obs: Observation) -> tuple[tuple[str, int, int], ...]:
    """The current scene's relations, as perceived (the last step's record, else read off the poses)."""
    if obs.seen and obs.seen[-1].state_after == obs.state:
        return _triples(obs.seen[-1].relations_after)
    from llmscaffold.symbolic import relations

    return _triples(relations(obs.state))


def _pick(rng: np.random.Generator, values: Sequence[float], best: str) -> int:
    """Index of the max (best='max') or min value, ties broken by rng."""
    target = max(values) if best == "max" else min(values)
    ties = [i for i, v in enumerate(values) if v == target]
    return ties[int(rng.integers(len(ties)))] if len(ties) > 1 else ties[0]


class CuriousChooser:
    """Base: draws the llm's candidates as CandidateChooser does, then `pick` chooses one of them."""

    name = "curious"
    learns_from_run = True
    """Session i learns from sessions 0..i-1: the runner fills Observation.seen and runs sessions in order."""
    OWN: tuple[str, ...] = ()

    def __init__(self, **options: Any) -> None:
        from llmscaffold.core.runtime.policy_llm import LLMPolicy

        own = {k: options.pop(k) for k in list(options) if k in self.OWN}
        bad = sorted(set(options) - set(CANDIDATE_OPTIONS))
        if bad:
            raise UserError(f"policy {self.name!r}: unknown option {bad[0]!r}; it takes "
                            f"{', '.join((*self.OWN, *CANDIDATE_OPTIONS))}")
        self._shown = LLMPolicy(**options)  # draws the candidates; never asks a model
        self.configure(**own)

    def configure(self, **own: Any) -> None:
        """Read the policy's own options."""

    def pick(self, obs: Observation, candidates: list[Action], rng: np.random.Generator) -> tuple[int, str]:
        """(index of the chosen candidate, why in a few words)."""
        raise NotImplementedError

    def choose(self, obs: Observation) -> Decision:
        """The chosen candidate, drawn as the llm policy draws its candidates for this observation."""
        t0 = time.perf_counter()
        rng = np.random.default_rng(obs.seed)
        self._shown._object_order(rng, len(obs.state.objects))  # the llm policy draws the order first
        candidates = self._shown._candidates(rng, obs)
        index, why = self.pick(obs, candidates, rng)
        return Decision(action=candidates[index], candidates=list(candidates),
                        raw_response=f"curious:{self.name} chose {index + 1}: {why}",
                        policy_s=time.perf_counter() - t0)


def _check_int(name: str, policy: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise UserError(f"policy {policy!r}: {name} must be a whole number >= {low}, got {value!r}")
    return value


class NoveltyPolicy(CuriousChooser):
    """Count-based novelty: the candidate whose predicted outcome class has been seen least often.

    A candidate's outcome class is predicted as the most frequent class its action kind (shape
    grasped, shape landed on, position, affordance category, landing level) has had so far; a kind
    never tried is predicted to give a class never seen (count 0). Ties: fewer tries of the kind, then the seed.
    """

    name = "novelty"

    def pick(self, obs: Observation, candidates: list[Action], rng: np.random.Generator) -> tuple[int, str]:
        from llmscaffold.symbolic.learned.outcomes import action_kind, outcome_class

        classes: Counter = Counter()
        by_kind: dict[tuple, Counter] = defaultdict(Counter)
        for s in obs.seen:
            t = transition_of(s)
            c = outcome_class(t)
            classes[c] += 1
            by_kind[action_kind(t.state, t.relations, t.action)][c] += 1
        rels = _now_relations(obs)
        scores = []
        for a in candidates:
            seen_kind = by_kind.get(action_kind(obs.state, rels, a))
            if not seen_kind:
                scores.append((0, 0))
                continue
            predicted = max(sorted(seen_kind.items()), key=lambda kv: kv[1])[0]
            scores.append((classes[predicted], sum(seen_kind.values())))
        index = _pick(rng, scores, "min")  # type: ignore[arg-type]
        count, tries = scores[index]
        return index, f"predicted class seen {count} times, kind tried {tries} times ({len(classes)} classes seen)"


class UncertaintyPolicy(CuriousChooser):
    """Active learning (uncertainty sampling): the candidate the effect learner is least sure about.

    The learner (symbolic.learned.EffectLearner) is refit every `refit` transitions on everything
    seen so far; the candidate with the highest predictive entropy (status + fell + next relations)
    wins, ties by the seed. Until `warmup` transitions are seen it chooses at random.
    """

    name = "uncertainty"
    OWN = ("refit", "warmup", "max_iter")

    def configure(self, refit: int = 10, warmup: int = 10, max_iter: int = 60) -> None:
        self.refit = _check_int("refit", self.name, refit, 1)
        """Refit the learner every this many transitions."""
        self.warmup = _check_int("warmup", self.name, warmup, 1)
        """Random choices until this many transitions are seen."""
        self.max_iter = _check_int("max_iter", self.name, max_iter, 1)
        """Boosting rounds of the learner."""
        self._fit: tuple[tuple, Any] | None = None

    def _learner(self, seen: list[Seen]) -> tuple[Any, int]:
        """The learner fit on the first refit * (len(seen) // refit) transitions (kept until the next refit)."""
        from llmscaffold.symbolic.learned.model import EffectLearner

        n = len(seen) // self.refit * self.refit
        key = (n, seen[n - 1].state_after.state_id, seen[0].state_before.state_id)
        if self._fit is None or self._fit[0] != key:
            self._fit = (key, EffectLearner(seed=0, max_iter=self.max_iter).fit([transition_of(s) for s in seen[:n]]))
        return self._fit[1], n

    def pick(self, obs: Observation, candidates: list[Action], rng: np.random.Generator) -> tuple[int, str]:
        from llmscaffold.symbolic.learned.features import Transition

        if len(obs.seen) < max(self.warmup, self.refit):
            return int(rng.integers(len(candidates))), f"random: {len(obs.seen)} of {self.warmup} transitions seen"
        learner, n = self._learner(obs.seen)
        rels = _now_relations(obs)
        asked = [Transition(obs.state, rels, a, "", False, 0, frozenset()) for a in candidates]
        # rounded so that the last bits of a float sum never decide between equals
        entropy = [round(float(h), 9) for h in learner.entropy(asked)]
        index = _pick(rng, entropy, "max")
        return index, f"entropy {entropy[index]:.3f} nats (max of {len(candidates)}); learner fit on {n}"


class ProgressPolicy(CuriousChooser):
    """Learning progress (IAC): the action group whose prediction error fell most over a recent window.

    Groups are (shape grasped, shape landed on, position). Each group's predictor is the most
    frequent outcome class of its earlier transitions; its error on a transition is 1 if that class
    was wrong. Progress is the mean error over the `window` transitions before the last `window`
    minus the mean over the last `window`; a group with fewer than 2 x window transitions counts
    as progress 1 (still to be learned). With probability `epsilon` it chooses at random.
    """

    name = "progress"
    OWN = ("window", "epsilon")

    def configure(self, window: int = 5, epsilon: float = 0.2) -> None:
        self.window = _check_int("window", self.name, window, 1)
        """Transitions per window."""
        if isinstance(epsilon, bool) or not isinstance(epsilon, (int, float)) or not 0 <= epsilon <= 1:
            raise UserError(f"policy 'progress': epsilon must be a number from 0 to 1, got {epsilon!r}")
        self.epsilon = float(epsilon)
        """Probability of a random choice."""

    def errors(self, seen: list[Seen]) -> dict[tuple, list[int]]:
        """Each group's prediction errors, oldest first."""
        from llmscaffold.symbolic.learned.outcomes import outcome_class, shape_kind

        past: dict[tuple, Counter] = defaultdict(Counter)
        out: dict[tuple, list[int]] = defaultdict(list)
        for s in seen:
            t = transition_of(s)
            group, actual = shape_kind(t.state, t.relations, t.action), outcome_class(t)
            counts = past[group]
            predicted = max(sorted(counts.items()), key=lambda kv: kv[1])[0] if counts else None
            out[group].append(int(predicted != actual))
            counts[actual] += 1
        return out

    def progress(self, errors: list[int]) -> float:
        """Error fall from the older window to the recent one (1 while fewer than 2 windows are seen)."""
        w = self.window
        if len(errors) < 2 * w:
            return 1.0
        return float(np.mean(errors[-2 * w:-w]) - np.mean(errors[-w:]))

    def pick(self, obs: Observation, candidates: list[Action], rng: np.random.Generator) -> tuple[int, str]:
        from llmscaffold.symbolic.learned.outcomes import shape_kind

        explore = rng.random() < self.epsilon  # drawn every step, so the stream does not depend on it
        if explore:
            return int(rng.integers(len(candidates))), f"random (epsilon {self.epsilon})"
        errors = self.errors(obs.seen)
        rels = _now_relations(obs)
        groups = [shape_kind(obs.state, rels, a) for a in candidates]
        lp = [round(self.progress(errors.get(g, [])), 9) for g in groups]
        index = _pick(rng, lp, "max")
        return index, f"learning progress {lp[index]:.2f} in group {'/'.join(groups[index])}"


FACTORIES = {"novelty": NoveltyPolicy, "uncertainty": UncertaintyPolicy, "progress": ProgressPolicy}
