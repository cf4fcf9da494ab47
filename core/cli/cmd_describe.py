"""`llmscaffold describe STATE.json`: a state as the LLM sees it (or as JSON with --json)."""

from __future__ import annotations

import argparse

from llmscaffold.core.cli.flags import add_examples, add_shared


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `describe` command."""
    p = sub.add_parser(
        "describe", help="print the prompt a model sees for a state (or its relations as JSON)",
        description="Print the user prompt for a state: the objects sentence, one line per relation "
                    "and numbered candidate actions. STATE.json: {\"objects\": [{\"shape\": \"cube\", "
                    "\"color\": \"red\", \"size\": 0.05}, ...], \"poses\": [[x, y, z, qx, qy, qz, qw], ...]}. "
                    "--seed draws the candidates; --json prints objects, relations, stacks and tower height instead.",
    )
    p.add_argument("state", metavar="STATE.json", help="the state file (minimal form); - reads stdin")
    add_shared(p, "json")
    p.add_argument("--variant", default=None,
                   help="also print this system prompt first (interesting, novel, tower, or a variant file)")
    p.add_argument("--variants-file", default=None, help="file of user-defined variants")
    p.add_argument("--note", action="append", default=[],
                   help="note for the system prompt: colors, sphere, or a sentence (repeatable)")
    p.add_argument("--candidates", type=int, default=10, metavar="K",
                   help="number of candidate actions to list (0: the scene only; default 10)")
    p.add_argument("--candidate-mode", default="paper", help="paper, unique, no_noop or all (default paper)")
    p.add_argument("--positions", default="top,next", help="positions for candidates (default top,next)")
    p.add_argument("--position-weights", default=None, help="e.g. top=2,next=1 (default: that for top,next)")
    add_shared(p, "seed")
    p.add_argument("--object-order", default=None,
                   help="order of objects in the scene sentence, as indices, e.g. 2,0,1,3,4")
    add_examples(p, "llmscaffold describe STATE.json",
                 "llmscaffold describe STATE.json --json",
                 "llmscaffold describe - --variant interesting --candidates 5 --seed 3 < STATE.json")
    p.set_defaults(func=run)


def read_state(path: str):  # -> SceneState
    """Load a state file; every problem is a one-line UserError."""
    import json
    import sys
    from pathlib import Path

    from llmscaffold.core.base.types import SceneState, UserError

    p = Path(path)
    if path != "-" and p.is_dir():
        raise UserError(f"state file {path!r} is a folder; give a JSON file of the state")
    if path != "-" and not p.exists():
        raise UserError(f"state file {path!r} not found")
    if path != "-" and not p.is_file():
        raise UserError(f"state file {path!r} is not a regular file; give a JSON file of the state")
    try:
        data = json.loads(sys.stdin.read() if path == "-" else p.read_text(encoding="utf-8"))
    except RecursionError:
        raise UserError(f"state file {path!r} is nested too deeply to read; a state is two flat lists") from None
    except OSError as exc:
        raise UserError(f"cannot read state file {path!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise UserError(f"state file {path!r} is not a text file") from None
    except json.JSONDecodeError as exc:
        raise UserError(f"state file {path!r} is not valid JSON: {exc.msg} (line {exc.lineno})") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise UserError(f"state file {path!r} cannot be read: {str(exc).splitlines()[0]}") from None
    state = SceneState.from_minimal(data)
    from llmscaffold.symbolic import validate_state

    validate_state(state)
    return state


def _ints(text: str, what: str) -> list[int]:
    from llmscaffold.core.base.types import UserError

    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise UserError(f"cannot read {what} {text!r}; write indices like 2,0,1") from None


def describe_json(state) -> dict:
    """{"objects", "relations" (colour names), "stacks" (bottom to top), "tower_height", ...}."""
    from llmscaffold.symbolic import SceneGraph, off_table, tallest_possible, unsupported

    graph = SceneGraph.from_state(state)
    color = [o.color for o in state.objects]
    problems = unsupported(state)
    return {
        "resting": not problems,
        "unsupported": [{"object": color[i], "state": kind, "why": why} for i, kind, why in problems],
        "off_table": [color[i] for i in off_table(state)],
        "state_id": state.state_id,
        "objects": [{"index": i, "shape": o.shape, "color": o.color, "size": o.size}
                    for i, o in enumerate(state.objects)],
        "relations": [{"kind": r.kind, "subject": color[r.subject], "object": color[r.object]}
                      for r in graph.relations()],
        "stacks": [[color[i] for i in stack] for stack in graph.stacks()],
        "tower_height": graph.tower_height(),
        "tallest_possible": tallest_possible(state.objects),
    }


def run(args: argparse.Namespace) -> int:
    """Print the prompt (or the JSON description) for the state file."""
    import json

    import numpy as np

    from llmscaffold.core import prompts
    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.candidates import ActionSampler, make_candidates, parse_weights

    if args.variants_file and not args.variant:
        raise UserError("--variants-file needs --variant NAME (which of its variants to print)")
    state = read_state(args.state)
    if args.json:
        print(json.dumps(describe_json(state), indent=2))
        return 0
    from llmscaffold.symbolic import off_table, relations, unsupported

    # a state that cannot stand is described as it is, never as a normal scene
    problems = [why for _, _, why in unsupported(state)]
    if problems:
        print("Not a resting state: " + "; ".join(problems) + ".")
        print()
    floor = [state.objects[i].name for i in off_table(state)]
    if floor:  # the prompt names them, as the authors' did, and offers no action on them
        lie, them = ("lies", "it") if len(floor) == 1 else ("lie", "them")
        print(f"Off the table: the {', the '.join(floor)} {lie} on the floor; no candidate moves {them}.")
        print()

    order = prompts.check_order(_ints(args.object_order, "object order"), len(state.objects)) \
        if args.object_order else None
    rels = relations(state)
    if args.variant:
        variants = prompts.load_variants(args.variants_file) if args.variants_file else None
        print(prompts.system_prompt(args.variant, args.note, variants=variants))
        print()
    if not 0 <= args.candidates <= 1000:
        raise UserError(f"--candidates must be between 0 and 1000, got {args.candidates}")
    if args.seed < 0:
        raise UserError(f"--seed must be >= 0, got {args.seed}")
    if args.candidates == 0:
        print(prompts.scene_description(state, order, rels))
        return 0
    positions = tuple(p.strip() for p in args.positions.split(",") if p.strip())
    weights = parse_weights(args.position_weights) if args.position_weights else None
    sampler = ActionSampler(positions=positions, weights=weights)  # type: ignore[arg-type]
    cands = make_candidates(np.random.default_rng(args.seed), state, sampler,
                            k=args.candidates, mode=args.candidate_mode)
    print(prompts.user_prompt(state, [], cands, order, rels))
    return 0
