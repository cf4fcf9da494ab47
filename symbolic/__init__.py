"""llmscaffold.symbolic: scene graph, relations, towers, the fast symbolic effect model."""

from .beliefs import ABLATIONS, DEFAULT_BELIEFS, Beliefs
from .effect import EffectModel, Prediction
from .graph import SceneGraph, off_table, relations, tower_height, unsupported, validate_state
from .scene import (
    LEVEL_TOL, NEAR_PERP, NEAR_TOL, ON_DZ_TOL, ON_XY_FRAC, PENETRATION_TOL,
)
from .search import oracle_plan, plan_states, reach_probability, tallest_possible

__all__ = [
    "ABLATIONS", "DEFAULT_BELIEFS", "Beliefs",
    "EffectModel", "Prediction", "SceneGraph", "off_table", "relations", "tower_height", "unsupported", "validate_state",
    "oracle_plan", "plan_states", "reach_probability", "tallest_possible",
    "LEVEL_TOL", "NEAR_PERP", "NEAR_TOL", "ON_DZ_TOL", "ON_XY_FRAC", "PENETRATION_TOL",
]
