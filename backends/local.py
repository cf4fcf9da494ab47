"""The embedded local model: a GGUF file run in-process by llama-cpp-python (SmolLM2 by default)."""

from __future__ import annotations

import atexit
import copy
import importlib.util
import json
import os
import threading
import time
from pathlib import Path
from typing import Any

from llmscaffold.backends import local_models
from llmscaffold.backends.grammar import UnsupportedSchema, schema_to_gbnf, string_bound
from llmscaffold.backends.llama_decode import can_decode, generate, use_chat_template
from llmscaffold.backends.local_models import known_model
from llmscaffold.backends.model_files import SMOLLM2_FILE, smollm2_path
from llmscaffold.backends.types import BackendError, Completion, ScoreOptions, Scores

__all__ = ["SMOLLM2_FILE", "LocalLlamaBackend", "resolve_model_path", "model_problem", "smollm2_path"]
_INSTALL = ("pip install 'llmscaffold[local]' (on CPUs with AMX build llama-cpp-python with "
            "CMAKE_ARGS=-DGGML_NATIVE=OFF pip install --no-cache-dir llama-cpp-python)")

# One loaded model per (file, context, threads, template) per process, each with its own lock: a
# llama.cpp context is not safe to use from two threads at once, and loading is slow.
_LOADED: dict[tuple[str, int, int, str | None], tuple[Any, threading.Lock]] = {}
_LOAD_LOCK = threading.Lock()


def close_all() -> None:
    """Free every loaded model now (registered at exit)."""
    with _LOAD_LOCK:
        while _LOADED:
            _, (llm, lock) = _LOADED.popitem()
            with lock:
                try:
                    llm.close()
                except Exception:  # pragma: no cover - best effort at shutdown
                    pass


# Llama.__del__ at interpreter teardown runs after llama_cpp's module globals are gone and
# prints a traceback; closing explicitly while the interpreter is whole avoids it.
atexit.register(close_all)


def resolve_model_path(model: str, path: str | os.PathLike[str] | None = None) -> Path:
    """The GGUF file for a known model (local/smollm2, local/gemma3-270m), local/path:/some/file.gguf
    or an explicit path option."""
    if path is None and model.startswith("local/path:"):
        path = model[len("local/path:"):]
    if path is None:
        known = known_model(model)
        if known is not None:
            return known.locate()
        raise BackendError(
            f"unknown local model {model!r}: use {', '.join(local_models.names())}, "
            "local/path:/some/file.gguf or pass path=/some/file.gguf", model=model)
    p = Path(path).expanduser()
    if not p.is_file():
        raise BackendError(f"model {model!r}: GGUF file {p} does not exist; give the path of a .gguf file", model=model)
    return p


def model_problem(model: str) -> str | None:
    """None if model can run here, else why not (one line); a chunked model is assembled if needed."""
    if not llama_available():
        return "llama-cpp-python is not installed"
    try:
        resolve_model_path(model)
    except BackendError as exc:
        return str(exc)
    return None


def llama_available() -> bool:
    """True if llama-cpp-python can be imported here."""
    return importlib.util.find_spec("llama_cpp") is not None


def available_cores() -> int:
    """The CPU cores this process may run on (its affinity mask, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - macOS and Windows
        return os.cpu_count() or 1


def _cpu_times() -> tuple[int, int]:
    """(idle, total) jiffies of all CPUs since boot, from /proc/stat."""
    with open("/proc/stat", encoding="ascii") as f:
        fields = [int(x) for x in f.readline().split()[1:]]
    return fields[3] + (fields[4] if len(fields) > 4 else 0), sum(fields[:8])


def free_cores(window_s: float = 0.2) -> float:
    """How many cores were idle over a short window (the machine's count where unknown)."""
    try:
        idle0, total0 = _cpu_times()
        time.sleep(window_s)
        idle1, total1 = _cpu_times()
    except (OSError, ValueError, IndexError):  # not Linux
        return float(os.cpu_count() or 1)
    if total1 <= total0:
        return float(os.cpu_count() or 1)
    return (idle1 - idle0) / (total1 - total0) * (os.cpu_count() or 1)


def default_threads() -> int:
    """The cores this process may use and that are free now, shared with its sibling workers.

    llama.cpp's threads meet at spinning barriers, so one more thread than free cores makes
    every token many times slower (measured here: 20x with 2 threads beside one busy core).
    A pool sets $LLMSCAFFOLD_PROCESS_SHARE to its size in each worker, so N workers split the
    cores instead of each taking all of them; a lone process takes every free core.
    """
    try:
        share = max(1, int(os.environ.get("LLMSCAFFOLD_PROCESS_SHARE") or 1))
    except ValueError:
        share = 1
    if share not in _THREADS:
        mine = max(1, available_cores() // share)
        # with siblings, they are the load: counting them as busy would halve the share; decided
        # once per process, since each thread count is a model loaded of its own
        _THREADS[share] = mine if share > 1 else max(1, min(mine, int(free_cores() + 0.25)))
    return _THREADS[share]


_THREADS: dict[int, int] = {}


def _load(model: str, path: Path, n_ctx: int, n_threads: int,
          chat_template: str | None = None) -> tuple[Any, threading.Lock]:
    # the template is part of the key: the same file named as local/path:... prompts as its GGUF says
    key = (str(path.resolve()), n_ctx, n_threads, chat_template)
    with _LOAD_LOCK:
        if key in _LOADED:
            return _LOADED[key]
        if not llama_available():
            raise BackendError(f"model {model!r} needs llama-cpp-python: {_INSTALL}", model=model)
        import logging

        import llama_cpp
        import llama_cpp._logger as llama_logger
        from llama_cpp._utils import suppress_stdout_stderr

        try:
            # Llama() sets llama.cpp's log level itself and still prints notes while it builds the
            # context (Gemma 3's SWA cache note): silence the load, as Llama silences its model load.
            # Prompt evaluation would otherwise use every core (n_threads_batch defaults to the
            # CPU count), with the same spinning cost on a busy machine as generation.
            with suppress_stdout_stderr(disable=False):
                llm = llama_cpp.Llama(model_path=str(path), n_ctx=n_ctx, n_threads=n_threads,
                                      n_threads_batch=n_threads, verbose=False, seed=0)
        except Exception as exc:
            raise BackendError(f"model {model!r}: cannot load {path}: {exc}; is it a GGUF file?", model=model) from None
        # and no chatter after it either, not even at llama.cpp's level NONE
        llama_logger.logger.setLevel(logging.CRITICAL + 1)
        if chat_template is not None and "tokenizer.chat_template" not in llm.metadata:
            use_chat_template(llm, chat_template)
        _LOADED[key] = (llm, threading.Lock())
        return _LOADED[key]


def bound_strings(schema: dict[str, Any], max_tokens: int) -> dict[str, Any]:
    """A copy of schema where unbounded string properties get a maxLength that fits max_tokens.

    A small model asked for free reasoning keeps writing until max_tokens cuts the JSON off
    mid-string, which then does not parse; bounding the strings lets the grammar close it.
    """
    out = copy.deepcopy(schema)
    props = out.get("properties")
    if not isinstance(props, dict):
        return out
    budget = string_bound(out, max_tokens)
    for p in props.values():
        if isinstance(p, dict) and p.get("type") == "string" and "maxLength" not in p:
            p["maxLength"] = budget
    return out


def grammar_for(schema: dict[str, Any], max_tokens: int) -> str:
    """The GBNF text that constrains an answer to schema within max_tokens.

    Flat object schemas (the structured answers) compile here, with bounded repetition whose
    nesting does not grow with the bound; llama-cpp-python's own converter turns a maxLength of
    N into N nested groups, which llama.cpp refuses beyond 256. Other shapes fall back to it.
    """
    try:
        return schema_to_gbnf(schema, max_tokens)
    except UnsupportedSchema:
        from llama_cpp.llama_grammar import json_schema_to_gbnf

        return json_schema_to_gbnf(json.dumps(bound_strings(schema, max_tokens)))


_CHECKED: dict[tuple[int, str], str | None] = {}


def grammar_problem(llm: Any, text: str) -> str | None:
    """None if llama.cpp builds this grammar for llm's vocabulary, else why not.

    llama-cpp-python hands a grammar that fails to build to the sampler chain as a null
    pointer, and the process then dies; building it once here first turns that into an error.
    """
    import llama_cpp

    key = (id(llm), text)
    if key not in _CHECKED:
        vocab = llm._model.vocab
        sampler = llama_cpp.llama_sampler_init_grammar(vocab, text.encode("utf-8"), b"root")
        if not sampler:
            _CHECKED[key] = "llama.cpp cannot build the grammar for this JSON schema"
        else:
            llama_cpp.llama_sampler_free(sampler)
            _CHECKED[key] = None
    return _CHECKED[key]


class LocalLlamaBackend:
    """A GGUF model in-process: loaded once per process, serialised per model, schema-constrained."""

    prefers_structured = True
    accepts_images = False
    text_only_reason = "the embedded llama.cpp model reads text only"

    def __init__(self, model: str = "local/smollm2", path: str | os.PathLike[str] | None = None,
                 n_ctx: int = 2048, n_threads: int | None = None, structured: bool | None = None,
                 prefix_cache: bool = True) -> None:
        self.model = model
        """The name the user gave (local/smollm2, local/gemma3-270m, local/path:...)."""
        known = known_model(model) if path is None else None
        self.path = resolve_model_path(model, path)
        """The GGUF file."""
        self.chat_template = known.chat_template if known is not None else None
        """The chat template used where the GGUF carries none (from the table of known models)."""
        self.n_ctx = int(n_ctx)
        """Context window in tokens."""
        self.n_threads = int(n_threads or os.environ.get("LLMSCAFFOLD_LLAMA_THREADS") or default_threads())
        """CPU threads llama.cpp uses (option n_threads, else $LLMSCAFFOLD_LLAMA_THREADS, else default_threads())."""
        default = known.prefers_structured if known is not None else True
        self.prefers_structured = default if structured is None else bool(structured)
        self.prefix_cache = bool(prefix_cache)
        """Reuse the evaluated prompt prefix of the previous call (llama-cpp-python's prefix match)."""
        if not llama_available():
            raise BackendError(f"model {model!r} needs llama-cpp-python: {_INSTALL}", model=model)

    def _grammar(self, llm: Any, schema: dict[str, Any], max_tokens: int) -> str:
        try:
            text = grammar_for(schema, max_tokens)
        except Exception as exc:  # the fallback converter's own refusals
            raise BackendError(f"model {self.model!r}: cannot turn the JSON schema into a grammar ({exc}); "
                               "simplify the schema or answer without structured output", model=self.model) from None
        problem = grammar_problem(llm, text)
        if problem:
            raise BackendError(f"model {self.model!r}: {problem} (max_tokens={max_tokens}); lower max_tokens, "
                               "simplify the schema or answer without structured output", model=self.model)
        return text

    def _check_length(self, llm: Any, messages: list[dict[str, Any]]) -> None:
        # llama-cpp-python only notices an overlong prompt after evaluating what fits, slowly
        # and with a numpy broadcast error; count first (the chat template adds ~8 per message).
        text = "\n".join(str(m.get("content", "")) for m in messages)
        n = len(llm.tokenize(text.encode("utf-8"), add_bos=False)) + 8 * len(messages)
        if n + 16 > self.n_ctx:
            raise BackendError(f"model {self.model!r}: the prompt has about {n} tokens, more than the "
                               f"context window allows (n_ctx={self.n_ctx}); shorten the prompt or raise "
                               "n_ctx", model=self.model)

    def complete(self, messages: list[dict[str, Any]], params: dict[str, Any]) -> Completion:
        """Generate an answer; with params['json_schema'] the output is grammar-constrained JSON."""
        llm, lock = _load(self.model, self.path, self.n_ctx, self.n_threads, self.chat_template)
        max_tokens = int(params.get("max_tokens", 256))
        temperature = float(params.get("temperature", 0.0))
        # Distinct samples at temperature > 0 are distinct seeds: reproducible, yet different.
        seed = int(params.get("seed", params.get("sample_index", 0)))
        schema = params.get("json_schema")
        start = time.perf_counter()
        self._check_length(llm, messages)
        try:
            with lock:
                grammar = self._grammar(llm, schema, max_tokens) if schema is not None else None
                if can_decode(llm):
                    out = generate(llm, messages, max_tokens, temperature, seed, grammar, self.prefix_cache)
                    text, usage, finish = out.text, (out.prompt_tokens, out.completion_tokens), out.finish_reason
                else:  # a GGUF without a chat template: llama-cpp-python's own chat formats
                    text, usage, finish = self._chat_completion(llm, messages, max_tokens, temperature, seed, grammar)
        except BackendError:
            raise
        except ValueError as exc:
            raise BackendError(f"model {self.model!r}: {exc}; shorten the prompt or raise n_ctx "
                               f"(now {self.n_ctx})", model=self.model) from None
        except Exception as exc:  # llama.cpp faults are not transient: retrying would repeat them
            raise BackendError(f"model {self.model!r} failed: {exc}", model=self.model) from None
        return Completion(
            text=text, model=self.model, prompt_tokens=usage[0], completion_tokens=usage[1],
            cost_usd=0.0, latency_s=time.perf_counter() - start, finish_reason=finish,
        )

    def score(self, messages: list[dict[str, Any]], options: ScoreOptions) -> Scores:
        """P(each candidate number 1..n) after the chat prompt and options.prefix (backends.llama_score)."""
        from llmscaffold.backends.llama_score import score_numbers

        llm, lock = _load(self.model, self.path, self.n_ctx, self.n_threads, self.chat_template)
        self._check_length(llm, messages)
        if not can_decode(llm):
            raise BackendError(f"model {self.model!r}: its GGUF has no chat template, which score mode needs "
                               "to open the answer; use --choice generate", model=self.model)
        start = time.perf_counter()
        try:
            with lock:
                out = score_numbers(llm, messages, options.n, options.prefix, self.prefix_cache)
        except ValueError as exc:
            raise BackendError(f"model {self.model!r}: {exc}; shorten the prompt or raise n_ctx", model=self.model) from None
        return Scores(probs=out.probs, model=self.model, prompt_tokens=out.prompt_tokens,
                      completion_tokens=out.branch_tokens, latency_s=time.perf_counter() - start)

    def _chat_completion(self, llm: Any, messages: list[dict[str, Any]], max_tokens: int, temperature: float,
                         seed: int, grammar: str | None) -> tuple[str, tuple[int, int], str | None]:
        from llama_cpp import LlamaGrammar

        if not self.prefix_cache:
            llm.reset()  # forget the evaluated prompt: the next call evaluates all of it
        resp = llm.create_chat_completion(
            messages=messages, max_tokens=max_tokens, temperature=temperature, seed=seed,
            grammar=LlamaGrammar.from_string(grammar, verbose=False) if grammar is not None else None)
        choice, usage = resp["choices"][0], resp.get("usage") or {}
        return (choice["message"].get("content") or "",
                (int(usage.get("prompt_tokens", 0)), int(usage.get("completion_tokens", 0))), choice.get("finish_reason"))
