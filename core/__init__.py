"""llmscaffold.core: domain types, prompts, parsing, policies, sessions, the run store, the CLI."""

from llmscaffold.core.base.shapes import parse_object_counts  # noqa: F401
from llmscaffold.core.base.types import (  # noqa: F401
    COLORS, POSITIONS, Action, Choice, ObjectSpec, Outcome, OutcomeStatus, Pose, Relation,
    SceneState, UserError, WorldConfig, make_objects,
)

# Decision-making surface; these modules import only pydantic/numpy and core.base.types at load time.
from llmscaffold.core.parsing import ParseError, parse_choice  # noqa: E402,F401

# Runtime surface (sessions, the run store, presets), loaded on first use so that importing
# llmscaffold.core stays light (the session runner pulls in numpy and the physics lazily).
_LAZY = {
    "ExperimentConfig": "llmscaffold.core.config",
    "make_config": "llmscaffold.core.config",
    "PRESETS": "llmscaffold.core.presets",
    "get_preset": "llmscaffold.core.presets",
    "RunStore": "llmscaffold.core.store",
    "RunInfo": "llmscaffold.core.store",
    "run_summary": "llmscaffold.core.store",
    "run_experiment": "llmscaffold.core.runtime.experiment",
    "run_session": "llmscaffold.core.runtime.stepping",
}


def __getattr__(name: str):  # PEP 562: resolve the runtime names lazily
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'llmscaffold.core' has no attribute {name!r}")

# Decision surface loaded on first use (candidates and policies import numpy).
_LAZY.update({
    "ActionSampler": "llmscaffold.core.candidates",
    "make_candidates": "llmscaffold.core.candidates",
    "Policy": "llmscaffold.core.runtime.policies",
    "make_policy": "llmscaffold.core.runtime.policies",
    "register_policy": "llmscaffold.core.runtime.policies",
    "LLMPolicy": "llmscaffold.core.runtime.policy_llm",
    "parse_structured": "llmscaffold.core.parsing",
    "choice_schema": "llmscaffold.core.parsing",
    "system_prompt": "llmscaffold.core.prompts",
    "user_prompt": "llmscaffold.core.prompts",
})
