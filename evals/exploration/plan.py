"""The comparison's runs: every policy on every setting, several seeds, at one budget (sessions x steps)."""

from __future__ import annotations

from dataclasses import dataclass

from llmscaffold.core.base.types import UserError
from llmscaffold.core.config import ExperimentConfig, make_config

POLICIES = ("random", "llm", "novelty", "uncertainty", "progress", "oracle")
"""The policies compared, baselines first, the oracle (the upper bound) last."""
MIXED = "mixed"
"""The mixed-shape setting: cubes, a sphere, a cone and a plank."""
MIXED_OBJECTS = "2 cubes + 1 sphere + 1 cone + 1 plank"
SETTINGS = ("exp1", "exp2", "exp3", "exp5", MIXED)
"""The paper's settings with the 'interesting' prompt (exp1, exp2, exp3, exp5) and the mixed-shape one."""
DEFAULT_SETTINGS = ("exp2", "exp5", MIXED)
"""What the command compares unless told: 5 cubes, 4 cubes and a sphere (three positions), mixed shapes."""


@dataclass(frozen=True)
class Planned:
    """One run of the comparison."""

    setting: str
    policy: str
    seed: int
    config: ExperimentConfig


def setting_config(setting: str) -> ExperimentConfig:
    """The base config of a setting (its preset's; mixed: exp3's with mixed shapes)."""
    from llmscaffold.core.base.shapes import parse_object_counts
    from llmscaffold.core.presets import get_preset

    if setting not in SETTINGS:
        raise UserError(f"unknown setting {setting!r} for compare-exploration; use some of {', '.join(SETTINGS)}")
    if setting == MIXED:
        base = get_preset("exp3").config
        return make_config(base, name=MIXED, objects=parse_object_counts(MIXED_OBJECTS))
    return get_preset(setting).config


def plan(settings: tuple[str, ...] = DEFAULT_SETTINGS, policies: tuple[str, ...] = POLICIES, seeds: int = 3,
         sessions: int = 20, steps: int = 10, mode: str = "symbolic", model: str = "local/smollm2") -> list[Planned]:
    """Every (setting, policy, seed) run, seed s for every policy alike (the same spawns)."""
    from llmscaffold.core.runtime.policies import policy_names

    if seeds < 1 or sessions < 1 or steps < 1:
        raise UserError(f"--seeds, --sessions and --steps must be at least 1, got {seeds}, {sessions}, {steps}")
    unknown = [p for p in policies if p not in policy_names()]
    if unknown:
        raise UserError(f"unknown policy {unknown[0]!r}; use some of {', '.join(POLICIES)} (or any of "
                        f"{', '.join(policy_names())})")
    out = []
    for setting in settings:
        base = setting_config(setting)
        for policy in policies:
            for seed in range(seeds):
                cfg = make_config(base, name=f"explore-{setting}-{policy}", policy=policy, seed=seed,
                                  sessions=sessions, steps=steps, mode=mode, model=model)
                out.append(Planned(setting, policy, seed, cfg))
    return out
