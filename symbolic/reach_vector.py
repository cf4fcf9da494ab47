"""Reach curves of the column chain: its steps for all its column states at once in numpy arrays (and one by one).

A column state of at most 5 cubes is one int64: its columns as slots of 12 bits (site << 3 |
height), sorted, empty slots last (all ones). Each step takes every (source slot, target slot,
position) over every state in a handful of array operations, with the chain's own site tables
(release site, reach per level, sites within a footprint); the moves reach_columns hands to the
effect model (a release near a column) and the states that are not all columns go through
ColumnChain itself, so both paths give one distribution. Merging by key (np.unique) is exact:
the masses of equal states are summed.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Mapping

import numpy as np

from llmscaffold.core.base.types import DEFAULT_DISPLACEMENT, SceneState

from .effect import CONTACT_MARGIN
from .reach_columns import ColumnChain, NotColumnar
from .reach_release import GOAL as _GOAL

_BITS = 12
_EMPTY = (1 << _BITS) - 1
_MAX_SITES = _EMPTY >> 3  # site ids below this fit a slot
_SHIFTS = None


class VectorSteps:
    """Array tables of one ColumnChain and its reach curve, step by step."""

    def __init__(self, chain: ColumnChain, max_fallbacks: int = 100_000) -> None:
        if chain.n > 5:
            raise NotColumnar("more than 5 cubes for the vectorised column chain")
        self.c, self.n = chain, chain.n
        self.max_fallbacks = max_fallbacks
        self.shifts = np.arange(self.n, dtype=np.int64) * _BITS
        self._fb: dict[tuple, object] = {}
        self._size = -1
        self._sent: dict[int, bool] = {}
        self._tables()

    def _tables(self, occupied=()) -> None:
        """Release sites of the sites occupied (registered as they are first occupied, so that the
        registry holds the sites columns reach, not all the table), reach and nearness of all sites."""
        c = self.c
        for s in occupied:
            if not self._sent.get(s):
                for pos, _ in c.positions:
                    c._release_site(int(s), pos)
                self._sent[s] = True
        size = len(c.sites)
        if size >= _MAX_SITES:
            raise NotColumnar(f"more than {_MAX_SITES} column sites")
        if size == self._size and not occupied:
            return
        # a site not yet occupied releases nowhere yet (-1): no state holds it, so no move reads it
        self.shift = np.array([[c._shift.get((s, pos), s if pos == "top" else -1) for s in range(size)]
                               for pos, _ in c.positions], dtype=np.int64)
        self.valid = np.array([row + [False] * (self.n + 2 - len(row)) for row in c._valid], dtype=bool)
        xy = np.array(c.sites, dtype=float)
        e = 2 * c.h + CONTACT_MARGIN  # as ColumnChain._is_near
        near = (np.abs(xy[:, None, 0] - xy[None, :, 0]) < e) & (np.abs(xy[:, None, 1] - xy[None, :, 1]) < e)
        np.fill_diagonal(near, False)
        self.near = near
        self._size = size

    # -- keys ---------------------------------------------------------------------------
    def pack(self, slots: np.ndarray) -> np.ndarray:
        """int64 keys of sorted (N, n) slot arrays."""
        return (slots << self.shifts).sum(axis=1)

    def unpack(self, keys: np.ndarray) -> np.ndarray:
        """(N, n) slots of int64 keys."""
        return (keys[:, None] >> self.shifts) & _EMPTY

    def from_chain(self, key: int) -> int:
        """The int64 key of a ColumnChain column key."""
        vals = sorted((q << 3) | h for q, h in self.c.columns(key))
        vals += [_EMPTY] * (self.n - len(vals))
        return sum(v << (_BITS * k) for k, v in enumerate(vals))

    def to_chain(self, slots) -> int:
        """The ColumnChain column key of one row of slots."""
        b = self.c.bits
        return sum(int(v & 7) << (b * int(v >> 3)) for v in slots if v != _EMPTY)

    # -- steps --------------------------------------------------------------------------
    def _add(self, got, mass: float, need: int, out: list, tup: dict) -> float:
        """File one successor from the chain's own path; the mass reaching the goal."""
        if got == _GOAL:
            return mass
        if self.c.height(got) >= need:
            if got.__class__ is tuple:
                tup[got] = tup.get(got, 0.0) + mass
            else:
                out.append((self.from_chain(got), mass))
        return 0.0

    def step(self, keys: np.ndarray, mass: np.ndarray, tup: dict, need: int):
        """One random action from every state: (keys, masses, tuple states, mass reaching the goal)."""
        c, n, goal = self.c, self.n, self.c.goal
        pair = 1.0 / (n * (n - 1))
        slots = self.unpack(keys)
        used = slots != _EMPTY
        site = np.where(used, slots >> 3, 0)
        fresh = [int(q) for q in np.unique(site[used]) if not self._sent.get(int(q))]
        if fresh:
            self._tables(fresh)
        height = np.where(used, slots & 7, 0)
        top = height.max(axis=1)
        out_k, out_m, extra, reached = [], [], [], 0.0
        new_tup: dict = {}
        for a in range(n):
            for b in range(n):
                w_all = (height[:, b] - (a == b)) * height[:, a]
                rows = np.nonzero(w_all > 0)[0]
                if not rows.size:
                    continue
                s_r, h_r, v_r = site[rows], height[rows], slots[rows]
                p, hp, r = s_r[:, a], h_r[:, a], s_r[:, b]
                base = mass[rows] * w_all[rows] * pair
                for pi, (pos, w) in enumerate(c.positions):
                    m = base * w
                    q = self.shift[pi][r]
                    eq = (s_r == q[:, None]) & (h_r > 0)
                    lev = (h_r * eq).sum(axis=1) + 1
                    close = self.near[q[:, None], s_r] & (h_r > 0) & ~eq
                    close[:, a] &= hp > 1  # a lone source column is gone once grasped
                    fb = close.any(axis=1)
                    noop = ~fb & ((q == p) | ~self.valid[q, lev])
                    done = ~fb & ~noop & (lev >= goal)
                    move = ~fb & ~noop & ~done
                    reached += float(m[done].sum())
                    keep = noop & (top[rows] >= need)
                    out_k.append(keys[rows[keep]])
                    out_m.append(m[keep])
                    idx = np.nonzero(move)[0]
                    if idx.size:
                        vn = v_r[idx].copy()
                        vn[:, a] = np.where(hp[idx] > 1, vn[:, a] - 1, _EMPTY)
                        onto = eq[idx].any(axis=1)
                        k_on = np.nonzero(onto)[0]
                        vn[k_on, eq[idx][k_on].argmax(axis=1)] += 1
                        k_new = np.nonzero(~onto)[0]
                        vn[k_new, (vn[k_new] == _EMPTY).argmax(axis=1)] = (q[idx][k_new] << 3) | 1
                        vn.sort(axis=1)
                        hn = np.where(vn == _EMPTY, 0, vn & 7).max(axis=1)
                        ok = hn >= need
                        out_k.append(self.pack(vn[ok]))
                        out_m.append(m[idx][ok])
                    for i in np.nonzero(fb)[0]:
                        key = self.to_chain(v_r[i])
                        fk = (key, int(p[i]), int(r[i]), pos)
                        got = self._fb.get(fk)
                        if got is None:
                            if c.fallbacks >= self.max_fallbacks:
                                raise NotColumnar(f"more than {self.max_fallbacks} moves for the effect model")
                            got = self._fb[fk] = c._fallback(*fk)
                        reached += self._add(got, float(m[i]), need, extra, new_tup)
        for key, mk in tup.items():
            succ_keys, probs = c.successors(key)
            if c.fallbacks > self.max_fallbacks:
                raise NotColumnar(f"more than {self.max_fallbacks} moves for the effect model")
            for k, q in zip(succ_keys, probs):
                reached += self._add(k, mk * q, need, extra, new_tup)
        if extra:
            out_k.append(np.array([k for k, _ in extra], dtype=np.int64))
            out_m.append(np.array([m for _, m in extra], dtype=float))
        if len(c.sites) != self._size:  # the effect model put a cube somewhere new
            self._tables()
        all_k = np.concatenate(out_k) if out_k else np.zeros(0, dtype=np.int64)
        all_m = np.concatenate(out_m) if out_m else np.zeros(0)
        uniq, inv = np.unique(all_k, return_inverse=True)
        return uniq, np.bincount(inv, weights=all_m, minlength=uniq.size), new_tup, reached


def vector_reach(chain: ColumnChain, steps: int, max_states: int = 60_000,
                 max_fallbacks: int = 100_000) -> list[float]:
    """chain_reach of reach_columns, by array steps: P(goal tower by step t), t = 1..steps."""
    if chain.height(chain.start) >= chain.goal:
        return [1.0] * steps
    vs = VectorSteps(chain, max_fallbacks)
    if chain.start.__class__ is tuple:
        keys, mass, tup = np.zeros(0, dtype=np.int64), np.zeros(0), {chain.start: 1.0}
    else:
        keys, mass, tup = np.array([vs.from_chain(chain.start)], dtype=np.int64), np.ones(1), {}
    reached, out, prev = 0.0, [], 1
    for t in range(1, steps + 1):
        size = keys.size + len(tup)
        need = chain.goal - (steps - t)
        # checked before the step (a count, so a scene always gets the same answer): the states held,
        # and, while no state can be dropped yet (need <= 1), the next step's if they grow as in the last
        if size > 3 * max_states or (need <= 1 and size * size > max_states * prev):
            raise NotColumnar(f"{size} column states after step {t - 1}, growing {size / prev:.1f}x a step: "
                              f"past what the exact computation holds ({max_states} a step)")
        prev = max(size, 1)
        keys, mass, tup, got = vs.step(keys, mass, tup, need)
        reached += got
        out.append(min(1.0, reached))
    return out


def column_reach(state: SceneState, position_probs: Mapping[str, float], steps: int,
                 displacement: float = DEFAULT_DISPLACEMENT, goal: int | None = None,
                 max_states: int = 400_000) -> list[float]:
    """P(the goal tower (default: the tallest possible) has stood by step t), t = 1..steps, exactly.

    For the random policy (the sampler's draw: source uniform, target uniform among the others,
    position by `position_probs`) in symbolic mode; NotColumnar when the scene or a state reached
    is not identical cubes in columns, or more than max_states states would be needed.
    """
    chain = ColumnChain(state, position_probs, displacement, goal)
    return chain_reach(chain, steps, max_states)


def chain_reach(chain: ColumnChain, steps: int, max_states: int = 400_000) -> list[float]:
    """The reach curve of a ColumnChain from its start, t = 1..steps."""
    goal = chain.goal
    if chain.height(chain.start) >= goal:
        return [1.0] * steps
    heights: dict[int, int] = {}
    dist = {chain.start: 1.0}
    reached, out = 0.0, []
    for t in range(1, steps + 1):
        need = goal - (steps - t)  # one action raises the tallest column by at most one
        new: dict[int, float] = defaultdict(float)
        for key, mass in dist.items():
            keys, probs = chain.successors(key)
            for k, q in zip(keys, probs):
                if k == _GOAL:
                    reached += mass * q
                    continue
                hk = heights.get(k)
                if hk is None:
                    hk = heights[k] = chain.height(k)
                if hk >= need:
                    new[k] += mass * q
        if len(chain.succ) > max_states:
            raise NotColumnar(f"more than {max_states} column states by step {t}")
        dist = new
        out.append(min(1.0, reached))
    return out


__all__ = ["VectorSteps", "chain_reach", "column_reach", "vector_reach"]
