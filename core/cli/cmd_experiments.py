"""`llmscaffold experiments`: the paper's experiment presets and where each comes from."""

from __future__ import annotations

import argparse
import json
import sys

from llmscaffold.core.cli.flags import add_examples, add_shared


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `experiments` command."""
    p = sub.add_parser("experiments", help="list the paper's experiment presets with their provenance",
                       description="List the presets `llmscaffold run PRESET` accepts.")
    add_shared(p, "json")
    add_examples(p, "llmscaffold experiments", "llmscaffold experiments --json")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the preset table (or its JSON)."""
    from llmscaffold.backends.local_models import KNOWN_MODELS, names
    from llmscaffold.core.presets import preset_table

    rows = preset_table()
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    for r in rows:
        prov = r["provenance"]
        weights = ",".join(f"{k}={v:g}" for k, v in r["position_weights"].items())
        print(f"{r['name']:<6} {r['summary']}")
        print(f"       {r['sessions']} sessions x {r['steps']} steps, policy {r['policy']} ({r['model']}), "
              f"mode {r['mode']}, position weights {weights}, {r['max_reasks']} re-asks, "
              f"object order {r['object_order']}, physics {r['physics']}")
        src = r["sources"]
        for label, key in (("mode", "mode"), ("weights", "position_weights"), ("re-asks", "max_reasks"),
                           ("object order", "object_order"), ("physics", "physics")):
            print(f"       source of {label}: {src[key]}")
        print(f"       paper: {prov['section']}, {prov['figure']}")
        print(f"       reported: {prov['reported']}")
        if prov["compare_with"]:
            print(f"       compare with: {', '.join(prov['compare_with'])}")
    print("\nrun one with `llmscaffold run exp1` (flags override, e.g. --policy random --mode symbolic;\n"
          "--policy-option max_reasks=N; a --config file with object_order \"fixed\" keeps the given order)")
    print("embedded models for --model, offline with the 'local' extra: "
          + "; ".join(f"{m} ({KNOWN_MODELS[m].note})" for m in names()))
    return 0
