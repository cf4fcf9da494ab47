"""Replays: a recorded session as a captioned GIF or MP4 (before and after each step, the arm's motion)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from llmscaffold.core.base.records import StepRecord
from llmscaffold.core.base.types import UserError
from llmscaffold.evals.report.replay_frames import Job, Pose, Scene, paint_all, workers_for

FORMATS = (".gif", ".mp4")
FPS = 10
HOLD_S = 1.2  # how long the before and after frames stay up
# Arm-motion frames per action, evenly spaced after its start (the arm at home there is the
# 'before' frame already): reach, grasp, carry, place, away. Each is a render, the replay's main cost.
MOTION_FRAMES = 5
SAMPLE_EVERY = 10  # simulation steps between recorded arm poses (each costs microseconds, not a render)
CAPTION_H = 64
DEFAULT_SIZE = (640, 480)


@dataclass
class Replay:
    """What a replay wrote."""

    out: Path
    frames: int
    """Frames shown at FPS (a held picture counts once per tenth of a second)."""
    steps: int
    seconds: float
    motion_steps: int
    """Steps whose arm motion was re-enacted (arm mode only)."""
    pictures: int = 0
    """Distinct scenes and arm poses rendered (a state shown twice is rendered once)."""
    workers: int = 1
    """Processes that rendered them."""


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1 has one bitmap size only
        return ImageFont.load_default()


def caption(img: np.ndarray, lines: Sequence[str]) -> np.ndarray:
    """The picture with a dark band below it holding the lines of text (drawn with Pillow)."""
    from PIL import Image, ImageDraw

    h, w, _ = img.shape
    canvas = Image.new("RGB", (w, h + CAPTION_H), (28, 30, 34))
    canvas.paste(Image.fromarray(img), (0, 0))
    draw = ImageDraw.Draw(canvas)
    font = _font(max(12, w // 45))
    for i, line in enumerate(lines[:2]):
        draw.text((10, h + 6 + i * (CAPTION_H // 2 - 2)), line, fill=(235, 235, 235), font=font)
    return np.asarray(canvas)


def _motion(world: Any, rec: StepRecord) -> list[Pose]:
    """Re-enact the step's action in arm mode from its recorded start; the arm's poses on its way."""
    world.load(rec.state_before)  # physics starts from the recorded state
    sim, robot = world._sim, world.show_arm()
    p, cid = world._p, world._cid
    joints = range(p.getNumJoints(robot.body, physicsClientId=cid))
    samples: list[Pose] = []
    step, count = sim.step, [0]

    def sampling_step(n: int = 1) -> None:
        step(n)
        count[0] += n
        if count[0] >= SAMPLE_EVERY:
            count[0] = 0
            q = tuple(s[0] for s in p.getJointStates(robot.body, joints, physicsClientId=cid))
            bodies = tuple((tuple(pos), tuple(orn)) for pos, orn in
                           (p.getBasePositionAndOrientation(b, physicsClientId=cid) for b in world._bodies))
            samples.append(Pose(rec.state_before, q, bodies))

    sim.step = sampling_step  # the World's Sim has no hook: an instance attribute shadows its method
    try:
        world.execute(rec.decision.action, "arm")
    finally:
        del sim.step
    if not samples:
        return []
    last = len(samples) - 1
    picks = dict.fromkeys(round(i * last / MOTION_FRAMES) for i in range(1, MOTION_FRAMES + 1))
    return [samples[k] for k in picks]


def _plan(steps: Sequence[StepRecord], world_config: Any, motion: bool) -> tuple[list[Job], list[tuple], int]:
    """The pictures to render (each state once), the frames (picture index, caption lines, tenths held), and
    how many steps' arm motion is among them."""
    jobs: list[Job] = []
    n_motion = 0
    seen: dict[str, int] = {}
    frames: list[tuple] = []
    hold = max(1, round(HOLD_S * FPS))

    def scene(state: Any) -> int:
        if state.state_id not in seen:
            seen[state.state_id] = len(jobs)
            jobs.append(Scene(state))
        return seen[state.state_id]

    names = steps[0].state_before.names()
    world = None
    try:
        for rec in steps:
            action = rec.decision.action
            sentence = action.sentence(rec.state_before.objects) if action is not None else "no action"
            head = f"step {rec.step + 1}/{len(steps)}: {sentence}"
            frames.append((scene(rec.state_before), (head, f"before: tower height {rec.height_before}"), hold))
            if motion and rec.mode == "arm" and action is not None:
                if world is None:
                    from llmscaffold.physics import World

                    world = World.from_state(rec.state_before, world_config)
                poses = _motion(world, rec)
                n_motion += bool(poses)
                for pose in poses:
                    frames.append((len(jobs), (head, "the arm at work (re-enacted from the recorded start)"), 1))
                    jobs.append(pose)
            fell = ", fell" if rec.fell else ""
            moved = ", moved: " + ", ".join(names[m] for m in rec.moved) if rec.moved else ""
            frames.append((scene(rec.state_after), (head, f"after: {rec.status.value}{fell}{moved}; tower height "
                                                          f"{rec.height_after}"), hold))
    finally:
        if world is not None:
            world.close()
    return jobs, frames, n_motion


def render_session(steps: Sequence[StepRecord], out: Path, world_config: Any = None,
                   size: tuple[int, int] = DEFAULT_SIZE, motion: bool = True,
                   progress: Callable[[int, int], None] | None = None, workers: int | None = None) -> Replay:
    """Write the session's steps to out (.gif or .mp4): before, arm motion (arm mode), after; captioned.

    workers: processes rendering the pictures (default: 2 for a session with many, else 1); the file is
    the same whatever the count.
    """
    from llmscaffold.evals.report.snapshots import state_points

    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise UserError(f"--out {out} must end in .gif or .mp4")
    if not steps:
        raise UserError("the session has no recorded steps to replay")
    t0 = time.perf_counter()
    # One camera for the whole session, so nothing jumps between frames
    side_points = state_points([steps[0].state_before, *(s.state_after for s in steps)])
    points = side_points  # the main view adds the arm itself
    jobs, plan, n_motion = _plan(steps, world_config, motion)
    n_workers = workers_for(len(jobs), workers)
    pictures = paint_all(jobs, world_config, size, points, side_points, n_workers, progress)
    frames = [(caption(pictures[k], lines), held) for k, lines, held in plan]
    from llmscaffold.evals.report.replay_encode import write_frames

    write_frames(out, frames, FPS)
    return Replay(out=out, frames=sum(h for _, h in frames), steps=len(steps), seconds=time.perf_counter() - t0,
                  motion_steps=n_motion,
                  pictures=len(jobs), workers=n_workers)


def replay(store: Any, run_id: str, session: int, out: Path, size: tuple[int, int] = DEFAULT_SIZE,
           motion: bool = True, progress: Callable[[int, int], None] | None = None,
           workers: int | None = None) -> Replay:
    """Replay session of run_id from the store to out."""
    info = store.run(run_id)
    sessions = [s.session_index for s in store.sessions(run_id)]
    if session not in sessions:
        have = f"0..{max(sessions)}" if sessions else "none"
        raise UserError(f"run {run_id} has no session {session} (sessions: {have})")
    steps = list(store.steps(run_id, session))
    return render_session(steps, out, info.experiment_config().world_config(), size, motion, progress, workers)


def tallest_session(store: Any, run_id: str) -> int | None:
    """The session whose tallest tower is the run's tallest (the first such), None if no steps."""
    best: tuple[int, int] | None = None
    for session, _step, _before, after in store.heights(run_id):
        if best is None or after > best[0]:
            best = (after, session)
    return None if best is None else best[1]
