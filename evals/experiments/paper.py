"""The paper's reported outcomes per experiment, with the few numbers its text gives."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class Reported(BaseModel):
    """What the paper reports for one experiment."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    setup: str
    """Objects, positions and prompt."""
    outcome: str
    """The reported outcome, in the paper's words (shortened)."""
    reach: dict[str, tuple[int, int]] = Field(default_factory=dict)
    """policy -> (sessions reaching the tallest tower, sessions), where the text gives a number."""


# From the paper's Experiments section (REFERENCE.md, "Experiments and reported outcomes").
PAPER: dict[str, Reported] = {
    "exp1": Reported(setup="4 cubes; top, next; interesting",
                     outcome="LLM reaches the tallest tower (4) much earlier than random"),
    "exp2": Reported(setup="5 cubes; top, next; interesting",
                     outcome="LLM higher and sooner; random reaches 5 in only 1 of 40 sessions",
                     reach={"random": (1, 40)}),
    "exp3": Reported(setup="5 cubes; top, next, front; interesting",
                     outcome="random never reaches 5; LLM reaches 5 in 8 of 40 sessions",
                     reach={"random": (0, 40), "llm": (8, 40)}),
    "exp4": Reported(setup="5 cubes; top, next; novel (vs interesting)",
                     outcome="'novel' gives notably lower towers than 'interesting'"),
    "exp5": Reported(setup="4 cubes + 1 sphere; top, next, front; interesting",
                     outcome="random never reaches 5; LLM reaches 5 once; lower average than exp3",
                     reach={"random": (0, 40), "llm": (1, 40)}),
    "exp6a": Reported(setup="5 cubes; top, next, front; tower",
                      outcome="tall towers in most sessions"),
    "exp6b": Reported(setup="4 cubes + 1 sphere; top, next, front; tower",
                      outcome="clear drop against exp6a: GPT-3.5 puts the sphere mid-tower"),
    # not run in the paper: its discussion proposes it, the authors' repository has the prompt
    "exp6a-ask": Reported(setup="5 cubes; top, next, front; tower, may ask for another set",
                          outcome="not run (future work, Sec. IV); compare with exp6a"),
    "exp6b-ask": Reported(setup="4 cubes + 1 sphere; top, next, front; tower, may ask for another set",
                          outcome="not run (future work, Sec. IV); compare with exp6b"),
}

# The authors' released code, measured on a 2-core machine (REFERENCE.md): seconds per arm action.
AUTHORS_ARM_S_PER_ACTION = (1.0, 1.7)


def reported_reach(experiment: str, policy: str) -> str:
    """'8/40' where the paper gives a count for this experiment and policy, else '-'."""
    rep = PAPER.get(experiment)
    if rep is None or policy not in rep.reach:
        return "-"
    k, n = rep.reach[policy]
    return f"{k}/{n}"
