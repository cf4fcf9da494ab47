"""`llmscaffold run [PRESET]`: run exploration sessions (a paper preset or ad-hoc flags)."""

from __future__ import annotations

import argparse
import json
import sys

from llmscaffold.core.cli.flags import add_examples, add_shared, progress_on


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the `run` command."""
    p = sub.add_parser(
        "run", help="run exploration sessions (paper presets exp1..exp6b or ad-hoc flags)",
        description="Run exploration sessions and record every step in the run store. "
        "Flags override the preset's values. See `llmscaffold experiments` for the presets. --seed draws "
        "each session's scene, object order and candidates (default: the preset's or the config's, else 0). "
        "--json prints the run's summary.",
    )
    p.add_argument("preset", nargs="?", help="a paper experiment: exp1..exp5, exp6a, exp6b")
    p.add_argument("--config", metavar="FILE", help="an ExperimentConfig as .json or .toml (flags override it)")
    p.add_argument("--objects", help="e.g. '5 cubes' or '4 cubes + 1 sphere'")
    p.add_argument("--positions", help="comma-separated subset of top,next,front "
                   "(without --position-weights: the default weights for them)")
    p.add_argument("--position-weights", help="sampling weights, a weight > 0 for every position, e.g. top=2,next=1")
    p.add_argument("--steps", type=int, help="interactions per session (default 10)")
    p.add_argument("--sessions", type=int, help="sessions (default 40)")
    add_shared(p, "seed", seed={"default": None})
    p.add_argument("--policy", help="llm (default), saycan (model score x symbolic feasibility), random, oracle, "
                                    "scripted, or a reference chooser over the candidates an LLM would see: first, "
                                    "oracle-no-sphere (-cone, -lying, -bridge, -topple, -order)")
    p.add_argument("--model", help="model for the llm policy (default local/smollm2, the embedded model; "
                                   "local/gemma3-270m is the second embedded one; the paper used gpt-3.5-turbo)")
    p.add_argument("--variant", help="system prompt: interesting, novel, tower, or a variants file's name")
    p.add_argument("--notes", action="append", help="note appended to the system prompt (colors, sphere, or text); repeatable")
    p.add_argument("--mode", choices=("arm", "kinematic", "symbolic"),
                   help="execution fidelity (presets: arm, as the paper; ad-hoc runs: kinematic)")
    p.add_argument("--object-order", choices=("random", "fixed"),
                   help="random (default, as the authors): each session draws which object takes which index "
                        "(and so its colour and place in the prompt); fixed: the order given, for order-bias studies")
    p.add_argument("--physics", choices=("authors", "tuned-0.6"),
                   help="gravity and friction: authors (default: their BlocksWorld_v4's, friction 0.5) or tuned-0.6 "
                        "(this project's earlier lateral friction 0.6, as runs stored before it had the choice)")
    p.add_argument("--max-reasks", type=int, metavar="N",
                   help="re-asks when an answer does not parse (default 20, as the released code)")
    p.add_argument("--candidates", type=int, help="candidate actions per step (default 10)")
    p.add_argument("--candidate-mode", choices=("paper", "unique", "no_noop", "all"),
                   help="paper: k with replacement (default); unique; no_noop; all")
    p.add_argument("--temperature", type=float, help="sampling temperature (default 0)")
    p.add_argument("--choice", choices=("generate", "score"),
                   help="generate: sample and parse an answer (default, the paper); score: choose from the "
                        "model's probabilities of the candidate numbers (embedded or logprob models)")
    p.add_argument("--max-tokens", type=int, help="completion token limit per call")
    p.add_argument("--api-base", metavar="URL",
                   help="OpenAI-compatible server for --model openai/<name> (llama.cpp server, vLLM, LM Studio)")
    add_timeout_flag(p)
    add_observation_flags(p)
    p.add_argument("--policy-option", action="append", metavar="KEY=VALUE",
                   help="extra policy option (VALUE as JSON, else text), e.g. max_reasks=5; repeatable; "
                   "no credentials (they would be stored): use the provider's environment variable")
    p.add_argument("--name", help="label for an ad-hoc run (default: the preset's name or 'adhoc')")
    add_shared(p, "db")
    p.add_argument("--workers", type=int, default=1, help="worker processes (results do not depend on it)")
    add_executor_flags(p)
    p.add_argument("--resume", action="store_true",
                   help="continue the latest run with this config (skip done sessions, continue partial ones)")
    p.add_argument("--run", dest="run_id", metavar="RUN_ID",
                   help="resume this run with its stored config (only --api-base and --timeout may change: the server)")
    p.add_argument("--takeover", action="store_true",
                   help="resume even though another live process holds the run (that process then stops)")
    add_shared(p, "json", "no_progress", "quiet")
    add_examples(p, "llmscaffold run exp3 --policy random",
                 "llmscaffold run exp6b --model gpt-3.5-turbo --workers 4",
                 "llmscaffold run exp3 --resume --json --quiet")
    p.set_defaults(func=run)


def add_observation_flags(p: argparse.ArgumentParser, several: bool = False) -> None:
    """--observation and --image-size (run; bench takes several observations, comma-separated)."""
    p.add_argument("--observation", metavar="text|image|text+image" + (",..." if several else ""),
                   help="what the model is shown: text (default, the paper's prompt), image (the scene's "
                        "picture with the instructions and candidates, no state description) or text+image "
                        "(the prompt plus the picture), for vision models such as gpt-4o"
                        + ("; several, comma-separated, compare them on the same items" if several else ""))
    p.add_argument("--image-size", metavar="WxH",
                   help="size of the picture sent with an image observation (default 512x384)")


def observation_options(args: argparse.Namespace, several: bool = False) -> dict:
    """The observation flags as options ({} when neither is given); UserError on a bad value."""
    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.observation import check_observation, parse_size

    out: dict = {}
    if getattr(args, "observation", None) is not None:
        modes = [m.strip() for m in args.observation.split(",") if m.strip()] if several else [args.observation]
        if not modes:
            raise UserError("--observation is empty; give text, image or text+image")
        modes = [check_observation(m) for m in modes]
        out["observations" if several else "observation"] = modes if several else modes[0]
    if getattr(args, "image_size", None) is not None:
        out["image_size"] = parse_size(args.image_size)
        asked = out.get("observations") or [out.get("observation", "text")]
        options = getattr(args, "policy_option", None) or []
        by_option = any(o.partition("=")[0].strip() == "observation" for o in options)
        if not by_option and not any(m != "text" for m in asked):
            raise UserError("--image-size applies to an image observation: add --observation image or text+image")
    return out


def add_timeout_flag(p: argparse.ArgumentParser) -> None:
    """--timeout SECONDS (run, bench, reproduce): the deadline of one model call, all of it."""
    p.add_argument("--timeout", type=float, metavar="SECONDS",
                   help="longest one call to a model's server may take in all (default 300); past it the "
                        "call counts as a transient failure and is retried")


def client_flags(args: argparse.Namespace) -> dict:
    """The server options given by --api-base and --timeout ({} when neither is)."""
    out: dict = {}
    if getattr(args, "api_base", None):
        out["api_base"] = args.api_base
    if getattr(args, "timeout", None) is not None:
        out["timeout"] = args.timeout
    return out


def add_executor_flags(p: argparse.ArgumentParser) -> None:
    """--executor, --address, --rpm, --tpm (run and bench)."""
    p.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local: this machine's processes (default); ray: tasks on a Ray cluster")
    p.add_argument("--address", metavar="ADDR",
                   help="with --executor ray: an existing cluster (HOST:PORT or auto); default: start a local one")
    p.add_argument("--rpm", type=int, metavar="N",
                   help="requests per minute per model, shared by every worker (a provider limits the key)")
    p.add_argument("--tpm", type=int, metavar="N", help="tokens per minute per model, shared by every worker")


def rate_limit(args: argparse.Namespace):  # -> RateLimit | None
    """The shared RateLimit the flags ask for, or None."""
    from llmscaffold.core.base.types import UserError

    if args.rpm is None and args.tpm is None:
        return None
    from llmscaffold.backends.ratelimit import RateLimit

    try:
        return RateLimit(rpm=args.rpm, tpm=args.tpm)
    except ValueError as exc:
        raise UserError(str(exc)) from None


_CONFIG_FLAGS = (
    "objects", "positions", "position_weights", "steps", "sessions", "seed", "policy", "model", "variant",
    "notes", "mode", "candidates", "candidate_mode", "temperature", "max_tokens", "name", "object_order",
    "max_reasks", "physics",
)


def build_config(args: argparse.Namespace):  # -> ExperimentConfig
    """The config from the preset or --config file (if any) and the flags given."""
    from llmscaffold.backends.registry import through_litellm
    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.config import ExperimentConfig, load_config, make_config, refuse_workers
    from llmscaffold.core.presets import get_preset

    if args.preset and args.config:
        raise UserError("give a preset or --config FILE, not both")
    base = get_preset(args.preset).config if args.preset else None
    if args.config:
        data = _read_config_file(args.config)
        refuse_workers(data, f"config file {args.config}")
        base = load_config(data, f"config file {args.config}")
    overrides = {f: getattr(args, f, None) for f in _CONFIG_FLAGS}
    if overrides["candidates"] is not None and overrides["candidates"] < 1:
        raise UserError(f"--candidates must be at least 1, got {overrides['candidates']}")
    _check_api_base(args.api_base)
    seen = observation_options(args)
    server = client_flags(args)
    if getattr(args, "choice", None):
        seen = {**seen, "choice": args.choice}
    if args.policy_option or server or seen:
        options = dict(base.policy_options) if base is not None else {}
        options.update(_policy_options(args.policy_option or []))
        options.update(seen)  # kept in the run's config: a resume shows the model the same
        if server:
            options["client_options"] = {**options.get("client_options", {}), **server}
        overrides["policy_options"] = options
    policy = overrides["policy"] or (base.policy if base is not None else "llm")
    model = overrides["model"] or (base or ExperimentConfig()).model
    if args.timeout is not None and (policy not in ("llm", "saycan") or not through_litellm(model)):
        who = f"the {policy} policy" if policy not in ("llm", "saycan") else model
        raise UserError(f"--timeout is the deadline of a call to a model's server; {who} asks none "
                        "(it runs in this process): drop --timeout")
    if seen and policy not in ("llm", "saycan"):
        flags = "--choice" if set(seen) == {"choice"} else "--observation, --image-size and --choice"
        raise UserError(f"{flags} apply to the llm and saycan policies, not {policy}")
    if base is not None and overrides["policy"] not in (None, base.policy) and overrides["name"] is None:
        # 'exp2 --policy random' is the paper's baseline for exp2: name it so
        overrides["name"] = f"{base.name}-{overrides['policy']}"
    # --positions without --position-weights: make_config drops the base's weights for the
    # defaults of the new positions; workers is run_experiment's argument, not the config's
    from llmscaffold.core.store.variants import pin_variant_files

    return pin_variant_files(make_config(base, **overrides))


def _check_api_base(url: str | None) -> None:
    from llmscaffold.core.base.types import UserError

    # an empty value (an unset variable in a script) would send the key to the provider's default server
    if url is not None and not url.strip():
        raise UserError("--api-base is empty; give the server's URL, e.g. http://127.0.0.1:8080/v1, or drop it")


def _refuse_changes_on_resume(args: argparse.Namespace) -> None:
    """UserError for --run ID with flags that would change the recorded run (all but --api-base)."""
    from pathlib import Path

    from llmscaffold.core.base.types import UserError

    given = [f"--{f.replace('_', '-')}" for f in _CONFIG_FLAGS if getattr(args, f, None) is not None]
    given += ["--policy-option"] if args.policy_option else []
    given += [f for f in ("--observation", "--image-size", "--choice") if getattr(args, f[2:].replace("-", "_"), None)]
    given += ["--config"] if args.config else []
    if args.preset or given:
        what = ", ".join(([args.preset] if args.preset else []) + given)
        raise UserError(f"--run {args.run_id} resumes a recorded run with its stored config (only --api-base and "
                        f"--timeout may change); drop {what}, or start a new run without --run")
    _check_api_base(args.api_base)
    if not Path(args.db).exists():
        raise UserError(f"--db {args.db} does not exist, so it holds no run {args.run_id!r}; "
                        "give the store the run was recorded in with --db PATH")


def _resumed_config(store, args: argparse.Namespace):  # -> ExperimentConfig | None
    """For --run ID: None (the stored config), or the stored config with another --api-base or --timeout."""
    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.config import ExperimentConfig

    server = client_flags(args)
    if not server:
        return None
    stored = store.run(args.run_id).experiment_config()
    if stored.policy not in ("llm", "saycan"):
        flags = " and ".join(f"--{k.replace('_', '-')}" for k in server)
        raise UserError(f"{flags}: run {args.run_id} uses the {stored.policy} policy, which asks no model")
    options = dict(stored.policy_options)
    options["client_options"] = {**options.get("client_options", {}), **server}
    return ExperimentConfig.model_validate({**stored.model_dump(mode="json"), "policy_options": options})


def _read_config_file(path: str) -> dict:
    from pathlib import Path

    from llmscaffold.core.base.types import UserError

    p = Path(path)
    if not p.is_file():
        raise UserError(f"--config {path}: no such file")
    try:
        if p.suffix == ".toml":
            import tomllib

            data = tomllib.loads(p.read_text(encoding="utf-8"))
        elif p.suffix == ".json":
            data = json.loads(p.read_text(encoding="utf-8"))
        else:
            raise UserError(f"--config {path}: use a .json or .toml file")
    except (ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, UserError):
            raise
        raise UserError(f"--config {path} is not valid {p.suffix[1:].upper()}: {str(exc).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise UserError(f"--config {path}: expected a table/object of config fields")
    return data


def _policy_options(items: list[str]) -> dict:
    from llmscaffold.core.base.types import UserError

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UserError(f"--policy-option {item!r}: write KEY=VALUE, e.g. max_reasks=5")
        try:
            out[key.strip()] = json.loads(value)
        except ValueError:
            out[key.strip()] = value
    return out


def run(args: argparse.Namespace) -> int:
    """Run (or resume) the sessions, then print the summary."""
    from llmscaffold.core.base.types import UserError
    from llmscaffold.core.runtime.executors import make_executor
    from llmscaffold.core.runtime.experiment import run_experiment
    from llmscaffold.core.store import RunStore, run_summary
    from llmscaffold.core.store.variants import check_variants_unchanged

    if args.takeover and not (args.resume or args.run_id):
        raise UserError("--takeover only applies when resuming: add --resume or --run RUN_ID")
    if args.run_id is not None:
        _refuse_changes_on_resume(args)
    config = build_config(args) if args.run_id is None else None
    executor, limit = make_executor(args.executor, args.workers, args.address), rate_limit(args)
    with RunStore(args.db) as store:
        if args.run_id is not None:
            config = _resumed_config(store, args)
        elif args.resume:
            check_variants_unchanged(store, config)
            _refuse_resume_of_nothing(store, config)
        run_id = run_experiment(
            config, store, workers=args.workers, resume=args.resume or args.run_id is not None,
            progress=progress_on(args), run_id=args.run_id, takeover=args.takeover,
            executor=executor, rate_limit=limit,
        )
        summary = run_summary(store, run_id)
        store.check_run_on_disk(run_id)  # "recorded in X" only when X still holds it
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        _print_text(summary, args.db)
    return 0


def _refuse_resume_of_nothing(store, config) -> None:
    """--resume with no run of this config to continue while another run is unfinished: one line naming
    that run (the flags differ from the run's, so a new run would start silently beside it)."""
    from llmscaffold.core.base.types import UserError

    if store.latest_run(config) is not None:
        return
    unfinished = [r for r in store.runs() if r.status != "done"]
    if unfinished:
        r = unfinished[-1]
        raise UserError(f"--resume found no run with these settings in the store, but run {r.run_id} ({r.name}, "
                        f"{r.status}) is unfinished: continue it with `llmscaffold run --run {r.run_id} --db "
                        f"{store.path}`, or drop --resume to start a new run")


def _print_text(s: dict, db: str) -> None:
    heights = " ".join("-" if h is None else f"{h:.2f}" for h in s["mean_max_height_per_step"])
    who = s["policy"] + (f" ({s['model']}, {s['variant']})" if s["model"] else "")
    print(f"run {s['run_id']} ({s['status']}): {s['sessions_done']}/{s['sessions']} sessions x {s['steps']} steps, "
          f"{s['objects']}, positions {','.join(s['positions'])}, policy {who}, mode {s['mode']}")
    print(f"tallest possible tower {s['tallest_possible']}: reached in {s['sessions_reaching_tallest']} "
          f"of {s['sessions']} sessions")
    print(f"mean tower height after each step: {heights}")
    if s["model_calls"]:
        print(f"model calls {s['model_calls']} ({s['cached_calls']} cached), tokens "
              f"{s['prompt_tokens']}+{s['completion_tokens']}, cost ${s['cost_usd']:.4f}")
    print(f"recorded in {db}")
