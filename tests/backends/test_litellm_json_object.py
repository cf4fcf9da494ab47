"""The json_object fallback's pieces: which faults read as a refused json_schema, and the schema in the prompt."""

from __future__ import annotations

import json

from llmscaffold.backends.litellm_backend import json_object_format, refuses_json_schema, schema_in_prompt

SCHEMA = {"type": "object", "properties": {"selected_action": {"type": "integer"}}, "required": ["selected_action"]}


class Fault(Exception):
    def __init__(self, text: str, status_code: int | None) -> None:
        super().__init__(text)
        self.status_code = status_code


def test_llama_cpp_server_s_refusal_reads_as_a_refusal():
    # the message llama.cpp's server (llama-cpp-python 0.3.38) answers with HTTP 500
    text = ("OpenAIException - 1 validation error: {'type': 'literal_error', 'loc': ('body', 'response_format', "
            "'type'), 'msg': \"Input should be 'text' or 'json_object'\", 'input': 'json_schema'}")
    assert refuses_json_schema(Fault(text, 500))
    assert refuses_json_schema(Fault("response_format json_schema is not supported", 400))


def test_other_faults_are_not_refusals():
    assert not refuses_json_schema(Fault("Internal Server Error", 500))  # names no response_format
    assert not refuses_json_schema(Fault("Rate limit: json_schema requests", 429))  # a rate limit stays one
    assert not refuses_json_schema(Fault("Connection error.", None))


def test_schema_goes_into_the_system_message_and_the_callers_messages_are_untouched():
    msgs = [{"role": "system", "content": "Choose one."}, {"role": "user", "content": "1 ) Put it"}]
    out = schema_in_prompt(msgs, SCHEMA)
    assert out[0]["content"].startswith("Choose one.\n\n") and json.dumps(SCHEMA, sort_keys=True) in out[0]["content"]
    assert out[1] == msgs[1] and msgs[0]["content"] == "Choose one."
    bare = schema_in_prompt([{"role": "user", "content": "hi"}], SCHEMA)
    assert bare[0]["role"] == "system" and "JSON schema" in bare[0]["content"] and bare[1]["content"] == "hi"
    assert json_object_format(SCHEMA) == {"type": "json_object", "schema": SCHEMA}
