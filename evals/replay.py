"""Replays: a recorded session as a captioned GIF or MP4 (before and after each step, the arm's motion)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from llmscaffold.core.records import StepRecord
from llmscaffold.core.types import UserError

FORMATS = (".gif", ".mp4")
FPS = 10
HOLD_S = 1.2  # how long the before and after frames stay up
MOTION_FRAMES = 6  # arm-motion frames per action: enough to follow it, cheap enough for 30 s a session
SAMPLE_EVERY = 10  # simulation steps between recorded arm poses (each costs microseconds, not a render)
CAPTION_H = 64


@dataclass
class Replay:
    """What a replay wrote."""

    out: Path
    frames: int
    steps: int
    seconds: float
    motion_steps: int
    """Steps whose arm motion was re-enacted (arm mode only)."""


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


def _inset(main: np.ndarray, side: np.ndarray) -> np.ndarray:
    """The side view (a third as wide) in the main view's top-right corner, with a thin frame."""
    h, w, _ = main.shape
    sh, sw, _ = side.shape
    small = side
    out = main.copy()
    out[4:sh + 8, w - sw - 8:w - 4] = 40
    out[6:sh + 6, w - sw - 6:w - 6] = small
    return out


def _motion(renderer: Any, rec: StepRecord, points: list, size: tuple[int, int]) -> list[np.ndarray]:
    """Re-enact the step's action in arm mode from its recorded start; frames of the arm on its way."""
    world = renderer.world(rec.state_before)  # rebuilt: physics starts from the recorded state
    sim, robot = world._sim, world._arm()
    p, cid = world._p, world._cid
    samples: list[tuple[list[float], list[tuple]]] = []
    step, count = sim.step, [0]

    def sampling_step(n: int = 1) -> None:
        step(n)
        count[0] += n
        if count[0] >= SAMPLE_EVERY:
            count[0] = 0
            q = [s[0] for s in p.getJointStates(robot.body, range(p.getNumJoints(robot.body, physicsClientId=cid)),
                                                physicsClientId=cid)]
            samples.append((q, [p.getBasePositionAndOrientation(b, physicsClientId=cid) for b in world._bodies]))

    sim.step = sampling_step  # the World's Sim has no hook: an instance attribute shadows its method
    try:
        world.execute(rec.decision.action, "arm")
    finally:
        del sim.step
    if not samples:
        return []
    frames = []
    for k in np.linspace(0, len(samples) - 1, min(MOTION_FRAMES, len(samples))).round().astype(int):
        q, poses = samples[k]
        for j, v in enumerate(q):
            p.resetJointState(robot.body, j, v, physicsClientId=cid)
        for b, (pos, orn) in zip(world._bodies, poses):
            p.resetBasePositionAndOrientation(b, pos, orn, physicsClientId=cid)
        frames.append(renderer.frame("main", points))
    return frames


def render_session(steps: Sequence[StepRecord], out: Path, world_config: Any = None,
                   size: tuple[int, int] = (640, 480), motion: bool = True,
                   progress: Callable[[int], None] | None = None) -> Replay:
    """Write the session's steps to out (.gif or .mp4): before, arm motion (arm mode), after; captioned."""
    import imageio.v3 as iio

    from llmscaffold.evals.snapshots import Renderer, state_points
    from llmscaffold.physics.render import ARM_POINTS

    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise UserError(f"--out {out} must end in .gif or .mp4")
    if not steps:
        raise UserError("the session has no recorded steps to replay")
    t0 = time.perf_counter()
    # One camera for the whole session, so nothing jumps between frames
    side_points = state_points([steps[0].state_before, *(s.state_after for s in steps)])
    points = side_points + list(ARM_POINTS)
    hold = max(1, round(HOLD_S * FPS))
    frames: list[np.ndarray] = []
    n_motion = 0
    with Renderer(world_config, *size) as r:
        names = steps[0].state_before.names()
        for i, rec in enumerate(steps):
            action = rec.decision.action
            sentence = action.sentence(rec.state_before.objects) if action is not None else "no action"
            head = f"step {rec.step + 1}/{len(steps)}: {sentence}"
            inset = (size[0] // 3, size[1] // 3)
            before = _inset(r.render(rec.state_before, "main", points), r.frame("side", side_points, inset))
            frames += [caption(before, [head, f"before: tower height {rec.height_before}"])] * hold
            if motion and rec.mode == "arm" and action is not None:
                moving = _motion(r, rec, points, size)
                n_motion += bool(moving)
                frames += [caption(f, [head, "the arm at work (re-enacted from the recorded start)"]) for f in moving]
            fell = ", fell" if rec.fell else ""
            moved = ", moved: " + ", ".join(names[m] for m in rec.moved) if rec.moved else ""
            after = _inset(r.render(rec.state_after, "main", points), r.frame("side", side_points, inset))
            frames += [caption(after, [head, f"after: {rec.status.value}{fell}{moved}; tower height "
                                             f"{rec.height_after}"])] * hold
            if progress is not None:
                progress(i + 1)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp{out.suffix}")
    try:
        if out.suffix.lower() == ".gif":
            iio.imwrite(tmp, np.stack(frames), extension=".gif", duration=1000 // FPS, loop=0)
        else:
            # even sides: the H.264 encoder's yuv420p needs them
            h, w = frames[0].shape[0] // 2 * 2, frames[0].shape[1] // 2 * 2
            iio.imwrite(tmp, np.stack([f[:h, :w] for f in frames]), extension=".mp4", fps=FPS, codec="libx264",
                        plugin="FFMPEG", macro_block_size=1)
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    return Replay(out=out, frames=len(frames), steps=len(steps), seconds=time.perf_counter() - t0,
                  motion_steps=n_motion)


def replay(store: Any, run_id: str, session: int, out: Path, size: tuple[int, int] = (640, 480),
           motion: bool = True, progress: Callable[[int], None] | None = None) -> Replay:
    """Replay session of run_id from the store to out."""
    info = store.run(run_id)
    sessions = [s.session_index for s in store.sessions(run_id)]
    if session not in sessions:
        have = f"0..{max(sessions)}" if sessions else "none"
        raise UserError(f"run {run_id} has no session {session} (sessions: {have})")
    steps = list(store.steps(run_id, session))
    return render_session(steps, out, info.experiment_config().world_config(), size, motion, progress)


def tallest_session(store: Any, run_id: str) -> int | None:
    """The session whose tallest tower is the run's tallest (the first such), None if no steps."""
    best: tuple[int, int] | None = None
    for session, _step, _before, after in store.heights(run_id):
        if best is None or after > best[0]:
            best = (after, session)
    return None if best is None else best[1]
