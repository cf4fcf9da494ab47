"""The tabletop World: one PyBullet client, one Generator, three ways to execute an action."""

from __future__ import annotations

import functools
import math
import time
from typing import Any, Literal

import numpy as np

from llmscaffold.core.base.types import (
    TABLE_TOP_Z, TABLE_X, TABLE_Y, Action, Outcome, OutcomeStatus, SceneState, UserError, WorldConfig,
)
from llmscaffold.physics import placement as pl
from llmscaffold.physics.kinematics import IK_POS_TOL, down_rotation
from llmscaffold.physics.robot import Robot, Sim
from llmscaffold.physics.scene import (
    DT, bounds, build_static, configure, create_object, initial_state, on_table, yaw_of,
)
from llmscaffold.symbolic.geometry import GRIP_MAX_WIDTH, inner_radius, too_wide

Mode = Literal["kinematic", "arm", "symbolic"]
MODES = ("kinematic", "arm", "symbolic")
# The arm never places exactly centred; neither do we: a small offset of the release point
# (drawn from the world's Generator) also keeps a cube from balancing on a sphere, which
# only an exactly centred placement does in the simulator.
JITTER = (0.004, 0.008)
# Object widths a world takes: the parallel-jaw gripper's fingers reach 1.5 cm below the grasp
# point (narrower objects slip under them) and open 2 x 4.5 cm (symbolic.geometry.GRIP_MAX_WIDTH:
# wider ones are too_wide to grasp, but stand on the table as targets, up to MAX_SIZE).
MIN_SIZE, MAX_SIZE = 0.02, 0.15
PENETRATION = 0.004  # resting contacts overlap by a millimetre or so; more is an error


def _pybullet():
    """Import pybullet (heavy: only when a world is made) without its build-time banner."""
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    import os

    # The C extension prints "pybullet build time: ..." on import, straight to the file
    # descriptors; silence them for the import only, so CLI output stays clean.
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        import pybullet
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
    return pybullet


class World:
    """A PyBullet tabletop with a UR10, cubes and spheres; deterministic given seed and actions."""

    def __init__(self, config: WorldConfig | None = None):
        p = _pybullet()
        self.config = config if config is not None else WorldConfig()
        for o in self.config.objects:
            if not MIN_SIZE <= o.size <= MAX_SIZE:
                raise UserError(f"the {o.name} is {o.size} m wide; a world takes objects from "
                                f"{MIN_SIZE} to {MAX_SIZE} m (the gripper closes on those up to "
                                f"{GRIP_MAX_WIDTH} m): choose a size in that range")
        self._given = tuple(self.config.objects)  # what reset draws from (load() replaces config's)
        self._p = p
        self._cid = p.connect(p.DIRECT)
        if self._cid < 0:
            raise RuntimeError("could not start a PyBullet DIRECT client")
        self._sim = Sim(p, self._cid)
        self._robot: Robot | None = None
        self._built = False
        self._bodies: list[int] = []
        self.rng = np.random.default_rng(0)
        self.seed: int | None = None
        self._put: SceneState | None = None  # the state put_back last checked, and its seed
        self._put_seed = 0

    # -- building ----------------------------------------------------------------------
    def reset(self, seed: int) -> SceneState:
        """Rebuild table, robot and objects; objects at random spaced poses drawn from seed
        (and, with object_order random, which object takes which index)."""
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        start = initial_state(self.config.model_copy(update={"objects": self._given}), self.seed, self.rng)
        self.config = self.config.model_copy(update={"objects": start.objects})
        self._build(start)
        return self.state()

    @classmethod
    def from_state(cls, state: SceneState, config: WorldConfig | None = None,
                   seed: int | None = None) -> "World":
        """A world holding exactly the recorded poses (rebuilt from scratch, not restored)."""
        if config is not None and not _same_objects(config, state):
            raise UserError("the config's objects differ from the state's objects; "
                            "pass a config with the same objects or none")
        world = cls(config or WorldConfig(objects=state.objects))
        world.load(state, seed)
        return world

    def load(self, state: SceneState, seed: int | None = None) -> SceneState:
        """Rebuild this world (same client) to hold exactly the state; as from_state, but reused."""
        _check_rebuildable(state)
        if tuple(self.config.objects) != tuple(state.objects):
            self.config = self.config.model_copy(update={"objects": state.objects})
        self.seed = int(state.state_id, 16) if seed is None else int(seed)
        self.rng = np.random.default_rng(self.seed)
        self._build(state)
        return self.state()

    def _build(self, state: SceneState) -> None:
        p, cid = self._p, self._cid
        p.resetSimulation(physicsClientId=cid)
        configure(p, cid, len(state.objects), self.config.physics)
        self._sim.steps = 0
        self._table = build_static(p, cid, self.config.physics)
        # The arm is loaded on first use: kinematic and symbolic worlds never step it, and an
        # idle multibody costs a third of every simulation step.
        self._robot = None
        self._built = True
        self._bodies = [create_object(p, cid, o, pose, self.config.physics) for o, pose in zip(state.objects, state.poses)]

    def put_back(self, state: SceneState) -> None:
        """Move every object to the state's pose, at rest, as load(state) would, without rebuilding.

        For a state with this world's objects (in the same order), no arm loaded, and every
        orientation the identity or a shape's rest in quarter turns (_resets_as_created: PyBullet
        may store another quaternion a bit differently when a body is moved than when it is
        made); anything else loads. Each body's collision object leaves the world and comes back (a
        filter reset), which drops its contact caches, so what follows is step for step what
        follows load(state) (tests/physics/test_physics_put_back.py compares the poses bit for
        bit). Costs microseconds where a load costs milliseconds. The Generator is reseeded as load does.
        """
        if (not self._built or self._robot is not None or tuple(self.config.objects) != tuple(state.objects)
                or not all(_resets_as_created(pose.orientation) for pose in state.poses)):
            self.load(state)
            return
        if state is not self._put:  # the same state again (each candidate of an item): checked once
            _check_rebuildable(state)
            self._put, self._put_seed = state, int(state.state_id, 16)
        p, cid = self._p, self._cid
        for body, pose in zip(self._bodies, state.poses):
            p.resetBasePositionAndOrientation(body, pose.position, pose.orientation, physicsClientId=cid)
            p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=cid)
            # in the world's order, as load creates them: the collision objects' order decides the solver's
            p.setCollisionFilterGroupMask(body, -1, 1, -1, physicsClientId=cid)
        self._sim.steps = 0
        self.seed = self._put_seed
        self.rng = np.random.default_rng(self.seed)

    def state(self) -> SceneState:
        """The scene as it is now."""
        self._require_built()
        return SceneState(objects=self.config.objects, poses=pl.read_poses(self._sim, self._bodies))

    def show_arm(self) -> Robot:
        """The arm, loaded at home if this world has none yet (pictures show it; physics then steps it too)."""
        self._require_built()
        return self._arm()

    def _arm(self) -> Robot:
        if self._robot is None:
            self._robot = Robot(self._sim)
        return self._robot

    def _require_built(self) -> None:
        if not self._built:
            raise UserError("the world is empty: call reset(seed) or use World.from_state(state)")

    # -- acting ------------------------------------------------------------------------
    def execute(self, action: Action, mode: Mode = "kinematic", seed: int | None = None) -> Outcome:
        """Carry out the action in the given mode; failures come back as an Outcome status.

        seed: draw this action's randomness (the release jitter) from its own Generator, so the
        outcome depends on the scene, the action and the seed only, not on earlier actions;
        None draws from the world's Generator (seeded by reset/load) and advances it.
        """
        if mode not in MODES:
            raise UserError(f"unknown mode {mode!r}; use one of: {', '.join(MODES)}")
        if not isinstance(action, Action):
            raise UserError(f"expected an Action, got {type(action).__name__}")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise UserError(f"an action seed is a non-negative integer, got {seed!r}")
        self._require_built()
        t0, steps0 = time.perf_counter(), self._sim.steps
        before = self.state()

        def outcome(status: OutcomeStatus, detail: str = "", after: SceneState | None = None,
                    moved: tuple[int, ...] = (), fell: bool = False) -> Outcome:
            return Outcome(status=status, state_after=after or before, moved=moved, fell=fell,
                           sim_steps=self._sim.steps - steps0, mode=mode, detail=detail,
                           wall_s=time.perf_counter() - t0)

        n = len(before.objects)
        if action.source >= n or action.target >= n:
            return outcome(OutcomeStatus.invalid, f"object index out of range for {n} objects")
        if mode == "symbolic":
            return self._symbolic(before, action, outcome)
        for idx in (action.source, action.target):
            if not on_table(before.poses[idx], before.objects[idx]):
                return outcome(OutcomeStatus.off_table,
                               f"the {before.objects[idx].name} is off the table")
        # Drawn before anything can fail, so every mode consumes the Generator alike.
        rng = self.rng if seed is None else np.random.default_rng(int(seed))
        radius = rng.uniform(*JITTER)
        angle = rng.uniform(0.0, 2 * math.pi)
        grasped = _top_of(before, action.source)
        tgt = before.poses[action.target].position
        d = self.config.displacement
        offset = {"top": (0.0, 0.0), "next": (0.0, d), "front": (d, 0.0)}[action.position]
        spot = (tgt[0] + offset[0], tgt[1] + offset[1])
        if not (TABLE_X[0] < spot[0] < TABLE_X[1] and TABLE_Y[0] < spot[1] < TABLE_Y[1]):
            # The robot does not let go beyond the edge (the symbolic model agrees).
            return outcome(OutcomeStatus.off_table,
                           f"the release point {np.round(spot, 3).tolist()} is beyond the table")
        release_xy = (spot[0] + radius * math.cos(angle), spot[1] + radius * math.sin(angle))
        if too_wide(before.objects[grasped], before.poses[grasped].orientation):
            return outcome(OutcomeStatus.too_wide, f"the {before.objects[grasped].name} is wider than the "
                           f"gripper opens ({GRIP_MAX_WIDTH} m) whichever way it turns")
        try:
            if mode == "kinematic":
                if self._robot is not None:  # an earlier arm action left it over the scene
                    self._robot.reset_home()
                status, detail, release = self._kinematic(before, grasped, release_xy)
            else:
                from llmscaffold.physics.arm import pick_and_place

                status, detail, release = pick_and_place(
                    self._sim, self._arm(), self._bodies, before, grasped, release_xy)
        except self._p.error as exc:  # a simulator failure must not end the session
            return outcome(OutcomeStatus.invalid, f"simulator error: {exc}")
        after = self.state()
        moved, fell, off = pl.judge(before, after, grasped, release)
        if off and status == OutcomeStatus.ok:
            status = OutcomeStatus.off_table
            detail = "pushed off the table: " + ", ".join(before.objects[i].name for i in off)
        return outcome(status, detail, after, moved, fell)

    def _reach(self, grasp: np.ndarray, release: np.ndarray) -> str:
        """Empty if the arm can reach both poses, else why not."""
        for label, pt in (("grasp", grasp), ("release", release)):
            if not _reachable(*(float(c) for c in pt)):
                return f"the {label} point {np.round(pt, 3).tolist()} is out of the arm's reach"
        return ""

    def _kinematic(self, before: SceneState, grasped: int, release_xy: tuple[float, float]
                   ) -> tuple[OutcomeStatus, str, tuple[float, float, float] | None]:
        spec, pose = before.objects[grasped], before.poses[grasped]
        yaw = yaw_of(pose.orientation)
        z = pl.landing_z(self._sim, spec, release_xy, yaw, skip=self._bodies[grasped],
                         orientation=pose.orientation) + pl.RELEASE_GAP
        release = (release_xy[0], release_xy[1], z)
        why = self._reach(np.array(pose.position), np.array(release))
        if why:
            return OutcomeStatus.unreachable, why, None
        self._p.resetBasePositionAndOrientation(self._bodies[grasped], release, pose.orientation,
                                                physicsClientId=self._cid)
        self._p.resetBaseVelocity(self._bodies[grasped], (0, 0, 0), (0, 0, 0),
                                  physicsClientId=self._cid)
        pl.settle(self._sim, self._bodies)
        return OutcomeStatus.ok, "", release

    def _symbolic(self, before: SceneState, action: Action, outcome: Any) -> Outcome:
        try:
            from llmscaffold.symbolic import EffectModel
        except ImportError as exc:
            raise UserError("symbolic mode needs llmscaffold.symbolic.EffectModel, "
                            f"which is not available: {exc}") from None
        try:
            pred = EffectModel(displacement=self.config.displacement).predict(before, action)
        except UserError as exc:  # e.g. a scene the symbolic reading rejects
            return outcome(OutcomeStatus.invalid, f"symbolic model: {exc}")
        pl.set_poses(self._sim, self._bodies, pred.state_after.poses)
        return outcome(OutcomeStatus(pred.status), "", pred.state_after, tuple(pred.moved),
                       bool(pred.fell))

    def simulate(self, seconds: float) -> SceneState:
        """Let physics run for a while with nothing acting (to check what stays put)."""
        self._require_built()
        if not (0 <= seconds <= 60):
            raise UserError(f"simulate seconds must be between 0 and 60, got {seconds}")
        self._sim.step(int(round(seconds / DT)))
        return self.state()

    # -- output and lifetime -----------------------------------------------------------
    def snapshot_png(self, path: str | None = None, width: int = 640, height: int = 480) -> bytes:
        """A PNG picture of the scene (TinyRenderer, headless); also written to path if given."""
        from llmscaffold.physics.render import encode_png

        data = encode_png(self.rgb(width, height))
        if path is not None:
            with open(path, "wb") as fh:
                fh.write(data)
        return data

    def rgb(self, width: int = 640, height: int = 480) -> np.ndarray:
        """The scene's main view as an (h, w, 3) uint8 array (the picture snapshot_png encodes)."""
        from llmscaffold.physics.render import render_view

        self._require_built()
        return render_view(self._p, self._cid, width, height)

    @property
    def sim_steps(self) -> int:
        """Physics steps simulated since the last build."""
        return self._sim.steps

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self._cid is not None and self._cid >= 0:
            try:
                self._p.disconnect(physicsClientId=self._cid)
            except self._p.error:
                pass
            self._cid = -1
            self._robot = None
            self._built = False

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # a forgotten close() must not leak a client
        try:
            self.close()
        except Exception:
            pass


@functools.lru_cache(maxsize=1)
def _exact_orientations() -> frozenset[tuple[float, float, float, float]]:
    """The identity and every shape's named rests turned by quarter turns: the orientations put_back moves to."""
    from llmscaffold.core.base.shapes import REST_POSES, rest_orientation

    quarter = (0.0, math.pi / 2, math.pi, -math.pi / 2, 3 * math.pi / 2)
    return frozenset({(0.0, 0.0, 0.0, 1.0)} | {rest_orientation(shape, rest, yaw) for shape, rests in REST_POSES.items()
                                               for rest in rests for yaw in quarter})


def _resets_as_created(orientation: tuple[float, float, float, float]) -> bool:
    """Whether a body moved to this orientation goes on bit for bit as one made in it.

    PyBullet turns the quaternion into a matrix and back on one of the two paths, which changes
    its last bits where the components are not exact in binary, and reading the pose back does
    not always show it (a rolled cylinder's pose read alike and then moved differently). The
    identity and the shapes' rests in quarter turns, which generated scenes use, go on alike (the
    2,000 shipped items' labels and tests/physics/test_physics_put_back.py); for others it loads.
    """
    return tuple(orientation) in _exact_orientations()


@functools.lru_cache(maxsize=4096)
def _reachable(x: float, y: float, z: float) -> bool:
    """Whether the tool reaches the point pointing down, from home (a grasp point comes back for
    every candidate action on the same scene: the IK is asked once)."""
    return bool(Robot.kinematics().ik(np.array((x, y, z)), down_rotation(0.0), Robot.home())[1] <= IK_POS_TOL)


def _top_of(state: SceneState, source: int) -> int:
    """The object a grasp aimed at source takes: the top of its stack. Scenes with shapes beyond
    cubes and spheres are read by the symbolic layer (footprints, tilted faces), as it predicts."""
    if all(o.shape in ("cube", "sphere") for o in state.objects):
        return pl.top_of_stack(state, source)
    from llmscaffold.symbolic import SceneGraph

    try:
        return SceneGraph.from_state(state).top_of(source)
    except UserError:  # a scene the symbolic reading refuses: the physics' own reading
        return pl.top_of_stack(state, source)


def _same_objects(config: WorldConfig, state: SceneState) -> bool:
    """Whether the state holds the config's objects (in some session's order, if it draws one)."""
    if config.object_order == "fixed":
        return tuple(config.objects) == tuple(state.objects)
    n = len(config.objects)
    if len(state.objects) != n:
        return False
    # a session's objects are the given ones permuted, colours kept by index
    key = lambda o: (o.shape, o.size, o.mass)  # noqa: E731
    colors_match = all(a.color == b.color for a, b in zip(config.objects, state.objects))
    return colors_match and sorted(map(key, config.objects)) == sorted(map(key, state.objects))


def _check_rebuildable(state: SceneState) -> None:
    """Refuse poses that would start the simulation inside something (it would explode)."""
    pos = [np.array(p.position) for p in state.poses]
    names = state.names()
    for i, (o, p) in enumerate(zip(state.objects, pos)):
        inside_x = TABLE_X[0] < p[0] < TABLE_X[1] and TABLE_Y[0] < p[1] < TABLE_Y[1]
        below = bounds(o, state.poses[i].orientation)[4]  # centre above the lowest point
        if inside_x and p[2] < TABLE_TOP_Z + below - PENETRATION and p[2] > below:
            raise UserError(f"the {names[i]} at z={p[2]:.3f} is inside the table (its top is "
                            f"at {TABLE_TOP_Z}); put it at z >= {TABLE_TOP_Z + below:.3f}")
        if p[2] < below - PENETRATION:
            raise UserError(f"the {names[i]} at z={p[2]:.3f} is below the floor")
        for j in range(i):
            # balls inside each object must not overlap (half the width; a quarter for a cone)
            gap = float(np.linalg.norm(p - pos[j])) - inner_radius(o) - inner_radius(state.objects[j])
            if gap < -PENETRATION:
                raise UserError(f"the {names[i]} and the {names[j]} overlap by {-gap * 1000:.0f} mm; "
                                "move them apart")
