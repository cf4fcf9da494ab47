"""Outcome classes and action kinds, read from what was observed (relations and shapes), never predicted.

An outcome class is the change an action made to the relation graph with the objects' names left
out, so "a cube stacked on a cube, tower one higher" is one class whichever cubes they were. An
action kind groups actions by what they handle (shape grasped, shape landed on, position). Both
feed the curious policies' counts and the exploration comparison's coverage.
"""

from __future__ import annotations

from collections import Counter
from typing import Iterable

from llmscaffold.core.base.types import Action, SceneState

from .features import KINDS, Scene, Transition, category, levels, on_maps

OutcomeClass = tuple
"""(status, fell, level change of the grasped object, tower height change, change in #on, #next, #front)."""


def outcome_class(t: Transition) -> OutcomeClass:
    """The transition's outcome class (identity-free change of the relation graph)."""
    scene = Scene(t.state, t.relations)
    g = scene.top_of(t.action.source)
    after = levels(on_maps(scene.n, list(t.relations_after))[0])
    before_n = Counter(k for k, _, _ in t.relations)
    after_n = Counter(k for k, _, _ in t.relations_after)
    return (t.status, bool(t.fell), after[g] - scene.level[g], max(after) - max(scene.level),
            *(after_n[k] - before_n[k] for k in KINDS))


def shape_kind(state: SceneState, relations: Iterable[tuple[str, int, int]], action: Action) -> tuple[str, str, str]:
    """(shape grasped, shape landed on or placed beside, position): progress's groups of actions."""
    scene = Scene(state, tuple(relations))
    g, land = scene.top_of(action.source), scene.top_of(action.target)
    return (state.objects[g].shape, state.objects[land].shape, action.position)


def action_kind(state: SceneState, relations: Iterable[tuple[str, int, int]], action: Action) -> tuple:
    """shape_kind plus the affordance category and the landing level: what novelty predicts outcomes by."""
    rels = tuple(relations)
    scene = Scene(state, rels)
    land = scene.top_of(action.target)
    return (*shape_kind(state, rels, action), category(scene, action), scene.level[land])


def graph_key(state: SceneState, relations: Iterable[tuple[str, int, int]]) -> str:
    """A name-free hash of the relation graph (objects as shapes, edges as relation kinds)."""
    import warnings

    import networkx as nx

    g = nx.DiGraph()
    for i, o in enumerate(state.objects):
        g.add_node(i, shape=o.shape)
    for kind, s, o in relations:
        g.add_edge(s, o, kind=kind)
    with warnings.catch_warnings():  # networkx 3.5 says its directed hashes changed: ours are compared within a run
        warnings.simplefilter("ignore", UserWarning)
        return nx.weisfeiler_lehman_graph_hash(g, node_attr="shape", edge_attr="kind", iterations=3)
