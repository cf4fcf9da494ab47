"""Reading a model's answer into a Choice: free text ("Selected action is : 10") or JSON.

Free text: the last "Selected action is" mention wins and its whole number is read (the
released code read only the first digit, so 10 became 1). Markdown emphasis, code fences and
headings are ignored. Without such a mention, an unambiguous "I choose action 3" / "Action 3"
/ a bare number is accepted. Out-of-range numbers and refusals raise ParseError.

With a prompt that invites it (tower_ask_new_set), parse_answer also reads a request for a
different set of actions ("Selected action is : a new set", "I would like to ask for a
different set of actions", or {"new_set": true}); see new_set_request for the rules that keep
an ordinary answer from ever reading as one.
"""

from __future__ import annotations

import json
import re
from typing import Any, NamedTuple, Sequence

from llmscaffold.core.base.types import Choice


class ParseError(ValueError):
    """The answer selects no valid candidate; the message says why."""


_WORDS = {
    "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8,
    "nine": 9, "ten": 10, "eleven": 11, "twelve": 12, "thirteen": 13, "fourteen": 14,
    "fifteen": 15, "sixteen": 16, "seventeen": 17, "eighteen": 18, "nineteen": 19, "twenty": 20,
}
# a number word only counts at the end of its line ("is three."), so "is one that ..." is no 3
# a digit run is a whole number only if no decimal, thousands or exponent part follows ("2.5",
# "1,000" and "1e1" are not the action 1)
_NUM = (r"(\d+(?![\d.,]\d)(?![eE][+\-]?\d)|(?:" + "|".join(_WORDS)
        + r")(?=\s*[.)\]>!]*\s*$))")
# what may sit between the key phrase and the number: 'is', ':', '=', '#', brackets, 'action'.
# Punctuation runs and keywords alternate, so the pattern cannot backtrack exponentially.
_PUNCT = r"[\s:=#<\[\(\-]*"
_SEP = _PUNCT + r"(?:(?:is|was|number|no|action|option|choice)\b\.?" + _PUNCT + r")*"
_SELECTED = re.compile(r"selected\s+action\b" + _SEP + _NUM, re.IGNORECASE | re.MULTILINE)
_SELECTED_KEY = re.compile(r"selected\s+action\b\s*(?:is\b|was\b|:|=)", re.IGNORECASE)
_CHOOSE = re.compile(
    r"\b(?:i\s+(?:would\s+|will\s+)?(?:choose|select|pick|go\s+with)|my\s+(?:choice|answer|selection)"
    r"|answer|choice|selection)\b" + _SEP + _NUM,
    re.IGNORECASE | re.MULTILINE,
)
_ACTION = re.compile(r"\b(?:action|option)\s*(?:number\s*|no\.\s*|#\s*)?" + _NUM,
                     re.IGNORECASE | re.MULTILINE)
_BARE = re.compile(r"^\s*[\(\[<#]?\s*(-?\d+)\s*[\)\]>.]?\s*$")
# "3 or 4", "3/4", "3, 4", "3 then 4", "3-4", "3 4": two actions named where one is asked for. Any
# separator (or none but blanks) on the same line counts: the selection is what follows the phrase.
_ALTERNATIVE = re.compile(r"[ \t]*(?:[,;|/&+\-\u2013\u2212][ \t]*)?(?:(?:or|and|then|to)\b[ \t]*)?"
                          r"(?:(?:action|option)[ \t]*)?#?[ \t]*(\d+)(?![\d.,]\d)", re.IGNORECASE)
_MINUS = ("-", "\u2212", "\u2013")
_REASONING = re.compile(r"<reasoning>(.*?)(?:</reasoning>|$)", re.IGNORECASE | re.DOTALL)
_FENCE = re.compile(r"```[a-zA-Z]*")
_REFUSAL = re.compile(
    r"\b(?:none\s+of\s+(?:the|these)|i\s+(?:can(?:'|no)t|cannot|am\s+unable|won't|will\s+not)"
    r"|i'm\s+(?:sorry|unable)|as\s+an\s+ai|unable\s+to\s+(?:choose|select|determine))",
    re.IGNORECASE,
)


# A request names a new set ("a different set of actions", "another list", "new options"); away
# from the "Selected action is" line it also needs a verb of asking in the same clause.
_SET_PHRASE = (r"\b(?:(?:a|the)\s+)?(?:different|new|another|fresh|other)\s+(?:set|list|batch|selection)\b"
               r"(?:\s+of\s+(?:actions|options|alternatives|candidates|choices))?"
               r"|\b(?:different|new|other|fresh|more)\s+(?:actions|options|alternatives|candidates|choices)\b")
_NEW_SET_TAIL = re.compile(_SET_PHRASE, re.IGNORECASE)
_NEW_SET_ASK = re.compile(
    r"\b(?:ask(?:ing)?|request(?:ing)?|like|want|need|prefer|give\s+me|provide|show\s+me|see|get|draw|generate)\b"
    r"[^.\n!?;]{0,40}?(?:" + _SET_PHRASE + ")", re.IGNORECASE)
# "no need to ask for ...", "I don't want a new set", "would not like another list"
_NEGATED = re.compile(r"(?:\b(?:not|no|never|without)|n't|\bnor)\s+(?:\w+\s+){0,2}$", re.IGNORECASE)


class NewSet(NamedTuple):
    """An answer that asks for a different set of actions instead of choosing one."""

    phrase: str
    """The words that asked (or 'new_set: true' for a JSON answer)."""
    reasoning: str
    """The answer's reasoning."""


def _clean(text: str) -> str:
    # emphasis and code markers wrap the key phrase in markdown answers ("**Selected action**: 3")
    text = _FENCE.sub(" ", text)
    text = re.sub(r"[*`_~]", "", text)
    return re.sub(r"^\s*#+\s*", "", text, flags=re.MULTILINE)


def _to_int(tok: str) -> int:
    if tok.lstrip("-").isdigit():
        # a huge number is out of range anyway (and int() refuses strings over 4300 digits):
        # any stand-in above every candidate number does
        return int(tok) if len(tok) <= 30 else 10**30
    return _WORDS[tok.lower()]


def _shown(tok: str) -> str:
    digits = tok.lstrip("-")
    return tok if len(digits) <= 20 else f"{tok[:12]}... (a number of {len(digits)} digits)"


def _checked(tok: str | int, n_candidates: int, where: str) -> int:
    number = tok if isinstance(tok, int) else _to_int(tok)
    if isinstance(tok, int):
        tok = str(tok) if abs(tok) < 10**30 else "a number of more than 30 digits"
    if not 1 <= number <= n_candidates:
        raise ParseError(f"{where} selects action {_shown(tok)}, outside 1..{n_candidates}")
    return number


def _number(clean: str, m: re.Match, n_candidates: int, where: str) -> int:
    """The action a match of a key phrase and _NUM selects: a sign and a second number count."""
    tok = m.group(1)
    start = m.start(1)
    if start > 0 and clean[start - 1] in _MINUS and tok.isdigit():  # "-3" is minus three, not the action 3
        tok = "-" + tok
    number = _checked(tok, n_candidates, where)
    alt = _ALTERNATIVE.match(clean, m.end(1))
    if alt and _to_int(alt.group(1)) != number:
        raise ParseError(f"{where} names two actions ({number} and {_shown(alt.group(1))}); one is asked for")
    return number


def extract_reasoning(text: str, selected_span: tuple[int, int] | None = None) -> str:
    """Text inside <reasoning>...</reasoning>; else the answer without its selection line."""
    m = _REASONING.search(text)
    if m:
        body = m.group(1)
        closed = m.group(0).lower().endswith("</reasoning>")
        cut = None if closed else _SELECTED_KEY.search(body)
        return (body[: cut.start()] if cut else body).strip()
    if selected_span is not None:
        start = text.rfind("\n", 0, selected_span[0]) + 1
        end = text.find("\n", selected_span[1])
        text = text[:start] + (text[end:] if end >= 0 else "")
    return text.strip()


def _reasoning(original: str, clean: str, span: tuple[int, int] | None) -> str:
    # tags are read from the original text, so the reasoning keeps its markdown
    if _REASONING.search(original):
        return extract_reasoning(original)
    return extract_reasoning(clean, span)


def parse_choice(text: str | None, n_candidates: int, sentences: Sequence[str] | None = None) -> Choice:
    """The 1-based selection in a free-text answer; raises ParseError with the reason.

    `sentences` (the candidates' sentences, optional) lets an answer that names the action
    ("Selected action is : Put the red cube on top of the blue cube") be read too.
    """
    if n_candidates < 1:
        raise ValueError("n_candidates must be >= 1")
    if text is None or not text.strip():
        raise ParseError("the answer is empty")
    clean = _clean(text)
    choice = _read_choice(text, clean, n_candidates, sentences)
    if sentences:
        _check_sentences(clean, choice.index, sentences)
    return choice


# "3 ) Put the red cube on top of the blue cube": a number with an action's sentence after it
_NUMBERED = re.compile(r"(?<![\w.])\(?(\d{1,3})\s*[).:]\s*\.?\s*(put\s+the\b[^\n.]*)", re.IGNORECASE)


def _norm(sentence: str) -> str:
    return " ".join(re.sub(r"[^a-z ]", " ", sentence.lower()).split())


def _check_sentences(clean: str, index: int, sentences: Sequence[str]) -> None:
    # A number written with the sentence of another action names two actions: executing either
    # would be a guess (small models copy a candidate's number beside another line's words).
    want = _norm(sentences[index - 1]) if index <= len(sentences) else None
    for m in _NUMBERED.finditer(clean):
        if int(m.group(1)) == index and _norm(m.group(2)) != want:
            raise ParseError(f"the answer gives {index} with another action's words: {m.group(2).strip()[:60]!r}")


def _echoed(clean: str, n_candidates: int, sentences: Sequence[str] | None) -> int | None:
    """N when the answer opens by repeating candidate N's line ("1) Put the ... cube")."""
    m = _NUMBERED.match(clean.lstrip())
    if not sentences or m is None:
        return None
    n = int(m.group(1))
    return n if 1 <= n <= min(n_candidates, len(sentences)) and _norm(m.group(2)) == _norm(sentences[n - 1]) else None


def _read_choice(text: str, clean: str, n_candidates: int, sentences: Sequence[str] | None) -> Choice:
    hits = list(_SELECTED.finditer(clean))
    keys = list(_SELECTED_KEY.finditer(clean))
    if keys and (not hits or keys[-1].start() > hits[-1].start()):
        # the final "Selected action is" carries no number: maybe a sentence, else nothing
        tail = clean[keys[-1].end():].split("\n", 1)[0]
        named = _match_sentence(tail, sentences)
        if named is not None:
            span = (keys[-1].start(), keys[-1].end())
            return Choice(index=named, reasoning=_reasoning(text, clean, span))
        raise ParseError(f"'Selected action is' is not followed by a number: {tail.strip()[:60]!r}")
    if hits:
        m = hits[-1]
        index = _number(clean, m, n_candidates, "'Selected action is'")
        return Choice(index=index, reasoning=_reasoning(text, clean, m.span()))
    echoed = _echoed(clean, n_candidates, sentences)
    if echoed is not None:
        return Choice(index=echoed, reasoning=clean.lstrip().split("\n", 1)[-1].strip())
    return _fallback(text, clean, n_candidates)


def _match_sentence(tail: str, sentences: Sequence[str] | None) -> int | None:
    if not sentences:
        return None
    norm = re.sub(r"[^a-z ]", "", tail.lower()).strip()
    found = [i for i, s in enumerate(sentences, 1) if re.sub(r"[^a-z ]", "", s.lower()).strip() == norm]
    return found[0] if len(found) == 1 else None


def _fallback(text: str, clean: str, n_candidates: int) -> Choice:
    bare = _BARE.match(clean)
    if bare:
        return Choice(index=_checked(bare.group(1), n_candidates, "the answer"), reasoning="")
    chosen = list(_CHOOSE.finditer(clean))
    if chosen:
        m = chosen[-1]
        index = _number(clean, m, n_candidates, "the answer")
        return Choice(index=index, reasoning=_reasoning(text, clean, m.span()))
    if _REFUSAL.search(clean):
        raise ParseError("the answer refuses to select an action")
    mentions = list(_ACTION.finditer(clean))
    numbers = {_to_int(m.group(1)) for m in mentions}
    if len(numbers) == 1:
        m = mentions[-1]
        index = _number(clean, m, n_candidates, "the answer")
        return Choice(index=index, reasoning=_reasoning(text, clean, m.span()))
    if len(numbers) > 1:
        raise ParseError(f"the answer mentions several actions ({', '.join(map(str, sorted(numbers)))}) "
                         "and says 'Selected action is' for none")
    raise ParseError("the answer has no 'Selected action is : <number>'")


def choice_schema(n_candidates: int | None = None, new_set: bool = False) -> dict[str, Any]:
    """JSON schema of the structured answer {"reasoning": str, ["new_set": bool,] "selected_action": int}."""
    selected: dict[str, Any] = {"type": "integer", "minimum": 1}
    if n_candidates is not None:
        selected["maximum"] = int(n_candidates)
    props: dict[str, Any] = {"reasoning": {"type": "string"}}
    if new_set:  # before the number, so a constrained model decides to ask before it picks
        props["new_set"] = {"type": "boolean"}
    props["selected_action"] = selected
    return {"type": "object", "properties": props, "required": list(props), "additionalProperties": False}


CHOICE_SCHEMA: dict[str, Any] = choice_schema()
"""The structured-answer schema without an upper bound (see choice_schema for one)."""


def parse_structured(text: str | dict | None, n_candidates: int) -> Choice:
    """A JSON answer {"reasoning": str, "selected_action": int} as a Choice; raises ParseError."""
    if n_candidates < 1:
        raise ValueError("n_candidates must be >= 1")
    data: Any = text
    if data is None or (isinstance(data, str) and not data.strip()):
        raise ParseError("the answer is empty")
    if isinstance(data, str):
        body = data.strip()
        fenced = re.search(r"```(?:json)?\s*(.*?)```", body, re.DOTALL | re.IGNORECASE)
        if fenced:
            body = fenced.group(1).strip()
        start, end = body.find("{"), body.rfind("}")
        if start < 0 or end < start:
            raise ParseError("the answer holds no JSON object")
        try:
            data = json.loads(body[start : end + 1])
        except json.JSONDecodeError as exc:
            raise ParseError(f"the answer is not valid JSON: {exc.msg}") from None
        except (ValueError, RecursionError) as exc:  # an integer of 4300+ digits, nesting thousands deep
            raise ParseError(f"the answer's JSON cannot be read: {type(exc).__name__}") from None
    if not isinstance(data, dict):
        raise ParseError("the JSON answer is not an object")
    if "selected_action" not in data:
        raise ParseError("the JSON answer has no 'selected_action'")
    raw = data["selected_action"]
    if isinstance(raw, bool):
        raise ParseError(f"'selected_action' is not a whole number: {raw!r}")
    if isinstance(raw, float) and raw.is_integer():
        raw = int(raw)
    if isinstance(raw, str) and raw.strip().isdigit():
        raw = int(raw.strip())
    if not isinstance(raw, int):
        raise ParseError(f"'selected_action' is not a whole number: {raw!r}")
    reasoning = data.get("reasoning", "")
    if not isinstance(reasoning, str):
        reasoning = json.dumps(reasoning)
    return Choice(index=_checked(raw, n_candidates, "'selected_action'"), reasoning=reasoning.strip())


def new_set_request(text: str | None) -> NewSet | None:
    """The request for a different set in a free-text answer, or None.

    Call it only on an answer that selects no action (parse_answer does): a valid choice always
    wins. It reads the text after the last "Selected action is" if that holds no number, else a
    clause that asks for a new set with a verb ("I would like a different set of actions"); a
    negated one ("no need for another set") is no request.
    """
    if text is None or not text.strip():
        return None
    clean = _clean(text)
    keys = list(_SELECTED_KEY.finditer(clean))
    if keys:
        tail = clean[keys[-1].end():].split("\n", 1)[0]
        m = _NEW_SET_TAIL.search(tail)
        if m and not _NEGATED.search(tail[: m.start()]):
            return NewSet(phrase=tail.strip(" \t:=#-")[:80], reasoning=_reasoning(text, clean, (keys[-1].start(), keys[-1].end())))
    for m in _NEW_SET_ASK.finditer(clean):
        if not _NEGATED.search(clean[max(0, m.start() - 40): m.start()]):
            return NewSet(phrase=m.group(0).strip()[:80], reasoning=_reasoning(text, clean, m.span()))
    return None


def _json_new_set(text: str | dict | None) -> NewSet | None:
    data: Any = text
    if isinstance(text, str):
        start, end = text.find("{"), text.rfind("}")
        if start < 0 or end < start:
            return None
        try:
            data = json.loads(text[start : end + 1])
        except (ValueError, RecursionError):
            return None
    if not isinstance(data, dict) or data.get("new_set") is not True:  # only a JSON true asks
        return None
    reasoning = data.get("reasoning", "")
    return NewSet(phrase="new_set: true", reasoning=reasoning.strip() if isinstance(reasoning, str) else "")


def parse_answer(text: str | None, n_candidates: int, sentences: Sequence[str] | None = None, *,
                 structured: bool = False, new_set: bool = False) -> Choice | NewSet:
    """A Choice, or (new_set) a NewSet request; raises ParseError if the answer is neither.

    Structured answers are read as JSON first, then as free text (a model may ignore the schema).
    A JSON answer with "new_set": true asks, whatever number it holds (the prompt says it asks
    instead of choosing); a free-text answer asks only if it selects no action.
    """
    if new_set and structured:
        asked = _json_new_set(text)
        if asked is not None:
            return asked
    try:
        if not structured:
            return parse_choice(text, n_candidates, sentences)
        try:
            return parse_structured(text, n_candidates)
        except ParseError as exc:
            try:
                return parse_choice(text, n_candidates, sentences)
            except ParseError:
                raise exc from None
    except ParseError:
        asked = new_set_request(text) if new_set and isinstance(text, str) else None
        if asked is None:
            raise
        return asked
