"""Pictures of recorded scenes (replays' frames, the viewer's snapshots), rendered here or across processes."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from llmscaffold.core.base.types import SceneState

# Below this many pictures a pool's start (forking, then building a physics world in each
# worker, ~0.3 s) costs more than the second core saves.
POOL_MIN_JOBS = 8
DEFAULT_WORKERS = 2


@dataclass(frozen=True)
class Scene:
    """A recorded state: the main view with the side view inset in its top-right corner."""

    state: SceneState


@dataclass(frozen=True)
class Pose:
    """The arm caught mid-action: the step's objects, every arm joint and every body pose as sampled."""

    state: SceneState
    joints: tuple[float, ...]
    bodies: tuple[tuple[tuple[float, ...], tuple[float, ...]], ...]


@dataclass(frozen=True)
class Still:
    """A state's main view framed on its own objects, as PNG bytes (the viewer's snapshots)."""

    state: SceneState


Job = Scene | Pose | Still


def inset(main: np.ndarray, side: np.ndarray) -> np.ndarray:
    """The side view in the main view's top-right corner, with a thin dark frame."""
    _, w, _ = main.shape
    sh, sw, _ = side.shape
    out = main.copy()
    out[4:sh + 8, w - sw - 8:w - 4] = 40
    out[6:sh + 6, w - sw - 6:w - 6] = side
    return out


class Painter:
    """One reused physics world that renders jobs, every one with the session's fixed cameras."""

    def __init__(self, world_config: Any, size: tuple[int, int], points: Sequence, side_points: Sequence):
        from llmscaffold.evals.report.snapshots import Renderer

        self.renderer = Renderer(world_config, *size)
        self.size, self.points, self.side_points = size, [tuple(p) for p in points], [tuple(p) for p in side_points]

    def paint(self, job: Job) -> Any:
        """The job's picture as an (h, w, 3) uint8 array (PNG bytes for a Still)."""
        r = self.renderer
        if isinstance(job, Still):
            return r.png(job.state)
        world = r.show(job.state)
        if isinstance(job, Scene):
            main = r.frame("main", self.points)
            return inset(main, r.frame("side", self.side_points, (self.size[0] // 3, self.size[1] // 3)))
        p, cid, robot = world._p, world._cid, world.show_arm()
        for j, v in enumerate(job.joints):
            p.resetJointState(robot.body, j, v, physicsClientId=cid)
        for b, (pos, orn) in zip(world._bodies, job.bodies):
            p.resetBasePositionAndOrientation(b, pos, orn, physicsClientId=cid)
        return r.frame("main", self.points)

    def close(self) -> None:
        """Release the physics client."""
        self.renderer.close()


_PAINTER: Painter | None = None  # one per pool process, made by its initializer


def _init(world_config: Any, size: tuple[int, int], points: Sequence, side_points: Sequence) -> None:
    global _PAINTER
    _PAINTER = Painter(world_config, size, points, side_points)


def _paint(job: Job) -> Any:
    assert _PAINTER is not None
    return _PAINTER.paint(job)


def workers_for(n_jobs: int, workers: int | None) -> int:
    """How many processes render n_jobs pictures: 1 for few, else the asked number (default 2), at most
    one per picture and per CPU (rendering is CPU-bound)."""
    from llmscaffold.core.runtime.workers import cap_workers

    if workers is not None:
        if workers < 1:
            from llmscaffold.core.base.types import UserError

            raise UserError(f"--workers must be at least 1, got {workers}")
        return cap_workers(workers, n_jobs)
    return 1 if n_jobs < POOL_MIN_JOBS else max(1, min(DEFAULT_WORKERS, os.cpu_count() or 1))


def paint_all(jobs: Sequence[Job], world_config: Any, size: tuple[int, int], points: Sequence = (),
              side_points: Sequence = (), workers: int = 1,
              progress: Callable[[int, int], None] | None = None) -> list[Any]:
    """Every job's picture, in order; the same pictures whatever the worker count (TinyRenderer is exact)."""
    import multiprocessing as mp

    out: list[Any] = []
    # a daemonic process (a pool's worker) may not start processes of its own: it renders alone
    if workers <= 1 or len(jobs) < 2 or mp.current_process().daemon:
        painter = Painter(world_config, size, points, side_points)
        try:
            for job in jobs:
                out.append(painter.paint(job))
                if progress is not None:
                    progress(len(out), len(jobs))
        finally:
            painter.close()
        return out
    from concurrent.futures import ProcessPoolExecutor

    # fork, as the session executor does: no re-import, and a script without a __main__ guard works;
    # each worker makes its own PyBullet client and never touches one this process may hold
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    chunk = max(1, len(jobs) // (workers * 4))
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init,
                             initargs=(world_config, size, list(points), list(side_points))) as pool:
        for img in pool.map(_paint, jobs, chunksize=chunk):
            out.append(img)
            if progress is not None:
                progress(len(out), len(jobs))
    return out
