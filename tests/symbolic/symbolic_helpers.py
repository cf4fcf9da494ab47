"""Hand-made scenes for the symbolic tests."""

from __future__ import annotations

from llmscaffold.core.types import TABLE_TOP_Z, Pose, SceneState, make_objects

Z1 = TABLE_TOP_Z + 0.025  # centre of a default object on the table
S = 0.05  # default size


def scene(shapes: list[str], xyz: list[tuple[float, float, float]], orientations=None) -> SceneState:
    """A state with the given shapes (colours by order) at the given centres."""
    orientations = orientations or [(0.0, 0.0, 0.0, 1.0)] * len(xyz)
    return SceneState(objects=make_objects(shapes), poses=tuple(
        Pose(position=p, orientation=q) for p, q in zip(xyz, orientations)))


def level(k: int) -> float:
    """Centre height of an object at level k (1 = on the table)."""
    return Z1 + S * (k - 1)


def spread(shapes: list[str]) -> SceneState:
    """Objects apart on the table, in no relation to each other."""
    xy = [(0.55, -0.40), (0.90, -0.10), (0.62, 0.22), (0.95, 0.42), (0.70, -0.05), (0.52, 0.48)]
    return scene(shapes, [(x, y, Z1) for x, y in xy[: len(shapes)]])
