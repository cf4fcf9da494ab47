"""llmscaffold.physics: the PyBullet tabletop world (UR10, gripper, cubes and spheres)."""
