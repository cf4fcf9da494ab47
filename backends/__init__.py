"""llmscaffold.backends: LLM access through LiteLLM, the embedded local model, fakes.

    client = LLMClient("local/smollm2", cache=SQLiteCache("runs.sqlite"))  # or gpt-4o, scripted...
    answer = client.complete(messages, temperature=0.0, max_tokens=256, json_schema=schema)
    answers = client.complete_many([{"messages": m} for m in batch])      # concurrent, in order

Model names: any LiteLLM model string (gpt-3.5-turbo, anthropic/<name>, ollama_chat/<name>,
openai/<name> with api_base=...), local/smollm2, local/gemma3-270m or local/path:/file.gguf (in-process
llama.cpp), and the fakes scripted, echo, failing. Add your own with register_backend(name_or_prefix, factory).
"""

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
