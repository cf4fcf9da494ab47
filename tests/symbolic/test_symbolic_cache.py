"""The per-state cache: a state read once is staged, a second question caches it, once-read
states keep nothing alive beyond the staging ring, and the cache stays bounded."""

from __future__ import annotations

import gc

from llmscaffold.core.base.types import Action
from llmscaffold.symbolic import EffectModel
from llmscaffold.symbolic import cache
from llmscaffold.symbolic.layout import Layout
from llmscaffold.symbolic.scene import analyse, layout_of

from symbolic_helpers import scene, spread

MODEL = EffectModel()


def _clear() -> None:
    cache._CACHE.clear()
    cache._STAGED.clear()


def test_a_second_question_caches_the_staged_analysis():
    _clear()
    s = spread(["cube", "cube", "sphere"])
    lay, ana = cache.read(s)
    assert id(s) in cache._STAGED and id(s) not in cache._CACHE
    lay2, ana2 = cache.read(s)  # the staged entry itself, not a new reading
    assert lay2 is lay and ana2 is ana
    assert id(s) in cache._CACHE and id(s) not in cache._STAGED
    assert cache.read(s)[1] is ana
    # a prediction on it is a question too
    t = spread(["cube", "cube", "sphere"])
    MODEL.predict(t, Action(source=1, target=0, position="top"))
    MODEL.predict(t, Action(source=2, target=0, position="next"))
    assert id(t) in cache._CACHE


def test_once_read_states_keep_no_more_than_the_staging_ring():
    _clear()
    states = [scene(["cube", "cube"], [(0.5 + 0.001 * i, -0.2, 0.425), (0.6, 0.2, 0.425)]) for i in range(300)]
    gc.collect()
    before = sum(o.__class__ is Layout for o in gc.get_objects())
    for s in states:
        assert cache.read(s)[1].rels == ()
    gc.collect()
    kept = sum(o.__class__ is Layout for o in gc.get_objects()) - before
    assert kept <= cache.STAGE_N  # the 300 states live on, their readings do not
    assert len(cache._STAGED) <= cache.STAGE_N and not cache._CACHE
    # each answers as a reading from scratch, staged or not
    for s in states[::37]:
        assert cache.read(s)[1].rels == analyse(layout_of(s)).rels


def test_a_staged_entry_goes_with_its_state():
    _clear()
    s = spread(["cube", "sphere"])
    cache.read(s)
    key = id(s)
    del s
    gc.collect()
    assert key not in cache._STAGED


def test_cache_is_bounded_with_states_asked_about_twice():
    _clear()
    states = [spread(["cube", "cube"]) for _ in range(cache._CACHE_MAX + 5)]
    for s in states:
        cache.read(s)
        cache.read(s)
    assert len(cache._CACHE) <= cache._CACHE_MAX
    assert all(cache.read(s)[1].rels == () for s in states)
