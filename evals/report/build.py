"""`llmscaffold report`: figures, a Markdown report and a self-contained HTML page from a run store."""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from llmscaffold.core.base.types import UserError
from llmscaffold.core.store.outputs import write_text_atomic
from llmscaffold.evals.experiments.faithful import Faithfulness, check_faithful, initial_states, sampler_for
from llmscaffold.evals.experiments.metrics import RunMetrics, compute_metrics
from llmscaffold.evals.experiments.paper import PAPER
from llmscaffold.evals.report import plots
from llmscaffold.evals.report.doc import Document, Gallery, Heading, Image, Para, tables, to_html, to_markdown
from llmscaffold.evals.report.sections import (
    LoadedRun, faithfulness_step_tables, faithfulness_table, heights_table, new_set_table, reach_table, reference_table,
    significance_table, sphere_order_table, summary_table,
)
from llmscaffold.evals.report.snapshots import snapshot

# Pairs of presets the paper compares across runs (its Fig. 3, Fig. 5 and Fig. 6).
COMPARISONS: tuple[tuple[str, str, str], ...] = (
    ("exp2", "exp4", "Prompt variants: interesting (exp2) vs novel (exp4)"),
    ("exp3", "exp5", "Object sets: 5 cubes (exp3) vs 4 cubes + 1 sphere (exp5)"),
    ("exp6a", "exp6b", "Tower prompt: 5 cubes (exp6a) vs 4 cubes + 1 sphere (exp6b)"),
    ("exp6a", "exp6a-ask", "Asking for another set: 5 cubes, forced choice (exp6a) vs may ask (exp6a-ask)"),
    ("exp6b", "exp6b-ask", "Asking for another set: 4 cubes + 1 sphere, forced choice (exp6b) vs may ask (exp6b-ask)"),
)


class ReportOptions(BaseModel):
    """What goes into a report."""

    model_config = ConfigDict(extra="forbid")

    run_ids: list[str] | None = None
    """Runs to report (None: every run in the store with at least one step)."""
    snapshots: bool = True
    """Render scene snapshots of notable steps (needs the physics world)."""
    max_snapshot_runs: int = Field(8, ge=0)
    """Render snapshots (and replays) for at most this many runs."""
    replays: bool = True
    """Embed a replay (GIF) of each run's tallest-tower session; only with snapshots (both need physics)."""
    exact: bool = True
    """Compare random runs with the exact symbolic reach probability."""
    exact_steps: int = Field(10, ge=1)
    """Compare reach by each step up to this one (or the run's last, if fewer)."""
    exact_states: int = Field(1, ge=1)
    """Initial scenes the exact value is computed on (the first sessions')."""
    exact_max_objects: int | None = Field(None, ge=2)
    """Skip the exact value for scenes with more objects (None: never; 5 cubes take seconds)."""
    n_boot: int = Field(1000, ge=100)
    """Bootstrap resamples per interval."""
    seed: int = 0
    """Seed of the bootstrap."""
    title: str = "llmscaffold report"
    """The report's title, its first line."""
    preface: list[str] = Field(default_factory=list)
    """Paragraphs before everything else (e.g. which model `reproduce` ran on)."""


class ReportResult(BaseModel):
    """Where a report was written."""

    model_config = ConfigDict(extra="forbid")

    markdown: Path
    """report.md"""
    html: Path
    """report.html (self-contained)."""
    figures: list[Path]
    """PNG figures (an SVG lies beside each)."""
    runs: list[str]
    """Run ids reported."""
    faithfulness: list[Faithfulness] = Field(default_factory=list)
    """Random-baseline checks made."""
    notes: list[str] = Field(default_factory=list)
    """Things left out, and why."""
    replays: list[Path] = Field(default_factory=list)
    """Replay GIFs written (one per run, its tallest-tower session)."""
    tables: list[dict[str, Any]] = Field(default_factory=list)
    """The report's tables as the Markdown shows them (report_doc.tables), for --json."""


Progress = Callable[[str, int, int], None]
"""Told (stage, done, total) as a report's parts are made."""


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "run"


def file_stem(run_id: str) -> str:
    """A file name for a run's figures: its id made safe, at most 60 characters, and a hash of the
    exact id, so that ids differing only in characters the slug drops ('x y', 'x_y') never collide."""
    return f"{_slug(run_id)[:48].rstrip('_.-') or 'run'}-{hashlib.sha256(run_id.encode()).hexdigest()[:10]}"


def task_key(run: LoadedRun) -> str:
    """What a run ran, whatever its label: experiment, objects, positions, weights, displacement."""
    cfg = run.config
    task = {
        "experiment": run.experiment, "objects": [[o.shape, o.size, o.mass] for o in cfg.objects],
        "positions": list(cfg.positions), "weights": cfg.weights(), "displacement": cfg.displacement,
    }
    return json.dumps(task, sort_keys=True)


def _short(text: str, limit: int = 80) -> str:
    # headings, titles and legends show a label; a 5,000-character one would make a figure
    # too large to draw
    return text if len(text) <= limit else text[: limit - 3] + "..."


def experiment_of(config: Any) -> str:
    """The experiment a run belongs to: its name, without the '-random' that `run exp2 --policy random` adds."""
    name, suffix = str(config.name), f"-{config.policy}"
    return name[: -len(suffix)] if name.endswith(suffix) and len(name) > len(suffix) else name


def run_label(config: Any) -> str:
    """'exp3 random', 'exp3 llm gpt-3.5-turbo', 'exp4 llm gpt-3.5-turbo novel'."""
    parts = [experiment_of(config), config.policy]
    if config.policy == "llm":
        parts.append(config.model)
        preset = _preset_variant(experiment_of(config))
        if preset is None or config.variant != preset:
            parts.append(config.variant)
    return " ".join(parts)


def _preset_variant(name: str) -> str | None:
    try:
        from llmscaffold.core.presets import PRESETS
    except ImportError:  # pragma: no cover - presets ship with core
        return None
    p = PRESETS.get(name)
    return p.config.variant if p else None


def load_runs(store: Any, run_ids: Sequence[str] | None = None) -> tuple[list[LoadedRun], list[str]]:
    """Metrics of the chosen runs (streamed from the store) and notes on runs left out."""
    infos = store.runs()
    if run_ids:
        known = {i.run_id: i for i in infos}
        missing = [r for r in run_ids if r not in known]
        if missing:
            hint = ", ".join(list(known)[-5:]) or "none"
            raise UserError(f"no run {missing[0]!r} in {store.path}; runs there: {hint}")
        infos = [known[r] for r in run_ids]
    loaded, notes, seen = [], [], set()
    for info in infos:
        if info.n_steps == 0:
            notes.append(f"run {info.run_id} has no recorded steps; left out")
            continue
        try:
            cfg = info.experiment_config()
        except Exception as exc:
            notes.append(f"run {info.run_id}: its config cannot be read ({exc}); left out")
            continue
        label = run_label(cfg)
        if label in seen:
            label = f"{label} ({info.run_id[-6:]})"
        seen.add(label)
        tallest = _tallest(cfg)
        metrics = compute_metrics(store.steps(info.run_id), run_id=info.run_id, label=label, tallest_possible=tallest)
        loaded.append(LoadedRun(
            run_id=info.run_id, experiment=experiment_of(cfg), policy=cfg.policy, model=cfg.model if cfg.policy == "llm" else "",
            variant=cfg.variant, mode=cfg.mode, objects=cfg.objects_text(), positions=", ".join(cfg.positions),
            config=cfg, metrics=metrics,
        ))
    return loaded, notes


def _tallest(cfg: Any) -> int:
    from llmscaffold.symbolic import tallest_possible

    return int(tallest_possible(cfg.objects))


def _figures(doc: Document, runs: list[RunMetrics], out: Path, name: str, title: str,
             rng: np.random.Generator, n_boot: int, exact: dict[str, list[float]],
             methods: dict[str, str] | None = None) -> list[Path]:
    figs_dir = out / "figures"
    made = []
    specs = [
        ("heights", plots.height_distributions(runs, f"{title}: tallest tower after each step"),
         "Share of sessions by the tallest tower standing after each step (bars: runs, colours: heights)."),
        ("mean", plots.mean_height_curves(runs, rng, f"{title}: average height", n_boot=n_boot),
         "Mean tallest tower per step with 95% bootstrap bands."),
        ("reach", plots.reach_curves(runs, exact, f"{title}: sessions with the tallest tower", methods),
         "Share of sessions that had built the tallest possible tower by each step (dashed: the random "
         "policy's exact value, or its Monte Carlo estimate where the legend says so)."),
    ]
    for kind, fig, caption in specs:
        paths = plots.save_figure(fig, figs_dir, f"{name}_{kind}")
        made.append(paths["png"])
        doc.add(Image(path=f"figures/{paths['png'].name}", caption=caption))
    return made


def _faithfulness(store: Any, run: LoadedRun, opts: ReportOptions) -> Faithfulness:
    steps = min(opts.exact_steps, run.metrics.n_steps)
    return check_faithful(run.metrics, initial_states(store, run.run_id), sampler_for(run.config), mode=run.mode,
                          steps=steps, displacement=run.config.displacement, exact_states=opts.exact_states)


def _snapshots(doc: Document, runs: Sequence[LoadedRun], out: Path, limit: int, notes: list[str]) -> None:
    doc.add(Heading("Notable steps", 2),
            Para("Scenes rebuilt from the recorded poses and rendered: each run's tallest tower and "
                 "its first failed placements (status not ok, a fall, or an affordance error)."))
    for run in runs[:limit]:
        images = []
        for n in run.metrics.notable:
            when = "after" if n.kind == "tallest" else "before"
            state = n.state_after if n.kind == "tallest" else n.state_before
            path = out / "snapshots" / f"{file_stem(run.run_id)}_s{n.session_index}_t{n.step}_{n.kind}.png"
            why = snapshot(state, path, run.config.world_config())
            if why is not None:
                notes.append(f"snapshots left out: {why}")
                return
            caption = f"{n.kind}: session {n.session_index}, step {n.step + 1} ({when}): {n.action}; {n.note}"
            images.append(Image(path=f"snapshots/{path.name}", caption=caption))
            if n.kind == "failed":
                after = path.with_name(path.stem + "_after.png")
                if snapshot(n.state_after, after, run.config.world_config()) is None:
                    images.append(Image(path=f"snapshots/{after.name}", caption="... and after it"))
        if images:
            doc.add(Heading(_short(run.label), 3), Gallery(images=images))
    if len(runs) > limit:
        notes.append(f"snapshots rendered for the first {limit} runs only")


def build_report(db: str | Path, out: str | Path, options: ReportOptions | None = None,
                 progress: Progress | None = None) -> ReportResult:
    """Read the runs of db and write figures, report.md and report.html under out."""
    from llmscaffold.core.store import RunStore

    opts = options or ReportOptions()
    db_path, out_dir = Path(db), Path(out)
    if not db_path.is_file():
        raise UserError(f"no run store at {db_path}; record runs with `llmscaffold run` or `llmscaffold demo`, "
                        "or pass --db PATH")
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"--out {out_dir} exists and is not a folder; give a folder for the report")
    store = RunStore(db_path)
    try:
        runs, notes = load_runs(store, opts.run_ids)
        if not runs:
            raise UserError(f"no runs with recorded steps in {db_path}; record some with `llmscaffold run` "
                            "(e.g. `llmscaffold run exp1 --policy random`) or `llmscaffold demo`")
        out_dir.mkdir(parents=True, exist_ok=True)
        return _write(store, runs, notes, db_path, out_dir, opts, progress or (lambda *_: None))
    finally:
        store.close()


def _write(store: Any, runs: list[LoadedRun], notes: list[str], db_path: Path, out: Path,
           opts: ReportOptions, tick: Progress) -> ReportResult:
    rng = np.random.default_rng(opts.seed)
    doc = Document(title=opts.title)
    doc.add(*[Para(p) for p in opts.preface])
    doc.add(Para(f"Run store `{db_path}`: {len(runs)} run(s). Heights are the tallest tower standing after each "
                 "step; 'tallest' is the tallest tower the objects allow."))
    doc.add(Heading("Runs", 2), summary_table(runs, rng, opts.n_boot))

    faith: list[Faithfulness] = []
    if opts.exact:
        for k, r in enumerate(runs):
            tick("exact reach", k, len(runs))
            if r.policy != "random":
                continue
            if opts.exact_max_objects is not None and len(r.config.objects) > opts.exact_max_objects:
                notes.append(f"exact reach probability for {r.label} skipped: {len(r.config.objects)} objects "
                             f"(more than exact_max_objects={opts.exact_max_objects})")
                continue
            try:
                f = _faithfulness(store, r, opts)
            except Exception as exc:  # an exact computation that cannot run must not sink the report
                notes.append(f"exact reach probability for {r.label} unavailable: {type(exc).__name__}: {exc}")
                continue
            faith.append(f)
            if f.method != "exact":
                notes.append(f"random baseline of {r.label}: compared with a {f.method_label()} estimate "
                             f"(standard error beside each value), since the {f.why}")
    exact_by_label = {f.label: f.exact for f in faith}
    method_by_label = {f.label: f.method_label() for f in faith}

    figures: list[Path] = []
    # Runs are compared only with runs of the same task: grouped by what they ran, not by label
    # (two runs named alike with other objects are two groups, each with its own figures).
    by_task: dict[str, list[LoadedRun]] = {}
    for r in runs:
        by_task.setdefault(task_key(r), []).append(r)
    groups: dict[str, list[LoadedRun]] = {}
    for group in by_task.values():
        groups.setdefault(group[0].experiment, []).extend(group)
    headings = [f"{_short(g[0].experiment)}: {g[0].objects}; {g[0].positions}" for g in by_task.values()]
    for k, (heading, group) in enumerate(zip(headings, by_task.values())):
        tick("figures", k, len(headings))
        first = group[0]
        name = first.experiment
        if headings.count(heading) > 1:  # same label and objects text, another task (sizes, weights)
            heading += f" (run {first.run_id[-6:]}, weights {first.config.weights()})"
        doc.add(Heading(heading, 2))
        if name in PAPER:
            doc.add(Para(f"Paper: {PAPER[name].outcome}."))
        figures += _figures(doc, [g.metrics for g in group], out, file_stem(first.run_id), _short(name), rng,
                            opts.n_boot, exact_by_label, method_by_label)
        doc.add(heights_table(group), reach_table(group))
        pairs = [(a, b) for i, a in enumerate(group) for b in group[i + 1:]]
        sig = significance_table(pairs)
        if sig is not None:
            doc.add(sig)

    for a_name, b_name, title in COMPARISONS:
        a_runs = [r for r in groups.get(a_name, []) if r.policy != "random"]
        b_runs = [r for r in groups.get(b_name, []) if r.policy != "random"]
        if not a_runs or not b_runs:
            continue
        doc.add(Heading(title, 2))
        fig = plots.mean_height_curves([r.metrics for r in a_runs + b_runs], rng, title, n_boot=opts.n_boot)
        paths = plots.save_figure(fig, out / "figures", f"compare_{a_name}_{b_name}")
        figures.append(paths["png"])
        doc.add(Image(path=f"figures/{paths['png'].name}", caption="Mean tallest tower per step, 95% bootstrap bands."))
        sig = significance_table([(a, b) for a in a_runs for b in b_runs])
        if sig is not None:
            doc.add(sig)

    ref = reference_table(runs)
    if ref is not None:
        doc.add(Heading("The paper's reported outcomes beside ours", 2), ref)
    ns = new_set_table(runs)
    if ns is not None:
        doc.add(Heading("Requests for another set of actions", 2), ns)
    so = sphere_order_table(runs)
    if so is not None:
        doc.add(Heading("The sphere's place in the list and mid-tower placements", 2), so)
    ft = faithfulness_table(faith)
    if ft is not None:
        doc.add(Heading("Random baseline vs the exact computation", 2), ft, *faithfulness_step_tables(faith))
    from llmscaffold.evals.report.learned import learned_blocks

    learned, learned_figures = learned_blocks(store, runs, out)
    doc.add(*learned)
    figures += learned_figures
    replays: list[Path] = []
    if opts.snapshots and opts.max_snapshot_runs > 0:
        tick("snapshots", 0, 1)
        _snapshots(doc, runs, out, opts.max_snapshot_runs, notes)
        if opts.replays:
            from llmscaffold.evals.report.replays import add_replays

            replays = add_replays(doc, store, runs, out, opts.max_snapshot_runs, notes, file_stem, _short,
                                  lambda k, n: tick("replays", k, n))
    if notes:
        doc.add(Heading("Notes", 2), *[Para(n) for n in dict.fromkeys(notes)])

    md, page = out / "report.md", out / "report.html"
    write_text_atomic(md, to_markdown(doc))  # whole files or none, never onto the store
    write_text_atomic(page, to_html(doc, out))
    return ReportResult(markdown=md, html=page, figures=figures, runs=[r.run_id for r in runs],
                        faithfulness=faith, notes=list(dict.fromkeys(notes)), replays=replays, tables=tables(doc))
