"""The per-state cache of layouts and analyses: weak, bounded, and kept only for states asked about twice.

Sessions, affordance labels and searches ask about the same state many times (one question per
candidate action), so caching saves most of the work; most states, though, are asked about once
(a physics result checked, a scene validated, a benchmark's fresh scene). A state read from
scratch is staged: its entry waits among the last STAGE_N such reads and moves into the cache
when the state is asked about again. So a state read once keeps nothing alive for long, and
reading many once-only states allocates no more than it frees (the garbage collector counts
allocations: a cache that grows with every state read brings on its collections, and then full
ones over the whole heap, each as long as thousands of predictions). Predicted states (built by
EffectModel.predict when asked for) go into the cache directly: their sessions go on from them.

Entries are keyed by id(state) and hold their state weakly: an entry goes when its state is
freed, and is only used for the very object it was made for (a dead state's id may be reused).
The cache is bounded: at the bound its oldest entry goes for each new one (a dict keeps
insertion order), so a full cache also frees as much as it takes.
"""

from __future__ import annotations

import weakref

from llmscaffold.core.base.types import DEFAULT_DISPLACEMENT, SceneState

from . import scene as _scene
from .layout import Layout, layout_of
from .scene import Analysis, analyse, analyse_moved

_CACHE_MAX = 1024
STAGE_N = 32  # once-read states whose entries wait for a second question


class Pending:
    """An analysis computed on first use: most predicted states are never looked at closely."""

    __slots__ = ("lay", "old", "g", "simple", "displacement", "near", "_ana")

    def __init__(self, lay: Layout, old: Analysis, g: int, simple: bool, displacement: float, near: bool) -> None:
        self.lay, self.old, self.g, self.simple = lay, old, g, simple
        self.displacement, self.near = displacement, near
        self._ana: Analysis | None = None

    def get(self) -> Analysis:
        """The analysis (computed once)."""
        if self._ana is None:
            if self.simple:
                self._ana = analyse_moved(self.lay, self.old, self.g, self.displacement, self.near)
            else:
                self._ana = analyse(self.lay, self.displacement, self.near)
        return self._ana


class _Ref(weakref.ref):
    """A cache entry: a weak reference to a state, with the state's id, layout and analysis (an
    Analysis, a Pending, or None with `old` and `g` when only g moved from the analysis `old`:
    the effect model's common case, which so needs no Pending of its own)."""

    __slots__ = ("key", "lay", "ana", "displacement", "old", "g")

    def get(self) -> Analysis:
        """The analysis (computed once)."""
        ana = self.ana
        if ana is None:
            ana = self.ana = analyse_moved(self.lay, self.old, self.g, self.displacement, True)
            self.old = None
        elif ana.__class__ is Pending:
            ana = self.ana = ana.get()
        return ana


def _forget(ref: _Ref) -> None:
    # the state died: drop its entry, unless the slot already holds a newer one
    key = ref.key
    if _CACHE.get(key) is ref:
        del _CACHE[key]
    elif _STAGED.get(key) is ref:
        del _STAGED[key]


_CACHE: dict[int, _Ref] = {}
_STAGED: dict[int, _Ref] = {}  # entries of states read once, each also in _RING
_RING: list[_Ref | None] = [None] * STAGE_N  # the staged entries, oldest at _next[0]
_next = [0]


def _cache(ref: _Ref) -> None:
    if len(_CACHE) >= _CACHE_MAX:
        del _CACHE[next(iter(_CACHE))]  # the oldest
    _CACHE[ref.key] = ref


def read(state: SceneState, displacement: float = DEFAULT_DISPLACEMENT) -> tuple[Layout, Analysis]:
    """Layout and analysis of a state (validated), cached per state object."""
    key = id(state)
    hit = _CACHE.get(key)
    if hit is not None and hit() is state and hit.displacement == displacement:
        ana = hit.ana
        if ana.__class__ is not Analysis:
            ana = hit.get()
        return hit.lay, ana
    hit = _STAGED.get(key)
    if hit is not None and hit() is state and hit.displacement == displacement:
        del _STAGED[key]  # asked about again: into the cache (its ring slot is reused in turn)
        _cache(hit)
        return hit.lay, hit.ana
    lay = layout_of(state)
    ana = analyse(lay, displacement)
    ref = _Ref(state, _forget)
    ref.key = key
    ref.lay, ref.ana, ref.displacement = lay, ana, displacement
    i = _next[0]
    old = _RING[i]  # the oldest staged entry makes room (if still staged: asked about once only)
    if old is not None and _STAGED.get(old.key) is old:
        del _STAGED[old.key]
    _RING[i] = ref
    _next[0] = i + 1 if i + 1 < STAGE_N else 0
    _STAGED[key] = ref
    return lay, ana


def remember(state: SceneState, lay: Layout, ana: "Analysis | Pending", displacement: float) -> None:
    """Store an analysis (or a pending one) computed elsewhere, e.g. for a predicted state."""
    ref = _Ref(state, _forget)
    ref.key = id(state)
    ref.lay, ref.ana, ref.displacement = lay, ana, displacement
    _cache(ref)


def remember_moved(state: SceneState, lay: Layout, old: Analysis, g: int, displacement: float) -> _Ref:
    """Store a state in which only object g moved from the analysis `old`, g having nothing on it
    before and after (analysed on first use, as analyse_moved); the entry, whose get() gives
    the analysis."""
    ref = _Ref(state, _forget)
    ref.key = id(state)
    ref.lay, ref.ana, ref.displacement, ref.old, ref.g = lay, None, displacement, old, g
    _cache(ref)
    return ref


# scene.py's names for the cache (it cannot import this module: this one imports it)
_scene._CACHE, _scene._CACHE_MAX, _scene.Pending = _CACHE, _CACHE_MAX, Pending
_scene.read, _scene.remember, _scene.remember_moved = read, remember, remember_moved
