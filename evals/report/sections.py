"""The tables of a report: run summaries, heights per step, significance, paper vs ours."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from llmscaffold.evals.experiments.faithful import Faithfulness
from llmscaffold.evals.experiments.metrics import RunMetrics
from llmscaffold.evals.experiments.paper import PAPER, reported_reach
from llmscaffold.evals.report.doc import Table
from llmscaffold.evals.stats import bootstrap_ci, fisher_reach, format_p, mann_whitney


@dataclass
class LoadedRun:
    """A run of the store with its metrics and what the report needs of its config."""

    run_id: str
    experiment: str
    policy: str
    model: str
    variant: str
    mode: str
    objects: str
    positions: str
    config: Any
    metrics: RunMetrics

    @property
    def label(self) -> str:
        """Display name, also used in plot legends."""
        return self.metrics.label


def _ci(values: Sequence[float], rng: np.random.Generator, n_boot: int) -> str:
    ci = bootstrap_ci(values, rng, n_boot=n_boot)
    if math.isnan(ci.estimate):
        return "n/a"
    return f"{ci.estimate:.2f} [{ci.low:.2f}, {ci.high:.2f}]"


def _mean(values: Sequence[float]) -> str:
    vals = [v for v in values if v is not None]
    return f"{sum(vals) / len(vals):.2f}" if vals else "-"


def _parse_cell(m: RunMetrics) -> str:
    if not m.attempts:
        return "-"
    extra = [f"{m.no_action_steps} steps without action"] if m.no_action_steps else []
    extra += [f"{m.fallback_steps} fallbacks"] if m.fallback_steps else []
    return f"{m.parse_failure_rate:.1%}" + (f" ({', '.join(extra)})" if extra else "")


def summary_table(runs: Sequence[LoadedRun], rng: np.random.Generator, n_boot: int) -> Table:
    """One row per run: sessions, reach of the tallest tower, heights with 95% CIs, errors, cost."""
    rows = []
    for r in runs:
        m = r.metrics
        last = m.step_values(m.n_steps - 1) if m.n_steps else []
        a = m.affordance
        rows.append([
            r.label, r.run_id, r.mode, m.n_sessions, m.n_steps, m.tallest_possible,
            f"{m.sessions_reaching_tallest}/{m.n_sessions}", _mean([f for f in m.first_reach() if f is not None]),
            _ci(m.session_max(), rng, n_boot), _ci(last, rng, n_boot),
            f"{a.on_sphere}/{a.sphere_mid_tower}/{a.resting_on_sphere}",
            _parse_cell(m),
            f"{m.prompt_tokens}+{m.completion_tokens}" if m.model_calls else "-",
            f"{m.cost_usd:.4f}" if m.model_calls else "-",
        ])
    return Table(
        headers=["run", "id", "mode", "sessions", "steps", "tallest possible", "reached tallest",
                 "mean first step", "max height (95% CI)", "height after last step (95% CI)",
                 "on sphere / sphere mid-tower / on top of sphere", "parse failures", "tokens (prompt+gen)",
                 "cost USD"],
        rows=rows,
        caption="Max height: the tallest tower a session built at any step (mean over sessions, bootstrap CI).",
    )


def heights_table(runs: Sequence[LoadedRun]) -> Table:
    """Mean tallest tower after each step, one row per run."""
    n = max((r.metrics.n_steps for r in runs), default=0)
    rows = []
    for r in runs:
        means = r.metrics.mean_height_per_step()
        rows.append([r.label] + [f"{v:.2f}" if not math.isnan(v) else "-" for v in means] + ["-"] * (n - len(means)))
    return Table(headers=["run"] + [f"step {t}" for t in range(1, n + 1)], rows=rows,
                 caption="Mean over sessions of the tallest tower standing after each step.")


def reach_table(runs: Sequence[LoadedRun]) -> Table:
    """Sessions that had built the tallest possible tower by each step, one row per run."""
    n = max((r.metrics.n_steps for r in runs), default=0)
    rows = [[r.label] + [str(k) for k in r.metrics.reached_by_step()] + ["-"] * (n - r.metrics.n_steps) for r in runs]
    return Table(headers=["run"] + [f"by {t}" for t in range(1, n + 1)], rows=rows,
                 caption="Sessions that had built the tallest possible tower by each step.")


def significance_table(pairs: Sequence[tuple[LoadedRun, LoadedRun]]) -> Table | None:
    """Mann-Whitney U on each session's max height and Fisher's exact test on reach, per pair."""
    rows = []
    for a, b in pairs:
        mw = mann_whitney(a.metrics.session_max(), b.metrics.session_max())
        if mw is None:
            continue
        ma, mb = a.metrics, b.metrics
        fp = fisher_reach(ma.sessions_reaching_tallest, ma.n_sessions, mb.sessions_reaching_tallest, mb.n_sessions)
        rows.append([a.label, b.label, f"{mw.median_a:g} vs {mw.median_b:g}", f"{mw.u:g}", format_p(mw.p_value),
                     f"{mw.rank_biserial:+.2f}", format_p(fp)])
    if not rows:
        return None
    return Table(headers=["run A", "run B", "median max height", "U", "p (Mann-Whitney)", "rank-biserial",
                          "p (Fisher, reach)"], rows=rows,
                 caption="Two-sided tests; rank-biserial > 0 means A's sessions reached higher towers.")


def reference_table(runs: Sequence[LoadedRun]) -> Table | None:
    """The paper's reported outcome beside ours, for each experiment present."""
    rows = []
    for exp in PAPER:
        present = [r for r in runs if r.experiment == exp]
        if not present:
            continue
        ours = "; ".join(
            f"{r.label}: tallest in {r.metrics.sessions_reaching_tallest}/{r.metrics.n_sessions}, "
            f"mean max {_mean(r.metrics.session_max())}"
            for r in present
        )
        paper_counts = ", ".join(
            f"{p} {reported_reach(exp, p)}" for p in ("random", "llm") if reported_reach(exp, p) != "-"
        ) or "-"
        rows.append([exp, PAPER[exp].setup, PAPER[exp].outcome, paper_counts, ours])
    if not rows:
        return None
    return Table(headers=["experiment", "setup", "paper: reported outcome (GPT-3.5, 40 sessions)",
                          "paper: sessions reaching tallest", "ours"], rows=rows)


def faithfulness_table(results: Sequence[Faithfulness]) -> Table | None:
    """Empirical vs exact reach of the tallest tower by the last step, for random runs."""
    if not results:
        return None
    rows = []
    for f in results:
        a = f.agreement
        se = f.exact_se[-1] if f.exact_se else 0.0
        expected = f"{a.expected:.3f}" + (f" ± {se:.3f}" if f.method != "exact" else "")
        rows.append([f.label, f.mode, f.sessions, f.initial_states, f.method_label(), f"step {f.test_step}",
                     f"{a.observed:.3f}", expected, f"[{a.low:.3f}, {a.high:.3f}]", format_p(a.p_value),
                     f"{f.max_abs_diff:.3f}", "yes" if a.agrees else "NO"])
    return Table(headers=["run", "mode", "sessions", "exact on scenes", "computed", "by", "empirical", "exact",
                          "99% CI of empirical", "p (binomial)", "max |diff| over steps", "agrees"], rows=rows,
                 caption="Share of sessions with the tallest possible tower by the step named. Exact: the random "
                         "policy's Markov chain over column states (symbolic.reach_columns) under the run's "
                         "sampler, averaged over the first sessions' initial scenes; where it does not apply "
                         "(a sphere, a cube left off centre), a Monte Carlo estimate of the same policy through "
                         "the symbolic effect model, ± its standard error, and named so.")


def faithfulness_step_tables(results: Sequence[Faithfulness]) -> list[Table]:
    """Per random run, empirical vs exact reach at every step, with each step's binomial p-value."""
    tables = []
    for f in results:
        steps = len(f.exact)
        se = f.exact_se or [0.0] * steps
        exact = [f"{e:.3f}" + (f" ± {s:.3f}" if f.method != "exact" else "") for e, s in zip(f.exact, se)]
        rows = [["empirical", *(f"{e:.3f}" for e in f.empirical[:steps])],
                ["exact" if f.method == "exact" else "Monte Carlo", *exact],
                ["p (binomial)", *(format_p(p) for p in f.step_p[:steps])]]
        tables.append(Table(headers=[f.label, *(f"step {t}" for t in range(1, steps + 1))], rows=rows,
                            caption=f"{f.label}: share of its {f.sessions} sessions with the tallest tower by each "
                                    f"step, against the {f.method_label()} value."))
    return tables


def sphere_order_table(runs: Sequence[LoadedRun]) -> Table | None:
    """For sphere runs: how often the sphere went mid-tower, by its place in the object list."""
    rows = []
    for r in runs:
        order = r.metrics.sphere_order()
        if not any(n for n, _, _ in order.values()):
            continue
        cells = [f"{mid}/{n} sessions ({steps} steps)" if n else "-" for n, mid, steps in order.values()]
        rows.append([r.label, r.config.object_order, *cells])
    if not rows:
        return None
    return Table(headers=["run", "object order", "sphere listed first", "sphere listed in the middle",
                          "sphere listed last"], rows=rows,
                 caption="Sessions that put the sphere on an unfinished tower (mid-tower), of the sessions whose "
                         "scene listed the sphere there. The paper: GPT-3.5 placed the sphere mid-tower 'if the "
                         "sphere was not the first or the last object appearing'.")


def new_set_table(runs: Sequence[LoadedRun]) -> Table | None:
    """For runs whose prompt invites it: how often the model asked for another set, and the heights."""
    from llmscaffold.core.prompts import invites_new_set

    rows = []
    for r in runs:
        m = r.metrics
        if r.policy != "llm" or not (m.new_set_requests or invites_new_set(r.variant)):
            continue
        with_, without = m.new_set_heights()
        rows.append([
            r.label, m.n_sessions, m.steps_total, m.new_set_requests,
            f"{m.new_set_requests / m.attempts:.1%}" if m.attempts else "-",
            f"{m.new_set_steps / m.steps_total:.1%}" if m.steps_total else "-", m.new_set_granted,
            "-" if math.isnan(with_) else f"{with_:.2f}", "-" if math.isnan(without) else f"{without:.2f}",
            _mean(m.session_max()),
        ])
    if not rows:
        return None
    return Table(headers=["run", "sessions", "steps", "requests", "requests per model ask", "steps with a request",
                          "granted (fresh sets drawn)", "mean height after steps with a request",
                          "mean height after other steps", "mean max height"], rows=rows,
                 caption="Requests for a different set of actions (prompt tower_ask_new_set, the authors' "
                         "system_prompt_tower_ask_new_set.md); a request beyond max_new_sets is a re-ask. The "
                         "comparison with the same preset without asking is in its section above.")
