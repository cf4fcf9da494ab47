"""llmscaffold.physics: the PyBullet tabletop world (UR10, gripper, cubes, spheres and the shapes of docs/shapes.md)."""

from llmscaffold.physics.world import MODES, World

__all__ = ["MODES", "World"]
