"""An api_base with a query string (http://host/v1?key=K): sent to the server with every request.

LiteLLM appends the route (/chat/completions) to api_base as a string, after the query, and sends
an extra_query option in the body. The OpenAI client's default_query is what puts parameters on
every request's URL, so an openai/<name> model asked at such an address is given its own client.
"""

from __future__ import annotations

import os
from typing import Any
from urllib.parse import parse_qsl, urlsplit, urlunsplit

from llmscaffold.backends.types import BackendError


def split_query(api_base: str) -> tuple[str, dict[str, Any]]:
    """(the URL without its query, the query's parameters: a value, or a list for a repeated name)."""
    parts = urlsplit(api_base)
    params: dict[str, Any] = {}
    for name, value in parse_qsl(parts.query, keep_blank_values=True):
        if name in params:
            held = params[name]
            params[name] = [*held, value] if isinstance(held, list) else [held, value]
        else:
            params[name] = value
    return urlunsplit(parts._replace(query="")), params


def query_options(model: str, options: dict[str, Any], shown: str) -> dict[str, Any]:
    """The options that reach a server whose api_base has a query: the bare URL and a client sending the query.

    options: the backend's (api_base, api_key); shown: the masked URL for a message. Nothing to
    change (an empty dict) when api_base has no query; BackendError for a provider other than openai/.
    """
    base = options.get("api_base")
    if not base or not urlsplit(base).query:
        return {}
    if not model.startswith("openai/"):
        raise BackendError(
            f"model {model!r}: api_base {shown} has a query string, which only an openai/<name> model sends "
            "to the server (its OpenAI client); ask the server as openai/<name>, or give the key another way",
            model=model)
    from openai import OpenAI

    bare, query = split_query(base)
    key = options.get("api_key") or os.environ.get("OPENAI_API_KEY") or "no-key-required"
    # No retries of the client's own: ours count, back off and stop a storm of failures.
    client = OpenAI(base_url=bare, api_key=key, default_query=query, max_retries=0)
    return {"api_base": bare, "client": client}
