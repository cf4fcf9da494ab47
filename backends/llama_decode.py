"""Decoding for the embedded model: the evaluated prompt prefix kept, the grammar asked about the
chosen token first and about the whole vocabulary only when it refuses that token."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from typing import Any

import numpy as np

# llama-cpp-python's sampler chain runs the grammar over every token of the vocabulary at every
# step (49,152 for SmolLM2), which costs more than the model itself. llama.cpp's own tools check
# the token the model prefers first and fall back to the whole vocabulary when it is refused;
# the result is the same token whenever the preferred one is allowed, which here is nearly always.

_TOKEN_DATA = np.dtype([("id", np.int32), ("logit", np.float32), ("p", np.float32)], align=True)


@dataclass
class Generated:
    """What one decoding produced."""

    text: str
    prompt_tokens: int
    completion_tokens: int
    finish_reason: str


def use_chat_template(llm: Any, template: str) -> None:
    """Prompt llm with this Jinja chat template (for a GGUF that carries none, e.g. a base model)."""
    llm._llmscaffold_template = template
    llm._llmscaffold_formatter = None


def chat_template(llm: Any) -> str | None:
    """The chat template prompts for llm are built with: the one given to it, else its GGUF's, else None."""
    given = getattr(llm, "_llmscaffold_template", None)
    if given is not None:
        return given
    if llm.chat_format == "chat_template.default":
        return llm.metadata.get("tokenizer.chat_template")
    return None


def can_decode(llm: Any) -> bool:
    """True if this model's prompts can be built here (a chat template given or carried by its GGUF)."""
    return chat_template(llm) is not None


def _formatter(llm: Any) -> Any:
    fmt = getattr(llm, "_llmscaffold_formatter", None)
    if fmt is None:
        from llama_cpp import llama_chat_format

        # built as llama-cpp-python builds its handler for the GGUF's template, so the prompt is
        # the one create_chat_completion would send
        eos, bos = llm.token_eos(), llm.token_bos()
        fmt = llama_chat_format.Jinja2ChatFormatter(
            template=chat_template(llm),
            eos_token=llm._model.token_get_text(eos) if eos != -1 else "",
            bos_token=llm._model.token_get_text(bos) if bos != -1 else "",
            stop_token_ids=[eos],
        )
        llm._llmscaffold_formatter = fmt
    return fmt


def prompt_text(llm: Any, messages: list[dict[str, Any]]) -> tuple[str, bool]:
    """(the chat prompt for messages with the assistant turn opened, whether a BOS must be added)."""
    result = _formatter(llm)(messages=messages)
    return result.prompt, not result.added_special


def prompt_tokens(llm: Any, messages: list[dict[str, Any]], answer_start: str = "") -> list[int]:
    """The tokens of the chat prompt for messages, generation prompt included (then answer_start)."""
    text, add_bos = prompt_text(llm, messages)
    return llm.tokenize((text + answer_start).encode("utf-8"), add_bos=add_bos, special=True)


def evaluate_prompt(llm: Any, tokens: list[int], reuse: bool) -> None:
    """Evaluate tokens into llm's KV cache (its logits then follow the last one), reusing a shared prefix."""
    # keep the KV cache of the longest prefix this prompt shares with what was evaluated last
    keep = 0
    if reuse and llm.n_tokens > 0:
        seen = llm.input_ids[: llm.n_tokens]
        limit = min(len(seen), len(tokens) - 1)  # at least one token is evaluated for fresh logits
        same = np.asarray(tokens[:limit], dtype=np.intc) == seen[:limit]
        keep = limit if same.all() else int(np.argmin(same))
    if keep == 0 or not llm._ctx.kv_cache_seq_rm(-1, keep, -1):
        llm.reset()
        keep = 0
    llm.n_tokens = keep
    llm.eval(tokens[keep:])


class _Grammar:
    """A llama.cpp grammar sampler, applied to one candidate or to the whole vocabulary."""

    def __init__(self, llm: Any, text: str) -> None:
        import llama_cpp

        self._lib = llama_cpp
        self._ptr = llama_cpp.llama_sampler_init_grammar(llm._model.vocab, text.encode("utf-8"), b"root")
        if not self._ptr:
            raise ValueError("llama.cpp cannot build the grammar")
        self._one = np.zeros(1, dtype=_TOKEN_DATA)
        self._all = np.zeros(llm.n_vocab(), dtype=_TOKEN_DATA)
        self._all["id"] = np.arange(llm.n_vocab(), dtype=np.int32)

    def _apply(self, cells: np.ndarray) -> None:
        arr = self._lib.llama_token_data_array(
            data=cells.ctypes.data_as(self._lib.llama_token_data_p), size=len(cells), selected=-1, sorted=False)
        self._lib.llama_sampler_apply(self._ptr, ctypes.byref(arr))

    def allows(self, token: int) -> bool:
        """True if the grammar accepts token next."""
        self._one["id"], self._one["logit"] = token, 0.0
        self._apply(self._one)
        return bool(np.isfinite(self._one["logit"][0]))

    def mask(self, logits: np.ndarray) -> np.ndarray:
        """logits with every token the grammar refuses next at -inf."""
        self._all["logit"] = logits
        self._apply(self._all)
        return self._all["logit"].copy()

    def accept(self, token: int) -> None:
        """Advance the grammar past token."""
        self._lib.llama_sampler_accept(self._ptr, token)

    def close(self) -> None:
        """Free the sampler."""
        if self._ptr:
            self._lib.llama_sampler_free(self._ptr)
            self._ptr = None


def _pick(logits: np.ndarray, temperature: float, rng: np.random.Generator | None) -> int:
    if temperature <= 0 or rng is None:
        return int(np.argmax(logits))
    # llama-cpp-python's defaults for chat completions: top-k 40, top-p 0.95, min-p 0.05
    top = np.argsort(-logits, kind="stable")[:40]
    z = logits[top] / temperature
    p = np.exp(z - z.max())
    p /= p.sum()
    keep = (np.cumsum(p) - p < 0.95) & (p >= 0.05 * p[0])
    p = np.where(keep, p, 0.0)
    return int(top[rng.choice(len(top), p=p / p.sum())])


def generate(llm: Any, messages: list[dict[str, Any]], max_tokens: int, temperature: float = 0.0,
             seed: int = 0, grammar: str | None = None, reuse_prefix: bool = True) -> Generated:
    """Answer messages with llm, constrained by the GBNF grammar text if given."""
    import llama_cpp

    tokens = prompt_tokens(llm, messages)
    vocab = llm._model.vocab
    rng = np.random.default_rng(seed) if temperature > 0 else None
    g = _Grammar(llm, grammar) if grammar is not None else None
    out: list[int] = []
    finish = "length"
    try:
        evaluate_prompt(llm, tokens, reuse_prefix)
        n_vocab = llm.n_vocab()
        while len(out) < max_tokens and llm.n_tokens < llm.n_ctx():
            logits = np.ctypeslib.as_array(llama_cpp.llama_get_logits_ith(llm._ctx.ctx, -1), shape=(n_vocab,))
            token = _pick(logits, temperature, rng)
            if g is not None and not g.allows(token):
                masked = g.mask(logits)
                if not np.isfinite(masked).any():
                    finish = "stop"  # nothing may follow: the grammar is complete
                    break
                token = _pick(masked, temperature, rng)
            if llama_cpp.llama_vocab_is_eog(vocab, token):
                finish = "stop"
                break
            if g is not None:
                g.accept(token)
            out.append(token)
            llm.eval([token])
    finally:
        if g is not None:
            g.close()
    text = llm.detokenize(out).decode("utf-8", errors="replace")
    return Generated(text=text, prompt_tokens=len(tokens), completion_tokens=len(out), finish_reason=finish)
