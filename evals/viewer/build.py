"""The run viewer: one offline HTML page (no CDN) of runs, sessions and steps, snapshots as files beside it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Sequence

from llmscaffold.core.base.records import StepRecord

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
    from llmscaffold.backends.images import readable  # an image observation's picture: a line naming its hash

    msgs = rec.decision.messages or []
    return "\n\n".join(f"[{m.get('role', '?')}]\n{readable(m.get('content', ''))}" for m in msgs)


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
                 size: tuple[int, int] = VIEW_SIZE, progress: Callable[[int, int], None] | None = None,
                 max_snapshots: int | None = None, workers: int | None = None, bench: bool = True) -> Path:
    """Write out/index.html and out/img/*.png for the runs (and the store's bench results); returns the page.

    max_snapshots: render the pictures of the first N steps of each run only (None: all);
    workers: processes rendering them (default: 2 when there are many).
    """
    from llmscaffold.core.store.outputs import atomic_output, write_text_atomic
    from llmscaffold.evals.report.replay_frames import Still, paint_all, workers_for
    from llmscaffold.symbolic import EffectModel

    out = Path(out)
    (out / "img").mkdir(parents=True, exist_ok=True)
    loaded = []
    for run_id in run_ids:
        info = store.run(run_id)
        loaded.append((run_id, info, info.experiment_config(), list(store.steps(run_id))))
    # what is rendered: each state once, the first max_snapshots steps of each run
    todo: list[tuple[Any, list]] = []
    for _, _, cfg, recs in loaded:
        states: dict[str, Any] = {}
        for rec in recs[:max_snapshots] if snapshots else []:
            for state in (rec.state_before, rec.state_after):
                states.setdefault(state.state_id, state)
        todo.append((cfg, [st for sid, st in states.items() if not (out / f"img/{sid}.png").exists()]))
    total = sum(len(j) for _, j in todo) + sum(len(r) for *_, r in loaded)
    done = 0

    def tick(k: int, _n: int) -> None:
        if progress is not None:
            progress(done + k, total)

    for cfg, states in todo:
        if states:
            pngs = paint_all([Still(st) for st in states], cfg.world_config(), size,
                             workers=workers_for(len(states), workers), progress=tick)
            for st, data in zip(states, pngs):
                # whole or not at all: a file left half-written would be taken as rendered next time
                with atomic_output(out / f"img/{st.state_id}.png") as tmp:
                    tmp.write_bytes(data)
        done += len(states)
    runs = []
    for run_id, info, cfg, recs in loaded:
        model = EffectModel(displacement=cfg.displacement)
        shown = ({s.state_id for r in recs[:max_snapshots] for s in (r.state_before, r.state_after)}
                 if snapshots else set())
        sessions: dict[int, list] = {}
        for rec in recs:
            images = {sid: f"img/{sid}.png" for sid in (rec.state_before.state_id, rec.state_after.state_id)
                      if sid in shown}
            sessions.setdefault(rec.session_index, []).append(step_view(rec, model, images))
            done += 1
            tick(0, total)
        runs.append({"id": run_id, "name": info.name, "status": str(getattr(info, "status", "")),
                     "sessions": [{"index": k, "steps": v} for k, v in sorted(sessions.items())]})
    data: dict[str, Any] = {"runs": runs}
    if bench:
        from llmscaffold.evals.viewer.bench import bench_view

        data["bench"] = bench_view(store)
    page = out / "index.html"
    write_text_atomic(page, render_page(data))
    return page


# What could end the script element or start markup in it ("</script>", "<!--<script>" makes
# the HTML parser swallow the rest of the page), and the line ends old JS engines refuse in strings.
_INERT = str.maketrans({"<": "\\u003c", ">": "\\u003e", "&": "\\u0026", "\u2028": "\\u2028", "\u2029": "\\u2029"})


def inert_json(data: Any) -> str:
    """data as JSON that is inert inside a <script> element whatever its strings hold (same value parsed)."""
    # Outside strings JSON has none of these characters, so escaping them everywhere is exact.
    return json.dumps(data).translate(_INERT)


def render_page(data: dict[str, Any]) -> str:
    """The page: the data as JSON in the page, drawn by the page's own script."""
    blob = inert_json(data)
    from llmscaffold.evals.viewer.page import PAGE

    return PAGE.replace("/*DATA*/null", blob, 1)
