"""llmscaffold.core: domain types, prompts, parsing, policies, sessions, the run store, the CLI."""

from llmscaffold.core.types import (  # noqa: F401
    COLORS, POSITIONS, Action, Choice, ObjectSpec, Outcome, OutcomeStatus, Pose, Relation,
    SceneState, UserError, WorldConfig, make_objects, parse_object_counts,
)

# Decision-making surface; these modules import only pydantic/numpy and core.types at load time.
from llmscaffold.core.parsing import ParseError, parse_choice  # noqa: E402,F401
