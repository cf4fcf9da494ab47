"""Static scene and objects: table, floor, pedestal, objects of every shape; random spawn placement."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from llmscaffold.core.base.types import (
    DEFAULT_PHYSICS, SPAWN_X, SPAWN_Y, TABLE_TOP_Z, TABLE_X, TABLE_Y, ObjectSpec, Pose, SceneState, UserError,
    WorldConfig, session_objects,
)
from llmscaffold.physics.constants import constants
from llmscaffold.symbolic.geometry import extents, shape_table

DT = 1.0 / 240.0
ROBOT_BASE = (0.0, 0.0, TABLE_TOP_Z)
# The solver stops iterating once its residual is this small. 1e-4 is twice as fast but lets
# resting cubes creep (2 mm in 3 s; 60 mm as maximal-coordinate bodies); 1e-6 keeps the
# creep under 0.5 mm in 3 s.
SOLVER_RESIDUAL = 1e-6
# Objects as one-link multibodies: as plain rigid bodies (maximal coordinates) steps are
# ~10% cheaper but resting objects creep much more.
MAXIMAL = False

# Gravity and the objects' and table's friction: physics/constants.py, by name (WorldConfig.physics).
FINGER_FRICTION = 1.5

RGBA: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.1, 0.1, 1), "green": (0.1, 0.7, 0.1, 1), "blue": (0.1, 0.2, 0.9, 1),
    "purple": (0.55, 0.1, 0.7, 1), "black": (0.05, 0.05, 0.05, 1), "orange": (1.0, 0.5, 0.0, 1),
    "brown": (0.5, 0.3, 0.1, 1), "light green": (0.55, 0.95, 0.5, 1),
    "dark green": (0.0, 0.35, 0.1, 1), "yellow": (0.95, 0.9, 0.1, 1), "pink": (1.0, 0.6, 0.75, 1),
    "gray": (0.5, 0.5, 0.5, 1), "white": (0.95, 0.95, 0.95, 1), "cyan": (0.1, 0.85, 0.9, 1),
    "magenta": (0.9, 0.1, 0.8, 1), "navy": (0.05, 0.05, 0.4, 1),
}
FLOOR_RGBA = (1.0, 1.0, 1.0, 0.0)  # not drawn: a plain white background (a drawn plane shows shadow-map rings)

# Spawned objects must not stand in a next/front relation by accident: reject pairs that are
# nearly aligned on one axis and within this distance on the other (relations use ~15 cm).
ALIGN_TOL = 0.06
ALIGN_RANGE = 0.25
SPAWN_GAP = 0.05  # m: least clearance between spawned footprints (a plank is 25 cm long)


def solver_iterations(n_objects: int) -> int:
    """Constraint solver iterations: 50 keep a 10-cube tower still; 16 cubes need 150."""
    return 50 if n_objects <= 10 else 150


def configure(p: Any, cid: int, n_objects: int = 5, physics: str = DEFAULT_PHYSICS) -> None:
    """Gravity, step and solver settings of a fresh simulation."""
    p.setGravity(0, 0, -constants(physics).gravity, physicsClientId=cid)
    p.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=solver_iterations(n_objects),
                                solverResidualThreshold=SOLVER_RESIDUAL,
                                deterministicOverlappingPairs=1, physicsClientId=cid)


def build_static(p: Any, cid: int, physics: str = DEFAULT_PHYSICS) -> int:
    """Floor, table and the robot's pedestal; returns the table's body id."""
    floor = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
    floor = p.createMultiBody(0, floor, -1, (0, 0, 0), physicsClientId=cid)
    # The renderer draws a bare plane as a checkerboard, which outshouts the objects in every picture.
    p.changeVisualShape(floor, -1, textureUniqueId=-1, rgbaColor=FLOOR_RGBA, physicsClientId=cid)
    half = ((TABLE_X[1] - TABLE_X[0]) / 2, (TABLE_Y[1] - TABLE_Y[0]) / 2, TABLE_TOP_Z / 2)
    centre = ((TABLE_X[0] + TABLE_X[1]) / 2, (TABLE_Y[0] + TABLE_Y[1]) / 2, TABLE_TOP_Z / 2)
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(0.8, 0.7, 0.55, 1),
                              physicsClientId=cid)
    table = p.createMultiBody(0, col, vis, centre, physicsClientId=cid)
    c = constants(physics)
    p.changeDynamics(table, -1, lateralFriction=c.table_friction, rollingFriction=c.table_rolling,
                     spinningFriction=c.table_spinning, physicsClientId=cid)
    ped_half = (0.1, 0.1, TABLE_TOP_Z / 2)
    pvis = p.createVisualShape(p.GEOM_BOX, halfExtents=ped_half, rgbaColor=(0.3, 0.3, 0.3, 1),
                               physicsClientId=cid)
    p.createMultiBody(0, -1, pvis, (ROBOT_BASE[0], ROBOT_BASE[1], TABLE_TOP_Z / 2),
                      physicsClientId=cid)
    return table


def bounds(spec: ObjectSpec, orientation: Sequence[float]) -> tuple[float, ...]:
    """How far the object reaches from its centre along the world axes: (-x, +x, -y, +y, -z, +z).
    Cubes and spheres: half their size every way, whatever their orientation (as always here)."""
    if spec.shape == "cube" or spec.shape == "sphere":
        return (spec.size / 2,) * 6
    return extents(spec, orientation)


def _new_shape(p: Any, cid: int, spec: ObjectSpec, rgba) -> tuple[int, int]:
    """Collision and visual shapes of a cylinder (primitive), plank or tall box (box primitive) or a
    cone (trimesh's convex mesh, its centre of mass at the body origin)."""
    if spec.shape == "cylinder":
        r = spec.size / 2
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=r, height=spec.size, physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_CYLINDER, radius=r, length=spec.size, rgbaColor=rgba, physicsClientId=cid)
    elif spec.shape == "cone":
        mesh = shape_table(spec.shape, spec.size, spec.mass).mesh
        verts = mesh.vertices.tolist()
        col = p.createCollisionShape(p.GEOM_MESH, vertices=verts, physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_MESH, vertices=verts, indices=mesh.faces.reshape(-1).tolist(),
                                  rgbaColor=rgba, physicsClientId=cid)
    else:
        half = spec.half_extents
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=cid)
    return col, vis


def create_object(p: Any, cid: int, spec: ObjectSpec, pose: Pose, physics: str = DEFAULT_PHYSICS) -> int:
    """One dynamic object at the pose (its centre of mass there); returns its body id."""
    rgba = RGBA[spec.color]
    half = spec.size / 2
    if spec.shape == "cube":
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=(half,) * 3, physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=(half,) * 3, rgbaColor=rgba,
                                  physicsClientId=cid)
    elif spec.shape == "sphere":
        col = p.createCollisionShape(p.GEOM_SPHERE, radius=half, physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_SPHERE, radius=half, rgbaColor=rgba, physicsClientId=cid)
    else:
        col, vis = _new_shape(p, cid, spec, rgba)
    body = p.createMultiBody(spec.mass, col, vis, pose.position, pose.orientation,
                             useMaximalCoordinates=MAXIMAL, physicsClientId=cid)
    c = constants(physics)
    p.changeDynamics(body, -1, lateralFriction=c.object_friction, spinningFriction=c.spinning,
                     rollingFriction=c.rolling_of(spec.shape), physicsClientId=cid)
    if spec.shape not in ("cube", "sphere"):  # mass properties from trimesh (a mesh's are a box's otherwise)
        p.changeDynamics(body, -1, localInertiaDiagonal=shape_table(spec.shape, spec.size, spec.mass).inertia,
                         physicsClientId=cid)
    return body


def _aligned(a: np.ndarray, b: np.ndarray) -> bool:
    dx, dy = abs(a[0] - b[0]), abs(a[1] - b[1])
    return min(dx, dy) < ALIGN_TOL and max(dx, dy) < ALIGN_RANGE


def _clear(xy: np.ndarray, spec: ObjectSpec, placed: list[np.ndarray], objects: Sequence[ObjectSpec]) -> bool:
    """Whether upright footprints keep SPAWN_GAP apart (always so for cubes and spheres min_spacing apart)."""
    a = bounds(spec, (0.0, 0.0, 0.0, 1.0))
    for o, other in zip(placed, objects):
        b = bounds(other, (0.0, 0.0, 0.0, 1.0))
        if abs(xy[0] - o[0]) < a[0] + b[0] + SPAWN_GAP and abs(xy[1] - o[1]) < a[2] + b[2] + SPAWN_GAP:
            return False
    return True


def spawn_poses(rng: np.random.Generator, objects: Sequence[ObjectSpec],
                min_spacing: float, max_tries: int = 200) -> tuple[Pose, ...]:
    """Random resting poses in the spawn area, spaced apart, with no accidental relations;
    every shape in its canonical pose (docs/shapes.md)."""
    n = len(objects)
    for _ in range(max_tries):
        placed: list[np.ndarray] = []
        for k in range(n):
            for _ in range(200):
                xy = np.array([rng.uniform(*SPAWN_X), rng.uniform(*SPAWN_Y)])
                if (all(np.hypot(*(xy - o)) >= min_spacing and not _aligned(xy, o) for o in placed)
                        and _clear(xy, objects[k], placed, objects)):
                    placed.append(xy)
                    break
            else:
                break
        if len(placed) == n:
            return tuple(
                Pose(position=(float(xy[0]), float(xy[1]), TABLE_TOP_Z + bounds(spec, (0.0, 0.0, 0.0, 1.0))[4]))
                for xy, spec in zip(placed, objects)
            )
    raise UserError(
        f"cannot place {n} objects {min_spacing} m apart in the spawn area "
        f"x {SPAWN_X}, y {SPAWN_Y}; use fewer objects or a smaller min_spacing"
    )


def initial_state(config: WorldConfig, seed: int, rng: np.random.Generator | None = None) -> SceneState:
    """The scene World.reset(seed) builds, computed without a simulator (objects, order and poses).

    rng: the Generator seeded with `seed` to draw the poses from (World.reset keeps drawing from it).
    """
    seed = int(seed)
    objects = tuple(config.objects)
    if config.object_order == "random":
        # a stream of its own, so the poses drawn from the seed stay those of a fixed order
        order = np.random.default_rng([seed, 2]).permutation(len(objects))
        objects = session_objects(objects, [int(i) for i in order])
    poses = spawn_poses(np.random.default_rng(seed) if rng is None else rng, objects, config.min_spacing)
    return SceneState(objects=objects, poses=poses)


def on_table(pose: Pose, spec: ObjectSpec) -> bool:
    """True if the object rests on or above the table top, inside its edges."""
    x, y, z = pose.position
    return (TABLE_X[0] <= x <= TABLE_X[1] and TABLE_Y[0] <= y <= TABLE_Y[1]
            and z >= TABLE_TOP_Z + bounds(spec, pose.orientation)[4] - 0.01)


def yaw_of(orientation: Sequence[float]) -> float:
    """Yaw (about world z) of a quaternion (x, y, z, w), modulo a quarter turn for cubes."""
    x, y, z, w = orientation
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
