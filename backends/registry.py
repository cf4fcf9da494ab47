"""Backends registered by name or prefix; the built-ins are registered the same way a user's are."""

from __future__ import annotations

import threading
from typing import Any, Callable

from llmscaffold.backends.types import Backend, BackendError

Factory = Callable[..., Backend]
"""factory(model, **options) -> Backend."""

FALLBACK = "*"
"""The key of the factory used for model names nothing else matches (LiteLLM's)."""

_FACTORIES: dict[str, Factory] = {}
_LOCK = threading.Lock()


def register_backend(prefix_or_name: str, factory: Factory) -> None:
    """Register factory(model, **options) for an exact name ('echo'), a prefix ending in '/'
    ('local/'), or '*' for every name nothing else matches. A later registration replaces."""
    if not isinstance(prefix_or_name, str) or not prefix_or_name.strip():
        raise BackendError("register_backend needs a non-empty name or prefix such as 'mine' or 'mine/'")
    if not callable(factory):
        raise BackendError(f"register_backend({prefix_or_name!r}, ...): the factory must be callable")
    with _LOCK:
        _FACTORIES[prefix_or_name] = factory


def registered() -> list[str]:
    """Names and prefixes registered, sorted."""
    with _LOCK:
        return sorted(_FACTORIES)


def through_litellm(model: str) -> bool:
    """Whether a model name is asked through LiteLLM (a provider or a server), not a backend of its own."""
    return isinstance(model, str) and _lookup(model.strip()) is _litellm_factory


def _lookup(model: str) -> Factory | None:
    with _LOCK:
        if model in _FACTORIES:
            return _FACTORIES[model]
        prefixes = [k for k in _FACTORIES if k.endswith("/") and model.startswith(k)]
        if prefixes:
            return _FACTORIES[max(prefixes, key=len)]
        return _FACTORIES.get(FALLBACK)


def get_backend(model: str, **options: Any) -> Backend:
    """The backend for a model name: exact name, then longest prefix, then the fallback."""
    if not isinstance(model, str) or not model.strip():
        raise BackendError("no model given: pass a model name such as local/smollm2, gpt-4o or scripted")
    factory = _lookup(model.strip())
    if factory is None:
        raise BackendError(f"unknown model {model!r}: registered backends are {', '.join(registered())}",
                           model=model)
    try:
        return factory(model.strip(), **options)
    except BackendError:
        raise
    except TypeError as exc:
        raise BackendError(f"model {model!r}: bad option ({exc}); see the backend's documentation",
                           model=model) from None


# --- built-ins: lazy factories, so that importing the package loads neither litellm nor llama.cpp.

def _litellm_factory(model: str, **options: Any) -> Backend:
    from llmscaffold.backends.litellm_backend import LiteLLMBackend

    if model.startswith("litellm/"):
        model = model[len("litellm/"):]
    return LiteLLMBackend(model, **options)


def _local_factory(model: str, **options: Any) -> Backend:
    from llmscaffold.backends.local import LocalLlamaBackend

    return LocalLlamaBackend(model, **options)


def _scripted_factory(model: str, **options: Any) -> Backend:
    from llmscaffold.backends.fakes import ScriptedBackend

    return ScriptedBackend(model=model, **options)


def _echo_factory(model: str, **options: Any) -> Backend:
    from llmscaffold.backends.fakes import EchoBackend

    return EchoBackend(model=model, **options)


def _failing_factory(model: str, **options: Any) -> Backend:
    from llmscaffold.backends.fakes import FailingBackend

    return FailingBackend(model=model, **options)


register_backend(FALLBACK, _litellm_factory)
register_backend("litellm/", _litellm_factory)
register_backend("local/", _local_factory)
register_backend("local", _local_factory)
register_backend("scripted", _scripted_factory)
register_backend("echo", _echo_factory)
register_backend("failing", _failing_factory)
