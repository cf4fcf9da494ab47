"""Hand-made scenes for the symbolic tests."""

from __future__ import annotations

from llmscaffold.core.base.types import TABLE_TOP_Z, Pose, SceneState, make_objects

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


def posed(objects, poses) -> SceneState:
    """A state of the objects at ((x, y, z), (qx, qy, qz, qw)) poses, as a session recorded them."""
    return SceneState(objects=objects, poses=tuple(Pose(position=p, orientation=q) for p, q in poses))


def outcome_key(state: SceneState):
    """What the per-shape agreement compares: the relation triples and the tower height."""
    from llmscaffold.symbolic import SceneGraph

    graph = SceneGraph.from_state(state)
    return graph.relation_triples(), graph.tower_height()


def world_fixture(objects, physics: str | None = None):
    """A module-scoped fixture: one kinematic PyBullet world of the objects (default physics, or the
    named constants), shared by a file's tests."""
    import pytest

    @pytest.fixture(scope="module")
    def world():
        from llmscaffold.core.base.types import WorldConfig
        from llmscaffold.physics import World

        cfg = WorldConfig(objects=objects) if physics is None else WorldConfig(objects=objects, physics=physics)
        with World(cfg) as w:
            yield w

    return world
