"""Shape vocabulary: the words --objects takes for each shape, and the ways each shape rests."""

from __future__ import annotations

import math
from typing import Sequence

from llmscaffold.core.base.types import (
    COLORS, DEFAULT_SIZE, SHAPE_NOUN, SHAPE_PLURAL, SHAPES, ObjectSpec, UserError, make_objects,
)


# Every way a shape may be written in --objects: id, noun, plural, with '_' / '-' / ' ' alike.
_SHAPE_WORDS: dict[str, str] = {
    " ".join(w.replace("_", " ").replace("-", " ").split()): s
    for s in SHAPES for w in (s, SHAPE_NOUN[s], SHAPE_PLURAL[s])
}


def shape_of_word(word: str) -> str | None:
    """The shape id a word names ('tall boxes', 'tall_box', 'cone' ...), or None."""
    return _SHAPE_WORDS.get(" ".join(word.lower().replace("_", " ").replace("-", " ").split()))


def parse_object_counts(text: str, size: float = DEFAULT_SIZE) -> tuple[ObjectSpec, ...]:
    """Objects from '4 cubes + 1 sphere', '3 cubes + 1 cone + 1 plank', '4cube,1sphere' or
    'cube,cube,sphere'."""
    shapes: list[str] = []
    for part in text.replace("+", ",").split(","):
        part = part.strip().lower()
        if not part:
            continue
        count_txt = part[: len(part) - len(part.lstrip("0123456789"))]
        word = part[len(count_txt):].strip()
        name = shape_of_word(word)
        if name is None:
            raise UserError(
                f"cannot read objects {text[:80]!r}: unknown shape {word.rstrip('s')[:40]!r}; "
                f"write e.g. '4 cubes + 1 sphere' or '3 cubes + 1 cone + 1 plank' "
                f"(shapes: {', '.join(SHAPE_NOUN[s] for s in SHAPES)})"
            )
        # the count is checked before any list is built: '2000000000 cubes' must not build one
        digits = count_txt.lstrip("0") or ("0" if count_txt else "1")
        if len(digits) > 3 or len(shapes) + int(digits) > len(COLORS):
            shown = digits if len(digits) <= 20 else digits[:20] + "..."
            raise UserError(f"at most {len(COLORS)} objects are supported, got {f'{len(shapes)} + ' if shapes else ''}{shown}")
        shapes += [name] * int(digits)
    if len(shapes) < 2:
        raise UserError(f"objects {text!r}: need at least two objects")
    return make_objects(shapes, size)


# The ways each shape can rest on a flat surface, as rotations of its canonical pose (the first of
# each is the canonical one): (axis of the rotation, angle in degrees). A cone lies on its side
# with its apex on the table (tipped by 90 degrees plus its half-angle, atan(r / h) = atan(1/2)).
# The orientation of an object lives in its Pose; a resting pose is one of these, then a yaw.
REST_POSES: dict[str, dict[str, tuple[tuple[float, float, float], float]]] = {
    "cube": {"upright": ((1.0, 0.0, 0.0), 0.0)},
    "sphere": {"upright": ((1.0, 0.0, 0.0), 0.0)},
    "cylinder": {"upright": ((1.0, 0.0, 0.0), 0.0), "lying": ((1.0, 0.0, 0.0), 90.0)},
    "cone": {"upright": ((1.0, 0.0, 0.0), 0.0), "side": ((1.0, 0.0, 0.0), 90.0 + math.degrees(math.atan(0.5)))},
    "plank": {"flat": ((1.0, 0.0, 0.0), 0.0), "on_end": ((1.0, 0.0, 0.0), 90.0)},
    "tall_box": {"upright": ((1.0, 0.0, 0.0), 0.0), "lying": ((1.0, 0.0, 0.0), 90.0)},
}


def quat_mul(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float, float]:
    """The Hamilton product a * b of two quaternions (x, y, z, w): b's rotation, then a's."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by, aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw, aw * bw - ax * bx - ay * by - az * bz)


def rest_orientation(shape: str, rest: str | None = None, yaw: float = 0.0) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a shape resting as `rest` (REST_POSES; None: canonical), turned
    by `yaw` radians about the vertical. A plank 'flat' at yaw pi/2 is the authors' rotated long box."""
    rests = REST_POSES.get(shape)
    if rests is None:
        raise UserError(f"unknown shape {shape!r:.40}; use one of: {', '.join(SHAPES)}")
    if rest is None:
        rest = next(iter(rests))
    if rest not in rests:
        raise UserError(f"a {SHAPE_NOUN[shape]} rests as {', '.join(rests)}; got {rest!r:.40}")
    (ux, uy, uz), deg = rests[rest]
    half = math.radians(deg) / 2
    tilt = (ux * math.sin(half), uy * math.sin(half), uz * math.sin(half), math.cos(half))
    turn = (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    q = quat_mul(turn, tilt)
    return tuple(0.0 if abs(c) < 1e-15 else c for c in q)  # type: ignore[return-value]
