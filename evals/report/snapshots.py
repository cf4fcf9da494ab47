"""Scene snapshots for reports, replays and the viewer: rebuild recorded scenes and render them."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Sequence

from llmscaffold.core.base.types import SceneState

SNAP_W, SNAP_H = 800, 600


def state_points(states: Iterable[SceneState]) -> list[tuple[float, float, float]]:
    """Corners of every object's bounding box in the states: what a camera framing them must fit."""
    from llmscaffold.physics.render import box_corners
    from llmscaffold.physics.scene import bounds

    out: list[tuple[float, float, float]] = []
    for state in states:
        for o, pose in zip(state.objects, state.poses):
            b = bounds(o, pose.orientation)
            x, y, z = pose.position
            out += box_corners((x - b[0], y - b[2], z - b[4]), (x + b[1], y + b[3], z + b[5]))
    return out


class Renderer:
    """One physics world reused to render many recorded states (main and side views), arm shown."""

    def __init__(self, world_config: Any = None, width: int = SNAP_W, height: int = SNAP_H):
        from llmscaffold.core.base.types import WorldConfig
        from llmscaffold.physics import World

        self.width, self.height = width, height
        self._config = world_config
        self._world: Any = None
        self._World, self._WorldConfig = World, WorldConfig

    def world(self, state: SceneState) -> Any:
        """The world loaded with the state (the arm loaded too, at home, so it is in the picture)."""
        if self._world is None:
            self._world = self._World.from_state(state, self._config)
        else:
            self._world.load(state)
        # World loads its arm lazily (a rebuilt scene has none): pictures show it
        self._world.show_arm()
        return self._world

    def show(self, state: SceneState) -> Any:
        """The world showing the state: its bodies moved there (arm at home) when it holds the same objects.

        Moving bodies is a tenth of a rebuild's cost and looks the same; World.load when physics must
        start from the state (re-enacting an action) or the objects differ.
        """
        w = self._world
        if w is None or tuple(w.config.objects) != tuple(state.objects):
            return self.world(state)
        from llmscaffold.physics.placement import set_poses

        set_poses(w._sim, w._bodies, state.poses)
        w.show_arm().reset_home()
        return w

    def frame(self, view: str = "main", points: Sequence[Sequence[float]] | None = None,
              size: tuple[int, int] | None = None) -> Any:
        """The current world's picture as an (h, w, 3) array, framed on points (default: its objects)."""
        from llmscaffold.physics.render import render_view

        w = self._world
        width, height = size or (self.width, self.height)
        return render_view(w._p, w._cid, width, height, view, points)  # type: ignore[arg-type]

    def render(self, state: SceneState, view: str = "main",
               points: Sequence[Sequence[float]] | None = None) -> Any:
        """The state's picture as an (h, w, 3) uint8 array."""
        self.show(state)
        return self.frame(view, points)

    def png(self, state: SceneState, view: str = "main", points: Sequence[Sequence[float]] | None = None) -> bytes:
        """The state's picture as PNG bytes."""
        from llmscaffold.physics.render import encode_png

        return encode_png(self.render(state, view, points))

    def close(self) -> None:
        """Release the physics client."""
        if self._world is not None:
            self._world.close()
            self._world = None

    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def snapshot(state: SceneState, path: Path, world_config: Any = None, width: int = SNAP_W,
             height: int = SNAP_H, view: str = "main") -> str | None:
    """Render state to path (PNG); return None on success or the reason it could not be rendered."""
    try:
        renderer = Renderer(world_config, width, height)
    except Exception as exc:  # physics not installed or broken: the report goes on without images
        return f"physics unavailable ({type(exc).__name__}: {exc})"
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with renderer:
            data = renderer.png(state, view)
    except Exception as exc:  # a scene that cannot be rebuilt is reported, not fatal
        return f"{type(exc).__name__}: {exc}"
    if data[:4] != b"\x89PNG":
        return "the renderer returned no PNG"
    path.write_bytes(data)
    return None
