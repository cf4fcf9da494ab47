"""SayCan-style selection (Ahn et al. 2022): the candidate maximising P_model(candidate) x P_feasible.

P_model is the model's score of the candidate's number after the paper's prompt (score mode of the
llm policy); P_feasible is the symbolic effect model's: 1 for a candidate it predicts stays where
put, lands on the table, breaks no affordance (symbolic.affordance) and is no no-op, else `floor`.
"""

from __future__ import annotations

from typing import Any, Sequence

from llmscaffold.core.base.records import Observation
from llmscaffold.core.base.types import Action, SceneState, UserError
from llmscaffold.core.runtime.policy_llm import LLMPolicy

DEFAULT_FLOOR = 0.01
"""P_feasible of an infeasible candidate: small, so the model's choice still breaks ties among them."""


def is_feasible(state: SceneState, action: Action, model: Any) -> bool:
    """True if the effect model predicts the action stable, on the table, breaking no affordance, no no-op."""
    from llmscaffold.symbolic.affordance import affordance_violation

    pred = model.predict(state, action)
    if pred.fell or pred.noop or str(getattr(pred.status, "value", pred.status)) != "ok":
        return False
    return affordance_violation(state, action, pred.state_after) is None


def feasibility(state: SceneState, candidates: Sequence[Action], model: Any, floor: float = DEFAULT_FLOOR) -> list[float]:
    """P_feasible of each candidate: 1 if is_feasible, else floor."""
    return [1.0 if is_feasible(state, a, model) else float(floor) for a in candidates]


class SayCanPolicy(LLMPolicy):
    """The llm policy in score mode, its distribution weighted by the candidates' feasibility."""

    name = "saycan"

    def __init__(self, client: Any = None, cache: Any = None, effect_model: Any = None,
                 floor: float = DEFAULT_FLOOR, **options: Any) -> None:
        if not isinstance(floor, (int, float)) or isinstance(floor, bool) or not 0.0 <= floor <= 1.0:
            raise UserError(f"saycan option floor must be a number in [0, 1], got {floor!r}")
        if options.get("choice", "score") != "score":
            raise UserError("the saycan policy scores candidates: leave --choice out or give --choice score")
        super().__init__(client=client, cache=cache, effect_model=effect_model, **{**options, "choice": "score"})
        self.floor = float(floor)
        """P_feasible of a candidate the effect model finds infeasible."""

    def _model(self) -> Any:
        if self._effect_model is None:
            from llmscaffold.symbolic import EffectModel

            self._effect_model = EffectModel()
        return self._effect_model

    def weigh(self, obs: Observation, candidates: list[Action]) -> list[float]:
        """P_feasible of each candidate in obs.state."""
        return feasibility(obs.state, candidates, self._model(), self.floor)
