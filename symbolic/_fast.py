"""Cheap construction of already-validated shared pydantic objects (hot paths only)."""

from __future__ import annotations

from typing import Sequence

from llmscaffold.core.types import ObjectSpec, Pose, Relation, SceneState

_POSE_FIELDS = frozenset({"position", "orientation"})
_STATE_FIELDS = frozenset({"objects", "poses"})
_REL_FIELDS = frozenset({"kind", "subject", "object"})
UPRIGHT = (0.0, 0.0, 0.0, 1.0)
KINDS = ("on", "next", "front")

_set = object.__setattr__


def _build(cls, data: dict, fields: frozenset):
    # pydantic's model_construct costs ~4 us; data here comes from validated inputs or from our
    # own arithmetic on them, so the instance is filled directly (same state model_construct
    # leaves behind: no extra, no private attributes).
    obj = object.__new__(cls)
    _set(obj, "__dict__", data)
    _set(obj, "__pydantic_fields_set__", fields)
    _set(obj, "__pydantic_extra__", None)
    _set(obj, "__pydantic_private__", None)
    return obj


def pose(position: tuple[float, float, float], orientation: tuple[float, ...] = UPRIGHT) -> Pose:
    """A Pose from finite floats, without re-validation."""
    return _build(Pose, {"position": position, "orientation": orientation}, _POSE_FIELDS)


def state(objects: tuple[ObjectSpec, ...], poses: Sequence[Pose]) -> SceneState:
    """A SceneState from validated objects and poses, without re-validation."""
    return _build(SceneState, {"objects": objects, "poses": tuple(poses)}, _STATE_FIELDS)


def relation(code: int, subject: int, obj: int) -> Relation:
    """A Relation from an internal (kind code, subject, object) triple."""
    return _build(Relation, {"kind": KINDS[code], "subject": subject, "object": obj}, _REL_FIELDS)
