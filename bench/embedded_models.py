"""Both embedded models at the LLM policy's defaults, answer by answer, through the JSON grammar and free text.

    python bench/embedded_models.py [--quick] [--json PATH] [--floor NAME=VALUE] [--answers 5] [--free 2]

The prompts are exp1's real step prompts (a symbolic session of the random policy, one prompt per
step), built as the LLM policy builds them for each answer path: with the JSON system prompt and
the choice schema (grammar-constrained decoding), or with the paper's free-text format. Every
answer is generated at the defaults (max_tokens 512, temperature 0) by a freshly loaded model and
read by the policy's parser. Per model and path: seconds per answer, generated tokens per second
(completion tokens over the answer's seconds, prompt evaluation included), and the share of answers
that select a candidate. Free text is asked fewer times: a base model fills all 512 tokens.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from gate import Gate  # noqa: E402

MODELS = ("local/smollm2", "local/gemma3-270m")
JSON_PARSE_FLOOR = 1.0  # constrained decoding: every JSON answer parses, for either model


def step_prompts(steps: int, structured: bool) -> list[tuple[list[dict[str, Any]], int]]:
    """(messages, number of candidates) of exp1's first steps, as the LLM policy asks them."""
    import tempfile

    from llmscaffold.backends import register_backend
    from llmscaffold.backends.types import Completion
    from llmscaffold.core.config import make_config
    from llmscaffold.core.presets import get_preset
    from llmscaffold.core.runtime.experiment import run_experiment
    from llmscaffold.core.store import RunStore

    seen: list[tuple[list[dict[str, Any]], int]] = []

    class Recorder:
        prefers_structured = structured

        def __init__(self, model: str, **_: Any) -> None:
            self.model = model

        def complete(self, messages: list[dict[str, Any]], params: dict[str, Any]) -> Completion:
            n = params["json_schema"]["properties"]["selected_action"]["maximum"] if structured else 0
            seen.append(([dict(m) for m in messages], n))
            text = '{"reasoning": "", "selected_action": 1}' if structured else "Selected action is : 1"
            return Completion(text=text, model=self.model)

    register_backend("bench-recorder", Recorder)
    with tempfile.TemporaryDirectory() as tmp, RunStore(os.path.join(tmp, "p.db")) as store:
        cfg = make_config(get_preset("exp1").config, model="bench-recorder", sessions=1, steps=steps, mode="symbolic")
        run_experiment(cfg, store)
    return seen


def sentences_in(messages: list[dict[str, Any]]) -> list[str]:
    """The numbered actions the prompt lists ('N ) Put ...' lines), in order, as the parser gets them."""
    import re

    return re.findall(r"^\d+ \) (.*)$", messages[-1]["content"], flags=re.M)


def answer(model: str, prompts: list[tuple[list[dict[str, Any]], int]], structured: bool,
           verbose: bool = False) -> list[dict[str, float]]:
    """Each prompt answered at the policy's defaults: seconds, tokens and whether it parsed."""
    from llmscaffold.backends import local
    from llmscaffold.core.parsing import ParseError, choice_schema, parse_answer

    local.close_all()  # a fresh load per model and path: no prefix kept from the other path
    backend = local.LocalLlamaBackend(model)
    backend.complete([{"role": "user", "content": "hi"}], {"max_tokens": 1})  # load outside the timing
    out = []
    for messages, n in prompts:
        sentences = sentences_in(messages)
        n = n or len(sentences)
        params: dict[str, Any] = {"max_tokens": 512, "temperature": 0.0}
        if structured:
            params["json_schema"] = choice_schema(n)
        c = backend.complete(messages, params)
        try:
            parse_answer(c.text, n, sentences, structured=structured)
            ok = 1.0
        except ParseError:
            ok = 0.0
        if verbose:
            print(f"    {model} answered: {c.text[:300]!r}")
        out.append({"s": c.latency_s, "gen": c.completion_tokens, "prompt": c.prompt_tokens,
                    "tok_s": c.completion_tokens / c.latency_s, "ok": ok})
    local.close_all()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    Gate.add_arguments(ap, "2 JSON answers and 1 free-text answer per model")
    ap.add_argument("--answers", type=int, default=5, help="JSON answers per model (default 5)")
    ap.add_argument("--free", type=int, default=2, help="free-text answers per model (default 2)")
    ap.add_argument("--verbose", action="store_true", help="print the start of every answer")
    args = ap.parse_args(argv)
    gate = Gate("embedded_models", args)
    from llmscaffold.backends import local

    problems = [p for p in (local.model_problem(m) for m in MODELS) if p]
    if problems:
        print(f"bench/embedded_models.py needs both embedded models: {problems[0]}", file=sys.stderr)
        return 2
    n_json, n_free = (2, 1) if args.quick else (args.answers, args.free)
    prompts = {True: step_prompts(n_json, True), False: step_prompts(n_free, False)}
    threads = local.LocalLlamaBackend(MODELS[0]).n_threads
    gate.note(f"n_threads={threads} of {local.available_cores()} cores; load {os.getloadavg()[0]:.1f}; exp1 step "
              "prompts, max_tokens 512, temperature 0")
    for model in MODELS:
        short = model.split("/", 1)[1].replace("-", "_")
        for structured, path in ((True, "json"), (False, "free")):
            rows = answer(model, prompts[structured], structured, args.verbose)
            what = f"{model}, {'JSON grammar' if structured else 'free text'}"
            gate.figure(f"{short}_{path}_s", f"{what}: seconds per answer", [r["s"] for r in rows], "answers",
                        op="<=", fmt=".2f", unit="s")
            gate.figure(f"{short}_{path}_tokens_per_s", f"{what}: generated tokens per second",
                        [r["tok_s"] for r in rows], "answers", fmt=".1f")
            gate.figure(f"{short}_{path}_parsed", f"{what}: answers that select a candidate", [r["ok"] for r in rows],
                        "answers", floor=JSON_PARSE_FLOOR if structured else None, fmt=".0%")
            gate.note(f"{what}: prompt tokens {[int(r['prompt']) for r in rows]}, "
                      f"generated {[int(r['gen']) for r in rows]}")
    return gate.finish()


if __name__ == "__main__":
    sys.exit(main())
