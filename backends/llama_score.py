"""Score mode for the embedded model: P(each candidate number) after the prompt and an answer prefix,
exact from llama.cpp's logits, the shared prompt evaluated once and every number branched off it.

The probability of the number d is the product of its tokens' probabilities (the canonical
tokenization of prompt + prefix + d) times the probability that the number ends there: that the
next token does not start with a digit. So P("1") excludes "10", "12", ...; the probabilities of
1..n sum to at most 1, the rest being answers that are no candidate number.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from llmscaffold.backends.llama_decode import evaluate_prompt, prompt_text


# one-character strings only: `"" in "0123456789"` would be True
_DIGITS = frozenset("0123456789")


@dataclass
class Scored:
    """What one score evaluation produced."""

    probs: list[float]
    """P(number i) for i = 1..n, unnormalised."""
    prompt_tokens: int
    """Tokens of the prompt and prefix (shared by the candidates)."""
    branch_tokens: int
    """Tokens evaluated after the shared prompt (one per distinct number prefix)."""


def digit_mask(llm: Any) -> np.ndarray:
    """Which tokens of llm's vocabulary start with a digit (would extend a number), cached per model."""
    mask = getattr(llm, "_llmscaffold_digits", None)
    if mask is None:
        # the raw vocabulary text: a leading space shows as a marker (Ġ, ▁), so " 5" is no digit start
        get = llm._model.token_get_text
        mask = np.fromiter((get(t)[:1] in _DIGITS for t in range(llm.n_vocab())), dtype=bool, count=llm.n_vocab())
        llm._llmscaffold_digits = mask
    return mask


def candidate_tokens(llm: Any, messages: list[dict[str, Any]], n: int, prefix: str) -> tuple[list[int], list[list[int]]]:
    """(tokens shared by every candidate's full prompt, each number's own tokens after them)."""
    text, add_bos = prompt_text(llm, messages)
    seqs = [llm.tokenize(f"{text}{prefix}{d}".encode("utf-8"), add_bos=add_bos, special=True) for d in range(1, n + 1)]
    # the tokens all candidates share, but at least one of each number's own: its first token's
    # probability comes from the logits after the shared part
    shared = min(len(s) for s in seqs) - 1
    first = seqs[0]
    for s in seqs[1:]:
        same = np.asarray(s[:shared], dtype=np.int64) == np.asarray(first[:shared], dtype=np.int64)
        shared = shared if same.all() else int(np.argmin(same))
    return list(first[:shared]), [list(s[shared:]) for s in seqs]


def _log_softmax(llm: Any) -> np.ndarray:
    import llama_cpp

    n_vocab = llm.n_vocab()
    logits = np.ctypeslib.as_array(llama_cpp.llama_get_logits_ith(llm._ctx.ctx, -1), shape=(n_vocab,))
    z = logits.astype(np.float64)
    top = z.max()
    return z - (top + np.log(np.exp(z - top).sum()))


def _log_end(logp: np.ndarray, digits: np.ndarray) -> float:
    """log P(the next token starts no digit) from a log-softmax row."""
    rest = logp[~digits]
    top = rest.max()
    return float(top + np.log(np.exp(rest - top).sum()))


def score_numbers(llm: Any, messages: list[dict[str, Any]], n: int, prefix: str,
                  reuse_prefix: bool = True) -> Scored:
    """P(1..n) as the answer after messages' chat prompt and prefix (the caller holds llm's lock)."""
    shared, conts = candidate_tokens(llm, messages, n, prefix)
    longest = max(len(c) for c in conts)
    if len(shared) + longest + 1 > llm.n_ctx():
        raise ValueError(f"the prompt has {len(shared)} tokens, too many for the context window")
    digits = digit_mask(llm)
    evaluate_prompt(llm, shared, reuse_prefix)
    logp = np.zeros(n)
    evaluated = _branch(llm, conts, list(range(n)), 0, len(shared), _log_softmax(llm), digits, logp)
    return Scored(probs=[float(p) for p in np.exp(logp)], prompt_tokens=len(shared), branch_tokens=evaluated)


def _branch(llm: Any, conts: list[list[int]], members: list[int], depth: int, base: int, logp: np.ndarray,
            digits: np.ndarray, acc: np.ndarray) -> int:
    """Add to acc the log-probability of every member's tokens from depth on; tokens evaluated.

    Numbers sharing a token prefix ("1" and "10" where digits are single tokens) share its
    evaluation: the KV cache holds the path to the current node, rolled back after each child.
    """
    groups: dict[int, list[int]] = {}
    for i in members:
        groups.setdefault(conts[i][depth], []).append(i)
    evaluated = 0
    for token, group in groups.items():
        acc[group] += logp[token]
        llm.eval([token])
        evaluated += 1
        after = _log_softmax(llm)
        ended = [i for i in group if len(conts[i]) == depth + 1]
        if ended:
            acc[ended] += _log_end(after, digits)
        deeper = [i for i in group if len(conts[i]) > depth + 1]
        if deeper:
            evaluated += _branch(llm, conts, deeper, depth + 1, base, after, digits, acc)
        # back to the shared prompt plus this node's path, for the next sibling
        llm._ctx.kv_cache_seq_rm(-1, base + depth, -1)
        llm.n_tokens = base + depth
    return evaluated
