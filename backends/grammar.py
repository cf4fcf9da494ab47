"""GBNF grammars for the flat JSON answers the embedded model gives, with nesting that does not
grow with a length bound."""

from __future__ import annotations

import json
from typing import Any

# A string bound becomes `char{0,N}`; llama.cpp expands it into N rules, and refuses grammars
# whose repeated rules times repetitions exceed its own threshold, so keep every bound modest.
MAX_STRING_BOUND = 1000
# Enumerate an integer range as literals up to this many values (exact bounds, no digit tricks).
MAX_ENUMERATED_INTS = 1000

_PRELUDE = (
    'ws ::= " "?\n'
    # Any JSON string character but the quote, the backslash and control characters, or an escape.
    'char ::= [^"\\\\\\x00-\\x1F\\x7F] | "\\\\" (["\\\\/bfnrt] | "u" [0-9a-fA-F]{4})\n'
)


class UnsupportedSchema(ValueError):
    """The schema has a shape this compiler does not handle (the caller falls back)."""


def _literal(text: str) -> str:
    # json.dumps gives a JSON string; GBNF literals use the same escapes, so quote that text.
    return json.dumps(json.dumps(text))


def _integer_rule(spec: dict[str, Any]) -> str:
    lo, hi = spec.get("minimum"), spec.get("maximum")
    if isinstance(lo, bool) or isinstance(hi, bool):
        raise UnsupportedSchema("boolean integer bounds")
    if lo is not None and hi is not None:
        lo, hi = int(lo), int(hi)
        if hi < lo:
            raise UnsupportedSchema(f"empty integer range {lo}..{hi}")
        if hi - lo < MAX_ENUMERATED_INTS:
            return " | ".join(json.dumps(str(v)) for v in range(lo, hi + 1))
    if lo is not None and int(lo) >= 1:
        return '[1-9] [0-9]{0,17}'
    if lo is not None and int(lo) >= 0:
        return '"0" | [1-9] [0-9]{0,17}'
    return '"-"? ("0" | [1-9] [0-9]{0,17})'


def _value_rule(spec: Any, bound: int) -> str:
    if not isinstance(spec, dict):
        raise UnsupportedSchema("a property schema that is not an object")
    if "enum" in spec:
        values = spec["enum"]
        if not values or not all(isinstance(v, (str, int)) and not isinstance(v, bool) for v in values):
            raise UnsupportedSchema("an enum of other than strings and integers")
        return " | ".join(_literal(v) if isinstance(v, str) else json.dumps(str(v)) for v in values)
    kind = spec.get("type")
    if kind == "string":
        hi = min(int(spec.get("maxLength", bound)), MAX_STRING_BOUND)
        lo = min(int(spec.get("minLength", 0)), hi)
        return f'"\\"" char{{{lo},{hi}}} "\\""'
    if kind == "integer":
        return _integer_rule(spec)
    if kind == "boolean":
        return '"true" | "false"'
    raise UnsupportedSchema(f"property type {kind!r}")


def string_bound(schema: dict[str, Any], max_tokens: int) -> int:
    """Characters each unbounded string may take so that the whole answer fits max_tokens.

    Under a grammar every token adds at least one character, so N characters never need more
    than N tokens; about 24 tokens are kept for the keys, the number and the braces.
    """
    props = schema.get("properties") or {}
    n = sum(1 for p in props.values() if isinstance(p, dict) and p.get("type") == "string" and "maxLength" not in p)
    return max(8, min(MAX_STRING_BOUND, (int(max_tokens) - 24) // max(1, n)))


def schema_to_gbnf(schema: dict[str, Any], max_tokens: int) -> str:
    """A GBNF grammar for a flat object schema: every property in order, strings bounded.

    Raises UnsupportedSchema for nested objects, arrays and other shapes.
    """
    if not isinstance(schema, dict) or schema.get("type") != "object":
        raise UnsupportedSchema("the top level is not an object")
    props = schema.get("properties")
    if not isinstance(props, dict) or not props:
        raise UnsupportedSchema("an object without properties")
    bound = string_bound(schema, max_tokens)
    rules, parts = [], []
    for i, (name, spec) in enumerate(props.items()):
        rules.append(f"v{i} ::= {_value_rule(spec, bound)}")
        parts.append(f'{_literal(name)} ws ":" ws v{i}')
    body = ' ws "," ws '.join(parts)
    return f'root ::= "{{" ws {body} ws "}}"\n' + "\n".join(rules) + "\n" + _PRELUDE
