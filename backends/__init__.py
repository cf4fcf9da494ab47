"""llmscaffold.backends: LLM access through LiteLLM, the embedded local model, fakes."""

from llmscaffold.backends.cache import MemoryCache, ResponseCache, SQLiteCache, cache_key, public_params
from llmscaffold.backends.client import LLMClient
from llmscaffold.backends.fakes import EchoBackend, FailingBackend, ScriptedBackend
from llmscaffold.backends.loopback import LoopbackProcess, LoopbackServer
from llmscaffold.backends.registry import get_backend, register_backend, registered
from llmscaffold.backends.types import Backend, BackendError, Completion, Request, TransientBackendError

DEFAULT_LOCAL_MODEL = "local/smollm2"
"""The embedded model every install with the 'local' extra can run offline."""

__all__ = [
    "DEFAULT_LOCAL_MODEL", "Backend", "BackendError", "Completion", "EchoBackend", "FailingBackend",
    "LLMClient", "LoopbackProcess", "LoopbackServer", "MemoryCache", "Request", "ResponseCache", "SQLiteCache",
    "ScriptedBackend", "TransientBackendError", "cache_key", "get_backend", "public_params",
    "register_backend", "registered",
]
