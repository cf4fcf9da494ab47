"""Record free-text answers of the embedded model (SmolLM2) on real prompts, once, as data.

Run: python bench/record_answers.py [--out bench/data/answers_smollm2.jsonl] [--states 3] [--samples 4]

For every preset (exp1..exp6b: the variants interesting, novel and tower, cubes and a sphere)
a few scenes are played forward with random actions in symbolic mode, to give relations and a
history; the prompt is what the LLM policy sends in free-text mode (core/prompts.py, the
paper's output format, no JSON schema), with the paper's 10 candidates drawn with
replacement. The model answers at the preset's max_tokens (512); sample 0 at temperature 0
(the paper's setting; greedy, so further samples at 0 would repeat it), samples 1.. at
temperature 0.7 with the sample index as seed. Each row keeps the messages, the candidates'
sentences, the parameters and the answer.

"expected" (the 1-based candidate the answer selects, or "none" when it names no single
action), "kind" and "label_note" are written by hand afterwards (rules: bench/data/README.md). Rerunning keeps the label of every row whose id and
text are unchanged and leaves new or changed answers at null, which bench/decision.py
refuses until they are labelled.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

DEFAULT_OUT = Path(__file__).resolve().parent / "data" / "answers_smollm2.jsonl"
PRESETS = ("exp1", "exp2", "exp3", "exp4", "exp5", "exp6a", "exp6b")
SAMPLE_TEMPERATURE = 0.7


def prompts_for(preset: str, n_states: int) -> list[dict]:
    """[{id, preset, variant, notes, messages, candidates}] for n_states scenes of the preset."""
    from llmscaffold.core import prompts
    from llmscaffold.core.candidates import ActionSampler, make_candidates
    from llmscaffold.core.presets import get_preset
    from llmscaffold.physics import World

    cfg = get_preset(preset).config
    sampler = ActionSampler(positions=cfg.positions, weights=cfg.weights())
    sphere = "sphere" in cfg.objects_text()
    out = []
    with World(cfg.world_config()) as world:
        for s in range(n_states):
            rng = np.random.default_rng([PRESETS.index(preset), s])
            state = world.reset(seed=1000 * PRESETS.index(preset) + s)
            history = []
            for _ in range(int(rng.integers(0, 6))):  # 0 to 5 earlier actions: towers, relations, history
                action = sampler.sample(rng, len(state.objects))
                state = world.execute(action, mode="symbolic").state_after
                history.append(action)
            candidates = make_candidates(rng, state, sampler, k=10, mode="paper")
            # notes as the released code used them: none, the colours note, the sphere note
            notes = [[], ["colors"], ["sphere"] if sphere else ["colors"]][s % 3]
            msgs = prompts.messages(state, history, candidates, variant=cfg.variant, notes=notes)
            out.append({"id": f"{preset}-s{s}", "preset": preset, "variant": cfg.variant, "notes": notes,
                        "history_len": len(history), "messages": msgs,
                        "candidates": [a.sentence(state.objects) for a in candidates]})
    return out


def load_labels(path: Path) -> dict[str, tuple[str, object, str, str]]:
    """{id: (text, expected, kind, label_note)} of an existing file."""
    if not path.is_file():
        return {}
    rows = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    return {r["id"]: (r["text"], r.get("expected"), r.get("kind"), r.get("label_note", "")) for r in rows}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--states", type=int, default=3, help="scenes per preset")
    ap.add_argument("--samples", type=int, default=4, help="answers per prompt (sample 0 at temperature 0)")
    ap.add_argument("--max-tokens", type=int, default=None, help="default: the presets' max_tokens (512)")
    args = ap.parse_args(argv)
    import llama_cpp

    from llmscaffold.backends.local import LocalLlamaBackend
    from llmscaffold.core.config import ExperimentConfig

    max_tokens = args.max_tokens or ExperimentConfig.model_fields["max_tokens"].default
    backend = LocalLlamaBackend("local/smollm2", structured=False)
    old = load_labels(args.out)
    rows = []
    for preset in PRESETS:
        for p in prompts_for(preset, args.states):
            for k in range(args.samples):
                params = {"temperature": 0.0 if k == 0 else SAMPLE_TEMPERATURE, "max_tokens": max_tokens,
                          "sample_index": k}
                c = backend.complete(p["messages"], params)
                rid = f"{p['id']}-k{k}"
                text_old, expected, kind, note = old.get(rid, (None, None, None, ""))
                keep = text_old == c.text
                rows.append({"id": rid, **{key: p[key] for key in ("preset", "variant", "notes", "history_len")},
                             "model": f"local/smollm2 ({backend.path.name}, llama-cpp-python {llama_cpp.__version__})",
                             "params": params, "finish_reason": c.finish_reason,
                             "completion_tokens": c.completion_tokens, "messages": p["messages"],
                             "candidates": p["candidates"], "text": c.text,
                             "expected": expected if keep else None, "kind": kind if keep else None,
                             "label_note": note if keep else ""})
                print(f"{rid}: {c.completion_tokens} tokens, {c.latency_s:.1f} s"
                      f"{'' if keep else ' (needs a label)'}", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("".join(json.dumps(r, ensure_ascii=False) + "\n" for r in rows), encoding="utf-8")
    unlabelled = sum(r["expected"] is None for r in rows)
    print(f"wrote {len(rows)} answers to {args.out}; {unlabelled} need a label")
    return 0


if __name__ == "__main__":
    sys.exit(main())
