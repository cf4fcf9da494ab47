"""Scene snapshots for reports: rebuild a recorded scene in the physics world and render it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from llmscaffold.core.types import SceneState

SNAP_W, SNAP_H = 480, 360


def snapshot(state: SceneState, path: Path, world_config: Any = None, width: int = SNAP_W,
             height: int = SNAP_H) -> str | None:
    """Render state to path (PNG); return None on success or the reason it could not be rendered."""
    try:
        from llmscaffold.physics import World
    except Exception as exc:  # physics not installed or broken: the report goes on without images
        return f"physics unavailable ({type(exc).__name__}: {exc})"
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        world = World.from_state(state, world_config)
        try:
            data = world.snapshot_png(width=width, height=height)
        finally:
            world.close()
    except Exception as exc:  # a scene that cannot be rebuilt is reported, not fatal
        return f"{type(exc).__name__}: {exc}"
    if not isinstance(data, (bytes, bytearray)) or data[:4] != b"\x89PNG":
        return "the renderer returned no PNG"
    path.write_bytes(bytes(data))
    return None
