"""`llmscaffold replay`: a recorded session as a captioned GIF or MP4."""

from __future__ import annotations

import argparse

from llmscaffold.core.cli.flags import Console, add_examples, add_shared, progress_on


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `replay` command."""
    p = sub.add_parser(
        "replay", help="render a recorded session as a GIF or MP4 (before/after each step, the arm's motion)",
        description="Rebuild each step's recorded scenes and render them, captioned with the action and the "
                    "tower height; in arm mode the arm's motion is re-enacted from each step's recorded start. "
                    "Writes the file --out (.gif, or .mp4 with imageio-ffmpeg).",
    )
    add_shared(p, "db")
    p.add_argument("--run", dest="run_id", metavar="RUN_ID", help="run to replay (default: the latest run)")
    p.add_argument("--session", type=int, default=None, metavar="N",
                   help="0-based session index (default: the session with the tallest tower)")
    add_shared(p, "out", out={"required": True, "metavar": "FILE"})
    p.add_argument("--size", default="640x480", metavar="WxH", help="frame size (default 640x480)")
    p.add_argument("--no-motion", action="store_true", help="before and after frames only, also in arm mode")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="processes rendering the frames (default: 2 for a long session, 1 for a short one)")
    add_shared(p, "no_progress", "quiet")
    add_examples(p, "llmscaffold replay --db llmscaffold.db --session 3 --out s3.gif",
                 "llmscaffold replay --run RUN_ID --out tallest.gif",
                 "llmscaffold replay --session 0 --no-motion --size 320x240 --out s0.mp4")
    p.set_defaults(func=run)


def _size(text: str) -> tuple[int, int]:
    from llmscaffold.core.base.types import UserError

    w, sep, h = text.lower().partition("x")
    if not (sep and w.isdigit() and h.isdigit() and 64 <= int(w) <= 4096 and 64 <= int(h) <= 4096):
        raise UserError(f"--size {text!r}: write WIDTHxHEIGHT, each 64 to 4096, e.g. 640x480")
    return int(w), int(h)


def run(args: argparse.Namespace) -> int:
    """Render the replay."""
    from pathlib import Path

    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.cli.common import run_or_latest
    from llmscaffold.core.runtime.progress import bar
    from llmscaffold.core.store import RunStore
    from llmscaffold.core.store.outputs import check_output

    size = _size(args.size)
    if Path(args.out).suffix.lower() not in (".gif", ".mp4"):
        raise UserError(f"--out {args.out} must end in .gif or .mp4")
    if not Path(args.db).exists():
        raise UserError(f"--db {args.db} does not exist; record a run first with `llmscaffold run`")
    check_output(args.out, [args.db], stores=[args.db])
    try:
        from llmscaffold.evals.report.replay import replay, tallest_session
    except ImportError as exc:  # imageio is the viz extra
        raise UserError(f"replay needs the viz extra: pip install 'llmscaffold[viz]' ({exc})") from None
    with RunStore(args.db) as store:
        run_id = run_or_latest(store, args.run_id, args.db)
        session = args.session if args.session is not None else tallest_session(store, run_id)
        if session is None:
            raise UserError(f"run {run_id} has no recorded steps to replay")
        with bar(None, "replay", unit="picture", enabled=progress_on(args)) as b:
            done = replay(store, run_id, session, Path(args.out), size, not args.no_motion, _progress(b),
                          args.workers)
    motion = f", arm motion in {done.motion_steps}" if done.motion_steps else ""
    Console(args).result(f"wrote {done.out}: run {run_id}, session {session}, {done.steps} steps{motion}, "
          f"{done.frames} frames ({done.pictures} pictures, {done.workers} process(es)) in {done.seconds:.1f} s")
    return 0


def _progress(b):
    """A (done, total) callback driving the bar, or None off a terminal."""
    from llmscaffold.core.runtime.progress import counter

    if counter(b) is None:
        return None

    def tick(done: int, total: int) -> None:
        b.total = total
        b.update_to(done)
    return tick
