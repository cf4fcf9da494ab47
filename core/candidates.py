"""The random action sampler and the candidate actions offered to a model each step.

The sampler is the released code's: source uniform, target uniform among the others, position
by weights (top 2/3, next 1/3 with two positions; equal weights by default otherwise, since
the released code never drew `front`). Candidate modes: `paper` (k draws with replacement,
duplicates and no-ops possible), `unique` (k distinct), `no_noop` (k distinct, none predicted
to change nothing by the symbolic effect model), `all` (every action). Weights given
explicitly must give every allowed position a weight > 0 (check_weights). Objects pushed off the
table (on the floor) are in no candidate: the robot cannot reach them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal, Sequence

import numpy as np

from llmscaffold.core.base.types import POSITIONS, TABLE_TOP_Z, Action, Position, SceneState, UserError

CandidateMode = Literal["paper", "unique", "no_noop", "all"]
CANDIDATE_MODES: tuple[str, ...] = ("paper", "unique", "no_noop", "all")
CANDIDATE_OPTIONS = ("positions", "weights", "k", "candidate_mode", "object_order", "candidate_order")
"""The llm policy's options that decide its candidates: the choosers among them take the same ones."""

PAPER_WEIGHTS: dict[str, float] = {"top": 2.0, "next": 1.0}
"""The released code's position weights (front was never drawn there)."""


def default_weights(positions: Sequence[str]) -> dict[str, float]:
    """Top 2 : next 1 for the paper's two positions; equal weights for any other set."""
    if tuple(positions) in (("top", "next"), ("next", "top")):
        return dict(PAPER_WEIGHTS)
    return {p: 1.0 for p in positions}


_WEIGHTS_EXAMPLE = "e.g. 'top=2,next=1'"


def parse_weights(text: str) -> dict[str, float]:
    """'top=2,next=1' -> {'top': 2.0, 'next': 1.0}; UserError naming the part it cannot read.

    The one parser of weights text (run's --position-weights, describe's, text in a config);
    which positions need a weight is check_weights' rule, applied once positions are known.
    """
    out: dict[str, float] = {}
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        name, sep, value = (x.strip() for x in part.partition("="))
        if not sep or name not in POSITIONS:
            raise UserError(f"cannot read position weights {text!r}: write name=weight, {_WEIGHTS_EXAMPLE} "
                            f"(positions: {', '.join(POSITIONS)})")
        if name in out:
            raise UserError(f"position weights {text!r} give {name!r} twice; give each position once")
        try:
            out[name] = float(value)
        except ValueError:
            raise UserError(f"position weight for {name!r} must be a number, got {value!r}") from None
    if not out:
        raise UserError(f"cannot read position weights {text!r}: write name=weight, {_WEIGHTS_EXAMPLE}")
    return out


def check_weights(positions: Sequence[str], weights: dict[str, float]) -> dict[str, float]:
    """Weights given explicitly, as floats in positions' order; UserError unless valid.

    The rule (run, describe and the sampler alike): every allowed position has a finite weight
    > 0 and no other position is named. A partial set is refused rather than filled with 0,
    which would silently never draw (nor offer) the missing position; leave the weights out to
    get default_weights(positions), or drop a position from positions to exclude it.
    """
    extra = sorted(set(weights) - set(positions))
    if extra:
        raise UserError(f"position weights name {extra}, not in use: the positions are {list(positions)}; "
                        "add them to the positions or drop their weights")
    missing = [p for p in positions if p not in weights]
    if missing:
        raise UserError(f"position weights give no weight for {missing}; give a weight > 0 for every one of "
                        f"the positions {list(positions)}, or give no weights for the defaults")
    out: dict[str, float] = {}
    for p in positions:
        try:
            w = float(weights[p])
        except (TypeError, ValueError):
            raise UserError(f"position weight for {p!r} must be a number, got {weights[p]!r}") from None
        if not (0.0 < w < float("inf")):
            raise UserError(f"position weight for {p!r} must be a finite number > 0, got {weights[p]!r} "
                            "(to never draw a position, drop it from the positions)")
        out[p] = w
    return out


@dataclass(frozen=True)
class ActionSampler:
    """Random actions: uniform source, uniform target != source, position by weights."""

    positions: tuple[Position, ...] = ("top", "next")
    """Positions that can be drawn, in the order actions are enumerated."""
    weights: dict[str, float] | None = None
    """Relative weight per position; None: default_weights(positions)."""

    def __post_init__(self) -> None:
        # a plain dataclass, so bad input surfaces as UserError (pydantic would wrap it)
        object.__setattr__(self, "positions", tuple(self.positions))
        bad = [p for p in self.positions if p not in POSITIONS]
        if bad:
            raise UserError(f"unknown position(s) {bad}; use top, next or front")
        if not self.positions or len(set(self.positions)) != len(self.positions):
            raise UserError(f"positions must be distinct and non-empty, got {list(self.positions)}")
        if self.weights is not None:
            object.__setattr__(self, "weights", check_weights(self.positions, self.weights))
        # sample() runs for every candidate of every step: its thresholds are computed once
        probs = self.position_probs()
        object.__setattr__(self, "_thresholds", tuple(self._cumulative()))
        # rounding can leave the last cumulative sum just under 1: fall back to a drawable position
        object.__setattr__(self, "_fallback", [p for p, w in probs.items() if w > 0][-1])

    def __hash__(self) -> int:
        return hash((self.positions, tuple(sorted((self.weights or {}).items()))))

    def position_probs(self) -> dict[str, float]:
        """Probability of each position (weights normalised)."""
        w = self.weights if self.weights is not None else default_weights(self.positions)
        raw = [float(w.get(p, 0.0)) for p in self.positions]
        total = sum(raw)
        if total == float("inf"):  # each weight finite, their sum not (top=1e308,next=1e308): their ratio counts
            top = max(raw)
            raw = [x / top for x in raw]
            total = sum(raw)
        return {p: x / total for p, x in zip(self.positions, raw)}

    def _cumulative(self) -> list[float]:
        total, out = 0.0, []
        for p in self.position_probs().values():
            total += p
            out.append(total)
        return out

    def sample(self, rng: np.random.Generator, n_objects: int, allowed: Sequence[int] | None = None) -> Action:
        """One random action for a scene of n objects (among `allowed` ones only, if given)."""
        return self.sample_many(rng, n_objects, 1, allowed)[0]

    def sample_many(self, rng: np.random.Generator, n_objects: int, k: int,
                    allowed: Sequence[int] | None = None) -> list[Action]:
        """k actions drawn one after another, as k calls of sample() draw them (the paper's candidates)."""
        _check_n(n_objects)
        pick = None if allowed is None else list(allowed)
        m = n_objects if pick is None else len(pick)
        _check_n(m)
        integers, random = rng.integers, rng.random
        steps = tuple(zip(self.positions, self._thresholds))  # type: ignore[attr-defined]
        out = []
        for _ in range(k):
            # draws as many numbers as with every object allowed: only their meaning changes
            source = int(integers(m))
            target = int(integers(m - 1))
            if target >= source:
                target += 1
            if pick is not None:
                source, target = pick[source], pick[target]
            u = float(random())
            position = self._fallback  # type: ignore[attr-defined]
            for pos, cum in steps:
                if u < cum:
                    position = pos
                    break
            out.append(_action(source, target, position))
        return out

    def all_actions(self, n_objects: int) -> list[Action]:
        """Every action with a position this sampler can draw (any weight), in a fixed order."""
        _check_n(n_objects)
        return [
            Action(source=s, target=t, position=p)
            for s in range(n_objects) for t in range(n_objects) if s != t for p in self.positions
        ]

    def n_actions(self, n_objects: int) -> int:
        """How many actions exist: n (n - 1) x positions (60 for 5 objects and 3 positions)."""
        _check_n(n_objects)
        return n_objects * (n_objects - 1) * len(self.positions)

    def probabilities(self, n_objects: int) -> dict[Action, float]:
        """The exact probability of drawing each action (sums to 1)."""
        pair = 1.0 / (n_objects * (n_objects - 1))
        probs = self.position_probs()
        return {a: pair * probs[a.position] for a in self.all_actions(n_objects)}


_ACTIONS: dict[tuple[int, int, str], Action] = {}


def _action(source: int, target: int, position: str) -> Action:
    """The Action (immutable, so one instance serves every draw of it)."""
    key = (source, target, position)
    action = _ACTIONS.get(key)
    if action is None:
        action = _ACTIONS[key] = Action(source=source, target=target, position=position)  # type: ignore[arg-type]
    return action


def on_table(state: SceneState) -> list[int] | None:
    """Indices of the objects on the table; None when all are (the common case)."""
    idx = [i for i, p in enumerate(state.poses) if p.position[2] >= TABLE_TOP_Z]
    if len(idx) == len(state.poses):
        return None
    # with fewer than two left no action exists: offer them all (physics answers off_table)
    return idx if len(idx) >= 2 else None


def _check_n(n_objects: int) -> None:
    if n_objects < 2:
        raise UserError(f"actions need at least two objects, got {n_objects}")


def make_candidates(
    rng: np.random.Generator,
    state: SceneState,
    sampler: ActionSampler,
    k: int = 10,
    mode: str = "paper",
    effect_model: Any = None,
) -> list[Action]:
    """The numbered candidates for one step (see the module docstring for the modes).

    `unique` and `no_noop` draw without replacement with the sampler's probabilities, and give
    fewer than k when fewer actions qualify. `effect_model` (default symbolic.EffectModel())
    decides what a no-op is.
    """
    n = len(state.objects)
    if mode not in CANDIDATE_MODES:
        raise UserError(f"unknown candidate mode {mode!r}; use one of: {', '.join(CANDIDATE_MODES)}")
    if mode != "all" and (not isinstance(k, int) or k < 1):
        raise UserError(f"the number of candidates must be a positive integer, got {k!r}")
    allowed = on_table(state)
    if mode == "paper":
        return sampler.sample_many(rng, n, k, allowed)
    probs = sampler.probabilities(n)
    if allowed is not None:
        keep = set(allowed)
        probs = {a: p for a, p in probs.items() if a.source in keep and a.target in keep}
    if mode == "all":
        return list(probs)
    pool = [a for a, p in probs.items() if p > 0]
    if mode == "no_noop":
        if effect_model is None:
            from llmscaffold.symbolic import EffectModel

            effect_model = EffectModel()
        useful = [a for a in pool if not effect_model.predict(state, a).noop]
        # if every action is predicted a no-op (degenerate scene) offer the unique draw instead
        pool = useful or pool
    return _draw_without_replacement(rng, pool, [probs[a] for a in pool], k)


def _draw_without_replacement(rng: np.random.Generator, pool: list[Action], weights: list[float],
                              k: int) -> list[Action]:
    p = np.asarray(weights, dtype=float)
    p = p / p.sum()
    size = min(k, len(pool))
    picks = rng.choice(len(pool), size=size, replace=False, p=p)
    return [pool[int(i)] for i in picks]


def order_candidates(rng: np.random.Generator, candidates: Sequence[Action], order: str) -> list[Action]:
    """Reorder candidates for order-bias studies: sampled (as drawn), shuffled, reversed, sorted."""
    cands = list(candidates)
    if order == "sampled":
        return cands
    if order == "reversed":
        return cands[::-1]
    if order == "sorted":
        return sorted(cands, key=lambda a: (a.source, a.target, POSITIONS.index(a.position)))
    if order == "shuffled":
        return [cands[int(i)] for i in rng.permutation(len(cands))]
    raise UserError(f"unknown candidate order {order!r}; use sampled, shuffled, reversed or sorted")
