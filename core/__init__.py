"""llmscaffold.core: domain types, prompts, parsing, policies, sessions, the run store, the CLI."""

from llmscaffold.core.types import (  # noqa: F401
    COLORS, POSITIONS, Action, Choice, ObjectSpec, Outcome, OutcomeStatus, Pose, Relation,
    SceneState, UserError, WorldConfig, make_objects, parse_object_counts,
)
