"""Pictures of scene states for vision models: render a state to PNG, deterministically, once.

The model sees the snapshots' main view (TinyRenderer, shadows, the arm at home behind the
objects; physics.render), at IMAGE_SIZE by default: 512x384 renders about 3x faster than the
800x600 snapshots and fits one 512-pixel tile of OpenAI's vision input. The picture depends on
the state alone: each state is rebuilt from scratch (World.load) before it is rendered, so the
same state gives the same bytes in any order, process or worker.
"""

from __future__ import annotations

import hashlib
import re
from collections import OrderedDict
from typing import Annotated, Any, NamedTuple

from pydantic import BeforeValidator

from llmscaffold.core.base.records import ImageRef
from llmscaffold.core.base.types import SceneState, UserError
from llmscaffold.core.prompts import OBSERVATIONS

IMAGE_SIZE: tuple[int, int] = (512, 384)
"""Default width x height of the picture a model is sent."""
IMAGE_VIEW = "main"
"""The snapshot view a model is sent (physics.render.VIEWS)."""


class SceneImage(NamedTuple):
    """A rendered state: PNG bytes, their sha256 and the size."""

    png: bytes
    sha256: str
    width: int
    height: int

    def ref(self) -> ImageRef:
        """The record of this picture (hash and size, no bytes)."""
        return ImageRef(sha256=self.sha256, width=self.width, height=self.height)


def check_observation(value: str) -> str:
    """The observation mode, or UserError naming the ones there are."""
    if value not in OBSERVATIONS:
        raise UserError(f"unknown observation {value!r}; use one of: {', '.join(OBSERVATIONS)}")
    return value


def parse_size(text: str | tuple[int, int] | list[int]) -> tuple[int, int]:
    """(width, height) from 'WxH' (or a pair); UserError unless both are 16..4096 pixels."""
    if isinstance(text, (tuple, list)) and len(text) == 2:
        w, h = text
    else:
        m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", str(text))
        if m is None:
            raise UserError(f"image size {text!r}: write WIDTHxHEIGHT, e.g. 512x384")
        w, h = m.groups()
    try:
        w, h = int(w), int(h)
    except (TypeError, ValueError):
        raise UserError(f"image size {text!r}: width and height must be whole numbers, e.g. 512x384") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise UserError(f"image size {w}x{h}: width and height must be between 16 and 4096 pixels")
    return w, h


def _size_field(v: Any) -> tuple[int, int]:
    try:
        return parse_size(v)
    except UserError as exc:
        raise ValueError(str(exc)) from None  # pydantic names the field and wraps it


ImageSize = Annotated[tuple[int, int], BeforeValidator(_size_field)]
"""A config field holding (width, height): 'WxH' or a pair, 16..4096 pixels each."""

class SceneImager:
    """Renders states for a model: one PyBullet world reused, each state rendered once (kept by state id)."""

    def __init__(self, size: tuple[int, int] = IMAGE_SIZE, keep: int = 64) -> None:
        self.size = parse_size(size)
        """Width and height of every picture."""
        self.keep = int(keep)
        """How many recent pictures are kept (a re-ask or a permutation renders nothing again)."""
        self.rendered = 0
        """Pictures rendered so far (not counting those served from the kept ones)."""
        self._world: Any = None
        self._kept: OrderedDict[str, SceneImage] = OrderedDict()

    def image(self, state: SceneState) -> SceneImage:
        """The state's picture."""
        hit = self._kept.get(state.state_id)
        if hit is not None:
            self._kept.move_to_end(state.state_id)
            return hit
        from llmscaffold.physics.render import encode_png, render_view

        world = self._show(state)
        width, height = self.size
        png = encode_png(render_view(world._p, world._cid, width, height, IMAGE_VIEW))  # type: ignore[arg-type]
        img = SceneImage(png, hashlib.sha256(png).hexdigest(), width, height)
        self.rendered += 1
        self._kept[state.state_id] = img
        while len(self._kept) > self.keep:
            self._kept.popitem(last=False)
        return img

    def _show(self, state: SceneState) -> Any:
        # A full rebuild, not bodies moved: the picture must not depend on what was shown before.
        from llmscaffold.physics import World

        if self._world is None:
            self._world = World.from_state(state)
        else:
            self._world.load(state)
        # World loads its arm only when it moves; the snapshots show it at home, and so do these
        self._world._arm()
        return self._world

    def close(self) -> None:
        """Release the physics client."""
        if self._world is not None:
            self._world.close()
            self._world = None

    def __enter__(self) -> "SceneImager":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
