"""Physics labels of generated items: every candidate executed in PyBullet, the symbolic
prediction beside it, and whether the two agree.

Labels come from kinematic mode (the object is put at the release pose and physics settles
it; World.execute(mode="kinematic")), each candidate from the state as a freshly loaded world
holds it (World.put_back where the objects are the same, bit for bit a fresh load), with its own
release seed, so a label depends on the state, the action and the seed only: the same item
gets the same labels in any worker and any order. Items are made in chunks by worker
processes (run_chunks), one reused PyBullet client per worker.
"""

from __future__ import annotations

import hashlib
from typing import Any, Sequence

from llmscaffold.core.base.types import DEFAULT_PHYSICS, Action, SceneState

LABEL_MODE = "kinematic"
AT_REST_S = 0.5  # seconds a scene with precarious stacks must stand untouched to be used
AT_REST_TOL = 0.002  # m: moving less than this while standing counts as at rest
_WORLD: Any = None  # this process's PyBullet world, built on first use


def action_seed(item_key: str, k: int) -> int:
    """The release-jitter seed of candidate k (0-based) of an item."""
    return int(hashlib.sha256(f"{item_key}:{k}".encode()).hexdigest()[:12], 16)


def _world(state: SceneState, physics: str = DEFAULT_PHYSICS) -> Any:
    """This process's world with those physics constants, holding exactly the state, as a freshly
    loaded world holds it."""
    global _WORLD
    if _WORLD is None or _WORLD.config.physics != physics:
        from llmscaffold.core.base.types import WorldConfig
        from llmscaffold.physics import World

        if _WORLD is not None:
            _WORLD.close()
        _WORLD = World.from_state(state, WorldConfig(objects=state.objects, physics=physics))
    elif tuple(_WORLD.config.objects) == tuple(state.objects) and getattr(_WORLD, "_robot", None) is None:
        _WORLD.put_back(state)  # the same objects: moved, not made again (a tenth of the cost)
    else:
        _reload(_WORLD, state)
    return _WORLD


def _reload(world: Any, state: SceneState) -> None:
    """world.load(state) without rebuilding the table: the objects are removed and created anew.

    A fresh simulation costs as much again as an action (resetSimulation and the static bodies);
    this gives step for step the same outcomes (tests/evals/test_gen_suites.py checks labels
    against fresh worlds). It reaches into World's build; where that changes, it loads.
    """
    from llmscaffold.physics import scene

    n_old = len(world.config.objects)
    bodies = getattr(world, "_bodies", None)
    if (bodies is None or not getattr(world, "_built", False) or getattr(world, "_robot", None) is not None
            or scene.solver_iterations(n_old) != scene.solver_iterations(len(state.objects))):
        world.load(state)
        return
    p, cid = world._p, world._cid
    for body in bodies:
        p.removeBody(body, physicsClientId=cid)
    world.config = world.config.model_copy(update={"objects": state.objects})
    world._bodies = [scene.create_object(p, cid, o, pose, world.config.physics)
                    for o, pose in zip(state.objects, state.poses)]


def _on(relations: Sequence[Any]) -> list[list[int]]:
    return sorted([r.subject, r.object] for r in relations if r.kind == "on")


_BEFORE: list[Any] = [None, None]  # the last state labelled and its scene graph (every candidate asks)


def _before(state: SceneState) -> Any:
    """The scene graph of the state before the action, read once for all of an item's candidates."""
    from llmscaffold.symbolic import SceneGraph

    if _BEFORE[0] is not state:
        _BEFORE[:] = [state, SceneGraph.from_state(state)]
    return _BEFORE[1]


def physics_label(state: SceneState, action: Action, seed: int, physics: str = DEFAULT_PHYSICS) -> dict[str, Any]:
    """What the action does in PyBullet (kinematic): status, height, what fell, what rests on what."""
    from llmscaffold.symbolic import SceneGraph

    out = _world(state, physics).execute(action, LABEL_MODE, seed=seed)
    before, after = _before(state), SceneGraph.from_state(out.state_after)
    grasped = before.top_of(action.source)
    return {
        "status": str(getattr(out.status, "value", out.status)),
        "height_after": after.tower_height(),
        "fell": bool(out.fell),
        "displaced": [i for i in out.moved if i != grasped],
        "on": _on(after.relations()),
        "noop": after.relation_triples() == before.relation_triples(),
    }


def symbolic_label(state: SceneState, action: Action, model: Any) -> dict[str, Any]:
    """The symbolic effect model's prediction of the same fields."""
    pred = model.predict(state, action)
    return {
        "status": str(getattr(pred.status, "value", pred.status)),
        "height_after": int(pred.heights),
        "fell": bool(pred.fell),
        "displaced": [i for i in pred.moved if i != pred.grasped],
        "on": _on(pred.relations()),
        "noop": bool(pred.noop),
    }


def at_rest(state: SceneState, physics: str = DEFAULT_PHYSICS) -> bool:
    """Whether the scene stands in PyBullet for AT_REST_S with nothing moving more than AT_REST_TOL."""
    import math

    after = _world(state, physics).simulate(AT_REST_S)
    return all(math.dist(a.position, b.position) < AT_REST_TOL for a, b in zip(state.poses, after.poses))


def label_item(state: SceneState, candidates: Sequence[Action], key: str,
               physics: str = DEFAULT_PHYSICS) -> list[dict[str, Any]]:
    """Labels of every candidate (physics with those constants, symbolic, their agreement, the affordance broken)."""
    from llmscaffold.evals.scoring import affordance_violation
    from llmscaffold.symbolic import EffectModel

    model = EffectModel()
    out = []
    for k, action in enumerate(candidates):
        phys = _guarded(lambda s, a, seed: physics_label(s, a, seed, physics), state, action, action_seed(key, k))
        sym = _guarded(symbolic_label, state, action, model)
        out.append({
            "physics": phys, "symbolic": sym,
            "agrees": phys["height_after"] == sym["height_after"] and phys["fell"] == sym["fell"]
            and "error" not in phys and "error" not in sym,
            "rests_agree": phys["on"] == sym["on"],
            "affordance": affordance_violation(state, action, _after(model, state, action)),
        })
    return out


def _after(model: Any, state: SceneState, action: Action) -> SceneState:
    """The symbolic state after the action (the state before where the model cannot say)."""
    from llmscaffold.core.base.types import UserError

    try:
        return model.predict(state, action).state_after
    except UserError:
        return state


def _guarded(fn: Any, state: SceneState, action: Action, arg: Any) -> dict[str, Any]:
    """The label, or, where reading the outcome fails (an impossible scene after it), an 'error'
    label that agrees with nothing, so the item is marked as a disagreement instead of lost."""
    from llmscaffold.core.base.types import UserError
    from llmscaffold.symbolic import tower_height

    try:
        return fn(state, action, arg)
    except UserError as exc:
        return {"status": "error", "error": str(exc)[:300], "height_after": tower_height(state), "fell": True,
                "displaced": [], "on": [], "noop": False}


def default_workers() -> int:
    """Worker processes for labelling: the CPUs this process may use, at most 8."""
    from llmscaffold.core.runtime.workers import usable_cpus

    return max(1, min(8, usable_cpus()))


def labelling_pool(workers: int) -> Any:
    """A process pool for run_chunks (a context manager), or None for labelling in this process."""
    if workers <= 1:
        return None
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # fork: the workers start at once with the modules already imported (no PyBullet client
    # exists in the parent, so none is shared)
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else "spawn")
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx)


def run_chunks(fn: Any, jobs: list[Any], workers: int, chunk: int = 2, pool: Any = None) -> list[Any]:
    """fn over chunks of jobs, results in job order: in this process (workers=1), in the given
    pool, or in a pool of `workers` processes made for this call. fn's results depend on the jobs alone."""
    chunks = [jobs[i:i + chunk] for i in range(0, len(jobs), chunk)]
    if pool is not None:
        return [r for res in pool.map(fn, chunks) for r in res]
    if workers <= 1 or len(chunks) <= 1:
        return [r for c in chunks for r in fn(c)]
    from llmscaffold.core.runtime.workers import cap_workers

    with labelling_pool(cap_workers(workers, len(chunks))) as own:
        return [r for res in own.map(fn, chunks) for r in res]
