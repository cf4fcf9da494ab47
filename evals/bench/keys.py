"""The names bench rows are stored under: a model's key, its observation and its row kind."""

from __future__ import annotations

import hashlib
import json
import re
from typing import Any


def model_key(model: str, client: Any) -> str:
    """The model as stored and reported: its name, plus the options that choose what answers.

    'openai/m', whichever server (--api-base) it is asked at: the same model asked the same thing
    is the same row, as it is the same cache entry. Other identifying options (a GGUF path, a
    mock answer) add '#' and a short hash of their canonical JSON.
    """
    # LLMClient._identity is what its response cache keys on (credentials, transport settings
    # and the address already removed); backends has no public accessor for it.
    ident = {k: v for k, v in (getattr(client, "_identity", None) or {}).items() if k != "api_base"}
    key = model
    if ident:
        blob = json.dumps(ident, sort_keys=True, separators=(",", ":"), default=str).encode()
        key += "#" + hashlib.sha256(blob).hexdigest()[:8]
    return key


def observed_key(key: str, observation: str, size: tuple[int, int]) -> str:
    """The stored model name of an observation: the model key for text (as before pictures), else
    'KEY (text+image 512x384)', so that text and picture answers are rows of the same bench."""
    return key if observation == "text" else f"{key} ({observation} {size[0]}x{size[1]})"


def stored_key(model: str, client: Any, kind: str, observation: str, size: tuple[int, int]) -> str:
    """The model name a row is stored under: observed_key of the model key, marked by the row kind
    (generate: unmarked; score, saycan/<model>, feasible: evals.bench.score_mode.kind_key)."""
    from llmscaffold.evals.bench.score_mode import asked_model, kind_key

    return observed_key(kind_key(model_key(asked_model(model) or model, client), kind), observation, size)


_OBSERVED = re.compile(r"^(?P<model>.+) \((?P<obs>image|text\+image) (?P<size>\d+x\d+)\)$")


def split_observed(key: str) -> tuple[str, str]:
    """observed_key undone: ('KEY', 'text+image 512x384') or (key, 'text')."""
    m = _OBSERVED.match(key)
    return (m["model"], f"{m['obs']} {m['size']}") if m else (key, "text")
