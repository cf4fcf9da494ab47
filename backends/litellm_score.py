"""Score mode for LiteLLM models: P(candidate number) from the provider's logprobs/top_logprobs.

The answer prefix is sent as a trailing assistant message (providers that continue a prefilled
answer take it as its start; others answer after it), with max_tokens 3, temperature 0,
logprobs and 20 top_logprobs (OpenAI's most). An approximation, unlike the embedded model's exact
scores:
- P(d) for a number written as one token is that token's probability at the first position
  that is not whitespace (tokens compared without surrounding spaces; a leading whitespace
  token the model chose multiplies in); numbers outside the top 20 get 0;
- a number of several tokens ("10" as "1", "0") is known only along the answer's own path: the
  first token chosen, the rest read from the next position's top_logprobs;
- termination: where the next position is returned and the chosen token was the whole number,
  P(d) is multiplied by the probability that the next token starts no digit (within the top 20).
So the probabilities of 1..n sum to at most 1.
"""

from __future__ import annotations

import math
from typing import Any

TOP_LOGPROBS = 20
"""OpenAI's maximum of alternatives per position."""


def _field(obj: Any, name: str) -> Any:
    return obj.get(name) if isinstance(obj, dict) else getattr(obj, name, None)


def _tops(position: Any) -> dict[str, float]:
    """{token stripped: probability} of one position's alternatives (the chosen token included)."""
    out: dict[str, float] = {}
    alts = list(_field(position, "top_logprobs") or [])
    seen = {str(_field(a, "token")) for a in alts}
    if str(_field(position, "token")) not in seen:  # a provider may list only the others
        alts.append(position)
    for a in alts:
        token, lp = _field(a, "token"), _field(a, "logprob")
        if token is None or lp is None:
            continue
        key = str(token).strip()
        out[key] = out.get(key, 0.0) + math.exp(float(lp))
    return out


def _ends(position: Any | None) -> float:
    """P(the token at position starts no digit) as far as its alternatives tell (1 if unknown)."""
    if position is None:
        return 1.0
    digit = sum(p for t, p in _raw_tops(position).items() if t[:1].isdigit())
    return max(0.0, 1.0 - digit)


def _raw_tops(position: Any) -> dict[str, float]:
    out: dict[str, float] = {}
    for a in _field(position, "top_logprobs") or [position]:
        token, lp = _field(a, "token"), _field(a, "logprob")
        if token is not None and lp is not None:
            out[str(token)] = out.get(str(token), 0.0) + math.exp(float(lp))
    return out


def numbers_from_logprobs(content: list[Any], n: int) -> list[float]:
    """P(1..n) from OpenAI-style logprobs content (one entry per generated position)."""
    lead, pos = 1.0, list(content)
    while pos and not str(_field(pos[0], "token") or "").strip():  # a whitespace token before the number
        lead *= math.exp(float(_field(pos[0], "logprob") or 0.0))
        pos = pos[1:]
    if not pos:
        return [0.0] * n
    first = _tops(pos[0])
    chosen = str(_field(pos[0], "token") or "").strip()
    second = _tops(pos[1]) if len(pos) > 1 else {}
    probs = []
    for d in range(1, n + 1):
        s = str(d)
        p = first.get(s, 0.0)
        if p and chosen == s:
            p *= _ends(pos[1] if len(pos) > 1 else None)
        if s != chosen and chosen and s.startswith(chosen) and chosen.isdigit():
            p += first.get(chosen, 0.0) * second.get(s[len(chosen):], 0.0) * (_ends(pos[2]) if len(pos) > 2 else 1.0)
        probs.append(lead * p)
    return probs
