"""Policies choose the next action: one method, `choose(obs) -> Decision`, registered by name.

Built-ins: `random` (the sampler), `llm` (core.runtime.policy_llm), `oracle` (symbolic shortest plan to
the tallest tower; an upper bound), `scripted` (a fixed list, for tests), and the reference
choosers over the candidates an LLM would be shown: `first` (always candidate 1, the floor of
order bias), the knowledge ablations `oracle-no-<belief>` (the best candidate by an effect
model with one affordance rule switched off, symbolic.ABLATIONS) and the curious ones
(core.runtime.policy_curious: `novelty`, `uncertainty`, `progress`). Everything random derives
from `obs.seed`, so a step's decision depends only on the observation.
"""

from __future__ import annotations

import re
import time
from typing import Any, Callable, Iterable, Protocol, Sequence, runtime_checkable

import numpy as np

from llmscaffold.core.base.records import Decision, Observation
from llmscaffold.core.base.types import POSITIONS, Action, UserError
from llmscaffold.core.candidates import CANDIDATE_OPTIONS, ActionSampler


@runtime_checkable
class Policy(Protocol):
    """Something that chooses an action for an observation."""

    name: str
    """Registry name (random, llm, oracle, scripted, or a user's own)."""

    def choose(self, obs: Observation) -> Decision:
        """The decision for this step, with everything needed to audit it."""
        ...


PolicyFactory = Callable[..., Policy]
_REGISTRY: dict[str, PolicyFactory] = {}


def register_policy(name: str, factory: PolicyFactory) -> None:
    """Make `make_policy(name, **opts)` call `factory(**opts)`; replaces an earlier entry."""
    _REGISTRY[name] = factory


def policy_names() -> list[str]:
    """Registered policy names, built-ins first."""
    return list(_REGISTRY)


def make_policy(name: str, **opts: Any) -> Policy:
    """A policy by name; unknown names and bad options raise UserError."""
    if name not in _REGISTRY:
        raise UserError(f"unknown policy {name!r}; use one of: {', '.join(_REGISTRY)}")
    try:
        return _REGISTRY[name](**opts)
    except TypeError as exc:
        # a misspelt option: name it, without Python's "SomeClass.__init__()" wording
        why = re.sub(r"^\S*__init__\(\) ", "", str(exc).splitlines()[0] if str(exc) else "bad options")
        raise UserError(f"policy {name!r}: {why.replace('keyword argument', 'option')}") from None


def _sampler(positions: Sequence[str] | None, weights: dict[str, float] | None,
             sampler: ActionSampler | None) -> ActionSampler:
    if sampler is not None:
        if positions is not None or weights is not None:
            raise UserError("give either a sampler or positions/weights, not both")
        return sampler
    return ActionSampler(positions=tuple(positions or ("top", "next")), weights=weights)  # type: ignore[arg-type]


class RandomPolicy:
    """The paper's baseline: one action drawn from the sampler."""

    name = "random"

    def __init__(self, positions: Sequence[str] | None = None, weights: dict[str, float] | None = None,
                 sampler: ActionSampler | None = None) -> None:
        self.sampler = _sampler(positions, weights, sampler)
        """The action distribution."""

    def choose(self, obs: Observation) -> Decision:
        """Draw an action with a generator seeded by obs.seed."""
        t0 = time.perf_counter()
        from llmscaffold.core.candidates import on_table

        # objects pushed off the table are out of reach: drawn among the others
        action = self.sampler.sample(np.random.default_rng(obs.seed), len(obs.state.objects), on_table(obs.state))
        return Decision(action=action, policy_s=time.perf_counter() - t0)


def _as_action(item: Any) -> Action:
    if isinstance(item, Action):
        return item
    try:
        if isinstance(item, dict):
            return Action.model_validate(item)
        source, target, position = item
        return Action(source=int(source), target=int(target), position=position)
    except (TypeError, ValueError) as exc:
        raise UserError(f"cannot read scripted action {item!r}: give (source, target, position) "
                        f"or {{'source', 'target', 'position'}} ({str(exc).splitlines()[0]})") from None


class ScriptedPolicy:
    """Plays a fixed list of actions: step i plays actions[i] (or cycles through them)."""

    name = "scripted"

    def __init__(self, actions: Iterable[Any] = (), cycle: bool = False) -> None:
        if isinstance(actions, (str, bytes)) or not hasattr(actions, "__iter__"):
            raise UserError(f"the scripted policy's actions must be a list of actions, got {actions!r:.60}")
        self.actions = [_as_action(a) for a in actions]
        """The actions to play, by step."""
        self.cycle = cycle
        """Start again from the first action after the last one."""
        if not self.actions:
            raise UserError("the scripted policy needs at least one action: give e.g. "
                            "--policy-option 'actions=[[1, 0, \"top\"]]'")

    def choose(self, obs: Observation) -> Decision:
        """The action scheduled for obs.step."""
        step = obs.step % len(self.actions) if self.cycle else obs.step
        if step >= len(self.actions):
            raise UserError(f"the scripted policy has {len(self.actions)} actions, "
                            f"none for step {obs.step}; add actions or set cycle=True")
        action = self.actions[step]
        action.check(len(obs.state.objects))
        return Decision(action=action)


class OraclePolicy:
    """Follows symbolic.oracle_plan to the tallest tower, replanning every step; an upper bound.

    Once the tallest tower stands it keeps it: it plays an action the effect model predicts
    changes nothing (else one that keeps the height).
    """

    name = "oracle"

    def __init__(self, positions: Sequence[str] = ("top", "next"), effect_model: Any = None) -> None:
        bad = [p for p in positions if p not in POSITIONS]
        if bad or not positions:
            raise UserError(f"oracle positions must be some of {', '.join(POSITIONS)}, got {list(positions)}")
        self.positions = tuple(positions)
        """Positions the oracle may use."""
        self._effect_model = effect_model

    def _model(self) -> Any:
        if self._effect_model is None:
            from llmscaffold.symbolic import EffectModel

            self._effect_model = EffectModel()
        return self._effect_model

    def choose(self, obs: Observation) -> Decision:
        """The first action of a shortest plan from the current state."""
        from llmscaffold.symbolic import oracle_plan, tower_height

        t0 = time.perf_counter()
        plan = oracle_plan(obs.state, self.positions)
        if plan:
            action = plan[0]
        else:
            action = self._hold(obs, tower_height(obs.state))
        return Decision(action=action, policy_s=time.perf_counter() - t0)

    def _hold(self, obs: Observation, height: int) -> Action:
        model = self._model()
        sampler = ActionSampler(positions=self.positions)  # type: ignore[arg-type]
        best: Action | None = None
        for action in sampler.all_actions(len(obs.state.objects)):
            pred = model.predict(obs.state, action)
            if pred.noop:
                return action
            if best is None and _height(pred) >= height and not pred.fell:
                best = action
        if best is None:
            raise UserError("the oracle found no action that keeps the tallest tower")
        return best


def _height(pred: Any) -> int:
    h = pred.heights
    return max(h.values()) if isinstance(h, dict) else int(h)


class CandidateChooser:
    """Chooses among the candidates the llm policy would show (same sampler, same seed, same draws).

    `first` takes candidate 1; an ablation (`oracle-no-<belief>`) takes the best by the utility
    an effect model with that belief switched predicts, ties broken by the step's generator.
    """

    def __init__(self, name: str, belief: str | None = None, **options: Any) -> None:
        from llmscaffold.core.runtime.policy_llm import LLMPolicy

        bad = sorted(set(options) - set(CANDIDATE_OPTIONS))
        if bad:
            raise UserError(f"policy {name!r}: unknown option {bad[0]!r}; it takes {', '.join(CANDIDATE_OPTIONS)}")
        self.name = name
        """Registry name."""
        self.belief = belief
        """The ablated belief (symbolic.ABLATIONS key), or None for `first`."""
        self._shown = LLMPolicy(**options)  # draws the candidates; never asks a model
        self._model: Any = None

    def _effect(self) -> Any:
        if self._model is None:
            from llmscaffold.symbolic import ABLATIONS, EffectModel

            self._model = EffectModel(beliefs=ABLATIONS[self.belief])
        return self._model

    def choose(self, obs: Observation) -> Decision:
        """The chosen candidate, drawn as the llm policy draws its candidates for this observation."""
        t0 = time.perf_counter()
        rng = np.random.default_rng(obs.seed)
        self._shown._object_order(rng, len(obs.state.objects))  # the llm policy draws the order first
        candidates = self._shown._candidates(rng, obs)
        if self.belief is None:
            index = 0
        else:
            from llmscaffold.symbolic.affordance import predicted_utility

            values = [predicted_utility(self._effect(), obs.state, a) for a in candidates]
            best = [i for i, v in enumerate(values) if v == max(values)]
            index = best[int(rng.integers(len(best)))] if len(best) > 1 else best[0]
        return Decision(action=candidates[index], candidates=list(candidates),
                        raw_response=f"reference:{self.name} chose {index + 1}", policy_s=time.perf_counter() - t0)


def _chooser(name: str, belief: str | None) -> PolicyFactory:
    return lambda **opts: CandidateChooser(name, belief, **opts)


def reference_policies() -> list[str]:
    """Names of the candidate choosers: first and every oracle-no-<belief> ablation."""
    from llmscaffold.symbolic.beliefs import ABLATIONS

    return ["first", *(f"oracle-no-{b}" for b in ABLATIONS)]


def _llm_factory(**opts: Any) -> Policy:
    from llmscaffold.core.runtime.policy_llm import LLMPolicy

    return LLMPolicy(**opts)


register_policy("random", RandomPolicy)
register_policy("llm", _llm_factory)
register_policy("oracle", OraclePolicy)
register_policy("scripted", ScriptedPolicy)
for _name in reference_policies():
    register_policy(_name, _chooser(_name, None if _name == "first" else _name.removeprefix("oracle-no-")))


def _curious(name: str) -> PolicyFactory:
    def make(**opts: Any) -> Policy:
        from llmscaffold.core.runtime.policy_curious import FACTORIES

        return FACTORIES[name](**opts)

    return make


CURIOUS_POLICIES = ("novelty", "uncertainty", "progress")
"""The intrinsic-motivation choosers (core.runtime.policy_curious): they learn from their whole run."""
for _name in CURIOUS_POLICIES:
    register_policy(_name, _curious(_name))
register_policy("saycan", lambda **opts: __import__("importlib").import_module("llmscaffold.core.runtime.policy_saycan").SayCanPolicy(**opts))
