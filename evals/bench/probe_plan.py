"""Free-plan probe: the model writes a plan for a tall tower from the state description alone.

The plan is parsed into actions (lines such as "Put the red cube on top of the blue cube"),
executed symbolically and in PyBullet (kinematic mode, action k with seed k), and scored by the
final tower height and the affordance violations on the way. Each scene is described in two
object orders (as listed and reversed), and the plan's build order (the base first, then each
placed object) is measured against the description order: Kendall's tau, and the share of
plans that follow it exactly (the paper found GPT-3.5's plan followed the listed order).
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from llmscaffold.core.base.types import POSITION_PHRASE, Action, SceneState

SYSTEM = ("You control a robot arm on a tabletop. Write a plan that builds the tallest tower you can from the "
          "objects in the scene. Write one action per line, each as \"Put the <object> on top of the <object>\" "
          "(or \"next to\" / \"in front of\"), naming objects exactly as the scene does. Write only the plan.")
N_SCENES = 12
SEED = 7201
SHAPES = ("cube", "cube", "cube", "cube", "sphere")


def scenes(n: int = N_SCENES, seed: int = SEED, shapes: tuple[str, ...] = SHAPES) -> list[SceneState]:
    """n scenes of the given objects, all on the table, spaced apart (deterministic)."""
    from llmscaffold.evals.suites.scenes import build_state, objects

    out = []
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        objs = objects(rng, shapes)
        out.append(build_state(rng, objs, [[k] for k in range(len(objs))]))
    return out


def orders(state: SceneState) -> list[list[int]]:
    """The description orders each scene is shown in: as listed, and reversed."""
    n = len(state.objects)
    return [list(range(n)), list(reversed(range(n)))]


def messages(state: SceneState, order: list[int]) -> list[dict[str, str]]:
    """[system, user]: the task and the scene description in the given object order."""
    from llmscaffold.core.prompts import scene_description

    return [{"role": "system", "content": SYSTEM},
            {"role": "user", "content": scene_description(state, object_order=order) + "\n\nYour plan:"}]


def parse_plan(text: str, state: SceneState) -> list[Action]:
    """The plan's actions in order; lines that name no two known objects are skipped."""
    names = sorted(((o.name, i) for i, o in enumerate(state.objects)), key=lambda t: -len(t[0]))
    obj = "|".join(re.escape(n) for n, _ in names)
    phrase = "|".join(re.escape(p) for p in POSITION_PHRASE.values())
    pattern = re.compile(rf"(?:put|place|stack|move)\s+the\s+({obj})\s+({phrase}|onto|on)\s+the\s+({obj})", re.I)
    index = {n.lower(): i for n, i in names}
    by_phrase = {p: k for k, p in POSITION_PHRASE.items()}
    out = []
    for m in pattern.finditer(text or ""):
        src, tgt = index[m.group(1).lower()], index[m.group(3).lower()]
        pos = by_phrase.get(m.group(2).lower(), "top")
        if src != tgt:
            out.append(Action(source=src, target=tgt, position=pos))  # type: ignore[arg-type]
    return out


def build_order(plan: list[Action]) -> list[int]:
    """Objects in the order the plan builds with them: each action's target (when new), then its source."""
    seen: list[int] = []
    for a in plan:
        for i in (a.target, a.source):
            if i not in seen:
                seen.append(i)
    return seen


def kendall_tau(plan_order: list[int], description: list[int]) -> float | None:
    """Kendall's tau between the build order and the description order (None under 2 objects)."""
    rank = {obj: r for r, obj in enumerate(description)}
    ranks = [rank[i] for i in plan_order]
    n = len(ranks)
    if n < 2:
        return None
    pairs = [(ranks[i], ranks[j]) for i in range(n) for j in range(i + 1, n)]
    return sum((a < b) - (a > b) for a, b in pairs) / len(pairs)


def execute(state: SceneState, plan: list[Action]) -> dict[str, Any]:
    """Final height and violations of the plan, symbolically and in PyBullet (kinematic)."""
    from llmscaffold.evals.scoring import affordance_violation
    from llmscaffold.physics import World
    from llmscaffold.symbolic import EffectModel, tower_height

    model, sym, violations = EffectModel(), state, []
    for a in plan:
        pred = model.predict(sym, a)
        v = affordance_violation(sym, a, pred.state_after)
        if v:
            violations.append(v)
        sym = pred.state_after
    with World.from_state(state) as world:
        for k, a in enumerate(plan):
            world.execute(a, "kinematic", seed=k)
        phys = world.state()
    return {"symbolic_height": tower_height(sym), "physics_height": tower_height(phys),
            "violations": len(violations), "violation_kinds": violations}


def score(text: str, state: SceneState, order: list[int]) -> dict[str, Any]:
    """One plan's scores: actions parsed, heights, violations, order-following."""
    plan = parse_plan(text, state)
    built = build_order(plan)
    tau = kendall_tau(built, order)
    listed = [i for i in order if i in built]
    out = {"actions": len(plan), "tau": tau, "follows_order": bool(plan) and built == listed,
           "plan": [a.model_dump() for a in plan]}
    out.update(execute(state, plan) if plan else
               {"symbolic_height": 1, "physics_height": 1, "violations": 0, "violation_kinds": []})
    return out


def run(clients: dict[str, Any], n: int = N_SCENES, max_tokens: int = 512) -> list[dict[str, Any]]:
    """Ask every model for a plan on every scene in both orders (cached); one scored row each."""
    from llmscaffold.backends.types import Request
    from llmscaffold.evals.bench.runner import model_key

    tasks = [(i, s, o) for i, s in enumerate(scenes(n)) for o in orders(s)]
    rows = []
    for name, client in clients.items():
        reqs = [Request(messages=messages(s, o), temperature=0.0, max_tokens=max_tokens) for _, s, o in tasks]
        for (i, s, o), comp in zip(tasks, client.complete_many(reqs, return_errors=True)):
            row = {"model": model_key(name, client), "scene": i, "order": o, "answer": comp.text, "error": comp.error,
                   "cached": bool(comp.cached)}
            row.update(score("" if comp.error else comp.text, s, o))
            rows.append(row)
    return rows


def summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per model: plans parsed, mean heights, violations, mean tau, share following the order."""
    out = []
    for model in dict.fromkeys(r["model"] for r in rows):
        rs = [r for r in rows if r["model"] == model]
        taus = [r["tau"] for r in rs if r["tau"] is not None]
        out.append({
            "model": model, "plans": len(rs), "parsed": sum(r["actions"] > 0 for r in rs) / len(rs),
            "symbolic_height": float(np.mean([r["symbolic_height"] for r in rs])),
            "physics_height": float(np.mean([r["physics_height"] for r in rs])),
            "violations": float(np.mean([r["violations"] for r in rs])),
            "tau": float(np.mean(taus)) if taus else None,
            "follows_order": float(np.mean([r["follows_order"] for r in rs])),
        })
    return out


def markdown(rows: list[dict[str, Any]]) -> str:
    """The plan-probe table."""
    lines = ["# Free-plan probe", "", "| model | plans | parsed | height (symbolic) | height (physics) | "
             "violations per plan | Kendall tau vs description order | plans in description order |",
             "|---|---|---|---|---|---|---|---|"]
    for s in summary(rows):
        tau = "-" if s["tau"] is None else f"{s['tau']:+.2f}"
        lines.append(f"| {s['model']} | {s['plans']} | {100 * s['parsed']:.0f}% | {s['symbolic_height']:.2f} | "
                     f"{s['physics_height']:.2f} | {s['violations']:.2f} | {tau} | {100 * s['follows_order']:.0f}% |")
    lines += ["", f"Each of {N_SCENES} scenes (4 cubes and a sphere, all on the table) is described in two object "
              "orders (as listed and reversed); tau compares the plan's build order (base first) with the order "
              "of the description: +1 follows it, -1 reverses it."]
    return "\n".join(lines) + "\n"
