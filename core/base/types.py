"""Shared domain types: the ground floor every part of llmscaffold builds on.

Only pydantic, numpy-free and fast to import. Every other folder may import this module;
it imports nothing of the project (core/base/shapes.py, the shape vocabulary, builds on it).
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
from enum import Enum
from typing import Any, Literal, Sequence

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

Shape = Literal["cube", "sphere", "cylinder", "cone", "plank", "tall_box"]
Position = Literal["top", "next", "front"]
POSITIONS: tuple[Position, ...] = ("top", "next", "front")
SHAPES: tuple[Shape, ...] = ("cube", "sphere", "cylinder", "cone", "plank", "tall_box")
NEW_SHAPES: tuple[Shape, ...] = ("cylinder", "cone", "plank", "tall_box")
"""The shapes beyond the paper's cubes and spheres (docs/shapes.md)."""
# How prompts name each shape ("the black tall box"), and its plural ("3 tall boxes").
SHAPE_NOUN: dict[str, str] = {"cube": "cube", "sphere": "sphere", "cylinder": "cylinder", "cone": "cone",
                              "plank": "plank", "tall_box": "tall box"}
SHAPE_PLURAL: dict[str, str] = {"cube": "cubes", "sphere": "spheres", "cylinder": "cylinders", "cone": "cones",
                                "plank": "planks", "tall_box": "tall boxes"}
# Half-extents (x, y, z) of each shape in its canonical pose (identity orientation), per metre of
# `size` (its width): the authors' BlocksWorld_v4 sizes at the default size 0.05 (cylinder radius
# 0.025, height 0.05; tall box 5 x 5 x 10 cm; long box 5 x 25 x 5 cm, long along y); the cone's
# (base radius 0.025, height 0.05) is ours. A cone's pose is its centre of mass, h/4 above its base.
SHAPE_HALF_EXTENTS: dict[str, tuple[float, float, float]] = {
    "cube": (0.5, 0.5, 0.5), "sphere": (0.5, 0.5, 0.5), "cylinder": (0.5, 0.5, 0.5),
    "cone": (0.5, 0.5, 0.5), "plank": (0.5, 2.5, 0.5), "tall_box": (0.5, 0.5, 1.0),
}

# Colour names are the object identifiers in prompts; the first five are the authors' order.
COLORS: tuple[str, ...] = (
    "red", "green", "blue", "purple", "black",
    "orange", "brown", "light green", "dark green", "yellow",
    "pink", "gray", "white", "cyan", "magenta", "navy",
)

# Table geometry, as in the authors' world: a static box whose top is at z = 0.40 m.
TABLE_TOP_Z = 0.40
TABLE_X = (0.2, 1.6)
TABLE_Y = (-1.0, 1.0)
# Where objects spawn at reset, and how far apart (centre to centre) they must be.
SPAWN_X = (0.5, 1.0)
SPAWN_Y = (-0.5, 0.5)
DEFAULT_SIZE = 0.05  # cube edge / sphere diameter in metres
DEFAULT_MASS = 0.1
PhysicsName = Literal["authors", "tuned-0.6"]
"""Named physics constant sets (physics/constants.py): the authors' BlocksWorld_v4 values, or this
project's earlier lateral friction 0.6 (kept so what was made with it rebuilds as it was)."""
DEFAULT_PHYSICS: PhysicsName = "authors"
DEFAULT_DISPLACEMENT = 0.15  # next = +y, front = +x of the target, metres

# Sentence fragments of the paper's prompts, per position.
POSITION_PHRASE: dict[str, str] = {"top": "on top of", "next": "next to", "front": "in front of"}


class UserError(ValueError):
    """Bad input from a user: the CLI prints the message in one line and exits with code 2."""


class RecordError(UserError):
    """A record built with bad fields: a UserError (and a ValueError) whose errors() are pydantic's."""

    def __init__(self, message: str, exc: ValidationError | None = None) -> None:
        super().__init__(message)  # args = (message,): pickles to and from worker processes
        self._exc = exc

    def errors(self) -> list[dict[str, Any]]:
        """The validation errors, as pydantic's ValidationError.errors() gives them."""
        return self._exc.errors() if self._exc is not None else [{"loc": (), "msg": str(self)}]


class Record(BaseModel):
    """A pydantic model whose constructor raises RecordError: library users catch UserError."""

    def __init__(self, /, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise RecordError(f"invalid {type(self).__name__}: {short_error(exc)}", exc) from None


class _Frozen(Record):
    model_config = ConfigDict(frozen=True, extra="forbid")


def _no_bool(v: Any) -> Any:
    # pydantic reads True as 1.0 and "1.5" as 1.5 for a float; a pose or size is a number, never
    # a flag or text, so such input is a mistake to name, not to guess at.
    if isinstance(v, (list, tuple)):
        for c in v:
            if c.__class__ is not float:
                _no_bool(c)
    elif isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise ValueError(f"expected a number, got {v!r:.40}")
    return v


MAX_SIZE = 1.0
"""Largest object size (m) a scene may hold: the table is 1.4 m x 2 m."""
MAX_MASS = 100.0
"""Largest object mass (kg)."""


class ObjectSpec(_Frozen):
    """One object on the table: its shape, its colour (the id in prompts) and size."""

    shape: Shape
    """cube, sphere, cylinder, cone, plank or tall_box (docs/shapes.md)."""
    color: str
    """Colour name, unique within a scene; the identifier used in prompts."""
    size: float = DEFAULT_SIZE
    """Width in metres: cube edge, sphere / cylinder / cone diameter, plank / tall box cross-section
    (the other dimensions follow SHAPE_HALF_EXTENTS)."""
    mass: float = DEFAULT_MASS
    """Mass in kg."""

    @field_validator("color")
    @classmethod
    def _color_known(cls, v: str) -> str:
        if v not in COLORS:
            raise ValueError(f"unknown colour {v!r}; known colours: {', '.join(COLORS)}")
        return v

    @field_validator("size", "mass", mode="before")
    @classmethod
    def _number(cls, v: Any) -> Any:
        return _no_bool(v)

    @field_validator("size", "mass")
    @classmethod
    def _positive(cls, v: float, info: Any) -> float:
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"must be a positive finite number, got {v}")
        top = MAX_SIZE if info.field_name == "size" else MAX_MASS
        if v > top:
            unit = "m (the table is 1.4 m x 2 m)" if info.field_name == "size" else "kg"
            raise ValueError(f"must be at most {top:g} {unit}, got {v:g}")
        return v

    @property
    def name(self) -> str:
        """'red cube', 'black tall box', as the prompts say it."""
        return f"{self.color} {SHAPE_NOUN.get(self.shape, self.shape)}"

    @property
    def half_extents(self) -> tuple[float, float, float]:
        """Half-extents (x, y, z) in metres in the canonical pose (identity orientation)."""
        fx, fy, fz = SHAPE_HALF_EXTENTS[self.shape]
        return (fx * self.size, fy * self.size, fz * self.size)


def make_objects(shapes: Sequence[str], size: float = DEFAULT_SIZE) -> tuple[ObjectSpec, ...]:
    """Objects with colours by creation order (red, green, blue, ...), one per shape given."""
    if len(shapes) > len(COLORS):
        raise UserError(f"at most {len(COLORS)} objects are supported, got {len(shapes)}")
    out = []
    for shape, color in zip(shapes, COLORS):
        if shape not in SHAPES:
            raise UserError(f"unknown shape {shape!r:.40}; use one of: {', '.join(SHAPES)}")
        out.append(ObjectSpec(shape=shape, color=color, size=size))  # type: ignore[arg-type]
    return tuple(out)


def session_objects(objects: Sequence[ObjectSpec], permutation: Sequence[int]) -> tuple[ObjectSpec, ...]:
    """Objects with shapes and sizes permuted and colours kept by index: object i is
    objects[permutation[i]] painted objects[i].color (the authors' colour follows the index)."""
    if sorted(permutation) != list(range(len(objects))):
        raise UserError(f"object order {list(permutation)} is not a permutation of 0..{len(objects) - 1}")
    return tuple(objects[j].model_copy(update={"color": objects[i].color}) for i, j in enumerate(permutation))


class Pose(_Frozen):
    """A rigid pose: position (x, y, z) in metres, orientation as a quaternion (x, y, z, w)."""

    position: tuple[float, float, float]
    """World position of the object's centre, metres."""
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    """Quaternion (x, y, z, w), PyBullet's order."""

    @field_validator("position", "orientation", mode="before")
    @classmethod
    def _numbers(cls, v: Any) -> Any:
        return _no_bool(v)

    @field_validator("position", "orientation")
    @classmethod
    def _finite(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if not all(math.isfinite(c) for c in v):
            raise ValueError(f"pose components must be finite numbers, got {list(v)}")
        return v

    @field_validator("orientation")
    @classmethod
    def _unit(cls, v: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        norm = math.sqrt(sum(c * c for c in v))
        if norm < 1e-6:
            raise ValueError(f"orientation {list(v)} is not a rotation: a quaternion (x, y, z, w) needs a non-zero norm")
        if abs(norm - 1.0) > 1e-9:
            return tuple(c / norm for c in v)  # type: ignore[return-value]
        return v

    @classmethod
    def from_list(cls, values: Sequence[float]) -> "Pose":
        """From [x, y, z] or [x, y, z, qx, qy, qz, qw]."""
        try:
            vals = [float(v) for v in _no_bool(list(values))]
        except OverflowError:  # an integer past float's range (10**400): no place on any table
            raise UserError(f"a pose value is too large to be a coordinate: {str(values)[:40]}...; "
                            "give metres and a unit quaternion") from None
        if len(vals) == 3:
            return cls(position=tuple(vals))  # type: ignore[arg-type]
        if len(vals) == 7:
            return cls(position=tuple(vals[:3]), orientation=tuple(vals[3:]))  # type: ignore[arg-type]
        raise UserError(f"a pose is [x, y, z] or [x, y, z, qx, qy, qz, qw]; got {len(vals)} numbers")

    def to_list(self) -> list[float]:
        """[x, y, z, qx, qy, qz, qw]."""
        return [*self.position, *self.orientation]


def _round(v: float) -> float:
    # 0.1 mm / 1e-4 quaternion resolution: far below what relations depend on, and
    # coarse enough that float noise from a rebuild does not change the hash.
    r = round(v, 4)
    return 0.0 if r == 0 else r


class SceneState(_Frozen):
    """An immutable scene: the objects and where each one is, with a content hash."""

    objects: tuple[ObjectSpec, ...]
    """The objects, in their canonical (creation) order; indices refer to this order."""
    poses: tuple[Pose, ...]
    """One pose per object, same order."""

    @model_validator(mode="after")
    def _consistent(self) -> "SceneState":
        if len(self.objects) != len(self.poses):
            raise ValueError(f"{len(self.objects)} objects but {len(self.poses)} poses")
        colors = [o.color for o in self.objects]
        if len(set(colors)) != len(colors):
            raise ValueError(f"colours must be unique within a scene, got {colors}")
        return self

    @property
    def state_id(self) -> str:
        """Stable content hash (16 hex chars) of objects and rounded poses."""
        payload = {
            "objects": [[o.shape, o.color, round(o.size, 6), round(o.mass, 6)] for o in self.objects],
            "poses": [[_round(c) for c in p.to_list()] for p in self.poses],
        }
        blob = json.dumps(payload, separators=(",", ":"), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def to_minimal(self) -> dict[str, Any]:
        """The minimal JSON form: {"objects": [...], "poses": [[x, y, z, qx, qy, qz, qw], ...]}."""
        return {
            "objects": [o.model_dump() for o in self.objects],
            "poses": [p.to_list() for p in self.poses],
        }

    @classmethod
    def from_minimal(cls, data: Any) -> "SceneState":
        """Parse the minimal JSON form (poses as lists or as Pose dicts); raises UserError."""
        if not isinstance(data, dict) or "objects" not in data or "poses" not in data:
            raise UserError('a state is a JSON object with "objects" and "poses"')
        try:
            objects = tuple(ObjectSpec.model_validate(o) for o in data["objects"])
            poses = tuple(
                Pose.from_list(p) if isinstance(p, (list, tuple)) else Pose.model_validate(p)
                for p in data["poses"]
            )
            return cls(objects=objects, poses=poses)
        except (TypeError, ValueError) as exc:
            if isinstance(exc, UserError):
                raise
            raise UserError(f"invalid state: {short_error(exc)}") from None

    def names(self) -> list[str]:
        """Object names ('red cube', ...) in canonical order."""
        return [o.name for o in self.objects]


def short_error(exc: Exception) -> str:
    """The first problem of a (pydantic) validation error as 'field.path: message', one line."""
    errors = getattr(exc, "errors", None)
    if callable(errors):
        try:
            first = errors()[0]
            loc = ".".join(str(p) for p in first.get("loc", ()))
            msg = str(first.get("msg", "invalid")).removeprefix("Value error, ")
            return f"{loc}: {msg}" if loc else msg
        except Exception:  # pragma: no cover - fall back to the plain text
            pass
    return str(exc).splitlines()[0]


class Action(_Frozen):
    """Pick the top of the source's stack and place it top / next / front of the target."""

    source: int
    """Index of the grasped object (the top of its stack is what the gripper takes)."""
    target: int
    """Index of the reference object."""
    position: Position
    """top: stack on the target; next: +displacement in y; front: +displacement in x."""

    @model_validator(mode="after")
    def _valid(self) -> "Action":
        if self.source < 0 or self.target < 0:
            raise ValueError("object indices must be >= 0")
        if self.source == self.target:
            raise ValueError("source and target must be different objects")
        return self

    def check(self, n_objects: int) -> None:
        """Raise UserError if an index is out of range for a scene of n objects."""
        for label, idx in (("source", self.source), ("target", self.target)):
            if idx >= n_objects:
                raise UserError(f"action {label} index {idx} is out of range for {n_objects} objects")

    def sentence(self, objects: Sequence[ObjectSpec]) -> str:
        """'Put the green cube on top of the red cube', as in the paper's prompts."""
        self.check(len(objects))
        src, tgt = objects[self.source].name, objects[self.target].name
        return f"Put the {src} {POSITION_PHRASE[self.position]} the {tgt}"


class OutcomeStatus(str, Enum):
    """How an executed action ended."""

    ok = "ok"
    unreachable = "unreachable"  # IK could not reach the grasp or release pose
    too_wide = "too_wide"  # the grasped object is wider than the gripper opens, every way it is turned
    grasp_failed = "grasp_failed"  # the gripper closed on nothing
    dropped = "dropped"  # the object slipped out during transfer
    off_table = "off_table"  # something ended below the table top or outside it
    invalid = "invalid"  # the action itself was malformed for this scene


class Outcome(_Frozen):
    """The result of executing one action: a status and the settled next state."""

    status: OutcomeStatus
    """ok, or why the action did not do what was asked."""
    state_after: SceneState
    """The settled scene after the action (equal to the state before on early failure)."""
    moved: tuple[int, ...] = ()
    """Indices of objects whose pose changed by more than 1 cm."""
    fell: bool = False
    """True if something that was placed did not stay where it was released (toppled, rolled)."""
    sim_steps: int = 0
    """Physics steps simulated (0 in symbolic mode)."""
    wall_s: float = 0.0
    """Wall-clock seconds spent executing."""
    mode: Literal["arm", "kinematic", "symbolic"] = "kinematic"
    """Which execution fidelity produced this outcome."""
    detail: str = ""
    """Human-readable note (why it failed)."""


class Relation(_Frozen):
    """A spatial relation between two objects, as the prompt states it."""

    kind: Literal["on", "next", "front"]
    """on: subject rests on object; next: subject is ~+15 cm in y; front: ~+15 cm in x."""
    subject: int
    """Index of the subject object."""
    object: int
    """Index of the reference object."""

    def sentence(self, objects: Sequence[ObjectSpec]) -> str:
        """'the green cube is stacked on the red cube.' (the released code's wording)."""
        s, o = objects[self.subject].name, objects[self.object].name
        verb = {"on": "is stacked on", "next": "is next to", "front": "is in front of"}[self.kind]
        return f"the {s} {verb} the {o}."


class Choice(_Frozen):
    """What a model selected: the 1-based candidate number and its reasoning."""

    index: int = Field(ge=1)
    """1-based number of the selected candidate action."""
    reasoning: str = ""
    """The model's explanation (text inside <reasoning>, or all other text)."""


class WorldConfig(_Frozen):
    """What a world holds and how its actions displace objects."""

    objects: tuple[ObjectSpec, ...] = Field(default_factory=lambda: make_objects(["cube"] * 5))
    """Objects to spawn, in canonical order."""
    displacement: float = DEFAULT_DISPLACEMENT
    """Offset of next (+y) and front (+x) placements, metres."""
    min_spacing: float = 0.15
    """Minimum centre distance between objects at spawn, metres."""
    object_order: Literal["random", "fixed"] = "fixed"
    """fixed: reset spawns `objects` as given; random: reset(seed) draws which object takes which
    index from the seed, colours staying with the index (session_objects)."""
    physics: PhysicsName = DEFAULT_PHYSICS
    """Gravity and friction constants by name (physics/constants.py): authors (default) or tuned-0.6."""

    @model_validator(mode="after")
    def _unique(self) -> "WorldConfig":
        colors = [o.color for o in self.objects]
        if len(set(colors)) != len(colors):
            raise ValueError(f"colours must be unique, got {colors}")
        if len(self.objects) < 2:
            raise ValueError("a world needs at least two objects")
        return self
