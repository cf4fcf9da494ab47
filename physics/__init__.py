"""llmscaffold.physics: the PyBullet tabletop world (UR10, gripper, cubes and spheres)."""

from llmscaffold.physics.world import MODES, World

__all__ = ["MODES", "World"]
