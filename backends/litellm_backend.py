"""The LiteLLM backend: any LiteLLM model string (gpt-4o, anthropic/..., openai/<name> + api_base)."""

from __future__ import annotations

import contextvars
import functools
import json
import logging
import math
import os
import threading
import time
from typing import Any

from llmscaffold.backends.images import TEXT_ONLY_HINT, has_images
from llmscaffold.backends.scrub import redact_url, scrub
from llmscaffold.backends.types import BackendError, Completion, ScoreOptions, Scores, TransientBackendError

_HINT = "or use --model local/smollm2"
# Env names validate_environment lists that have working defaults (ollama on localhost).
_OPTIONAL_ENV_SUFFIXES = ("_API_BASE", "_BASE_URL", "_HOST")
# Options that are ours, not LiteLLM's.
_OWN_OPTIONS = {"structured", "timeout"}
DEFAULT_TIMEOUT_S = 300.0
"""Seconds one model call may take in all (--timeout), whatever the server sends meanwhile."""
READ_TIMEOUT_S = 60.0
"""Seconds one read from the server may wait (shorter when the whole call's deadline is)."""
# (model, api_base) of the servers that refused response_format json_schema in this process.
_JSON_OBJECT_ONLY: set[tuple[str, str]] = set()
log = logging.getLogger(__name__)


def load_litellm() -> Any:
    """Import litellm offline and quiet (its cost map from the package, no banner prints)."""
    os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
    import litellm

    litellm.suppress_debug_info = True
    return litellm


class LiteLLMBackend:
    """Completes through litellm.completion; maps its faults to transient or clear errors."""

    def __init__(self, model: str, structured: bool = False, **options: Any) -> None:
        litellm = load_litellm()
        self.model = model
        """The LiteLLM model string."""
        self.prefers_structured = bool(structured)
        self.deadline_s = check_deadline(options.pop("timeout", DEFAULT_TIMEOUT_S), model)
        """Seconds one call may take in all; past them it is a transient timeout (retried)."""
        self._options = dict(options)
        try:
            litellm.get_llm_provider(model=model, api_base=options.get("api_base"))
        except Exception:
            raise BackendError(
                f"unknown model {model!r}: give a LiteLLM model string (gpt-4o, anthropic/<name>, "
                f"ollama_chat/<name>, openai/<name> with api_base) {_HINT}, scripted or echo",
                model=model,
            ) from None
        self._check_keys()
        base = options.get("api_base")
        self._shown_base = redact_url(str(base), remember=False) if base else "its default address"
        # ?key=K reaches the server on every request (LiteLLM would append the route after it)
        from llmscaffold.backends.query_base import query_options

        self._options.update(query_options(model, self._options, self._shown_base))
        if options.get("api_base") and "input_cost_per_token" not in options and model not in litellm.model_cost:
            # A self-hosted server (llama.cpp, vLLM, LM Studio, our loopback) is free; saying
            # so spares LiteLLM a slow search of its price map on every call.
            self._options.update(input_cost_per_token=0.0, output_cost_per_token=0.0)

    @functools.cached_property
    def accepts_images(self) -> bool:
        """False when LiteLLM's model map says the model takes no images, else True (a model it
        does not know, e.g. openai/<name> on your own server, is taken at its word)."""
        return self.text_only_reason is None

    @functools.cached_property
    def text_only_reason(self) -> str | None:
        """Why the model takes no images (None: it may take them)."""
        try:
            info = load_litellm().get_model_info(self.model)
        except Exception:  # not in the map: a custom or self-hosted model
            return None
        vision = info.get("supports_vision")
        # OpenAI's entries say True for every vision model; elsewhere an unset flag means unknown
        openai = info.get("litellm_provider") in ("openai", "azure") and not self._options.get("api_base")
        if vision is False or (vision is None and openai):
            return "LiteLLM's model map lists no vision support for it"
        return None

    def _check_keys(self) -> None:
        opts = self._options
        if "mock_response" in opts:
            return
        if self.model.startswith("openai/") and opts.get("api_base") and "api_key" not in opts \
                and not os.environ.get("OPENAI_API_KEY"):
            # Local OpenAI-compatible servers (llama.cpp, vLLM, LM Studio) take any key, but
            # the OpenAI client refuses to start without one.
            opts["api_key"] = "no-key-required"
        if "api_key" in opts:
            return
        report = load_litellm().validate_environment(model=self.model, api_base=opts.get("api_base"))
        missing = [k for k in report.get("missing_keys", []) if not k.endswith(_OPTIONAL_ENV_SUFFIXES)]
        if missing:
            names = " and ".join(missing)
            verb = "is" if len(missing) == 1 else "are"
            raise BackendError(f"model {self.model!r}: {names} {verb} not set: export it {_HINT}", model=self.model)

    def complete(self, messages: list[dict[str, Any]], params: dict[str, Any]) -> Completion:
        """One litellm.completion call (no retries here: the client retries)."""
        litellm = load_litellm()
        kwargs: dict[str, Any] = {k: v for k, v in self._options.items() if k not in _OWN_OPTIONS}
        kwargs["timeout"] = min(READ_TIMEOUT_S, self.deadline_s)
        schema = params.get("json_schema")
        start = time.perf_counter()
        try:
            resp, response_format = call_within(
                self.deadline_s, lambda: self._send_structured(litellm, messages, params, kwargs, schema))
        except DeadlinePassed:
            raise TransientBackendError(
                f"model {self.model!r} timed out: no whole answer from {self._where()} within "
                f"{self.deadline_s:g} s (--timeout)", kind="timeout") from None
        except Exception as exc:  # every LiteLLM fault becomes transient or a clear BackendError
            raise self._translate(exc, images=has_images(messages)) from None
        latency = time.perf_counter() - start
        try:
            choice = resp.choices[0]
            text = choice.message.content
        except (AttributeError, IndexError, TypeError):
            text = None
        if not isinstance(text, str):
            raise BackendError(f"model {self.model!r} answered without any text: check the server "
                               f"at {self._where()}", model=self.model)
        usage = getattr(resp, "usage", None)
        return Completion(
            text=text, model=self.model,
            prompt_tokens=int(getattr(usage, "prompt_tokens", 0) or 0),
            completion_tokens=int(getattr(usage, "completion_tokens", 0) or 0),
            cost_usd=_cost(litellm, resp), latency_s=latency,
            finish_reason=getattr(choice, "finish_reason", None), response_format=response_format,
        )

    def score_problem(self) -> str | None:
        """Why this model cannot score, known before asking (LiteLLM's table of provider params), else None."""
        litellm = load_litellm()
        try:
            _, provider, _, _ = litellm.get_llm_provider(model=self.model, api_base=self._options.get("api_base"))
            supported = litellm.get_supported_openai_params(model=self.model, custom_llm_provider=provider)
        except Exception:  # a model LiteLLM knows nothing about: its answer will tell
            return None
        if supported is not None and "logprobs" not in supported:
            return f"its provider ({provider}) returns no logprobs, by LiteLLM's table"
        return None

    def score(self, messages: list[dict[str, Any]], options: ScoreOptions) -> Scores:
        """P(candidate 1..n) from logprobs after the answer prefix (backends.litellm_score: an approximation)."""
        from llmscaffold.backends.litellm_score import TOP_LOGPROBS, numbers_from_logprobs

        if "mock_response" in self._options:  # LiteLLM's mock returns no logprobs: refuse as a provider would
            raise BackendError(f"model {self.model!r} returned no logprobs (a mock_response has none): "
                               "score mode needs them; use --choice generate", model=self.model)
        litellm = load_litellm()
        kwargs: dict[str, Any] = {k: v for k, v in self._options.items() if k not in _OWN_OPTIONS}
        kwargs.setdefault("timeout", 60.0)
        asked = [*messages, {"role": "assistant", "content": options.prefix}]
        try:
            resp = litellm.completion(model=self.model, messages=asked, temperature=0.0, max_tokens=3,
                                      logprobs=True, top_logprobs=TOP_LOGPROBS, num_retries=0, max_retries=0, **kwargs)
        except Exception as exc:
            raise self._translate(exc, images=has_images(messages)) from None
        try:
            content = resp.choices[0].logprobs.content  # type: ignore[union-attr]
        except (AttributeError, IndexError, TypeError):
            content = None
        if not content:
            raise BackendError(f"model {self.model!r} returned no logprobs: its provider cannot score "
                               "candidates; use --choice generate", model=self.model)
        usage = getattr(resp, "usage", None)
        return Scores(probs=numbers_from_logprobs(list(content), options.n), model=self.model,
                      prompt_tokens=int(getattr(usage, "prompt_tokens", 0) or 0),
                      completion_tokens=int(getattr(usage, "completion_tokens", 0) or 0), cost_usd=_cost(litellm, resp))

    def _send(self, litellm: Any, messages: list[dict[str, Any]], params: dict[str, Any],
              kwargs: dict[str, Any]) -> Any:
        """One litellm.completion call with these messages and options."""
        return litellm.completion(
            model=self.model, messages=messages,
            temperature=params.get("temperature", 0.0), max_tokens=params.get("max_tokens", 256),
            num_retries=0, max_retries=0, **kwargs,
        )

    def _send_structured(self, litellm: Any, messages: list[dict[str, Any]], params: dict[str, Any],
                         kwargs: dict[str, Any], schema: dict[str, Any] | None) -> tuple[Any, str | None]:
        """The response and the response_format type it was asked with (None: free text).

        A schema is sent as json_schema; a server that refuses that type (llama.cpp's own
        server takes only text and json_object) is asked again at once with json_object and the
        schema in the prompt, and from then on only so.
        """
        if schema is None:
            return self._send(litellm, messages, params, kwargs), None
        # Providers without structured output get plain text; the caller parses either.
        kwargs = {**kwargs, "drop_params": True}
        server = (self.model, str(self._options.get("api_base")))
        if server not in _JSON_OBJECT_ONLY:
            try:
                return self._send(litellm, messages, params, {**kwargs, "response_format": json_schema_format(schema)}), \
                    "json_schema"
            except Exception as exc:
                if not refuses_json_schema(exc):
                    raise
                log.warning("model %s: the server refused response_format json_schema; asking with json_object "
                            "and the schema in the prompt", self.model)
                _JSON_OBJECT_ONLY.add(server)
        return self._send(litellm, schema_in_prompt(messages, schema), params,
                          {**kwargs, "response_format": json_object_format(schema)}), "json_object"

    def _where(self) -> str:
        # The server as messages name it: never with the password of its user-info or a query value.
        return self._shown_base

    def _translate(self, exc: Exception, images: bool = False) -> Exception:
        litellm = load_litellm()
        msg = _scrub(str(exc).splitlines()[0] if str(exc) else type(exc).__name__, self._options)
        where = self._where()
        if images and isinstance(exc, litellm.BadRequestError) and "image" in msg.lower():
            return BackendError(f"model {self.model!r} refused the image ({msg}): {TEXT_ONLY_HINT}", model=self.model)
        if isinstance(exc, litellm.AuthenticationError):
            env = _key_env(self.model)
            return BackendError(f"model {self.model!r}: the API key was refused; check {env} {_HINT}", model=self.model)
        if isinstance(exc, litellm.RateLimitError):
            return TransientBackendError(f"model {self.model!r} is rate limited: {msg}", kind="rate_limit")
        if isinstance(exc, litellm.Timeout):
            return TransientBackendError(f"model {self.model!r} timed out: {msg}", kind="timeout")
        if "Connection error" in msg or isinstance(exc, litellm.APIConnectionError):
            return TransientBackendError(
                f"model {self.model!r}: cannot reach the server at {where}: "
                f"is it running? set api_base {_HINT}", kind="connection")
        if "Expecting value" in msg or "Received response" in msg:
            return TransientBackendError(
                f"model {self.model!r}: the server at {where} answered garbage "
                f"(not an OpenAI-style JSON answer): check api_base points at a chat-completions server",
                kind="server")
        status = getattr(exc, "status_code", None)
        if isinstance(exc, (litellm.InternalServerError, litellm.ServiceUnavailableError,
                            litellm.BadGatewayError)) or (isinstance(status, int) and status >= 500):
            return TransientBackendError(f"model {self.model!r}: server error: {msg}", kind="server")
        if isinstance(exc, litellm.NotFoundError):
            return BackendError(f"model {self.model!r} was not found by its provider: check the name ({msg})",
                                model=self.model)
        if isinstance(exc, litellm.ContextWindowExceededError):
            return BackendError(f"model {self.model!r}: the prompt is longer than its context window; "
                                "shorten the history or use a larger model", model=self.model)
        return BackendError(f"model {self.model!r} failed: {msg}", model=self.model)


class DeadlinePassed(Exception):
    """A call did not return within its deadline."""


def check_deadline(value: Any, model: str) -> float:
    """value as seconds > 0 (a finite number), else a BackendError in one line."""
    try:
        seconds = float(value)
    except (TypeError, ValueError):
        seconds = math.nan
    if isinstance(value, bool) or not (0 < seconds < math.inf):
        raise BackendError(f"model {model!r}: timeout must be a number of seconds > 0, got {value!r} "
                           f"(default {DEFAULT_TIMEOUT_S:g})", model=model)
    return seconds


def call_within(seconds: float, fn: Any) -> Any:
    """fn() in a daemon thread; DeadlinePassed when it has not returned within `seconds`.

    HTTP clients time out each read, so a server that sends a byte now and then keeps a call
    alive forever; only a clock around the whole call bounds it. The abandoned thread ends at
    the server's next pause longer than the read timeout, or when it closes the connection.
    """
    box: dict[str, Any] = {}
    done = threading.Event()
    context = contextvars.copy_context()  # LiteLLM keeps per-call state in context variables

    def target() -> None:
        try:
            box["value"] = context.run(fn)
        except BaseException as exc:  # noqa: BLE001 - raised again in the caller's thread
            box["error"] = exc
        finally:
            done.set()

    threading.Thread(target=target, name="llm-call", daemon=True).start()
    if not done.wait(seconds):
        raise DeadlinePassed
    if "error" in box:
        raise box["error"]
    return box["value"]


def _cost(litellm: Any, resp: Any) -> float:
    # LiteLLM prices every response while logging it; reuse that rather than price it twice
    # (pricing an unmapped model is slow: it searches the whole map before giving up).
    hidden = getattr(resp, "_hidden_params", None) or {}
    if "response_cost" in hidden:
        return float(hidden["response_cost"] or 0.0)
    try:
        return float(litellm.completion_cost(completion_response=resp) or 0.0)
    except Exception:  # models without a price (local servers, custom names) cost nothing here
        return 0.0


def _key_env(model: str) -> str:
    try:
        missing = load_litellm().validate_environment(model=model).get("missing_keys") or []
    except Exception:
        missing = []
    keys = [k for k in missing if not k.endswith(_OPTIONAL_ENV_SUFFIXES)]
    return " / ".join(keys) if keys else "the provider's API key variable"


def _scrub(text: str, options: dict[str, Any]) -> str:
    # Provider error strings sometimes echo the key back; never let one into a message.
    for name, value in options.items():
        if isinstance(value, str) and len(value) >= 6 and "key" in name.lower():
            text = text.replace(value, "***")
    return scrub(text)  # and every credential of the environment


def json_schema_format(schema: dict[str, Any]) -> dict[str, Any]:
    """response_format asking for JSON that follows schema (OpenAI's structured outputs)."""
    return {"type": "json_schema", "json_schema": {"name": "answer", "schema": schema}}


def json_object_format(schema: dict[str, Any]) -> dict[str, Any]:
    """response_format asking for a JSON object; llama-cpp-python's server also constrains it to schema."""
    return {"type": "json_object", "schema": schema}


def schema_in_prompt(messages: list[dict[str, Any]], schema: dict[str, Any]) -> list[dict[str, Any]]:
    """messages with the schema stated at the end of the system message (a new one if there is none)."""
    rule = ("Answer with one JSON object and nothing else. It must follow this JSON schema: "
            + json.dumps(schema, sort_keys=True))
    out = [dict(m) for m in messages]
    if out and out[0].get("role") == "system" and isinstance(out[0].get("content"), str):
        out[0]["content"] = f"{out[0]['content']}\n\n{rule}"
    else:
        out.insert(0, {"role": "system", "content": rule})
    return out


def refuses_json_schema(exc: Exception) -> bool:
    """True if a failed call reads as the server refusing response_format of type json_schema.

    llama.cpp's server answers HTTP 500 naming the allowed types (text, json_object); others
    answer 400 or 422. A fault that does not name response_format or its types is not a refusal.
    """
    status = getattr(exc, "status_code", None)
    if status is not None and status not in (400, 415, 422, 500, 501):
        return False
    text = str(exc).lower()
    return "json_schema" in text or "json_object" in text or "response_format" in text
