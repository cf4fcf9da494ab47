"""Cheap construction of already-validated shared pydantic objects (hot paths only)."""

from __future__ import annotations

from typing import Sequence

from pydantic import BaseModel

from llmscaffold.core.base.types import ObjectSpec, Pose, Relation, SceneState

_POSE_FIELDS = frozenset({"position", "orientation"})
_STATE_FIELDS = frozenset({"objects", "poses"})
_REL_FIELDS = frozenset({"kind", "subject", "object"})
UPRIGHT = (0.0, 0.0, 0.0, 1.0)
KINDS = ("on", "next", "front")

# The slot descriptors BaseModel declares: setting through them skips the attribute lookup of
# a generic setattr (the cost that remains is that of allocating the object and its dict).
_new = object.__new__
_set_dict = BaseModel.__dict__["__dict__"].__set__
_set_fields = BaseModel.__dict__["__pydantic_fields_set__"].__set__
_set_extra = BaseModel.__dict__["__pydantic_extra__"].__set__
_set_private = BaseModel.__dict__["__pydantic_private__"].__set__


def _build(cls, data: dict, fields: frozenset):
    # pydantic's model_construct costs ~4 us; data here comes from validated inputs or from our
    # own arithmetic on them, so the instance is filled directly (same state model_construct
    # leaves behind: no extra, no private attributes).
    obj = _new(cls)
    _set_dict(obj, data)
    _set_fields(obj, fields)
    _set_extra(obj, None)
    _set_private(obj, None)
    return obj


def pose(position: tuple[float, float, float], orientation: tuple[float, ...] = UPRIGHT) -> Pose:
    """A Pose from finite floats, without re-validation."""
    obj = _new(Pose)  # _build inlined: one Pose per predicted move
    _set_dict(obj, {"position": position, "orientation": orientation})
    _set_fields(obj, _POSE_FIELDS)
    _set_extra(obj, None)
    _set_private(obj, None)
    return obj


def state(objects: tuple[ObjectSpec, ...], poses: Sequence[Pose]) -> SceneState:
    """A SceneState from validated objects and poses, without re-validation."""
    obj = _new(SceneState)  # _build inlined: one SceneState per prediction
    _set_dict(obj, {"objects": objects, "poses": poses if poses.__class__ is tuple else tuple(poses)})
    _set_fields(obj, _STATE_FIELDS)
    _set_extra(obj, None)
    _set_private(obj, None)
    return obj


def relation(code: int, subject: int, obj: int) -> Relation:
    """A Relation from an internal (kind code, subject, object) triple."""
    return _build(Relation, {"kind": KINDS[code], "subject": subject, "object": obj}, _REL_FIELDS)
