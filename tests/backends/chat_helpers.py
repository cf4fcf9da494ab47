"""A small JSON schema and a 3-candidate chat, shared by the embedded-model tests."""

SCHEMA = {
    "type": "object",
    "properties": {"reasoning": {"type": "string"}, "selected_action": {"type": "integer", "minimum": 1, "maximum": 3}},
    "required": ["reasoning", "selected_action"],
}
MSG = [
    {"role": "system", "content": "Which manipulation alternative yields an interesting outcome? Choose one and explain."},
    {"role": "user", "content": "There is a red cube and a green cube in the current scene.\nPossible actions:\n"
                                "1 ) Put the red cube on top of the green cube\n"
                                "2 ) Put the green cube next to the red cube\n"
                                "3 ) Put the green cube on top of the red cube"},
]
