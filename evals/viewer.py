"""The run viewer: one offline HTML page (no CDN) of runs, sessions and steps, snapshots as files beside it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Sequence

from llmscaffold.core.records import StepRecord

VIEW_SIZE = (480, 360)  # small enough that a 40-session run's pictures render in minutes, not tens


def _candidates(rec: StepRecord, model: Any) -> list[dict[str, Any]]:
    """Each candidate with what the symbolic effect model says it does: height after, what falls."""
    objects, names = rec.state_before.objects, rec.state_before.names()
    out = []
    for i, a in enumerate(rec.decision.candidates):
        row: dict[str, Any] = {"n": i + 1, "sentence": a.sentence(objects)}
        try:
            pred = model.predict(rec.state_before, a)
            falls = [names[m] for m in pred.moved if m != pred.grasped] if pred.fell else []
            row.update(height_after=pred.tower_height, status=str(pred.status.value), falls=falls,
                       fell=bool(pred.fell))
        except Exception as exc:  # a candidate the model rejects is shown with why
            row.update(error=f"{type(exc).__name__}: {exc}")
        out.append(row)
    return out


def _prompt(rec: StepRecord) -> str:
    msgs = rec.decision.messages or []
    return "\n\n".join(f"[{m.get('role', '?')}]\n{m.get('content', '')}" for m in msgs)


def step_view(rec: StepRecord, model: Any, images: dict[str, str]) -> dict[str, Any]:
    """What the page shows of one step (all text, no markup)."""
    d = rec.decision
    objects = rec.state_before.objects
    choice = None if d.choice is None else {"index": d.choice.index, "reasoning": d.choice.reasoning}
    return {
        "step": rec.step, "status": rec.status.value, "fell": rec.fell, "mode": rec.mode,
        "action": d.action.sentence(objects) if d.action is not None else None,
        "height_before": rec.height_before, "height_after": rec.height_after,
        "prompt": _prompt(rec), "raw": d.raw_response, "choice": choice, "parse_error": d.parse_error,
        "fallback": d.fallback, "candidates": _candidates(rec, model),
        "relations_before": [r.sentence(objects) for r in rec.relations_before],
        "relations_after": [r.sentence(rec.state_after.objects) for r in rec.relations_after],
        "img_before": images.get(rec.state_before.state_id), "img_after": images.get(rec.state_after.state_id),
    }


def build_viewer(store: Any, run_ids: Sequence[str], out: Path, snapshots: bool = True,
                 size: tuple[int, int] = VIEW_SIZE, progress: Callable[[int], None] | None = None) -> Path:
    """Write out/index.html and out/img/*.png for the runs; returns the page's path."""
    from llmscaffold.symbolic import EffectModel

    out = Path(out)
    (out / "img").mkdir(parents=True, exist_ok=True)
    runs, done = [], 0
    renderer = None
    try:
        for run_id in run_ids:
            info = store.run(run_id)
            cfg = info.experiment_config()
            model = EffectModel(displacement=cfg.displacement)
            if snapshots:
                from llmscaffold.evals.snapshots import Renderer

                if renderer is not None:
                    renderer.close()
                renderer = Renderer(cfg.world_config(), *size)
            sessions: dict[int, list] = {}
            for rec in store.steps(run_id):
                images: dict[str, str] = {}
                for state in (rec.state_before, rec.state_after):
                    name = f"img/{state.state_id}.png"
                    if renderer is not None and not (out / name).exists():
                        (out / name).write_bytes(renderer.png(state))
                    if renderer is not None:
                        images[state.state_id] = name
                sessions.setdefault(rec.session_index, []).append(step_view(rec, model, images))
                done += 1
                if progress is not None:
                    progress(done)
            runs.append({"id": run_id, "name": info.name, "status": str(getattr(info, "status", "")),
                         "sessions": [{"index": k, "steps": v} for k, v in sorted(sessions.items())]})
    finally:
        if renderer is not None:
            renderer.close()
    page = out / "index.html"
    page.write_text(render_page({"runs": runs}), encoding="utf-8")
    return page


def render_page(data: dict[str, Any]) -> str:
    """The page: the data as JSON in the page, drawn by the page's own script."""
    # "</" inside a script element would end it: escaped, the JSON still parses the same
    blob = json.dumps(data).replace("</", "<\\/")
    from llmscaffold.evals.viewer_page import PAGE

    return PAGE.replace("/*DATA*/null", blob, 1)
