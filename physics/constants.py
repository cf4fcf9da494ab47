"""The physics constants a world is built with, by name: the authors' (the default) and this project's earlier ones."""

from __future__ import annotations

from dataclasses import dataclass
from llmscaffold.core.base.types import DEFAULT_PHYSICS


@dataclass(frozen=True)
class PhysicsConstants:
    """Gravity and the friction coefficients of the table and of every object."""

    gravity: float
    """m/s^2, downwards."""
    object_friction: float
    """Lateral (Coulomb) friction of every object."""
    table_friction: float
    """Lateral friction of the table top."""
    rolling: float
    """Rolling friction of every object that gets it (rolling_shapes)."""
    spinning: float
    """Spinning (torsional) friction of every object."""
    table_rolling: float
    """Rolling friction of the table."""
    table_spinning: float
    """Spinning friction of the table."""
    rolling_shapes: frozenset[str] | None
    """The shapes that get `rolling` (the rest get 0); None: every shape."""
    source: str
    """Where the values come from, and why they are what they are."""

    def rolling_of(self, shape: str) -> float:
        """The rolling friction of an object of this shape."""
        return self.rolling if self.rolling_shapes is None or shape in self.rolling_shapes else 0.0


PHYSICS: dict[str, PhysicsConstants] = {
    "authors": PhysicsConstants(
        gravity=9.807, object_friction=0.5, table_friction=0.5, rolling=0.0005, spinning=0.001,
        table_rolling=0.0005, table_spinning=0.001, rolling_shapes=None,
        source="the authors' BlocksWorld_v4 (mbatuhancelik/deepsym_active_exploration_submission, branch "
               "llm-exploration, commit 3fdc662), read back with getDynamicsInfo in their own simulator "
               "(REFERENCE.md, 2026-12-20): gravity 9.807; lateral friction PyBullet's default 0.5 on every "
               "object and the table; rolling 0.0005 and spinning 0.001 on every object, boxes included, "
               "and on the table",
    ),
    "tuned-0.6": PhysicsConstants(
        gravity=9.81, object_friction=0.6, table_friction=0.6, rolling=0.0005, spinning=0.001,
        table_rolling=0.0, table_spinning=0.0, rolling_shapes=frozenset({"sphere", "cylinder", "cone"}),
        source="this project's constants before issue 24: lateral friction 0.6 on objects and table, "
               "tuned so a 5-cube tower stands, a sphere stays on a cube and a cube slides off a sphere "
               "(tests/physics/test_physics_stability.py, which the authors' values pass too); rolling "
               "friction on round shapes only (a box needs none to stay put), none on the table; gravity "
               "9.81. Kept so runs, labels and suites made with them (every run stored before the "
               "`physics` field existed, the retired v1 generated suites) rebuild as they were",
    ),
}
"""Constant sets by name (the names core.base.types.PhysicsName allows); DEFAULT_PHYSICS is the authors'."""


def constants(name: str = DEFAULT_PHYSICS) -> PhysicsConstants:
    """The constants of that name (WorldConfig.physics has already checked it)."""
    return PHYSICS[name]
