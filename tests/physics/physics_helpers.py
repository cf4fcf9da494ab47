"""Shared builders for the physics tests: hand-made scenes and height readings."""

from __future__ import annotations

from llmscaffold.core.base.types import TABLE_TOP_Z, ObjectSpec, Pose, SceneState, make_objects


def scene(shapes: list[str], xyz: list[tuple[float, float, float]]) -> SceneState:
    """A state with the given shapes (colours by order) at the given centres."""
    objects = make_objects(shapes)
    return SceneState(objects=objects, poses=tuple(Pose(position=p) for p in xyz))


def tower(n: int, x: float = 0.75, y: float = 0.0, extra: list[tuple[str, tuple]] = ()) -> SceneState:
    """n cubes stacked at (x, y), then extra (shape, position) objects."""
    shapes = ["cube"] * n + [s for s, _ in extra]
    xyz = [(x, y, TABLE_TOP_Z + 0.025 + 0.05 * k) for k in range(n)] + [p for _, p in extra]
    return scene(shapes, xyz)


def on_table_z(spec: ObjectSpec) -> float:
    """Centre height of an object resting on the table."""
    return TABLE_TOP_Z + spec.size / 2
