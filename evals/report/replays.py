"""The report's replays: for each run, its tallest-tower session as a captioned GIF beside the report."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Sequence

from llmscaffold.evals.report.doc import Document, Heading, Image, Para

# Smaller than `llmscaffold replay`'s 640x480: the GIF is inlined in report.html, and a report of
# eight runs should stay a few megabytes and take seconds per run, not tens.
REPORT_REPLAY_SIZE = (480, 360)


def add_replays(doc: Document, store: Any, runs: Sequence[Any], out: Path, limit: int, notes: list[str],
                stem: Callable[[str], str], short: Callable[[str], str],
                progress: Callable[[int, int], None] | None = None) -> list[Path]:
    """Render each run's tallest-tower session (the first limit runs) to out/replays/*.gif; add them to doc."""
    try:
        from llmscaffold.evals.report.replay import render_session, tallest_session
    except ImportError as exc:  # imageio and Pillow are the viz extra
        notes.append(f"replays left out: they need the viz extra, pip install 'llmscaffold[viz]' ({exc})")
        return []
    written: list[Path] = []
    chosen = list(runs[:limit])
    blocks: list[Any] = []
    for i, run in enumerate(chosen):
        session = tallest_session(store, run.run_id)
        if session is None:
            continue
        steps = list(store.steps(run.run_id, session))
        path = out / "replays" / f"{stem(run.run_id)}_s{session}.gif"
        try:
            done = render_session(steps, path, run.config.world_config(), REPORT_REPLAY_SIZE)
        except Exception as exc:  # physics missing or a scene that cannot be rebuilt: the report goes on
            notes.append(f"replays left out: {type(exc).__name__}: {exc}")
            break
        written.append(path)
        tallest = max(s.height_after for s in steps)
        motion = ", the arm's motion re-enacted" if done.motion_steps else ""
        blocks += [Heading(short(run.label), 3),
                   Image(path=f"replays/{path.name}",
                         caption=f"session {session} (tallest tower {tallest}), {len(steps)} steps{motion}; "
                                 f"file replays/{path.name}")]
        if progress is not None:
            progress(i + 1, len(chosen))
    if blocks:
        doc.add(Heading("Replays", 2),
                Para("For each run, the session that built its tallest tower, step by step: the scene before and "
                     "after each action (side view inset), captioned with the action and the tower height."),
                *blocks)
    if len(runs) > limit:
        notes.append(f"replays rendered for the first {limit} runs only")
    return written
