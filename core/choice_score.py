"""Score mode's shared parts: the answer prefix, a distribution's entropy, the candidate it chooses.

A scored answer skips the reasoning: the model is asked for the number right after the start of
an answer with none, `Selected action is : ` in free text (the paper's format) and
`{"reasoning": "", "selected_action": ` in JSON (the order of core.parsing.choice_schema, and the
spacing the embedded model's grammar lets it write). Score mode never asks for a new set.
"""

from __future__ import annotations

import hashlib
import math
from typing import Literal, Sequence

import numpy as np

from llmscaffold.core.base.records import ChoiceDistribution

ChoiceMode = Literal["generate", "score"]
"""generate: sample an answer and parse it (the paper's way); score: read the candidate distribution."""

FREE_TEXT_PREFIX = "Selected action is : "
"""The free-text answer prefix (the paper's output format, without the reasoning block)."""

JSON_PREFIX = '{"reasoning": "", "selected_action": '
"""The JSON answer prefix: empty reasoning, then the number's field."""


def answer_prefix(structured: bool) -> str:
    """The answer prefix the candidate numbers are scored after."""
    return JSON_PREFIX if structured else FREE_TEXT_PREFIX


def entropy(dist: Sequence[float]) -> float:
    """Shannon entropy of a distribution, in nats."""
    return float(-sum(p * math.log(p) for p in dist if p > 0))


def normalised(probs: Sequence[float]) -> list[float]:
    """probs scaled to sum to 1 (uniform when they sum to 0)."""
    mass = float(sum(probs))
    return [p / mass for p in probs] if mass > 0 else [1.0 / len(probs)] * len(probs)


def pick(dist: Sequence[float], temperature: float, rng: np.random.Generator | None) -> int:
    """The chosen 1-based candidate: argmax (the first of ties) at temperature 0, else a draw from
    dist ** (1 / temperature), renormalised, with rng."""
    if temperature <= 0 or rng is None:
        return int(np.argmax(np.asarray(dist))) + 1
    logp = np.log(np.maximum(np.asarray(dist, dtype=np.float64), 1e-300)) / temperature
    w = np.exp(logp - logp.max())
    return int(rng.choice(len(w), p=w / w.sum())) + 1


def seeded_rng(*parts: object) -> np.random.Generator:
    """A generator seeded by the sha256 of parts (a bench row's item, model and sample)."""
    digest = hashlib.sha256(repr(parts).encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


def distribution(probs: Sequence[float], chosen: int, prefix: str, sampled: bool,
                 feasibility: Sequence[float] | None = None) -> ChoiceDistribution:
    """The record of a scored choice from the raw probabilities of 1..n."""
    dist = normalised(probs)
    return ChoiceDistribution(probs=[float(p) for p in probs], dist=dist, mass=float(sum(probs)),
                              entropy=entropy(dist), chosen=chosen, sampled=sampled, prefix=prefix,
                              feasibility=list(feasibility) if feasibility is not None else None)
