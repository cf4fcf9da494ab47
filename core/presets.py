"""The paper's experiments as named presets, each with where it comes from and what was reported."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

from llmscaffold.core.base.shapes import parse_object_counts
from llmscaffold.core.base.types import UserError
from llmscaffold.core.config import RELEASED_MAX_REASKS, ExperimentConfig

# Where each setting the paper leaves implicit comes from (shown by `llmscaffold experiments`).
SOURCES: dict[str, str] = {
    "mode": "arm: the paper moves a simulated UR10 (Sec. II-A, Fig. 1); kinematic and symbolic are flags",
    "weights_two": "top 2 : next 1, the released sampler (top with probability 2/3, next 1/3)",
    "weights_three": "uniform: neither the paper nor the released code gives three-position weights "
                     "(the released sampler never draws front); the paper's random baselines fit uniform",
    "max_reasks": f"{RELEASED_MAX_REASKS}, as the released loop re-asks when no number can be read",
    "object_order": "random per session from its seed, recorded in the states: the released init_objects "
                    "puts the sphere at a random index, colours following the index",
    "physics": "authors: gravity 9.807, lateral friction 0.5 (PyBullet's default) on objects and table, rolling "
               "0.0005 and spinning 0.001 on every object and the table, as the authors' BlocksWorld_v4 sets "
               "them (commit 3fdc662, read back with getDynamicsInfo; REFERENCE.md); --physics tuned-0.6 gives "
               "this project's earlier constants (physics/constants.py says why they were chosen)",
    "new_sets": "the paper's future work (Sec. IV: 'allowing the LLM to ask for another set of actions "
                "instead of forcing a selection'); prompt: the authors' system_prompt_tower_ask_new_set.md; "
                "up to 3 fresh sets per step (policy option max_new_sets; the released loop draws none)",
}
"""Why each preset setting is what it is."""


class Provenance(BaseModel):
    """Where a preset comes from in the paper, and the outcome the paper reports."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    section: str
    """Paper section."""
    figure: str
    """Figure showing the result."""
    reported: str
    """The reported outcome, from the paper's text."""
    compare_with: tuple[str, ...] = ()
    """Other presets (or policies) the paper compares this one with."""


class Preset(BaseModel):
    """A named experiment: its config and provenance."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    config: ExperimentConfig
    """The run config (policy llm, the embedded local model by default; the paper used gpt-3.5-turbo; temperature 0, 40 sessions of 10 steps)."""
    summary: str
    """One line: objects, positions, prompt."""
    provenance: Provenance
    """Paper section, figure and reported outcome."""
    sources: dict[str, str]
    """Where the mode, position weights, re-asks and object order come from."""

    @property
    def name(self) -> str:
        """The preset's name (exp1 ...)."""
        return self.config.name


def _preset(name: str, objects: str, positions: tuple[str, ...], variant: str, summary: str,
            **prov: object) -> Preset:
    # weights None: the one rule of ad-hoc runs too (core.candidates.default_weights)
    cfg = ExperimentConfig(
        name=name, objects=parse_object_counts(objects), positions=positions,  # type: ignore[arg-type]
        position_weights=None, variant=variant, policy="llm", model="local/smollm2",
        steps=10, sessions=40, seed=0, temperature=0.0, mode="arm", max_reasks=RELEASED_MAX_REASKS,
        object_order="random",
    )
    sources = {
        "mode": SOURCES["mode"],
        "position_weights": SOURCES["weights_two" if set(positions) == {"top", "next"} else "weights_three"],
        "max_reasks": SOURCES["max_reasks"],
        "object_order": SOURCES["object_order"],
        "physics": SOURCES["physics"],
    }
    if variant == "tower_ask_new_set":
        sources["new_sets"] = SOURCES["new_sets"]
    return Preset(config=cfg, summary=summary, provenance=Provenance(**prov), sources=sources)  # type: ignore[arg-type]


_SEC_A = "III-A Comparisons with the baseline exploration strategy"
PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        _preset(
            "exp1", "4 cubes", ("top", "next"), "interesting", "4 cubes; top, next; interesting prompt",
            section=_SEC_A, figure="Fig. 2a",
            reported="LLM-scaffolded exploration reaches the tallest tower (4) much earlier than random",
            compare_with=("random",),
        ),
        _preset(
            "exp2", "5 cubes", ("top", "next"), "interesting", "5 cubes; top, next; interesting prompt",
            section=_SEC_A, figure="Fig. 2b",
            reported="LLM higher and sooner; random reaches the tallest tower (5) in only 1 of 40 sessions",
            compare_with=("random",),
        ),
        _preset(
            "exp3", "5 cubes", ("top", "next", "front"), "interesting",
            "5 cubes; top, next, front; interesting prompt",
            section=_SEC_A, figure="Fig. 2c",
            reported="random never reaches 5; the LLM builds a 5-tower in 8 of 40 sessions",
            compare_with=("random",),
        ),
        _preset(
            "exp4", "5 cubes", ("top", "next"), "novel",
            "5 cubes; top, next; novel prompt (vs interesting; 'interesting' replaced, so it reads 'an novel')",
            section="III-B Effects of different prompts", figure="Fig. 3",
            reported="'novel' gives notably lower towers than 'interesting' (the model avoids repeating stacking)",
            compare_with=("exp2",),
        ),
        _preset(
            "exp5", "4 cubes + 1 sphere", ("top", "next", "front"), "interesting",
            "4 cubes + 1 sphere; top, next, front; interesting prompt",
            section="III-C Exploiting LLM's affordance knowledge", figure="Fig. 4, Fig. 5",
            reported="random never reaches 5; the LLM reaches 5 once; lower average height than exp3 "
            "(GPT-3.5 tries to stack cubes on the sphere)",
            compare_with=("random", "exp3"),
        ),
        _preset(
            "exp6a", "5 cubes", ("top", "next", "front"), "tower", "5 cubes; top, next, front; tower prompt",
            section="III-D Forcing GPT to use affordance", figure="Fig. 6",
            reported="tall towers in most sessions when asked to build the highest possible tower",
            compare_with=("exp6b",),
        ),
        _preset(
            "exp6b", "4 cubes + 1 sphere", ("top", "next", "front"), "tower",
            "4 cubes + 1 sphere; top, next, front; tower prompt",
            section="III-D Forcing GPT to use affordance", figure="Fig. 6",
            reported="a clear drop against exp6a: GPT-3.5 puts the sphere mid-tower and stacks cubes on it",
            compare_with=("exp6a",),
        ),
        _preset(
            "exp6a-ask", "5 cubes", ("top", "next", "front"), "tower_ask_new_set",
            "5 cubes; top, next, front; tower prompt inviting a request for a different set of actions",
            section="IV Discussion (future work); the authors' system_prompt_tower_ask_new_set.md",
            figure="none (not run in the paper)",
            reported="not reported: the paper proposes letting the LLM ask for another set instead of forcing "
            "a selection; compare with exp6a",
            compare_with=("exp6a",),
        ),
        _preset(
            "exp6b-ask", "4 cubes + 1 sphere", ("top", "next", "front"), "tower_ask_new_set",
            "4 cubes + 1 sphere; top, next, front; tower prompt inviting a request for a different set of actions",
            section="IV Discussion (future work); the authors' system_prompt_tower_ask_new_set.md",
            figure="none (not run in the paper)",
            reported="not reported: the paper expects fewer forced mid-tower sphere placements when the LLM may "
            "ask for another set; compare with exp6b",
            compare_with=("exp6b",),
        ),
    )
}


def get_preset(name: str) -> Preset:
    """The preset of that name; UserError listing the known ones."""
    try:
        return PRESETS[name]
    except KeyError:
        raise UserError(f"unknown preset {name!r}; known presets: {', '.join(PRESETS)} (see `llmscaffold experiments`)") from None


def preset_table() -> list[dict[str, object]]:
    """The presets as JSON-ready rows (name, summary, key config fields, provenance)."""
    rows = []
    for p in PRESETS.values():
        c = p.config
        rows.append({
            "name": p.name, "summary": p.summary, "objects": c.objects_text(), "positions": list(c.positions),
            "position_weights": c.weights(), "variant": c.variant, "policy": c.policy, "model": c.model,
            "sessions": c.sessions, "steps": c.steps, "mode": c.mode, "max_reasks": c.max_reasks,
            "object_order": c.object_order, "physics": c.physics, "provenance": p.provenance.model_dump(mode="json"),
            "sources": dict(p.sources),
        })
    return rows
